//! Hertz's elliptical contact: the coefficients m, n from complete elliptic integrals, the semi-axes and the
//! approach for a normal load, and the paper's update of normal force and ellipse (eqs. 14-15).
//!
//! Notation: A, B the principal relative curvatures (1/m) with A + B = (sum of the four principal curvatures)/2;
//! the curvature angle theta with cos(theta) = |A - B|/(A + B). For identical materials (E, nu):
//! `c = [3 N (1 - nu^2) / (2 E (A + B))]^(1/3)`, semi-axes `m c` (along the direction of the smaller curvature)
//! and `n c`, approach `delta = r c^2 (A + B)` with `r = 2 K(e) / (pi m)`. The axis ratio k = n/m solves
//! `B/A = (E(e)/k^2 - K(e)) / (K(e) - E(e))`, `e^2 = 1 - k^2`, and `m = (2 E(e) / (pi k^2))^(1/3)` (Johnson,
//! Contact Mechanics, 1985, section 4.2).

/// Complete elliptic integrals K(m), E(m) of parameter m = e^2 (0 <= m < 1), by the arithmetic-geometric mean.
pub fn elliptic_ke(m: f64) -> (f64, f64) {
    let (mut a, mut b) = (1.0f64, (1.0 - m).sqrt());
    let mut c = m.sqrt();
    let mut sum = 0.5 * c * c; // 2^(n-1) c_n^2 with n = 0
    let mut p = 0.5;
    for _ in 0..60 {
        if c.abs() < 1e-17 {
            break;
        }
        let an = 0.5 * (a + b);
        let bn = (a * b).sqrt();
        c = 0.5 * (a - b);
        p *= 2.0;
        sum += p * c * c;
        a = an;
        b = bn;
    }
    let k = std::f64::consts::PI / (2.0 * a);
    (k, k * (1.0 - sum))
}

/// Hertz coefficients of an elliptical contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzCoefficients {
    /// semi-axis factor along the direction of the smaller relative curvature (the longer semi-axis)
    pub m: f64,
    /// semi-axis factor along the direction of the larger relative curvature
    pub n: f64,
    /// approach factor r = 2 K(e) / (pi m)
    pub r: f64,
}

/// m, n, r for principal relative curvatures `a_curv`, `b_curv` (1/m, both > 0; their order does not matter).
pub fn coefficients(a_curv: f64, b_curv: f64) -> HertzCoefficients {
    let ratio = a_curv.max(b_curv) / a_curv.min(b_curv); // >= 1
    if !(ratio.is_finite()) || ratio <= 1.0 + 1e-14 {
        return HertzCoefficients {
            m: 1.0,
            n: 1.0,
            r: 1.0,
        };
    }
    let f = |k: f64| -> f64 {
        let (kk, ee) = elliptic_ke(1.0 - k * k);
        (ee / (k * k) - kk) / (kk - ee)
    };
    // f decreases from infinity (k -> 0) to 1 (k -> 1): bisection on log k
    let (mut lo, mut hi) = (1e-8f64.ln(), 0.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid.exp()) > ratio {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-15 {
            break;
        }
    }
    let k = (0.5 * (lo + hi)).exp();
    let (kk, ee) = elliptic_ke(1.0 - k * k);
    let m = (2.0 * ee / (std::f64::consts::PI * k * k)).cbrt();
    HertzCoefficients {
        m,
        n: k * m,
        r: 2.0 * kk / (std::f64::consts::PI * m),
    }
}

/// m, n for the curvature angle theta (rad), cos(theta) = |A - B| / (A + B).
pub fn coefficients_for_angle(theta: f64) -> HertzCoefficients {
    let c = theta.cos().abs();
    coefficients(1.0 - c, 1.0 + c)
}

/// Elastic constants of wheel and rail (identical materials).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus (Pa)
    pub young: f64,
    /// Poisson's ratio (-)
    pub poisson: f64,
}

impl Material {
    /// Steel: E = 2.06e11 Pa, nu = 0.3 (parameter sheet, "Wheel, rail, material").
    pub const STEEL: Material = Material {
        young: 2.06e11,
        poisson: 0.3,
    };

    /// Shear modulus G = E / (2 (1 + nu)) (Pa).
    pub fn shear(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }
}

/// A Hertz contact: semi-axes and approach at a normal load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    /// semi-axis in the rolling direction (m)
    pub a: f64,
    /// lateral semi-axis (m)
    pub b: f64,
    /// approach of the two bodies (m)
    pub delta: f64,
    /// Hertz constant K_h of N = K_h delta^(3/2) (N/m^1.5)
    pub k_hertz: f64,
}

/// Hertz contact for normal load `n` (N) with longitudinal relative curvature `a_long` and lateral `b_lat` (1/m).
pub fn ellipse(n: f64, a_long: f64, b_lat: f64, mat: &Material) -> Ellipse {
    let co = coefficients(a_long, b_lat);
    let sum = a_long + b_lat;
    let c = (3.0 * n.max(0.0) * (1.0 - mat.poisson * mat.poisson) / (2.0 * mat.young * sum)).cbrt();
    // the longer semi-axis lies along the smaller curvature
    let (a, b) = if a_long <= b_lat {
        (co.m * c, co.n * c)
    } else {
        (co.n * c, co.m * c)
    };
    let delta = co.r * c * c * sum;
    let k_hertz = if delta > 0.0 {
        n / delta.powf(1.5)
    } else {
        hertz_constant(a_long, b_lat, mat)
    };
    Ellipse {
        a,
        b,
        delta,
        k_hertz,
    }
}

/// K_h of `N = K_h delta^(3/2)`, which depends only on the curvatures and material (N/m^1.5).
pub fn hertz_constant(a_long: f64, b_lat: f64, mat: &Material) -> f64 {
    let e = ellipse(1.0, a_long, b_lat, mat);
    1.0 / e.delta.powf(1.5)
}

/// Paper eq. 14: the normal force for a dynamic penetration `q_d` (m, positive into the rail) on top of the static
/// load `n0` (N): `N = (n0^(2/3) + K_h^(2/3) q_d)^(3/2)`, zero when the wheel lifts off. Returns (N, dN/dq_d).
pub fn normal_force(n0: f64, k_hertz: f64, q_d: f64) -> (f64, f64) {
    let c = k_hertz.cbrt();
    normal_force_23(n0.max(0.0).cbrt().powi(2), c * c, q_d)
}

/// [`normal_force`] from `n0^(2/3)` and `K_h^(2/3)` (the hot path keeps them: no fractional powers per call).
#[inline]
pub fn normal_force_23(n0_23: f64, kh23: f64, q_d: f64) -> (f64, f64) {
    let base = n0_23 + kh23 * q_d;
    if base <= 0.0 {
        return (0.0, 0.0);
    }
    let r = base.sqrt();
    (base * r, 1.5 * r * kh23)
}

/// Paper eq. 15: semi-axes scaled from their static values (a0, b0 at load n0) to load `n`: `(n/n0)^(1/3)`.
pub fn scaled_axes(a0: f64, b0: f64, n0: f64, n: f64) -> (f64, f64) {
    if n0 <= 0.0 || n <= 0.0 {
        return (0.0, 0.0);
    }
    let s = (n / n0).cbrt();
    (a0 * s, b0 * s)
}
