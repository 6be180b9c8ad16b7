//! Tangential wheel/rail forces: creepages from the wheelset's kinematics, Kalker's linear coefficients from his
//! table, Shen-Hedrick-Elkins saturation, and Polach's method as a second choice.
//!
//! Contact frame: x in the rolling direction, y lateral in the contact plane, spin about the contact normal.
//! Linear theory (Kalker): `Fx = -G a b C11 xi_x`, `Fy = -G a b C22 xi_y - G (ab)^(3/2) C23 phi`,
//! `Mz = G (ab)^(3/2) C23 xi_y - G (ab)^2 C33 phi`, with `a` the semi-axis in the rolling direction, `b` lateral,
//! G the shear modulus, creepages `xi_x`, `xi_y` (-) and spin `phi` (1/m). Forces act on the wheel.

use super::hertz::Material;
use nalgebra::SMatrix;
use std::sync::OnceLock;

/// Kalker's creep coefficients C11, C22, C23, C33 at one ellipse shape and Poisson ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kalker {
    pub c11: f64,
    pub c22: f64,
    pub c23: f64,
    pub c33: f64,
}

struct Row {
    g: f64,
    c: [[f64; 3]; 3], // [coef][nu = 0, 0.25, 0.5] for c11, c22, c23
    c33: [f64; 2],    // nu = 0.25, 0.5
}

/// The table, in two branches: a/b <= 1 (g = a/b) and a/b >= 1 (g = b/a), each with rows g = 0.1 ... 1.0.
struct Table {
    ab: Vec<Row>,
    ba: Vec<Row>,
}

const TABLE_CSV: &str = include_str!("../../data/kalker/kalker_linear_creep_coefficients.csv");

fn table() -> &'static Table {
    static T: OnceLock<Table> = OnceLock::new();
    T.get_or_init(|| {
        let mut ab = Vec::new();
        let mut ba = Vec::new();
        for line in TABLE_CSV
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with("ratio"))
        {
            let f: Vec<&str> = line.split(',').collect();
            let x: Vec<f64> = f[1..]
                .iter()
                .map(|s| s.trim().parse().expect("Kalker table number"))
                .collect();
            let row = Row {
                g: x[0],
                c: [[x[1], x[2], x[3]], [x[4], x[5], x[6]], [x[7], x[8], x[9]]],
                c33: [x[10], x[11]],
            };
            if f[0] == "a/b" {
                ab.push(row);
            } else {
                ba.push(row);
            }
        }
        ab.sort_by(|p, q| p.g.partial_cmp(&q.g).unwrap());
        // the g = 1 row is shared: the b/a branch ends in it too
        let one = ab.last().expect("a/b = 1 row");
        ba.push(Row {
            g: one.g,
            c: one.c,
            c33: one.c33,
        });
        ba.sort_by(|p, q| p.g.partial_cmp(&q.g).unwrap());
        Table { ab, ba }
    })
}

/// Parabola through 1/C at nu = 0, 0.25, 0.5 (the interpolation the table's source uses).
fn nu_interp(c: [f64; 3], nu: f64) -> f64 {
    let inv = (nu - 0.25) * (nu - 0.5) * 8.0 / c[0] - (nu - 0.5) * nu * 16.0 / c[1]
        + nu * (nu - 0.25) * 8.0 / c[2];
    1.0 / inv
}

/// Kalker's coefficients for semi-axis ratio `a_over_b` (a in the rolling direction) and Poisson ratio `nu`.
///
/// Inside the table (0.1 <= g <= 1) linear in g between the rows and parabolic in 1/C over nu; below g = 0.1 the
/// asymptotes of Kalker's theory for C11, C22, C23 (as in the table's source), and C33 held at its g = 0.1 value
/// (the reference has no asymptote for it; a documented clamp).
pub fn kalker(a_over_b: f64, nu: f64) -> Kalker {
    let t = table();
    let (g, rows, narrow_along) = if a_over_b <= 1.0 {
        (a_over_b, &t.ab, true)
    } else {
        (1.0 / a_over_b, &t.ba, false)
    };
    let pi = std::f64::consts::PI;
    let c33_at = |row: &Row| -> f64 {
        // linear in 1/C between nu = 0.25 and 0.5 (no nu = 0 value)
        let w = (nu - 0.25) / 0.25;
        1.0 / ((1.0 - w) / row.c33[0] + w / row.c33[1])
    };
    if g < 0.1 {
        let c33 = c33_at(&rows[0]);
        if narrow_along {
            // a << b
            return Kalker {
                c11: pi * pi / 4.0 / (1.0 - nu),
                c22: pi * pi / 4.0,
                c23: pi * g.sqrt() / 3.0 / (1.0 - nu) * (1.0 + nu * ((16.0 / g).ln() - 5.0)),
                c33,
            };
        }
        // b << a
        let al = (16.0 / (g * g)).ln();
        let d = (1.0 - nu) * al + 2.0 * nu;
        return Kalker {
            c11: 2.0 * pi / (al - 2.0 * nu) / g * (1.0 + (3.0 - 4f64.ln()) / (al - 2.0 * nu)),
            c22: 2.0 * pi / g * (1.0 + (1.0 - nu) * (3.0 - 4f64.ln()) / d) / d,
            c23: 2.0 * pi / 3.0 / g.powf(1.5) / ((1.0 - nu) * al - 2.0 + 4.0 * nu),
            c33,
        };
    }
    let i = rows.partition_point(|r| r.g <= g).clamp(1, rows.len() - 1);
    let (r0, r1) = (&rows[i - 1], &rows[i]);
    let w = ((g - r0.g) / (r1.g - r0.g)).clamp(0.0, 1.0);
    let coef = |k: usize| {
        let c: [f64; 3] = std::array::from_fn(|j| (1.0 - w) * r0.c[k][j] + w * r1.c[k][j]);
        nu_interp(c, nu)
    };
    Kalker {
        c11: coef(0),
        c22: coef(1),
        c23: coef(2),
        c33: (1.0 - w) * c33_at(r0) + w * c33_at(r1),
    }
}

/// Creepages of one wheel: (xi_x, xi_y, spin) with their derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Creepages {
    pub xi_x: f64,
    pub xi_y: f64,
    /// spin creepage (1/m)
    pub spin: f64,
}

/// The kinematics a wheel's creepages come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelKinematics {
    /// forward speed V (m/s), > 0
    pub speed: f64,
    /// nominal rolling radius r0 (m): the wheelset spins at V / r0
    pub r0: f64,
    /// rolling radius at the contact (m), from the contact table
    pub radius: f64,
    /// contact angle (rad), positive when the contact normal leans towards the track centre
    pub contact_angle: f64,
    /// +1 for the left wheel, -1 for the right
    pub side: f64,
    /// longitudinal and lateral velocity of the wheel's material point at the contact, relative to the moving
    /// track frame (m/s): the generated element velocities (cx, cy) of the wheel contact
    pub vx: f64,
    pub vy: f64,
    /// wheelset yaw angle (rad) and rate (rad/s) relative to the track
    pub yaw: f64,
    pub yaw_rate: f64,
    /// track curvature at the wheelset (1/m, + left) and the contact's lateral distance from the track centre
    /// (m, + left): the wheelset turns with its track frame at V kappa, so a contact at y_c moves forward at
    /// V (1 - kappa y_c)
    pub curvature: f64,
    pub contact_y: f64,
}

impl WheelKinematics {
    /// Creepages: `xi_x = 1 - kappa y_c - r/r0 + vx/V`, `xi_y = (vy - V yaw)/(V cos delta)`,
    /// `spin = ((yaw_rate + V kappa) cos delta)/V - side sin delta / r0` (the wheel's angular velocity about the
    /// contact normal, which leans towards the track centre, over V; the track frame turns at V kappa).
    pub fn creepages(&self) -> Creepages {
        self.creepages_with(self.contact_angle.sin_cos())
    }

    /// [`WheelKinematics::creepages`] with the contact angle's sine and cosine given.
    #[inline]
    pub fn creepages_with(&self, (s, c): (f64, f64)) -> Creepages {
        let v = self.speed;
        Creepages {
            xi_x: 1.0 - self.curvature * self.contact_y - self.radius / self.r0 + self.vx / v,
            xi_y: (self.vy - v * self.yaw) / (v * c),
            spin: (self.yaw_rate + v * self.curvature) * c / v - self.side * s / self.r0,
        }
    }
}

/// Forces of one contact on the wheel, in the contact frame, with the Jacobian with respect to
/// (xi_x, xi_y, spin, N): rows fx, fy, mz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CreepForces {
    /// longitudinal force (N)
    pub fx: f64,
    /// lateral force (N)
    pub fy: f64,
    /// spin moment (N m)
    pub mz: f64,
    pub jac: SMatrix<f64, 3, 4>,
}

/// Which creep force law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CreepLaw {
    /// Kalker's linear theory, no saturation
    Linear,
    /// Kalker linear with Shen-Hedrick-Elkins saturation (the paper's choice)
    ShenHedrickElkins,
    /// Polach's method (2000), spin included only through its linear contribution to the lateral creepage
    Polach,
}

/// One contact's input to the force laws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPatch {
    /// semi-axes (m) at the reference load `n_ref`; eq. 15 scales them to the actual load
    pub a_ref: f64,
    pub b_ref: f64,
    pub n_ref: f64,
    /// wheel/rail friction coefficient (paper: 0.3)
    pub mu: f64,
    pub material: Material,
}

/// Linear forces and their Jacobian at normal load `n`.
#[inline(always)]
fn linear(
    patch: &ContactPatch,
    k: &Kalker,
    xi: &Creepages,
    n: f64,
) -> ([f64; 3], SMatrix<f64, 3, 4>) {
    let mut jac = SMatrix::<f64, 3, 4>::zeros();
    if n <= 0.0 || patch.n_ref <= 0.0 {
        return ([0.0; 3], jac);
    }
    let s = (n / patch.n_ref).cbrt();
    let (a, b) = (patch.a_ref * s, patch.b_ref * s);
    let g = patch.material.shear();
    let ab = a * b;
    let ab15 = ab * ab.sqrt();
    let ab2 = ab * ab;
    let f = [
        -g * ab * k.c11 * xi.xi_x,
        -g * ab * k.c22 * xi.xi_y - g * ab15 * k.c23 * xi.spin,
        g * ab15 * k.c23 * xi.xi_y - g * ab2 * k.c33 * xi.spin,
    ];
    jac[(0, 0)] = -g * ab * k.c11;
    jac[(1, 1)] = -g * ab * k.c22;
    jac[(1, 2)] = -g * ab15 * k.c23;
    jac[(2, 1)] = g * ab15 * k.c23;
    jac[(2, 2)] = -g * ab2 * k.c33;
    // ab ~ N^(2/3), (ab)^1.5 ~ N, (ab)^2 ~ N^(4/3)
    jac[(0, 3)] = (2.0 / 3.0) * f[0] / n;
    jac[(1, 3)] = ((2.0 / 3.0) * (-g * ab * k.c22 * xi.xi_y) + (-g * ab15 * k.c23 * xi.spin)) / n;
    jac[(2, 3)] = ((g * ab15 * k.c23 * xi.xi_y) + (4.0 / 3.0) * (-g * ab2 * k.c33 * xi.spin)) / n;
    (f, jac)
}

/// Creep forces of one contact at normal load `n` (N) for creepages `xi`. Always inlined (see
/// [`crate::friction::FrictionLaw::eval`]): the right-hand side drops the derivatives it does not use.
#[inline(always)]
pub fn forces(law: CreepLaw, patch: &ContactPatch, xi: &Creepages, n: f64) -> CreepForces {
    let k = kalker(patch.a_ref / patch.b_ref, patch.material.poisson);
    match law {
        CreepLaw::Linear => {
            let (f, jac) = linear(patch, &k, xi, n);
            CreepForces {
                fx: f[0],
                fy: f[1],
                mz: f[2],
                jac,
            }
        }
        CreepLaw::ShenHedrickElkins => she(patch, &k, xi, n),
        CreepLaw::Polach => polach_with_jacobian(patch, &k, xi, n),
    }
}

/// Shen-Hedrick-Elkins: the linear resultant `F` scaled to `mu N f(u)/u`, `u = F/(mu N)`,
/// `f(u) = u - u^2/3 + u^3/27` for u < 3, 1 beyond; the spin moment scaled by the same factor.
#[inline(always)]
fn she(patch: &ContactPatch, k: &Kalker, xi: &Creepages, n: f64) -> CreepForces {
    let (f, jl) = linear(patch, k, xi, n);
    let mun = patch.mu * n;
    let fr = (f[0] * f[0] + f[1] * f[1]).sqrt();
    if mun <= 0.0 || fr == 0.0 {
        return CreepForces {
            fx: f[0],
            fy: f[1],
            mz: f[2],
            jac: jl,
        };
    }
    let u = fr / mun;
    let (eps, deps_du) = if u < 3.0 {
        (1.0 - u / 3.0 + u * u / 27.0, -1.0 / 3.0 + 2.0 * u / 27.0)
    } else {
        (1.0 / u, -1.0 / (u * u))
    };
    // du/dx = (fx dfx/dx + fy dfy/dx) / (F mu N) - u/N dN/dx
    let mut du = [0.0; 4];
    for (j, d) in du.iter_mut().enumerate() {
        *d = (f[0] * jl[(0, j)] + f[1] * jl[(1, j)]) / (fr * mun);
    }
    du[3] -= u / n;
    let mut jac = SMatrix::<f64, 3, 4>::zeros();
    for i in 0..3 {
        for j in 0..4 {
            jac[(i, j)] = eps * jl[(i, j)] + f[i] * deps_du * du[j];
        }
    }
    CreepForces {
        fx: eps * f[0],
        fy: eps * f[1],
        mz: eps * f[2],
        jac,
    }
}

/// Polach (2000): `F = 2 mu N / pi (eps/(1 + eps^2) + atan(eps))`, `eps = 2/3 C pi a^2 b s / (mu N)` with the
/// creepage magnitude `s` and `C = 3/8 G/a sqrt((C11 xi_x)^2 + (C22 xi_y')^2)/s`, spin taken in as the linear
/// equivalent lateral creepage `xi_y' = xi_y + C23 sqrt(ab) spin / C22`; no spin moment.
fn polach(patch: &ContactPatch, k: &Kalker, xi: &Creepages, n: f64) -> [f64; 3] {
    if n <= 0.0 || patch.n_ref <= 0.0 || patch.mu <= 0.0 {
        return [0.0; 3];
    }
    let s = (n / patch.n_ref).cbrt();
    let (a, b) = (patch.a_ref * s, patch.b_ref * s);
    let g = patch.material.shear();
    let xy = xi.xi_y + k.c23 * (a * b).sqrt() * xi.spin / k.c22;
    let sx = k.c11 * xi.xi_x;
    let sy = k.c22 * xy;
    let mag = (xi.xi_x * xi.xi_x + xy * xy).sqrt();
    let w = (sx * sx + sy * sy).sqrt();
    if mag == 0.0 || w == 0.0 {
        return [0.0; 3];
    }
    let c = 3.0 / 8.0 * g / a * w / mag;
    let mun = patch.mu * n;
    let e = 2.0 / 3.0 * c * std::f64::consts::PI * a * a * b * mag / mun;
    let f = 2.0 * mun / std::f64::consts::PI * (e / (1.0 + e * e) + e.atan());
    // direction: that of the linear theory's force
    [-f * sx / w, -f * sy / w, 0.0]
}

fn polach_with_jacobian(patch: &ContactPatch, k: &Kalker, xi: &Creepages, n: f64) -> CreepForces {
    let f = polach(patch, k, xi, n);
    // derivatives by central differences of the closed form (documented; the law has no kinks away from s = 0)
    let mut jac = SMatrix::<f64, 3, 4>::zeros();
    let x = [xi.xi_x, xi.xi_y, xi.spin, n];
    for j in 0..4 {
        let h = if j == 3 {
            1e-6 * n.abs().max(1.0)
        } else {
            1e-7 * x[j].abs().max(1e-6)
        };
        let (mut p, mut m) = (x, x);
        p[j] += h;
        m[j] -= h;
        let fp = polach(
            patch,
            k,
            &Creepages {
                xi_x: p[0],
                xi_y: p[1],
                spin: p[2],
            },
            p[3],
        );
        let fm = polach(
            patch,
            k,
            &Creepages {
                xi_x: m[0],
                xi_y: m[1],
                spin: m[2],
            },
            m[3],
        );
        for i in 0..3 {
            jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    CreepForces {
        fx: f[0],
        fy: f[1],
        mz: f[2],
        jac,
    }
}
