//! Dry friction: the two-dimensional stick-slip element of the paper (eq. 9), the two elements it is compared
//! with (VAMPIRE, eqs. 1-3; Kolsch / ADAMS-Rail, eqs. 4-5), the constant-force friction wedges and the side frame /
//! adapter clearances.
//!
//! Every friction law works on a plane: relative displacement `d` and velocity `v` (2-vectors, m and m/s, in the
//! element's own axes from the generated element kinematics), an internal state `z` (2-vector, integrated with the
//! bodies) and the normal force `N` (N, may vary in time; a negative value is treated as zero: the surfaces have
//! separated and the element carries no friction force). It returns the element force `f` in the sense of `d`
//! (the body on the `+d` side is pushed back by `-f`, as `f = k d` for a spring), the rate `z_dot`, and all their
//! derivatives, so that the implicit integrator and the linearisation see exactly the law that is integrated.
//!
//! The stick test and the slip force act on the resultant of the two components, so every law is isotropic in
//! its plane: rotating `d`, `v` and `z` rotates `f` and `z_dot` by the same angle.

mod bearing;
mod clearance;
mod file;
mod kolsch;
mod wedge;
mod xia;

pub use bearing::{Bowl, BowlEval, SideBearer, SideBearerEval, SideBearerKind};
pub use clearance::{Clearance, ClearanceEval};
pub use kolsch::Kolsch;
pub use wedge::{SlopeMode, Wedge, WedgeEval, WedgeNormal};
pub use xia::{Vampire, Xia};

use crate::params::ParamError;
use nalgebra::{Matrix2, Vector2};
use std::path::Path;

pub type Vec2 = Vector2<f64>;
pub type Mat2 = Matrix2<f64>;

/// Which branch of its law an element is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The surfaces are stuck: the force is the stick spring's (paper eq. 9, first line).
    Stick,
    /// Stuck, but the stick spring has reached the static limit: force `mu_s N`, the spring anchor follows
    /// (eq. 9, second line; the VAMPIRE breakout of eq. 3).
    StaticLimit,
    /// Sliding: kinetic force `mu_k N` against the sliding velocity (eq. 9, third line).
    Slip,
    /// The Kolsch element has no modes: its force is smooth.
    Smooth,
}

/// One evaluation of a friction law with its derivatives (all 2 x 2 in the element plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionEval {
    /// Element force in the sense of `d` (N).
    pub force: Vec2,
    /// Rate of the internal state.
    pub z_dot: Vec2,
    pub mode: Mode,
    pub df_dd: Mat2,
    pub df_dv: Mat2,
    pub df_dz: Mat2,
    pub df_dn: Vec2,
    pub dzdot_dd: Mat2,
    pub dzdot_dv: Mat2,
    pub dzdot_dz: Mat2,
    pub dzdot_dn: Vec2,
}

impl FrictionEval {
    #[inline(always)]
    pub(crate) fn zero(mode: Mode) -> Self {
        FrictionEval {
            force: Vec2::zeros(),
            z_dot: Vec2::zeros(),
            mode,
            df_dd: Mat2::zeros(),
            df_dv: Mat2::zeros(),
            df_dz: Mat2::zeros(),
            df_dn: Vec2::zeros(),
            dzdot_dd: Mat2::zeros(),
            dzdot_dv: Mat2::zeros(),
            dzdot_dz: Mat2::zeros(),
            dzdot_dn: Vec2::zeros(),
        }
    }
}

/// The derivatives of one element with `NF` force rows, `NI` inputs (element components, whose rates are the same
/// rows of `e_dot`) and `NS` internal states: forces by inputs (`f_d`), input rates (`f_v`) and states (`f_s`), and
/// the state rates by the same (`s_d`, `s_v`, `s_s`). The system assembles its Jacobian from these through G.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementJac<const NF: usize, const NI: usize, const NS: usize> {
    pub f_d: nalgebra::SMatrix<f64, NF, NI>,
    pub f_v: nalgebra::SMatrix<f64, NF, NI>,
    pub f_s: nalgebra::SMatrix<f64, NF, NS>,
    pub s_d: nalgebra::SMatrix<f64, NS, NI>,
    pub s_v: nalgebra::SMatrix<f64, NS, NI>,
    pub s_s: nalgebra::SMatrix<f64, NS, NS>,
}

impl<const NF: usize, const NI: usize, const NS: usize> ElementJac<NF, NI, NS> {
    #[inline(always)]
    pub fn zeros() -> Self {
        ElementJac {
            f_d: nalgebra::SMatrix::zeros(),
            f_v: nalgebra::SMatrix::zeros(),
            f_s: nalgebra::SMatrix::zeros(),
            s_d: nalgebra::SMatrix::zeros(),
            s_v: nalgebra::SMatrix::zeros(),
            s_s: nalgebra::SMatrix::zeros(),
        }
    }
}

/// A friction law, selectable per element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionLaw {
    /// The paper's element, eq. 9: static and kinetic friction, stick-slip.
    Xia(Xia),
    /// VAMPIRE's element, eqs. 1-3: stick spring and damper capped at the breakout force.
    Vampire(Vampire),
    /// Kolsch's element (ADAMS/Rail), eqs. 4-5.
    Kolsch(Kolsch),
}

impl FrictionLaw {
    /// Evaluates the law at relative displacement `d` (m), velocity `v` (m/s), internal state `z` and normal
    /// force `n` (N). Always inlined, as are the wedge's, the bowl's and the side bearer's evaluations and the
    /// contact's: the right-hand side takes their values alone, and inlined there the compiler leaves out the
    /// derivatives it does not use (which the Jacobian's copy computes). Measured on `hunt-32`: 7-9 % less wall
    /// time, the same results bit for bit.
    #[inline(always)]
    pub fn eval(&self, d: Vec2, v: Vec2, z: Vec2, n: f64) -> FrictionEval {
        match self {
            FrictionLaw::Xia(x) => x.eval(d, v, z, n),
            FrictionLaw::Vampire(x) => x.eval(d, v, z, n),
            FrictionLaw::Kolsch(x) => x.eval(d, v, z, n),
        }
    }

    /// [`FrictionLaw::eval`] with eq. 9's branch given ([`Xia::eval_decided`]), and whether the state asks for the
    /// slip branch. The VAMPIRE and Kolsch elements have no such branch: `slip` is ignored, and false returned.
    #[inline(always)]
    pub fn eval_decided(
        &self,
        d: Vec2,
        v: Vec2,
        z: Vec2,
        n: f64,
        slip: Option<bool>,
    ) -> (FrictionEval, bool) {
        match self {
            FrictionLaw::Xia(x) => x.eval_decided(d, v, z, n, slip),
            FrictionLaw::Vampire(x) => (x.eval(d, v, z, n), false),
            FrictionLaw::Kolsch(x) => (x.eval(d, v, z, n), false),
        }
    }

    /// The internal state of an element that is stuck without load at relative displacement `d`.
    pub fn initial_state(&self, d: Vec2) -> Vec2 {
        match self {
            // the anchor of the stick spring sits at the current relative displacement
            FrictionLaw::Xia(_) | FrictionLaw::Vampire(_) => d,
            // the Kolsch state is its friction force
            FrictionLaw::Kolsch(_) => Vec2::zeros(),
        }
    }

    /// Stiffness (N/m) and damping (N s/m) of the element while it is stuck: the linearised element. Kolsch's
    /// element, smooth, is stiff by K0 + K1 at small amplitude.
    pub fn stuck_stiffness_damping(&self) -> (f64, f64) {
        match self {
            FrictionLaw::Xia(x) => (x.stick_stiffness, x.stick_damping),
            FrictionLaw::Vampire(x) => (x.stick_stiffness, x.stick_damping),
            FrictionLaw::Kolsch(x) => (x.k0 + x.k1, 0.0),
        }
    }

    /// Friction coefficients (static, kinetic) of the law.
    pub fn coefficients(&self) -> (f64, f64) {
        match self {
            FrictionLaw::Xia(x) => (x.mu_static, x.mu_kinetic),
            FrictionLaw::Vampire(x) => (x.mu, x.mu),
            FrictionLaw::Kolsch(x) => (x.mu_static, x.mu_static),
        }
    }
}

/// A friction law as an element's evaluation takes it: the law itself, or a closure (the linearisation's element,
/// the integrator's lock). A trait with an always-inlined method, not a closure: the right-hand side's copy of an
/// element then has the law inlined, and leaves out the derivatives it does not use. Through a closure the law
/// was a call of its own that returned all its derivatives (9 calls per right-hand side for the wedges, 6 for the
/// bowls and side bearers, docs/performance.md thirteenth session).
pub trait LawAt {
    /// The law's evaluation at relative displacement `d`, velocity `v`, internal state `z` and normal force `n`.
    fn law_at(&self, d: Vec2, v: Vec2, z: Vec2, n: f64) -> FrictionEval;
}

impl LawAt for FrictionLaw {
    #[inline(always)]
    fn law_at(&self, d: Vec2, v: Vec2, z: Vec2, n: f64) -> FrictionEval {
        self.eval(d, v, z, n)
    }
}

/// An element whose friction may be off (`None`: stuck at no force, as the bowls and side bearers without a law).
#[derive(Debug, Clone, Copy)]
pub struct OptionalLaw<'a>(pub &'a Option<FrictionLaw>);

impl LawAt for OptionalLaw<'_> {
    #[inline(always)]
    fn law_at(&self, d: Vec2, v: Vec2, z: Vec2, n: f64) -> FrictionEval {
        match self.0 {
            Some(l) => l.eval(d, v, z, n),
            None => FrictionEval::zero(Mode::Stick),
        }
    }
}

impl<F: Fn(Vec2, Vec2, Vec2, f64) -> FrictionEval + ?Sized> LawAt for F {
    #[inline(always)]
    fn law_at(&self, d: Vec2, v: Vec2, z: Vec2, n: f64) -> FrictionEval {
        self(d, v, z, n)
    }
}

/// Unit vector of `x` and |x|; the zero vector (and 0) when |x| is zero.
#[inline]
pub(crate) fn unit(x: Vec2) -> (Vec2, f64) {
    let n = x.norm();
    if n > 0.0 {
        (x / n, n)
    } else {
        (Vec2::zeros(), 0.0)
    }
}

/// Friction parameters of a wagon: the adapter law, its clearances, the wedges, the centre bowls and the side
/// bearers (TOML tables `[adapter_friction]`, `[adapter_clearance]`, `[wedge_friction]`, `[bowl_friction]`,
/// `[side_bearer_friction]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionParams {
    pub adapter: FrictionLaw,
    pub clearance: Clearance,
    pub wedge: Wedge,
    pub bowl: Bowl,
    pub side_bearer: SideBearer,
}

/// The built-in friction parameters (`params/friction.toml`): adapters 0.4/0.3 (paper section 4.1).
pub const BUILTIN_FRICTION: &str = include_str!("../../params/friction.toml");

impl FrictionParams {
    /// Parses the friction tables of a TOML text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, ParamError> {
        file::parse(text, file)
    }

    /// Reads a friction parameter file.
    pub fn load(path: &Path) -> Result<Self, ParamError> {
        let text = crate::params::read_file(path)?;
        Self::from_toml_str(&text, path)
    }

    /// The built-in set (`params/friction.toml`).
    pub fn builtin() -> Self {
        Self::from_toml_str(BUILTIN_FRICTION, Path::new("builtin:friction"))
            .expect("the built-in friction parameters are valid")
    }
}
