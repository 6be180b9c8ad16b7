//! Friction wedge dampers ("ride control", constant-damped): four per bolster, one at each face of each bolster end,
//! with a column normal force that follows the wedge's statics.
//!
//! **The part.** The wedge sits in a pocket of the bolster end, between the vertical column face of the side frame and
//! a bolster face sloped at `angle` from the vertical (37.5 deg, the Ride Control value of the parameter sheet); the gap
//! between slope and column narrows upwards. Its control spring is seated in the bolster pocket and pushes the wedge
//! up into that gap with the force `F_s = F_s0 - k_w u`, where `u` is the wedge's travel up the slope relative to the
//! bolster (its vertical component, m). The column pushes back with the normal force `N`; both faces carry friction.
//!
//! **The element** (`normal = "slope"`, the default). The wedge is massless and quasi-static; its slope travel `u`
//! is an internal state like the slider of the friction law. Per wedge:
//!
//! - The column face is rigid with two contact points, at its inner and outer edge (towards and away from the track
//!   centreline, `face_width` apart), each a penalty spring of half the face's `contact_stiffness` `k_c` (and half its
//!   `contact_damping`): `n_i = k_c/2 (delta_0 + s a_i + u tan(angle))`, zero when the edge lifts off; `a_i` is the
//!   bolster's longitudinal displacement against the side frame at that edge (element components `dx_inner`,
//!   `dx_outer`), `s = +1` at a front face (column ahead of the wedge), `-1` at a rear face, and `delta_0 = N_0/k_c`
//!   so that the column normal force is `N_0` in the design position. A bolster yawing against its side frame (truck
//!   warp) loads one edge and unloads the other: the face's width resists warp, as in the multi-point wedges of
//!   NUCARS, VAMPIRE and Universal Mechanism.
//! - Column face friction: the two-dimensional friction law (the paper's eq. 9) on the wedge's lateral and vertical
//!   motion against the column, `d_c = (dy, dz + u)`, velocity `(dy_dot, dz_dot + u_dot)`, at the normal force
//!   `N = n_inner + n_outer`.
//! - Slope face: the wedge's equilibrium (column normal `N` and friction `F_cz` on the wedge, spring `F_s`, slope
//!   normal `N_b` and friction `F_b` along the slope) gives
//!   `F_b = N sin(a) - (F_s + F_cz) cos(a)` and `N_b = N cos(a) + (F_s + F_cz) sin(a)`.
//!   The wedge holds on its slope while `|F_b| <= mu_b N_b`; beyond, it travels along the slope so that the excess
//!   decays: `u_dot = -(F_b -+ mu_b N_b) / eta`, a viscous regularisation of the massless wedge's slope slip with the
//!   relaxation time `slope_relaxation_time` (`eta = K_u tau`, `K_u` the slope force's stiffness in `u`). The column
//!   friction in that equation depends on `u_dot` itself (through the wedge's velocity on the column), so `u_dot` is
//!   the root of a scalar equation, increasing in `u_dot` (friction opposes motion): found by regula falsi, with its
//!   derivatives by the implicit function theorem.
//!
//! In a pure vertical stroke without warp the column approach is zero, the wedge holds on its slope (for the paper's
//! 0.4 on both faces at 37.5 deg: `|F_b| = mu N_0 cos(a) = 0.32 N_0 <= mu_b N_b = 0.41 N_0`), `N = N_0` and the
//! force-displacement loop is the constant-force rectangle (tested). Pushed towards its column, the same wedge is
//! self-locking (`sin a - (mu_c + mu_b) cos a - mu_b mu_c sin a < 0`): it cannot be driven down the slope, and the
//! column load rises with the contact stiffness; drawn away from it, the wedge follows up the slope and its column load
//! falls to `F_s (cos a - mu_b sin a) / (sin a + (mu_c + mu_b) cos a - mu_b mu_c sin a)`.
//!
//! `normal = "constant"` keeps the earlier element: `N = N_0` always (split equally between the edges), no slope
//! travel; valid when the slope does not slide, `mu_slope >= mu_column cos(angle)` (checked when read).
//!
//! Forces, in the element's axes (dx normal to the column face, dy lateral, dz vertical) and in the sense of the element
//! displacement `d = bolster point - side frame point`: the side frame's column receives `+f` and the bolster `-f`
//! (the massless wedge passes every force on), with `f = (s n_inner, s n_outer, f_y, f_z)` on the element rows
//! (`dx_inner`, `dx_outer`, `dy`, `dz`).

use super::{ElementJac, FrictionEval, FrictionLaw, LawAt, Vec2};

/// How the column normal force is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WedgeNormal {
    /// `N = N_0` always (the earlier constant-force element)
    Constant,
    /// from the wedge's slope statics, column contact at two edge points (module documentation)
    Slope,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wedge {
    /// friction law of the column face (paper: wedge friction coefficient 0.4)
    pub law: FrictionLaw,
    /// slope of the wedge's bolster face from the vertical (rad)
    pub angle: f64,
    /// column normal force in the design position N_0 (N) (paper: 20 kN)
    pub normal_force: f64,
    /// friction coefficient of the sloped face (-)
    pub slope_mu: f64,
    pub normal: WedgeNormal,
    /// control spring rate k_w (N/m, on the wedge's vertical travel)
    pub spring_rate: f64,
    /// column face contact stiffness k_c (N/m, whole face; half at each edge point)
    pub contact_stiffness: f64,
    /// column face contact damping (N s/m, whole face)
    pub contact_damping: f64,
    /// relaxation time of the slope slip regularisation (s)
    pub slope_relaxation_time: f64,
}

/// The wedge on its slope: holding, or travelling down or up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlopeMode {
    Holding,
    Down,
    Up,
}

/// A wedge angle's tangent, sine and cosine ([`Wedge::trig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WedgeTrig {
    ta: f64,
    sa: f64,
    ca: f64,
}

/// One wedge evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WedgeEval {
    /// forces on the element rows (dx_inner, dx_outer, dy, dz), in the sense of the element displacement (N)
    pub force: [f64; 4],
    /// rates of the internal states (column slider y, z; slope travel u)
    pub state_rate: [f64; 3],
    /// column normal force at the inner and outer edge (N)
    pub normal: [f64; 2],
    /// the column-face law's evaluation at `N`
    pub column: FrictionEval,
    pub slope: SlopeMode,
    /// slope friction force F_b and normal force N_b on the wedge (N)
    pub slope_force: [f64; 2],
    pub jac: ElementJac<4, 4, 3>,
}

impl Wedge {
    /// Control spring force in the design position, `F_s0 = N_0 tan(angle)` (N): what holds the frictionless wedge
    /// against its column with N_0.
    pub fn spring_force(&self) -> f64 {
        self.spring_force_at(self.angle.tan())
    }

    /// [`Wedge::spring_force`] from the angle's tangent (taken once per evaluation).
    #[inline]
    fn spring_force_at(&self, ta: f64) -> f64 {
        self.normal_force * ta
    }

    /// Stiffness of the slope force F_b in the slope travel u with the column face stuck (N/m): sets the viscosity of
    /// the slope slip regularisation.
    pub fn slope_stiffness(&self) -> f64 {
        let (sa, ca) = self.angle.sin_cos();
        self.slope_stiffness_at(self.angle.tan(), sa, ca)
    }

    /// [`Wedge::slope_stiffness`] from the angle's tangent, sine and cosine (taken once per evaluation).
    #[inline]
    fn slope_stiffness_at(&self, ta: f64, sa: f64, ca: f64) -> f64 {
        let (ks, _) = self.law.stuck_stiffness_damping();
        self.contact_stiffness * ta * sa + (self.spring_rate + ks) * ca
    }

    /// Evaluates a wedge with its own laws; `front` is true for a wedge at the front face of the bolster end. `x`, `xd`
    /// are the element inputs (dx_inner, dx_outer, dy, dz) and their rates, `s` the internal states.
    #[inline]
    pub fn eval(&self, front: bool, x: [f64; 4], xd: [f64; 4], s: [f64; 3]) -> WedgeEval {
        self.eval_trig(&self.trig(), front, x, xd, s)
    }

    /// The angle's tangent, sine and cosine, for [`Wedge::eval_trig`]: the wagon's wedges share one set of parameters,
    /// so a right-hand side takes them once for all of its wedges.
    pub fn trig(&self) -> WedgeTrig {
        let (sa, ca) = self.angle.sin_cos();
        WedgeTrig {
            ta: self.angle.tan(),
            sa,
            ca,
        }
    }

    /// [`Wedge::eval`] with the angle's functions given (`trig` must be this wedge's [`Wedge::trig`]).
    #[inline]
    pub fn eval_trig(
        &self,
        trig: &WedgeTrig,
        front: bool,
        x: [f64; 4],
        xd: [f64; 4],
        s: [f64; 3],
    ) -> WedgeEval {
        self.eval_with(trig, front, x, xd, s, true, &self.law)
    }

    /// As [`Wedge::eval_trig`] with the column-face law given as a trait object, not inlined (the integrator's
    /// discontinuity locking, off the right-hand side's inlined path).
    #[inline(never)]
    pub fn eval_trig_dyn(
        &self,
        trig: &WedgeTrig,
        front: bool,
        x: [f64; 4],
        xd: [f64; 4],
        s: [f64; 3],
        column_law: &dyn Fn(Vec2, Vec2, Vec2, f64) -> FrictionEval,
    ) -> WedgeEval {
        self.eval_with(trig, front, x, xd, s, true, column_law)
    }

    /// As [`Wedge::eval_trig`], with the column-face law given (the linearisation's stuck or sliding element) and the
    /// slope travel frozen unless `slope_free`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn eval_with(
        &self,
        trig: &WedgeTrig,
        front: bool,
        x: [f64; 4],
        xd: [f64; 4],
        s: [f64; 3],
        slope_free: bool,
        column_law: &(impl LawAt + ?Sized),
    ) -> WedgeEval {
        let sg = if front { 1.0 } else { -1.0 };
        let mut jac = ElementJac::<4, 4, 3>::zeros();
        let mut normal = [0.0; 2];
        let mut dn_dx = [0.0; 2];
        let mut dn_dxd = [0.0; 2];
        let mut dn_du = [0.0; 2];
        let slope = self.normal == WedgeNormal::Slope;
        let u = if slope { s[2] } else { 0.0 };
        let WedgeTrig { ta, sa, ca } = *trig;
        if slope {
            let (kc2, cc2) = (0.5 * self.contact_stiffness, 0.5 * self.contact_damping);
            let delta0 = self.normal_force / self.contact_stiffness;
            for i in 0..2 {
                let pen = delta0 + sg * x[i] + ta * u;
                if pen > 0.0 {
                    let n = kc2 * pen + cc2 * sg * xd[i];
                    if n > 0.0 {
                        normal[i] = n;
                        dn_dx[i] = sg * kc2;
                        dn_dxd[i] = sg * cc2;
                        dn_du[i] = ta * kc2;
                    }
                }
            }
        } else {
            normal = [0.5 * self.normal_force; 2];
        }
        let n_tot = normal[0] + normal[1];
        let dn_u = dn_du[0] + dn_du[1];
        let d_c = Vec2::new(x[2], x[3] + u);
        let z = Vec2::new(s[0], s[1]);
        // the column face's law at slope travel rate w (the wedge's vertical velocity against the column is
        // dz_dot + w)
        // (a macro, not a closure: inlined at each use, so the right-hand side's copy drops the unused derivatives)
        macro_rules! law_at {
            ($w:expr) => {
                column_law.law_at(d_c, Vec2::new(xd[2], xd[3] + $w), z, n_tot)
            };
        }
        let f_s = self.spring_force_at(ta) - self.spring_rate * u;
        // slope friction and normal force on the wedge, with the column's vertical friction force on it (-f_z)
        let slope_forces = |fz: f64| {
            let p = f_s - fz;
            (n_tot * sa - p * ca, n_tot * ca + p * sa)
        };
        let excess = |fz: f64| {
            let (f_b, n_b) = slope_forces(fz);
            let cap = self.slope_mu * n_b.max(0.0);
            if f_b > cap {
                f_b - cap
            } else if f_b < -cap {
                f_b + cap
            } else {
                0.0
            }
        };
        let eta = self.slope_stiffness_at(ta, sa, ca) * self.slope_relaxation_time;
        let mut w = 0.0;
        let mut fr = law_at!(0.0);
        let e0 = excess(fr.force[1]);
        let mut mode = SlopeMode::Holding;
        if slope && slope_free && e0 != 0.0 {
            // u_dot = w solves g(w) = w + excess(w) / eta = 0; g increases with w (the column friction opposes the
            // wedge's motion), g(0) = e0 / eta and g(-e0 / eta) has the other sign: regula falsi (Illinois)
            let g = |w: f64, fz: f64| w + excess(fz) / eta;
            let (mut a, mut b) = (0.0, -e0 / eta);
            let (mut ga, mut gb) = (e0 / eta, g(b, law_at!(b).force[1]));
            if gb == 0.0 {
                w = b;
            } else {
                let mut side = 0;
                w = b;
                for _ in 0..60 {
                    w = (a * gb - b * ga) / (gb - ga);
                    let gw = g(w, law_at!(w).force[1]);
                    if gw == 0.0 || (b - a).abs() <= 1e-12 * (a.abs() + b.abs()) + 1e-15 {
                        break;
                    }
                    if (gw > 0.0) == (ga > 0.0) {
                        a = w;
                        ga = gw;
                        if side == -1 {
                            gb *= 0.5;
                        }
                        side = -1;
                    } else {
                        b = w;
                        gb = gw;
                        if side == 1 {
                            ga *= 0.5;
                        }
                        side = 1;
                    }
                }
            }
            fr = law_at!(w);
            mode = if e0 > 0.0 {
                SlopeMode::Down
            } else {
                SlopeMode::Up
            };
        }
        let force = [sg * normal[0], sg * normal[1], fr.force[0], fr.force[1]];
        for i in 0..2 {
            jac.f_d[(i, i)] = sg * dn_dx[i];
            jac.f_v[(i, i)] = sg * dn_dxd[i];
            jac.f_s[(i, 2)] = sg * dn_du[i];
        }
        for a in 0..2 {
            let r = 2 + a;
            for j in 0..2 {
                jac.f_d[(r, j)] = fr.df_dn[a] * dn_dx[j];
                jac.f_v[(r, j)] = fr.df_dn[a] * dn_dxd[j];
                jac.s_d[(a, j)] = fr.dzdot_dn[a] * dn_dx[j];
                jac.s_v[(a, j)] = fr.dzdot_dn[a] * dn_dxd[j];
            }
            for b in 0..2 {
                jac.f_d[(r, 2 + b)] = fr.df_dd[(a, b)];
                jac.f_v[(r, 2 + b)] = fr.df_dv[(a, b)];
                jac.f_s[(r, b)] = fr.df_dz[(a, b)];
                jac.s_d[(a, 2 + b)] = fr.dzdot_dd[(a, b)];
                jac.s_v[(a, 2 + b)] = fr.dzdot_dv[(a, b)];
                jac.s_s[(a, b)] = fr.dzdot_dz[(a, b)];
            }
            if slope {
                jac.f_s[(r, 2)] = fr.df_dd[(a, 1)] + fr.df_dn[a] * dn_u;
                jac.s_s[(a, 2)] = fr.dzdot_dd[(a, 1)] + fr.dzdot_dn[a] * dn_u;
            }
        }
        let (f_b, n_b) = slope_forces(fr.force[1]);
        let mut state_rate = [fr.z_dot[0], fr.z_dot[1], w];
        if mode != SlopeMode::Holding {
            // implicit function theorem on g(w; inputs) = 0: dw = -(d excess, partial) / (eta + d excess / dw);
            // excess = a_n N + b_p P with P = F_s - f_z
            let sigma = if mode == SlopeMode::Down { 1.0 } else { -1.0 };
            let mu = if n_b > 0.0 { self.slope_mu } else { 0.0 };
            let a_n = sa - sigma * mu * ca;
            let b_p = -(ca + sigma * mu * sa);
            let den = eta - b_p * fr.df_dv[(1, 1)];
            let mut dw_d = [0.0; 4];
            let mut dw_v = [0.0; 4];
            let mut dw_s = [0.0; 3];
            for j in 0..4 {
                let dn_j = if j < 2 { dn_dx[j] } else { 0.0 };
                let dnd_j = if j < 2 { dn_dxd[j] } else { 0.0 };
                dw_d[j] = -(a_n * dn_j - b_p * jac.f_d[(3, j)]) / den;
                dw_v[j] = -(a_n * dnd_j - b_p * jac.f_v[(3, j)]) / den;
            }
            for t in 0..3 {
                let dn_t = if t == 2 { dn_u } else { 0.0 };
                let dp_t = -jac.f_s[(3, t)] - if t == 2 { self.spring_rate } else { 0.0 };
                dw_s[t] = -(a_n * dn_t + b_p * dp_t) / den;
            }
            // the law's outputs move with w through the vertical velocity
            for a in 0..2 {
                let (fv, zv) = (fr.df_dv[(a, 1)], fr.dzdot_dv[(a, 1)]);
                for j in 0..4 {
                    jac.f_d[(2 + a, j)] += fv * dw_d[j];
                    jac.f_v[(2 + a, j)] += fv * dw_v[j];
                    jac.s_d[(a, j)] += zv * dw_d[j];
                    jac.s_v[(a, j)] += zv * dw_v[j];
                }
                for t in 0..3 {
                    jac.f_s[(2 + a, t)] += fv * dw_s[t];
                    jac.s_s[(a, t)] += zv * dw_s[t];
                }
            }
            for j in 0..4 {
                jac.s_d[(2, j)] = dw_d[j];
                jac.s_v[(2, j)] = dw_v[j];
            }
            for t in 0..3 {
                jac.s_s[(2, t)] = dw_s[t];
            }
        } else {
            state_rate[2] = 0.0;
        }
        WedgeEval {
            force,
            state_rate,
            normal,
            column: fr,
            slope: mode,
            slope_force: [f_b, n_b],
            jac,
        }
    }

    /// Internal states of a wedge at rest at element inputs `x` (the column slider unloaded at the face's position,
    /// the wedge where its design position puts it).
    pub fn initial_state(&self, x: [f64; 4]) -> [f64; 3] {
        let z = self.law.initial_state(Vec2::new(x[2], x[3]));
        [z[0], z[1], 0.0]
    }
}
