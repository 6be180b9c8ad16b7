//! The car body's bearings on each bolster: the centre bowl's friction moment and the side bearers' top-face friction
//! (with the gapped side bearer as a variant).
//!
//! **Centre bowl** (`[bowl_friction]`). The bolster turns under the car body on the centre plate: a flat annulus of
//! dry (or liner) contact carrying the plate's vertical load `N` (element component `bowl_k.normal_force`, the bowl's
//! vertical penalty spring). Uniform pressure on a disc of radius `R` gives the friction moment `mu N 2R/3`; the
//! element applies the friction law (the paper's eq. 9, two-dimensional, used here in one dimension) to the travel
//! on the friction circle, `r_f psi` (`psi` the bolster's yaw against the car body, element component `bowl_k.yaw`),
//! at the plate load: the moment is `r_f f`, its breakout `mu_s N r_f`. `law = "none"` leaves the bowl's yaw to the
//! vehicle file's viscous `bowl.c_yaw` (the earlier stand-in).
//!
//! **Side bearers** (`[side_bearer_friction]`). `kind = "constant_contact"`: the vehicle file's preloaded spring
//! carries the vertical load (`side_bearer.preload + side_bearer.kz d_z`, in the generated model, element component
//! `normal_force`), and its top face slides on the car body's wear plate with friction in the horizontal plane
//! (longitudinal and lateral, element components `dx`, `dy`) at that load; the load falls to zero when the body lifts
//! off it. `kind = "gapped"`: the classic roller or pad bearer of Xia & True, out of contact until the body rolls
//! onto it: a stop of stiffness `gap_stiffness` beyond the vertical clearance `gap`, acting in the runtime on `dz`,
//! with friction on its face while loaded (the vehicle file's `side_bearer.kz` and `preload` must then be zero,
//! checked when the system is built).
//!
//! Forces are in the sense of the element displacement (bolster point - car body point), as for every element.

use super::{ElementJac, FrictionLaw, Mode, Vec2};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bowl {
    /// the friction law of the plate, or None: the viscous stand-in of the vehicle file only
    pub law: Option<FrictionLaw>,
    /// friction radius r_f (m)
    pub radius: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BowlEval {
    /// yaw moment in the sense of the relative yaw (N m)
    pub moment: f64,
    pub z_dot: Vec2,
    pub mode: Mode,
    /// inputs (yaw, normal_force), states (slider on the friction circle, 2 components of which the second stays 0)
    pub jac: ElementJac<1, 2, 2>,
}

impl Bowl {
    /// The bowl's moment at relative yaw `psi` (rad), its rate, plate load `n` (N) and slider state `z` (m on the
    /// friction circle).
    #[inline]
    pub fn eval(&self, psi: f64, psi_rate: f64, n: f64, z: Vec2) -> BowlEval {
        self.eval_with(psi, psi_rate, n, z, &super::OptionalLaw(&self.law))
    }

    /// As [`Bowl::eval`] with the law given as a trait object, not inlined (the integrator's discontinuity locking,
    /// off the right-hand side's inlined path).
    #[inline(never)]
    pub fn eval_dyn(
        &self,
        psi: f64,
        psi_rate: f64,
        n: f64,
        z: Vec2,
        law: &dyn Fn(Vec2, Vec2, Vec2, f64) -> super::FrictionEval,
    ) -> BowlEval {
        self.eval_with(psi, psi_rate, n, z, law)
    }

    /// As [`Bowl::eval`] with the law given (the linearisation's).
    #[inline(always)]
    pub fn eval_with(
        &self,
        psi: f64,
        psi_rate: f64,
        n: f64,
        z: Vec2,
        law: &(impl super::LawAt + ?Sized),
    ) -> BowlEval {
        let r = self.radius;
        let fr = law.law_at(Vec2::new(r * psi, 0.0), Vec2::new(r * psi_rate, 0.0), z, n);
        let mut jac = ElementJac::<1, 2, 2>::zeros();
        jac.f_d[(0, 0)] = r * r * fr.df_dd[(0, 0)];
        jac.f_d[(0, 1)] = r * fr.df_dn[0];
        jac.f_v[(0, 0)] = r * r * fr.df_dv[(0, 0)];
        for b in 0..2 {
            jac.f_s[(0, b)] = r * fr.df_dz[(0, b)];
            jac.s_d[(b, 0)] = r * fr.dzdot_dd[(b, 0)];
            jac.s_d[(b, 1)] = fr.dzdot_dn[b];
            jac.s_v[(b, 0)] = r * fr.dzdot_dv[(b, 0)];
            for c in 0..2 {
                jac.s_s[(b, c)] = fr.dzdot_dz[(b, c)];
            }
        }
        BowlEval {
            moment: r * fr.force[0],
            z_dot: fr.z_dot,
            mode: fr.mode,
            jac,
        }
    }

    pub fn initial_state(&self, psi: f64) -> Vec2 {
        match &self.law {
            Some(l) => l.initial_state(Vec2::new(self.radius * psi, 0.0)),
            None => Vec2::zeros(),
        }
    }
}

/// Constant contact or gapped side bearer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SideBearerKind {
    /// the preloaded spring of the vehicle file carries the load
    ConstantContact,
    /// a stop beyond the vertical clearance `gap` (m), of stiffness `stiffness` (N/m)
    Gapped { gap: f64, stiffness: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideBearer {
    pub kind: SideBearerKind,
    /// friction of the top face, or None
    pub law: Option<FrictionLaw>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideBearerEval {
    /// forces on the rows dx, dy, dz (N), in the sense of the element displacement
    pub force: [f64; 3],
    /// the bearer's vertical load (N)
    pub normal: f64,
    pub z_dot: Vec2,
    pub mode: Mode,
    /// inputs (dx, dy, dz, normal_force of the vehicle file's spring), states the top face's slider
    pub jac: ElementJac<3, 4, 2>,
}

impl SideBearer {
    /// `x` = (dx, dy, dz, spring load), `xd` their rates, `z` the top face's slider.
    #[inline]
    pub fn eval(&self, x: [f64; 4], xd: [f64; 4], z: Vec2) -> SideBearerEval {
        self.eval_with(x, xd, z, &super::OptionalLaw(&self.law))
    }

    /// As [`SideBearer::eval`] with the law given as a trait object, not inlined (the integrator's discontinuity
    /// locking, off the right-hand side's inlined path).
    #[inline(never)]
    pub fn eval_dyn(
        &self,
        x: [f64; 4],
        xd: [f64; 4],
        z: Vec2,
        law: &dyn Fn(Vec2, Vec2, Vec2, f64) -> super::FrictionEval,
    ) -> SideBearerEval {
        self.eval_with(x, xd, z, law)
    }

    #[inline(always)]
    pub fn eval_with(
        &self,
        x: [f64; 4],
        xd: [f64; 4],
        z: Vec2,
        law: &(impl super::LawAt + ?Sized),
    ) -> SideBearerEval {
        let mut jac = ElementJac::<3, 4, 2>::zeros();
        let (mut fz, mut dfz_dz) = (0.0, 0.0);
        if let SideBearerKind::Gapped { gap, stiffness } = self.kind {
            if x[2] > gap {
                fz = stiffness * (x[2] - gap);
                dfz_dz = stiffness;
            }
        }
        // dN/d(x): the spring load (input 3) and the gapped stop (input 2)
        let n = x[3].max(0.0) + fz;
        let dn = [0.0, 0.0, dfz_dz, if x[3] > 0.0 { 1.0 } else { 0.0 }];
        let fr = law.law_at(Vec2::new(x[0], x[1]), Vec2::new(xd[0], xd[1]), z, n);
        jac.f_d[(2, 2)] = dfz_dz;
        for a in 0..2 {
            for b in 0..2 {
                jac.f_d[(a, b)] = fr.df_dd[(a, b)];
                jac.f_v[(a, b)] = fr.df_dv[(a, b)];
                jac.f_s[(a, b)] = fr.df_dz[(a, b)];
                jac.s_d[(a, b)] = fr.dzdot_dd[(a, b)];
                jac.s_v[(a, b)] = fr.dzdot_dv[(a, b)];
                jac.s_s[(a, b)] = fr.dzdot_dz[(a, b)];
            }
            for j in 2..4 {
                jac.f_d[(a, j)] = fr.df_dn[a] * dn[j];
                jac.s_d[(a, j)] = fr.dzdot_dn[a] * dn[j];
            }
        }
        SideBearerEval {
            force: [fr.force[0], fr.force[1], fz],
            normal: n,
            z_dot: fr.z_dot,
            mode: fr.mode,
            jac,
        }
    }

    pub fn initial_state(&self, dx: f64, dy: f64) -> Vec2 {
        match &self.law {
            Some(l) => l.initial_state(Vec2::new(dx, dy)),
            None => Vec2::zeros(),
        }
    }
}
