//! Implicit integration: the two-stage L-stable Rosenbrock W-method ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999,
//! SIAM J. Sci. Comput. 20) with an embedded first-order solution for error control.
//!
//! With `gamma = 1 + 1/sqrt(2)` and `W = I - gamma h J`:
//! `W k1 = F(t, y) + gamma h F_t`, `W k2 = F(t + h, y + h k1) - 2 k1 - gamma h F_t`,
//! `y_new = y + 3/2 h k1 + 1/2 h k2`, error estimate `W^-1 h/2 (k1 + k2)` (filtered, Shampine 1982).
//! ROS2 keeps its second order for any matrix J (a W-method), so the Jacobian (generated df/dq, df/dqd, element
//! derivatives, contact differences) and its LU factors are reused over many steps; the Jacobian is renewed after
//! two rejected steps in a row and after `jac_age_max` steps, W is refactorised when h has moved away from the
//! factorised one (a single rejection only shrinks h). The linear systems
//! are solved on 66 unknowns (see [`ReducedLu`]). This choice, rather
//! than diffsol's BDF, keeps the Jacobian reuse explicit and cheap to reason about across the stick/slip switches;
//! the measurements are in the README.
//!
//! The algorithm is generic over the [`Problem`] (F, an approximate Jacobian, F_t, per-component absolute
//! tolerances and the solver of W): the wagon [`System`] is one, with [`ReducedLu`]; small problems with a known
//! solution use the dense [`DenseLu`] (tests/integrate.rs measures the order). [`Ros2`] keeps the statistics of its
//! last integration, also after a failure.
//!
//! Diagnostics: with the environment variable `THREEPIECE_TRACE` set (and `RUST_LOG=debug`), every step logs its
//! time, size, error and the state component with the largest error.

use crate::layout::{state_name, N_DOF};
use crate::system::{System, SystemError, FRICTION_BLOCKS, N_X};
use nalgebra::{DMatrix, DVector};
use std::ops::ControlFlow;
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// relative tolerance
    pub rtol: f64,
    /// absolute tolerances of positions (m, rad), velocities (m/s, rad/s) and friction states (m)
    pub atol_pos: f64,
    pub atol_vel: f64,
    pub atol_z: f64,
    /// the wagon's velocity tolerances weighted by each coordinate's inertia (`atol_vel sqrt(m_ref / m_j)`, m_ref a
    /// wheelset's mass): an error norm in kinetic energy, in which the light bolsters' and side frames' angular rates
    /// (which set most steps) count less. Off by default: measured on case 4.2 it takes 1.7 times fewer steps for
    /// 1.4-1.6 times larger differences from a tight run, about what a looser uniform tolerance trades
    /// (docs/performance.md). false: `atol_vel` for every velocity
    pub energy_norm: bool,
    pub h_init: f64,
    /// a step below this (s) is a failure
    pub h_min: f64,
    pub h_max: f64,
    pub jac_age_max: usize,
    pub max_steps: usize,
    /// Fixed steps of (about) this size, without error control (for convergence tests, and [`Method::Rk4`]'s
    /// step): the step is
    /// `(t1 - t0) / ceil((t1 - t0) / fixed_step)`, every step is accepted, and the integration ends at t1 exactly.
    /// `None`: the adaptive steps from `h_init` within `[h_min, h_max]`.
    pub fixed_step: Option<f64>,
    /// the integrator ([`Method`]): a Rosenbrock W-method, an explicit Runge-Kutta method, or the two in turns
    /// (`Method::Auto`, the default since the fourteenth session, which ignores `fixed_step` and `lock_modes` with
    /// a warning: a caller that sets either names its method; [`Method::default_for`] gives the default for a
    /// locking)
    pub method: Method,
    /// Discontinuity locking of the friction laws' branches (Park & Barton 1996, ACM TOMACS 6(2), without their
    /// location of the crossings): the later stages of a step evaluate eq. 9's elements on the branch (slip, or
    /// stick / static limit) that each took at the step's start ([`Problem::lock_modes`]), so that a switch takes
    /// effect at the end of the step it falls in instead of cutting the step. The stages and the error estimate then
    /// see no slip/stick switch inside a step (what else is discontinuous is not locked: stick against the static
    /// limit, a wedge slope's holding or sliding, the clearance stops, the wheel/rail contact); the switch times
    /// carry an error of up to a step, which shrinks with the step but is not controlled by the tolerance. Off by
    /// default (measured in docs/performance.md: fewer steps and rejections in every case, the same accuracy in case
    /// 4.2, and in case 4.1 a larger difference in a wheel's load; it changes every result of the friction cases;
    /// and at rtol 1e-3 case 4.4's ramp-down loses its hysteresis, hunting dying at 30.4 m/s against 27.1 m/s
    /// unlocked, which `study::nonlinear::critical_speed` warns of).
    pub lock_modes: bool,
}

/// What a problem does with its discontinuous laws' branches in the next right-hand sides ([`Problem::lock_modes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LockMode {
    /// each evaluation takes the branch its state asks for
    #[default]
    Off,
    /// as `Off`, and the branches taken are recorded (the step's first stage)
    Record,
    /// each element's recorded branch is taken again, in every evaluation of that element (the step's later stages)
    Replay,
}

/// Which method takes the steps: one of two Rosenbrock W-methods, which keep their order for any matrix in W (so
/// the Jacobian and its factors are reused across steps in the same way), or one of two explicit Runge-Kutta
/// methods (no Jacobian between steps, no linear solve).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// ROS2 (Verwer et al. 1999): 2 stages, order 2, embedded order 1, L-stable; the default where the friction
    /// branches are locked ([`Method::default_for`])
    Ros2,
    /// ROS34PW2 (Rang & Angermann 2005, BIT Numer. Math. 45, Table 4.3 of the method's coefficients): 4 stages,
    /// order 3 for any W, embedded order 2, L-stable and stiffly accurate; 3 new right-hand sides and 5 solves a
    /// step against ROS2's 1 and 3
    Ros34pw2,
    /// The classical explicit Runge-Kutta method (Kutta 1901): 4 stages, order 4, fixed steps
    /// ([`Options::fixed_step`]; by default [`RK4_STABILITY_FRACTION`] of the stability limit that the Jacobian's
    /// eigenvalues at the start give, at most [`RK4_STEP`]), no linear solve. Stable while every
    /// eigenvalue `lambda` of the Jacobian has `h lambda` inside its stability region (to -2.785 on the real axis,
    /// +-2.828 on the imaginary); beyond it a run may diverge ([`IntegrationError::ExplicitStep`]) or, where the
    /// model's nonlinearity bounds the growth (the creep's saturation), stay bounded and be wrong. Not for the
    /// critical-speed searches (`study::nonlinear::check_searchable`).
    Rk4,
    /// Bogacki & Shampine's explicit 3(2) pair (1989, Appl. Math. Lett. 2(4); MATLAB's ode23): 4 stages, the last
    /// the next step's first (3 right-hand sides a step), order 3, error control by the embedded order 2; stable to
    /// -2.51 on the real axis. The error control also holds the step within the stability limit.
    Bs32,
    /// ROS2 and bs32 in turns, each segment of the run with the one that costs less (measured by a count of the
    /// work, [`auto_cost`], so that results are reproducible): bs32 where the motion holds ROS2's step (irregular
    /// track, hunting), ROS2 where its step can grow (quiet track, low speed). See `Ros2::run_auto`. The default
    /// (fourteenth session, docs/performance.md): case 4.2 2.4 times faster than ROS2 and nearer a converged run,
    /// within a fifth of the faster of the two elsewhere.
    #[default]
    Auto,
}

/// [`Method::Rk4`]'s largest default step (s), for accuracy: on case 4.2's first 200 m, against ROS34PW2 at rtol
/// 1e-5, 0.5 ms differs by 0.097 mm, 2.4 kN and 1.7 kN (lateral, adapter 1R, wheel 1R load) where ROS2 at its
/// default tolerance differs by 0.057 mm, 1.1 kN and 8.3 kN; 0.8 ms by 0.31 mm, 6.3 kN and 6.9 kN (`cargo bench
/// --bench integrators`, docs/performance.md).
pub const RK4_STEP: f64 = 0.5e-3;

/// The fraction of the stability limit at the start that [`Method::Rk4`]'s default step takes: along case 4.2's
/// first 200 m the Jacobian's stiffest eigenvalues (real, the wheelsets' creep damping in pitch, longitudinal and
/// yaw: -3,200 to -5,000 1/s, measured every second once, docs/performance.md) put RK4's limit at 0.84 to 1.3
/// times its value at the start (0.667 ms); 0.75 stays below the lowest. Measured at a constant speed only: the
/// searches, whose ramps slow down (the creep's damping grows as 1/V), do not take RK4.
pub const RK4_STABILITY_FRACTION: f64 = 0.75;

/// RK4's stability polynomial `R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24` (the amplification of y' = lambda y over a
/// step, z = h lambda).
pub fn rk4_amplification(z: nalgebra::Complex<f64>) -> nalgebra::Complex<f64> {
    1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))
}

/// The largest step h for which `h lambda` stays in RK4's stability region along the ray from 0 (|R| <= 1 from
/// small steps up; along every ray into the left half-plane the boundary is crossed once). An eigenvalue with a
/// real part of zero or more (a neutral or growing mode of the model, which is not the method's to damp) still
/// limits the step to RK4's reach on the imaginary axis, `2 sqrt 2 / |Im lambda|`, beyond which the method would
/// amplify it; a real one does not limit it.
pub fn rk4_stability_limit(lambda: nalgebra::Complex<f64>) -> f64 {
    let r = lambda.norm();
    if !(r > 0.0 && r.is_finite()) {
        return f64::INFINITY;
    }
    if lambda.re >= 0.0 {
        return if lambda.im != 0.0 {
            8f64.sqrt() / lambda.im.abs()
        } else {
            f64::INFINITY
        };
    }
    // |z| up to 3.2 (the region reaches |z| = 2.96 at about 98 degrees); the first step out, refined by bisection
    let stable = |s: f64| rk4_amplification(lambda * (s / r)).norm() <= 1.0;
    let mut s = 1e-3;
    while s < 3.2 && stable(s * 1.01) {
        s *= 1.01;
    }
    let (mut lo, mut hi) = (s, s * 1.01);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo / r
}

/// RK4's stability limit for `p` at `(t, x)`: the smallest [`rk4_stability_limit`] over the eigenvalues of its
/// Jacobian there (balanced, as [`crate::stability::eigen::balance`] says the wagon's needs, and with the QR
/// iteration capped).
fn rk4_limit_at<P: Problem>(p: &mut P, t: f64, x: &[f64]) -> Result<f64, IntegrationError> {
    let n = x.len();
    let mut jac = DMatrix::<f64>::zeros(n, n);
    p.jacobian(t, x, &mut jac)?;
    crate::stability::eigen::balance(&mut jac);
    let schur = nalgebra::linalg::Schur::try_new(jac, f64::EPSILON, 1000 * n)
        .ok_or(IntegrationError::Spectrum { t })?;
    let limit = schur
        .complex_eigenvalues()
        .iter()
        .map(|&l| {
            if l.re.is_finite() && l.im.is_finite() {
                Ok(rk4_stability_limit(l))
            } else {
                Err(IntegrationError::Spectrum { t })
            }
        })
        .try_fold(f64::INFINITY, |m, l| l.map(|l| m.min(l)))?;
    Ok(limit)
}

/// An explicit Runge-Kutta method's Butcher tableau: `k_i = F(t + c_i h, y + h sum_j a_ij k_j)`,
/// `y_new = y + h sum_i b_i k_i`, and with an embedded pair the error estimate `h sum_i e_i k_i`
/// (`e = b - b_hat`). `fsal`: the last stage is at `(t + h, y_new)`, the next step's first.
struct Tableau {
    c: &'static [f64],
    a: &'static [&'static [f64]],
    b: &'static [f64],
    e: Option<&'static [f64]>,
    fsal: bool,
}

const RK4: Tableau = Tableau {
    c: &[0.0, 0.5, 0.5, 1.0],
    a: &[&[], &[0.5], &[0.0, 0.5], &[0.0, 0.0, 1.0]],
    b: &[1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
    e: None,
    fsal: false,
};

/// Bogacki & Shampine (1989), b_hat = (7/24, 1/4, 1/3, 1/8)
const BS32: Tableau = Tableau {
    c: &[0.0, 0.5, 0.75, 1.0],
    a: &[
        &[],
        &[0.5],
        &[0.0, 0.75],
        &[2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0],
    ],
    b: &[2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0, 0.0],
    e: Some(&[
        2.0 / 9.0 - 7.0 / 24.0,
        1.0 / 3.0 - 1.0 / 4.0,
        4.0 / 9.0 - 1.0 / 3.0,
        -1.0 / 8.0,
    ]),
    fsal: true,
};

impl Method {
    /// gamma of `W = I - gamma h J` (the W-methods)
    fn gamma(self) -> f64 {
        match self {
            Method::Ros2 => 1.0 + std::f64::consts::FRAC_1_SQRT_2,
            Method::Ros34pw2 => ros34pw2::GAMMA,
            Method::Rk4 | Method::Bs32 => 0.0,
            Method::Auto => Method::Ros2.gamma(),
        }
    }

    /// The step-size controller's exponent, -1 / (embedded order + 1).
    fn error_exponent(self) -> f64 {
        match self {
            Method::Ros2 | Method::Auto => -0.5,
            Method::Ros34pw2 | Method::Bs32 => -1.0 / 3.0,
            Method::Rk4 => 0.0,
        }
    }

    /// The explicit methods' tableau; None for the W-methods.
    fn tableau(self) -> Option<&'static Tableau> {
        match self {
            Method::Rk4 => Some(&RK4),
            Method::Bs32 => Some(&BS32),
            Method::Ros2 | Method::Ros34pw2 | Method::Auto => None,
        }
    }

    /// The default integrator: [`Method::Auto`], or [`Method::Ros2`] where the friction laws' branches are locked
    /// over a step ([`Options::lock_modes`]), which only the W-methods can do.
    pub fn default_for(lock_modes: bool) -> Method {
        if lock_modes {
            Method::Ros2
        } else {
            Method::Auto
        }
    }

    /// True where the method can lock the friction laws' branches over a step ([`Options::lock_modes`]): the
    /// W-methods. An explicit method evaluates each stage's own branches (and `Auto` runs one).
    pub fn takes_locking(self) -> bool {
        matches!(self, Method::Ros2 | Method::Ros34pw2)
    }

    /// True for the explicit methods (no Jacobian, no linear solves, no locking of the friction branches).
    pub fn is_explicit(self) -> bool {
        self.tableau().is_some()
    }

    /// The name used on the command line and in outputs.
    pub const fn name(self) -> &'static str {
        match self {
            Method::Ros2 => "ros2",
            Method::Ros34pw2 => "ros34pw2",
            Method::Rk4 => "rk4",
            Method::Bs32 => "bs32",
            Method::Auto => "auto",
        }
    }

    /// Every method by its name, for parsing.
    const CHOICES: [(&'static str, Method); 5] = [
        (Method::Ros2.name(), Method::Ros2),
        (Method::Ros34pw2.name(), Method::Ros34pw2),
        (Method::Rk4.name(), Method::Rk4),
        (Method::Bs32.name(), Method::Bs32),
        (Method::Auto.name(), Method::Auto),
    ];
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        crate::parse_choice(s, &Method::CHOICES)
    }
}

/// ROS34PW2 in the form `(I - gamma h J) k_i = F(t + alpha_i h, y + h sum_j alpha_ij k_j) + h J sum_j gamma_ij k_j
/// + gamma_i h F_t`, `y_new = y + h sum b_i k_i`, embedded `b_hat` (Rang & Angermann 2005).
#[allow(clippy::excessive_precision)] // the coefficients with the digits the paper gives
mod ros34pw2 {
    pub const GAMMA: f64 = 4.3586652150845900e-1;
    pub const ALPHA: [[f64; 4]; 4] = [
        [0.0; 4],
        [8.7173304301691801e-1, 0.0, 0.0, 0.0],
        [8.4457060015369423e-1, -1.1299064236484185e-1, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ];
    /// the off-diagonal gamma_ij (the diagonal is GAMMA)
    pub const GAMMA_IJ: [[f64; 4]; 4] = [
        [0.0; 4],
        [-8.7173304301691801e-1, 0.0, 0.0, 0.0],
        [-9.0338057013044082e-1, 5.4180672388095326e-2, 0.0, 0.0],
        [
            2.4212380706095346e-1,
            -1.2232505839045147,
            5.4526025533510214e-1,
            0.0,
        ],
    ];
    pub const B: [f64; 4] = [
        2.4212380706095346e-1,
        -1.2232505839045147,
        1.5452602553351020,
        4.3586652150845900e-1,
    ];
    pub const B_HAT: [f64; 4] = [
        3.7810903145819369e-1,
        -9.6042292212423178e-2,
        0.5,
        2.1793326075422950e-1,
    ];

    /// The coefficients in the variables `u = Gamma k` (Hairer & Wanner, Solving ODEs II, IV.7), which need no
    /// product with J: `(I - gamma h J) u_i = gamma (F(t + alpha_i h, y + h sum_j a_ij u_j) + gamma_i h F_t + sum_j
    /// c_ij u_j)`, `y_new = y + h sum m_i u_i`, error `h sum (m_i - m_hat_i) u_i`.
    pub struct Transformed {
        pub a: [[f64; 4]; 4],
        pub c: [[f64; 4]; 4],
        /// alpha_i (stage times) and gamma_i (row sums of Gamma, for F_t)
        pub alpha: [f64; 4],
        pub gamma_i: [f64; 4],
        pub m: [f64; 4],
        pub m_err: [f64; 4],
    }

    pub fn transformed() -> Transformed {
        // Gamma (lower triangular, diagonal GAMMA) and its inverse by forward substitution
        let mut g = GAMMA_IJ;
        for (i, row) in g.iter_mut().enumerate() {
            row[i] = GAMMA;
        }
        let mut gi = [[0.0; 4]; 4];
        for col in 0..4 {
            for i in 0..4 {
                let mut s = if i == col { 1.0 } else { 0.0 };
                for j in 0..i {
                    s -= g[i][j] * gi[j][col];
                }
                gi[i][col] = s / g[i][i];
            }
        }
        let mut t = Transformed {
            a: [[0.0; 4]; 4],
            c: [[0.0; 4]; 4],
            alpha: [0.0; 4],
            gamma_i: [0.0; 4],
            m: [0.0; 4],
            m_err: [0.0; 4],
        };
        for i in 0..4 {
            for j in 0..4 {
                t.a[i][j] = (0..4).map(|l| ALPHA[i][l] * gi[l][j]).sum();
                if j < i {
                    t.c[i][j] = -gi[i][j];
                }
            }
            t.alpha[i] = ALPHA[i].iter().sum();
            t.gamma_i[i] = g[i].iter().sum();
            t.m[i] = (0..4).map(|l| B[l] * gi[l][i]).sum();
            t.m_err[i] = (0..4).map(|l| (B[l] - B_HAT[l]) * gi[l][i]).sum();
        }
        t
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rtol: 1e-3,
            atol_pos: 1e-6,
            atol_vel: 1e-4,
            atol_z: 1e-6,
            energy_norm: false,
            h_init: 1e-4,
            h_min: 1e-9,
            h_max: 5e-3,
            jac_age_max: 20,
            max_steps: 5_000_000,
            fixed_step: None,
            method: Method::default_for(false),
            lock_modes: false,
        }
    }
}

impl Options {
    /// The same options at relative tolerance `rtol`, the absolute tolerances scaled with it
    /// (`tighter(self.rtol / rtol)`).
    pub fn with_rtol(&self, rtol: f64) -> Options {
        self.tighter(self.rtol / rtol)
    }

    /// The same options with both tolerances divided by `factor`.
    pub fn tighter(&self, factor: f64) -> Options {
        Options {
            rtol: self.rtol / factor,
            atol_pos: self.atol_pos / factor,
            atol_vel: self.atol_vel / factor,
            atol_z: self.atol_z / factor,
            ..*self
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stats {
    pub steps: usize,
    pub rejected: usize,
    pub rhs_evals: usize,
    pub jac_evals: usize,
    pub factorisations: usize,
    pub wall_time_s: f64,
    /// the fixed step (s), where the integration took one ([`Options::fixed_step`], or RK4's from the spectrum)
    pub fixed_step: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum IntegrationError {
    #[error("integration failed at t = {t:.6} s: step size {h:.3e} s below its floor; the largest error is in `{worst}` ({value:.3e}). Hint: a stick/slip switch or contact jump the tolerances cannot resolve; loosen the tolerances or check the parameters for a stiffness that makes the model singular")]
    StepSizeTooSmall {
        t: f64,
        h: f64,
        worst: &'static str,
        value: f64,
    },
    #[error("integration failed at t = {t:.6} s: state component `{component}` is {value} (not finite). Hint: the model diverged, typically a derailment or an unstable parameter set")]
    NotFinite {
        t: f64,
        component: &'static str,
        value: f64,
    },
    #[error("integration failed: too many steps ({steps}) before t = {t:.4} s")]
    TooManySteps { t: f64, steps: usize },
    /// a signal (SIGTERM, SIGINT) asked the program to stop ([`crate::interrupt`])
    #[error("interrupted at t = {t:.6} s{}", signal.map(|s| format!(" by {s}")).unwrap_or_default())]
    Interrupted {
        t: f64,
        signal: Option<&'static str>,
    },
    #[error(transparent)]
    System(#[from] SystemError),
    /// the QR iteration for the Jacobian's eigenvalues (RK4's stability limit) did not converge
    #[error("the eigenvalues of the Jacobian at t = {t:.6} s (for RK4's stability limit) did not converge: give the step with --step-ms, or take an error-controlled integrator (bs32, ros2)")]
    Spectrum { t: f64 },
    /// a failure of an explicit integrator at a fixed step (a state not finite, or the model's own error such as a
    /// wheelset thrown off the contact table), which a step beyond the method's stability limit can also give
    #[error("the explicit {method} at a fixed step of {h_ms:.3} ms failed (a step beyond the method's stability limit fails this way too: try a smaller --step-ms, or an error-controlled integrator, bs32 or ros2)")]
    ExplicitStep {
        method: &'static str,
        h_ms: f64,
        #[source]
        source: Box<IntegrationError>,
    },
}

/// Where the wagon's Jacobian can be nonzero, from the generated sparsity and the Jacobian's assembly
/// ([`System::jacobian_pattern`]). With it, [`ReducedLu`] reads only these entries when it takes a new Jacobian
/// instead of scanning its dense blocks; it keeps the nonzero ones, so what it stores (and every result) is the
/// same. Every list is ascending.
#[derive(Debug, Clone, PartialEq)]
pub struct JacobianPattern {
    /// per velocity row, the columns of q (A) and of qd (B)
    pub a: Vec<Vec<usize>>,
    pub b: Vec<Vec<usize>>,
    /// per friction state row, the columns of q (D; the same columns of qd for E)
    pub d: Vec<Vec<usize>>,
    /// per friction block ([`FRICTION_BLOCKS`]): the velocity rows where its states act (C) and the coordinates its
    /// rates depend on (D and E), one list for both
    pub blocks: Vec<Vec<usize>>,
}

/// The coordinates 0..N_DOF, the candidates of a block without a pattern.
const ALL_DOF: [usize; N_DOF] = {
    let mut a = [0; N_DOF];
    let mut i = 0;
    while i < N_DOF {
        a[i] = i;
        i += 1;
    }
    a
};

/// The candidate columns (or rows) `i` of a pattern's lists, or, without a pattern, every coordinate.
fn candidates(lists: Option<&[Vec<usize>]>, i: usize) -> &[usize] {
    lists.map_or(&ALL_DOF[..], |l| &l[i])
}

/// A dense matrix's nonzeros by rows, for the mat-vec products of every solve (the blocks of J are sparse).
struct Csr {
    start: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

impl Csr {
    /// Refills with the nonzero entries `f(i, j)` of an `nrow`-row matrix, reading in each row `i` only the candidate
    /// columns `cols(i)` (ascending), reusing the buffers.
    fn refill<'a>(
        &mut self,
        nrow: usize,
        cols: impl Fn(usize) -> &'a [usize],
        f: impl Fn(usize, usize) -> f64,
    ) {
        self.start.clear();
        self.col.clear();
        self.val.clear();
        self.start.push(0);
        for i in 0..nrow {
            for &j in cols(i) {
                let v = f(i, j);
                if v != 0.0 {
                    self.col.push(j as u32);
                    self.val.push(v);
                }
            }
            self.start.push(self.col.len());
        }
    }

    /// The positions `(i, j)` of the stored entries.
    fn entries(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.start
            .windows(2)
            .enumerate()
            .flat_map(move |(i, w)| self.col[w[0]..w[1]].iter().map(move |&j| (i, j as usize)))
    }

    /// Calls `f(i, j, value)` for every stored entry.
    fn for_each(&self, mut f: impl FnMut(usize, usize, f64)) {
        for i in 0..self.start.len().saturating_sub(1) {
            for k in self.start[i]..self.start[i + 1] {
                f(i, self.col[k] as usize, self.val[k]);
            }
        }
    }

    /// y += alpha M x
    #[inline]
    fn gemv_add(&self, y: &mut [f64], alpha: f64, x: &[f64]) {
        for (yi, w) in y.iter_mut().zip(self.start.windows(2)) {
            let (a, e) = (w[0], w[1]);
            *yi += alpha * sparse_dot(&self.val[a..e], &self.col[a..e], x);
        }
    }
}

/// LU factorisation with partial pivoting of a small dense matrix, in place in a buffer that is kept between
/// factorisations (no allocation), row by row so that the updates run over contiguous memory, skipping the rows
/// whose multiplier is zero (the wagon's Schur complement is sparse: bodies couple to their neighbours only).
/// Measured against nalgebra's `LU` on the wagon's 66 x 66 matrices (callgrind, 60 m of case 4.2): a quarter of
/// the instructions for the factorisation and half for the solves. [`SmallLu::factorise_blocks`] gives the same
/// factors over the blocks that can be non-zero (the wagon's bodies), in about two thirds of the time.
#[derive(Debug, Clone)]
pub struct SmallLu {
    n: usize,
    /// row-major: L below the diagonal (unit diagonal implied), U on and above it
    a: Vec<f64>,
    /// the row swapped with row k at step k
    piv: Vec<usize>,
    singular: bool,
    /// the factors' non-zero entries by rows, for the solves: L strictly below the diagonal, U above it
    l_start: Vec<usize>,
    l_col: Vec<u32>,
    l_val: Vec<f64>,
    u_start: Vec<usize>,
    u_col: Vec<u32>,
    u_val: Vec<f64>,
    u_diag: Vec<f64>,
    /// the row order of the factors: row k of L U is row `perm[k]` of the matrix (the exchanges of `piv` composed)
    perm: Vec<usize>,
    /// [`SmallLu::factorise_blocks`]: per block row, the column blocks right of the diagonal whose entries can be
    /// non-zero in the factors (with fill), and per block column the row blocks below it; `nb + 1` offsets each
    u_blocks: Vec<usize>,
    u_blocks_start: Vec<usize>,
    l_blocks: Vec<usize>,
    l_blocks_start: Vec<usize>,
    /// per block row, the column blocks left of the diagonal in the factors
    l_row_blocks: Vec<usize>,
    l_row_blocks_start: Vec<usize>,
    /// the block pattern, `nb x nb`: whether each block can be non-zero in the factors (an entry or fill)
    block_nz: Vec<bool>,
}

impl SmallLu {
    pub fn new(n: usize) -> SmallLu {
        SmallLu {
            n,
            a: vec![0.0; n * n],
            piv: vec![0; n],
            singular: false,
            l_start: Vec::with_capacity(n + 1),
            l_col: vec![0; n * n],
            l_val: vec![0.0; n * n],
            u_start: Vec::with_capacity(n + 1),
            u_col: vec![0; n * n],
            u_val: vec![0.0; n * n],
            u_diag: vec![0.0; n],
            perm: (0..n).collect(),
            u_blocks: Vec::with_capacity(n * n),
            u_blocks_start: Vec::with_capacity(n + 1),
            l_blocks: Vec::with_capacity(n * n),
            l_blocks_start: Vec::with_capacity(n + 1),
            l_row_blocks: Vec::with_capacity(n * n),
            l_row_blocks_start: Vec::with_capacity(n + 1),
            block_nz: Vec::with_capacity(n * n),
        }
    }

    /// The matrix to factorise, row-major (`n * n`); fill it, then call [`SmallLu::factorise`].
    pub fn matrix_mut(&mut self) -> &mut [f64] {
        &mut self.a
    }

    /// Factorises the matrix in place.
    pub fn factorise(&mut self) {
        let n = self.n;
        self.singular = false;
        for k in 0..n {
            let (p, _) = pivot_row(&self.a, n, k, n);
            exchange(&mut self.a, &mut self.piv, n, k, p);
            let d = self.a[k * n + k];
            if d == 0.0 || !d.is_finite() {
                self.singular = true;
                return;
            }
            let inv = 1.0 / d;
            let (upper, lower) = self.a.split_at_mut((k + 1) * n);
            let row_k = &upper[k * n + k + 1..k * n + n];
            for row_i in lower.chunks_exact_mut(n) {
                let l = row_i[k] * inv;
                row_i[k] = l;
                if l != 0.0 {
                    for (x, &u) in row_i[k + 1..].iter_mut().zip(row_k) {
                        *x -= l * u;
                    }
                }
            }
        }
        self.collect_factors(None);
    }

    /// Factorises the matrix in place as [`SmallLu::factorise`] does, bit for bit, over its blocks of `B x B`
    /// (`B` divides n) that can be non-zero: the blocks of the matrix that hold a non-zero entry, and the fill they
    /// make in the factors ([`SmallLu::block_pattern`]). Elsewhere the dense loop only subtracts `l * 0` from zeros.
    /// Block column by block column: its panel (the diagonal block and the blocks below it) pivot by pivot, then the
    /// diagonal block's rows right of it (forward substitution), then the blocks below and right of it (the Schur
    /// update). Every entry takes the dense loop's updates in the same order, each rounded alone, so the factors are
    /// the same; the rows that pivoting exchanges carry their multipliers, whose updates wait for the substitution.
    /// False, with the matrix left half factorised, when partial pivoting would take a row of another block (a
    /// larger entry below the pivot's block in its column), or when a pivot's reciprocal or a multiplier is not
    /// finite (the dense loop then spreads NaN over the whole row, outside the blocks too, and calls the matrix
    /// singular): fill the matrix again and call [`SmallLu::factorise`]. The wagon's Schur complement couples each
    /// body with its neighbours only.
    pub fn factorise_blocks<const B: usize>(&mut self) -> bool {
        self.block_pattern(B);
        self.factorise_in_block_pattern::<B>()
    }

    /// [`SmallLu::factorise_blocks`] over the block pattern of the last [`SmallLu::set_block_pattern`] (of blocks
    /// of `B`), which must hold every block with a non-zero entry of the matrix: the same factors bit for bit, and
    /// false where that one declines. A pattern kept for several matrices of the same structure saves reading each
    /// one's entries for it.
    pub fn factorise_in_block_pattern<const B: usize>(&mut self) -> bool {
        let n = self.n;
        assert!(
            B > 0 && n.is_multiple_of(B) && self.block_nz.len() == (n / B) * (n / B),
            "blocks of {B} in a matrix of {n}, their pattern set"
        );
        let nb = n / B;
        self.singular = false;
        let a = &mut self.a;
        for kb in 0..nb {
            let kr = kb * B;
            let below = &self.l_blocks[self.l_blocks_start[kb]..self.l_blocks_start[kb + 1]];
            let right = &self.u_blocks[self.u_blocks_start[kb]..self.u_blocks_start[kb + 1]];
            // the panel, pivot by pivot
            for kk in 0..B {
                let k = kr + kk;
                let (p, best) = pivot_row(a, n, k, kr + B);
                for &ib in below {
                    if (ib * B..(ib + 1) * B).any(|i| a[i * n + k].abs() > best) {
                        return false;
                    }
                }
                exchange(a, &mut self.piv, n, k, p);
                let d = a[k * n + k];
                if d == 0.0 || !d.is_finite() {
                    self.singular = true;
                    return true;
                }
                let inv = 1.0 / d;
                if !inv.is_finite() {
                    return false;
                }
                let uk = segment::<B>(a, n, k, kr);
                let rows_below = below.iter().flat_map(|&ib| ib * B..(ib + 1) * B);
                for i in (k + 1..kr + B).chain(rows_below) {
                    let row: &mut [f64; B] =
                        (&mut a[i * n + kr..i * n + kr + B]).try_into().unwrap();
                    let l = row[kk] * inv;
                    if !l.is_finite() {
                        return false;
                    }
                    row[kk] = l;
                    if l != 0.0 {
                        for j in kk + 1..B {
                            row[j] -= l * uk[j];
                        }
                    }
                }
            }
            // the diagonal block's rows in the blocks right of it
            for &jb in right {
                for kk in 0..B {
                    let uk = segment::<B>(a, n, kr + kk, jb * B);
                    for i in kr + kk + 1..kr + B {
                        row_update(a, n, i, kr + kk, jb * B, &uk);
                    }
                }
            }
            // the blocks below and right of it
            for kk in 0..B {
                let k = kr + kk;
                for &jb in right {
                    let uk = segment::<B>(a, n, k, jb * B);
                    for i in below.iter().flat_map(|&ib| ib * B..(ib + 1) * B) {
                        row_update(a, n, i, k, jb * B, &uk);
                    }
                }
            }
        }
        self.collect_factors(Some(B));
        true
    }

    /// The blocks of `bs x bs` that can be non-zero in the factors: those of the matrix with a non-zero entry, and
    /// the fill of the block elimination (block (i, j) once blocks (i, k) and (k, j) are, for k < i, j); as lists
    /// of the column blocks right of each diagonal block and of the row blocks below it, ascending.
    fn block_pattern(&mut self, bs: usize) {
        let n = self.n;
        let nb = n / bs;
        // a block is zero only if every entry is +0 or -0
        self.block_nz.clear();
        self.block_nz.resize(nb * nb, false);
        for (i, row) in self.a.chunks_exact(n).enumerate() {
            let nz = &mut self.block_nz[(i / bs) * nb..(i / bs + 1) * nb];
            for (b, seg) in nz.iter_mut().zip(row.chunks_exact(bs)) {
                *b |= seg.iter().any(|&v| v != 0.0);
            }
        }
        self.block_fill(bs);
    }

    /// The block pattern of [`SmallLu::factorise_in_block_pattern`] (blocks of `bs`) from the entries `(i, j)` that
    /// can be non-zero in the matrices to factorise (a superset of each one's non-zero entries).
    pub fn set_block_pattern(
        &mut self,
        bs: usize,
        entries: impl IntoIterator<Item = (usize, usize)>,
    ) {
        let n = self.n;
        assert!(
            bs > 0 && n.is_multiple_of(bs),
            "blocks of {bs} in a matrix of {n}"
        );
        let nb = n / bs;
        self.block_nz.clear();
        self.block_nz.resize(nb * nb, false);
        for (i, j) in entries {
            self.block_nz[(i / bs) * nb + j / bs] = true;
        }
        self.block_fill(bs);
    }

    /// The fill of the block pattern in `block_nz` and its lists.
    fn block_fill(&mut self, bs: usize) {
        let nb = self.n / bs;
        // the fill: a block is made non-zero once the blocks it is updated from are
        let nz = &mut self.block_nz;
        for kb in 0..nb {
            for ib in kb + 1..nb {
                if nz[ib * nb + kb] {
                    for jb in kb + 1..nb {
                        if nz[kb * nb + jb] {
                            nz[ib * nb + jb] = true;
                        }
                    }
                }
            }
        }
        self.u_blocks.clear();
        self.u_blocks_start.clear();
        self.l_blocks.clear();
        self.l_blocks_start.clear();
        self.l_row_blocks.clear();
        self.l_row_blocks_start.clear();
        self.u_blocks_start.push(0);
        self.l_blocks_start.push(0);
        self.l_row_blocks_start.push(0);
        for kb in 0..nb {
            self.u_blocks
                .extend((kb + 1..nb).filter(|&jb| self.block_nz[kb * nb + jb]));
            self.l_blocks
                .extend((kb + 1..nb).filter(|&ib| self.block_nz[ib * nb + kb]));
            self.l_row_blocks
                .extend((0..kb).filter(|&jb| self.block_nz[kb * nb + jb]));
            self.u_blocks_start.push(self.u_blocks.len());
            self.l_blocks_start.push(self.l_blocks.len());
            self.l_row_blocks_start.push(self.l_row_blocks.len());
        }
    }

    /// The factors' non-zero entries by rows, for the solves (buffers of a whole matrix's size, kept: no allocation):
    /// L strictly below the diagonal, U above it, in ascending columns; with `blocks`, read only in the blocks of
    /// [`SmallLu::block_pattern`] (the others hold zeros). Every entry read is written and the count moves on only
    /// past a non-zero one: the factors' zeros are scattered, and a branch on each entry mispredicts.
    fn collect_factors(&mut self, blocks: Option<usize>) {
        /// Row `row`'s entries in `cols` into `col`/`val` from position `m`.
        fn take(
            row: &[f64],
            cols: std::ops::Range<usize>,
            col: &mut [u32],
            val: &mut [f64],
            m: &mut usize,
        ) {
            for j in cols {
                let v = row[j];
                col[*m] = j as u32;
                val[*m] = v;
                *m += usize::from(v != 0.0);
            }
        }
        let n = self.n;
        let SmallLu {
            a,
            l_start,
            l_col,
            l_val,
            u_start,
            u_col,
            u_val,
            u_diag,
            perm,
            piv,
            u_blocks,
            u_blocks_start,
            l_row_blocks,
            l_row_blocks_start,
            ..
        } = self;
        // the exchanges applied in turn to the identity: b[perm[k]] is what `b.swap(k, piv[k])` for k = 0, 1, ...
        // leaves in b[k]
        for (k, p) in perm.iter_mut().enumerate() {
            *p = k;
        }
        for (k, &p) in piv.iter().enumerate() {
            perm.swap(k, p);
        }
        l_start.clear();
        u_start.clear();
        l_start.push(0);
        u_start.push(0);
        let (mut nl, mut nu) = (0, 0);
        for i in 0..n {
            let row = &a[i * n..i * n + n];
            match blocks {
                None => {
                    take(row, 0..i, l_col, l_val, &mut nl);
                    take(row, i + 1..n, u_col, u_val, &mut nu);
                }
                Some(bs) => {
                    let ib = i / bs;
                    for &jb in &l_row_blocks[l_row_blocks_start[ib]..l_row_blocks_start[ib + 1]] {
                        take(row, jb * bs..(jb + 1) * bs, l_col, l_val, &mut nl);
                    }
                    take(row, ib * bs..i, l_col, l_val, &mut nl);
                    take(row, i + 1..(ib + 1) * bs, u_col, u_val, &mut nu);
                    for &jb in &u_blocks[u_blocks_start[ib]..u_blocks_start[ib + 1]] {
                        take(row, jb * bs..(jb + 1) * bs, u_col, u_val, &mut nu);
                    }
                }
            }
            l_start.push(nl);
            u_diag[i] = row[i];
            u_start.push(nu);
        }
    }

    /// Whether the last factorisation exchanged rows.
    pub fn pivots_exchanged(&self) -> bool {
        self.piv.iter().enumerate().any(|(k, &p)| p != k)
    }

    /// The share of non-zero entries in the factors (L and U together), 0..1.
    pub fn density(&self) -> f64 {
        (self.l_start.last().copied().unwrap_or(0)
            + self.u_start.last().copied().unwrap_or(0)
            + self.n) as f64
            / (self.n * self.n) as f64
    }

    /// Solves A x = b in place; false (b unchanged in part) when A is singular.
    pub fn solve_mut(&self, b: &mut [f64]) -> bool {
        if self.singular {
            return false;
        }
        for k in 0..self.n {
            b.swap(k, self.piv[k]);
        }
        self.solve_in_row_order(b)
    }

    /// The row order of the factors ([`SmallLu::solve_in_row_order`]): entry k is the row of the matrix that is row
    /// k of L U.
    pub fn row_order(&self) -> &[usize] {
        &self.perm
    }

    /// Solves A x = b in place for a right-hand side already in the factors' row order (`b[k]` the entry of row
    /// `row_order()[k]`): the same as [`SmallLu::solve_mut`] without its exchanges. False when A is singular.
    pub fn solve_in_row_order(&self, b: &mut [f64]) -> bool {
        if self.singular {
            return false;
        }
        let n = self.n;
        for i in 1..n {
            let (a, e) = (self.l_start[i], self.l_start[i + 1]);
            let s = sparse_dot(&self.l_val[a..e], &self.l_col[a..e], b);
            b[i] -= s;
        }
        for i in (0..n).rev() {
            let (a, e) = (self.u_start[i], self.u_start[i + 1]);
            let s = sparse_dot(&self.u_val[a..e], &self.u_col[a..e], b);
            b[i] = (b[i] - s) / self.u_diag[i];
        }
        true
    }
}

/// Partial pivoting at step `k` of the row-major `n`-column matrix `a` over its rows `k..end`: the first of them with
/// the largest magnitude in column `k`, and that magnitude.
#[inline]
fn pivot_row(a: &[f64], n: usize, k: usize, end: usize) -> (usize, f64) {
    let mut p = k;
    let mut best = a[k * n + k].abs();
    for i in k + 1..end {
        let v = a[i * n + k].abs();
        if v > best {
            best = v;
            p = i;
        }
    }
    (p, best)
}

/// Records pivot row `p` of step `k` in `piv` and exchanges rows `k` and `p` (`p >= k`) of `a`.
#[inline]
fn exchange(a: &mut [f64], piv: &mut [usize], n: usize, k: usize, p: usize) {
    piv[k] = p;
    if p != k {
        let (top, bottom) = a.split_at_mut(p * n);
        top[k * n..k * n + n].swap_with_slice(&mut bottom[..n]);
    }
}

/// The `B` entries of row `r` of the row-major `n`-column matrix `a` from column `c0`.
#[inline]
fn segment<const B: usize>(a: &[f64], n: usize, r: usize, c0: usize) -> [f64; B] {
    let mut out = [0.0; B];
    out.copy_from_slice(&a[r * n + c0..r * n + c0 + B]);
    out
}

/// Row `i` of the row-major `n`-column matrix `a` less `l u` in its `B` columns from `c0`, `l` being its entry in
/// column `lc`: one update of the LU's elimination, skipped where `l` is zero as the dense loop skips it.
#[inline]
fn row_update<const B: usize>(
    a: &mut [f64],
    n: usize,
    i: usize,
    lc: usize,
    c0: usize,
    u: &[f64; B],
) {
    let l = a[i * n + lc];
    if l != 0.0 {
        let row: &mut [f64; B] = (&mut a[i * n + c0..i * n + c0 + B]).try_into().unwrap();
        for (x, &v) in row.iter_mut().zip(u) {
            *x -= l * v;
        }
    }
}

/// The dot product of a sparse row (`val` at columns `col`) with `x`, with four partial sums (the additions of one
/// sum wait for each other; four run side by side).
#[inline]
fn sparse_dot(val: &[f64], col: &[u32], x: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (v4, c4) = (val.chunks_exact(4), col.chunks_exact(4));
    let (rv, rc) = (v4.remainder(), c4.remainder());
    for (v, c) in v4.zip(c4) {
        for k in 0..4 {
            acc[k] += v[k] * x[c[k] as usize];
        }
    }
    let tail: f64 = rv.iter().zip(rc).map(|(v, &c)| v * x[c as usize]).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `W = I - gamma h J` for `J = [[0, I, 0], [A, B, C], [D, E, F]]` (rows q, qd, z), solved through the reduced
/// system in (k_qd, k_z) after eliminating `k_q = r_q + gamma h k_qd`, and then the friction states: their block
/// `R_zz = I - gamma h F` is block diagonal (2 x 2 or 3 x 3 per element, [`FRICTION_BLOCKS`], invertible in every
/// mode of the laws), so the Schur complement `S = R_vv - R_vz R_zz^-1 R_zv` leaves a 66 x 66 factorisation.
///
/// Each element's states couple to a few coordinates only: per block the rows of C and the columns of D and E
/// that are not zero are found once per Jacobian ([`ReducedLu::refactorise`] with `jacobian_changed`), and the
/// Schur complement is assembled from those small blocks, not from dense products. A new step size then costs the
/// assembly and the 66 x 66 LU.
pub struct ReducedLu {
    gh: f64,
    lu: SmallLu,
    // from the Jacobian alone
    a: Csr,
    b: Csr,
    d: Csr,
    blocks: Vec<Block>,
    /// where the Jacobian can be nonzero; `None`: every entry is read
    pattern: Option<JacobianPattern>,
    /// the work vector of `solve` in the factors' row order (no allocation per solve)
    pv: Vec<f64>,
    /// for the solves: entry k of a right-hand side in the factors' row order is entry `gather[k]` of b_v
    gather: Vec<usize>,
}

/// The position of each coordinate in the Schur complement's elimination order: the bodies of the wagon couple as
/// a tree (car body - bolsters - side frames - wheelsets), so the leaves go first, the car body last: eliminating
/// the car body first (the order of q) would couple every body with every other in the factors. It reverses the
/// order of the bodies, so it is its own inverse (checked below).
const ELIMINATION: [usize; N_DOF] = {
    let mut p = [0; N_DOF];
    let nb = N_DOF / 6;
    let mut i = 0;
    while i < N_DOF {
        p[i] = 6 * (nb - 1 - i / 6) + i % 6;
        i += 1;
    }
    p
};
const _: () = {
    let mut i = 0;
    while i < N_DOF {
        assert!(ELIMINATION[ELIMINATION[i]] == i);
        i += 1;
    }
};

/// One friction element's states in [`ReducedLu`]: offset and count in z, its block F of dF_z/dz, the velocity
/// rows its states act on (C's non-zero rows) and the coordinates its rates depend on (D's and E's non-zero
/// columns), then, for the factorised step, `R_zz^-1` and `Z = R_zz^-1 R_zv` on those columns.
#[derive(Default)]
struct Block {
    o: usize,
    n: usize,
    f: nalgebra::Matrix3<f64>,
    rows: Vec<usize>,
    c: Vec<[f64; 3]>,
    cols: Vec<usize>,
    e: Vec<[f64; 3]>,
    dd: Vec<[f64; 3]>,
    zinv: nalgebra::Matrix3<f64>,
    z: Vec<[f64; 3]>,
}

impl ReducedLu {
    fn new(jac: &DMatrix<f64>, gh: f64) -> ReducedLu {
        let nq = N_DOF;
        let nz = N_X - 2 * nq;
        // every buffer at its largest size at once: refactorisations never allocate
        let empty = |nrow: usize, ncol: usize| Csr {
            start: Vec::with_capacity(nrow + 1),
            col: Vec::with_capacity(nrow * ncol),
            val: Vec::with_capacity(nrow * ncol),
        };
        let block = || Block {
            rows: Vec::with_capacity(nq),
            c: Vec::with_capacity(nq),
            cols: Vec::with_capacity(nq),
            e: Vec::with_capacity(nq),
            dd: Vec::with_capacity(nq),
            z: Vec::with_capacity(nq),
            ..Block::default()
        };
        let mut r = ReducedLu {
            gh,
            lu: SmallLu::new(nq),
            a: empty(nq, nq),
            b: empty(nq, nq),
            d: empty(nz, nq),
            blocks: FRICTION_BLOCKS.iter().map(|_| block()).collect(),
            pattern: None,
            pv: vec![0.0; nq],
            gather: vec![0; nq],
        };
        r.refactorise(jac, gh, true);
        r
    }

    /// Reads only the entries of `pattern` when it takes a new Jacobian (the next [`ReducedLu::refactorise`] with
    /// `jacobian_changed`); the stored matrices are the same as without it when `pattern` holds every nonzero.
    pub fn set_pattern(&mut self, pattern: JacobianPattern) {
        assert!(
            pattern.a.len() == N_DOF
                && pattern.b.len() == N_DOF
                && pattern.d.len() == N_X - 2 * N_DOF
                && pattern.blocks.len() == FRICTION_BLOCKS.len(),
            "a Jacobian pattern of the wagon's shape"
        );
        self.pattern = Some(pattern);
    }

    /// What the factorisations take from the Jacobian: A, B and D as sparse rows, each block's F, C's rows and
    /// D's and E's columns (reusing the buffers), reading the pattern's entries or, without one, all.
    fn take_jacobian(&mut self, jac: &DMatrix<f64>) {
        let nq = N_DOF;
        let nz = N_X - 2 * nq;
        let pattern = self.pattern.take();
        let p = pattern.as_ref();
        self.a.refill(
            nq,
            |i| candidates(p.map(|p| &p.a[..]), i),
            |i, j| jac[(nq + i, j)],
        );
        self.b.refill(
            nq,
            |i| candidates(p.map(|p| &p.b[..]), i),
            |i, j| jac[(nq + i, nq + j)],
        );
        self.d.refill(
            nz,
            |i| candidates(p.map(|p| &p.d[..]), i),
            |i, j| jac[(2 * nq + i, j)],
        );
        debug_assert!((0..nz).all(|c| (0..nz).all(|e| {
            let blk = |i: usize| {
                FRICTION_BLOCKS
                    .iter()
                    .position(|&(o, n)| i >= o && i < o + n)
            };
            blk(c) == blk(e) || jac[(2 * nq + c, 2 * nq + e)] == 0.0
        })));
        for (k, (bl, &(o, n))) in self
            .blocks
            .iter_mut()
            .zip(FRICTION_BLOCKS.iter())
            .enumerate()
        {
            let cand = candidates(p.map(|p| &p.blocks[..]), k);
            let z = 2 * nq + o;
            debug_assert!(n == 2 || n == 3, "friction blocks of 2 or 3 states");
            bl.o = o;
            bl.n = n;
            bl.f = nalgebra::Matrix3::zeros();
            for a in 0..n {
                for b in 0..n {
                    bl.f[(a, b)] = jac[(z + a, z + b)];
                }
            }
            bl.rows.clear();
            bl.c.clear();
            for &i in cand {
                let mut c = [0.0; 3];
                for (a, ca) in c.iter_mut().enumerate().take(n) {
                    *ca = jac[(nq + i, z + a)];
                }
                if c.iter().any(|&v| v != 0.0) {
                    bl.rows.push(i);
                    bl.c.push(c);
                }
            }
            bl.cols.clear();
            bl.e.clear();
            bl.dd.clear();
            for &j in cand {
                let (mut e, mut d) = ([0.0; 3], [0.0; 3]);
                for a in 0..n {
                    e[a] = jac[(z + a, nq + j)];
                    d[a] = jac[(z + a, j)];
                }
                if e.iter().chain(&d).any(|&v| v != 0.0) {
                    bl.cols.push(j);
                    bl.e.push(e);
                    bl.dd.push(d);
                }
            }
        }
        self.pattern = pattern;
        // where the Schur complement can be non-zero for any gh, in the elimination order: the identity, A, B, and
        // each block's rows of C against its columns of D and E
        let blocks = self.blocks.iter().flat_map(|bl| {
            bl.rows
                .iter()
                .flat_map(move |&i| bl.cols.iter().map(move |&j| (i, j)))
        });
        let entries = (0..nq)
            .map(|i| (i, i))
            .chain(self.a.entries())
            .chain(self.b.entries())
            .chain(blocks);
        self.lu
            .set_block_pattern(6, entries.map(|(i, j)| (ELIMINATION[i], ELIMINATION[j])));
    }

    /// Factorises W for `gh`, taking the Jacobian's structure anew when it changed.
    fn refactorise(&mut self, jac: &DMatrix<f64>, gh: f64, jacobian_changed: bool) {
        if jacobian_changed {
            self.take_jacobian(jac);
        }
        self.assemble(gh);
        // over the bodies' 6 x 6 blocks; where partial pivoting exchanges rows of two bodies, the dense loop
        if !self.lu.factorise_in_block_pattern::<6>() {
            self.assemble(gh);
            self.lu.factorise();
        }
        // the Schur complement's row r is b_v's entry ELIMINATION[r] (ELIMINATION is its own inverse)
        for (g, &r) in self.gather.iter_mut().zip(self.lu.row_order()) {
            *g = ELIMINATION[r];
        }
        self.gh = gh;
        log::trace!("Schur complement factors: density {:.3}", self.lu.density());
    }

    /// Fills the LU's matrix with the Schur complement for `gh` (and each block's `R_zz^-1` and `Z`).
    fn assemble(&mut self, gh: f64) {
        let nq = N_DOF;
        let gh2 = gh * gh;
        // R_vv = I - gh B - gh^2 A, row-major in the LU's buffer, in the elimination order
        let s = self.lu.matrix_mut();
        s.fill(0.0);
        let at = |i: usize, j: usize| ELIMINATION[i] * nq + ELIMINATION[j];
        for i in 0..nq {
            s[at(i, i)] = 1.0;
        }
        self.b.for_each(|i, j, v| s[at(i, j)] -= gh * v);
        self.a.for_each(|i, j, v| s[at(i, j)] -= gh2 * v);
        for bl in &mut self.blocks {
            match bl.n {
                2 => bl.schur_terms::<2>(gh, s),
                _ => bl.schur_terms::<3>(gh, s),
            }
        }
    }

    /// Solves W k = r, working in k (its velocity part holds b_v and then x_v, its friction part b_z, y and x_z).
    fn solve(&mut self, r: &[f64], k: &mut [f64]) {
        let nq = N_DOF;
        let gh = self.gh;
        let (rq, rv, rz) = (&r[..nq], &r[nq..2 * nq], &r[2 * nq..]);
        let (kq, rest) = k.split_at_mut(nq);
        let (bv, y) = rest.split_at_mut(nq);
        bv.copy_from_slice(rv);
        y.copy_from_slice(rz);
        self.a.gemv_add(bv, gh, rq);
        self.d.gemv_add(y, gh, rq);
        // y = R_zz^-1 b_z; b_v - R_vz y; S x_v = that; x_z = y - Z x_v
        for bl in &self.blocks {
            match bl.n {
                2 => bl.reduce::<2>(gh, y, bv),
                _ => bl.reduce::<3>(gh, y, bv),
            }
        }
        // in the factors' row order
        for (p, &g) in self.pv.iter_mut().zip(&self.gather) {
            *p = bv[g];
        }
        let solved = self.lu.solve_in_row_order(&mut self.pv);
        for (i, b) in bv.iter_mut().enumerate() {
            *b = self.pv[ELIMINATION[i]];
        }
        if solved {
            for bl in &self.blocks {
                match bl.n {
                    2 => bl.back_substitute::<2>(bv, y),
                    _ => bl.back_substitute::<3>(bv, y),
                }
            }
            for ((kq, &rq), &xv) in kq.iter_mut().zip(rq).zip(bv.iter()) {
                *kq = rq + gh * xv;
            }
        } else {
            k.iter_mut().for_each(|v| *v = f64::NAN);
        }
    }
}

impl Block {
    /// For the factorised `gh` (`N` = the block's size): `R_zz^-1` (padded to 3 x 3 with the identity), `Z` on the
    /// block's columns, and the block's term `- R_vz Z` added into the Schur complement `s` (row-major, in the
    /// elimination order).
    fn schur_terms<const N: usize>(&mut self, gh: f64, s: &mut [f64]) {
        let nq = N_DOF;
        let gh2 = gh * gh;
        let mut m = nalgebra::Matrix3::<f64>::identity();
        for a in 0..N {
            for b in 0..N {
                m[(a, b)] -= gh * self.f[(a, b)];
            }
        }
        self.zinv = m
            .try_inverse()
            .unwrap_or_else(|| nalgebra::Matrix3::from_element(f64::NAN));
        // Z = R_zz^-1 R_zv on the block's columns, R_zv = -gh E - gh^2 D
        self.z.clear();
        for (e, d) in self.e.iter().zip(&self.dd) {
            let mut r = [0.0; N];
            for a in 0..N {
                r[a] = -gh * e[a] - gh2 * d[a];
            }
            let mut z = [0.0; 3];
            for (a, za) in z.iter_mut().enumerate().take(N) {
                *za = (0..N).map(|c| self.zinv[(a, c)] * r[c]).sum();
            }
            self.z.push(z);
        }
        // S = R_vv - R_vz Z with R_vz = -gh C
        for (&i, c) in self.rows.iter().zip(&self.c) {
            let row = &mut s[ELIMINATION[i] * nq..ELIMINATION[i] * nq + nq];
            for (&j, z) in self.cols.iter().zip(&self.z) {
                let cz: f64 = (0..N).map(|a| c[a] * z[a]).sum();
                row[ELIMINATION[j]] += gh * cz;
            }
        }
    }

    /// The block's part of the reduction of a right-hand side: `y = R_zz^-1 b_z` on its states (in place of b_z),
    /// and `- R_vz y` added into `b_v`.
    fn reduce<const N: usize>(&self, gh: f64, y: &mut [f64], bv: &mut [f64]) {
        let o = self.o;
        let mut bz = [0.0; N];
        bz.copy_from_slice(&y[o..o + N]);
        let mut yb = [0.0; N];
        for (a, ya) in yb.iter_mut().enumerate() {
            *ya = (0..N).map(|c| self.zinv[(a, c)] * bz[c]).sum();
        }
        y[o..o + N].copy_from_slice(&yb);
        for (&i, c) in self.rows.iter().zip(&self.c) {
            let cy: f64 = (0..N).map(|a| c[a] * yb[a]).sum();
            bv[i] += gh * cy;
        }
    }

    /// The block's states of the solution: `x_z = y - Z x_v`.
    fn back_substitute<const N: usize>(&self, xv: &[f64], y: &mut [f64]) {
        let o = self.o;
        let mut yb = [0.0; N];
        yb.copy_from_slice(&y[o..o + N]);
        for (&j, z) in self.cols.iter().zip(&self.z) {
            let v = xv[j];
            for a in 0..N {
                yb[a] -= z[a] * v;
            }
        }
        y[o..o + N].copy_from_slice(&yb);
    }
}

fn component_name(i: usize) -> &'static str {
    if i < N_DOF {
        state_name(i)
    } else if i < 2 * N_DOF {
        // velocities share the names of the coordinates
        state_name(i - N_DOF)
    } else {
        "friction state"
    }
}

/// The factorisation of `W = I - gamma h J` and the solves with it, several per step.
pub trait WSolver: Sized {
    /// Factorises `W = I - gh J` (`gh` = gamma h).
    fn factorise(jac: &DMatrix<f64>, gh: f64) -> Self;
    /// Factorises W anew for `gh`; `jacobian_changed` says whether `jac` changed since the last factorisation (a
    /// solver may keep what it derived from J alone). By default a new [`WSolver::factorise`].
    fn refactorise(&mut self, jac: &DMatrix<f64>, gh: f64, jacobian_changed: bool) {
        let _ = jacobian_changed;
        *self = Self::factorise(jac, gh);
    }
    /// Solves `W k = r`; a singular `W` leaves `k` all NaN (the step is then rejected).
    fn solve(&mut self, r: &[f64], k: &mut [f64]);
    /// Where the problem's Jacobian can be nonzero ([`Problem::jacobian_pattern`]); by default unused.
    fn set_pattern(&mut self, pattern: JacobianPattern) {
        let _ = pattern;
    }
}

/// A dense LU of the whole `W` (nalgebra), for any problem without a structure to exploit.
pub struct DenseLu {
    lu: nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
    b: DVector<f64>,
}

impl WSolver for DenseLu {
    fn factorise(jac: &DMatrix<f64>, gh: f64) -> DenseLu {
        let n = jac.nrows();
        let w = DMatrix::<f64>::identity(n, n) - jac * gh;
        DenseLu {
            lu: w.lu(),
            b: DVector::zeros(n),
        }
    }

    fn solve(&mut self, r: &[f64], k: &mut [f64]) {
        self.b.copy_from_slice(r);
        if self.lu.solve_mut(&mut self.b) {
            k.copy_from_slice(self.b.as_slice());
        } else {
            k.iter_mut().for_each(|v| *v = f64::NAN);
        }
    }
}

impl WSolver for ReducedLu {
    fn factorise(jac: &DMatrix<f64>, gh: f64) -> ReducedLu {
        ReducedLu::new(jac, gh)
    }

    fn refactorise(&mut self, jac: &DMatrix<f64>, gh: f64, jacobian_changed: bool) {
        ReducedLu::refactorise(self, jac, gh, jacobian_changed)
    }

    fn set_pattern(&mut self, pattern: JacobianPattern) {
        ReducedLu::set_pattern(self, pattern)
    }

    fn solve(&mut self, r: &[f64], k: &mut [f64]) {
        ReducedLu::solve(self, r, k)
    }
}

/// The time step of [`forward_difference`] for a step of size `h`.
fn ft_step(h: f64) -> f64 {
    1e-6_f64.max(1e-3 * h)
}

/// `ft = (F(t + d, x) - f0) / d` with `d = max(1e-6, 1e-3 h)`: one evaluation of F.
pub fn forward_difference<P: Problem>(
    p: &mut P,
    t: f64,
    x: &[f64],
    f0: &[f64],
    h: f64,
    ft: &mut [f64],
) -> Result<usize, IntegrationError> {
    let d = ft_step(h);
    p.rhs(t + d, x, ft)?;
    for (v, f) in ft.iter_mut().zip(f0) {
        *v = (*v - f) / d;
    }
    Ok(1)
}

/// An initial value problem `x' = F(t, x)` for [`Ros2`].
pub trait Problem {
    /// The solver of `W = I - gamma h J`: [`DenseLu`] unless the problem has a structure to exploit.
    type Lu: WSolver;

    /// The number of state components.
    fn dim(&self) -> usize;

    /// `f = F(t, x)`.
    fn rhs(&mut self, t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError>;

    /// `f = F(t, x)` for a state that is handed to the observer next (a problem can record its outputs' quantities
    /// here); by default [`Problem::rhs`].
    fn rhs_for_output(&mut self, t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError> {
        self.rhs(t, x, f)
    }

    /// The branches of the discontinuous laws in the next calls of [`Problem::rhs`] and
    /// [`Problem::rhs_for_output`] ([`Options::lock_modes`]); by default there are none, and nothing changes.
    fn lock_modes(&mut self, _mode: LockMode) {}

    /// An approximation `jac` of dF/dx at (t, x) (`jac` is `dim` x `dim`). Any matrix keeps ROS2's order (a
    /// W-method); a better one allows larger steps in the stiff components.
    fn jacobian(
        &mut self,
        t: f64,
        x: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), IntegrationError>;

    /// Where [`Problem::jacobian`] can write a nonzero, for the solver of W ([`WSolver::set_pattern`]); `None`
    /// (the default): anywhere.
    fn jacobian_pattern(&self) -> Option<JacobianPattern> {
        None
    }

    /// `ft = dF/dt (t, x)` given `f0 = F(t, x)`, for a step of size `h`; returns the number of evaluations of F it
    /// took. By default a forward difference over `max(1e-6, 1e-3 h)`.
    fn time_derivative(
        &mut self,
        t: f64,
        x: &[f64],
        f0: &[f64],
        h: f64,
        ft: &mut [f64],
    ) -> Result<usize, IntegrationError>
    where
        Self: Sized,
    {
        forward_difference(self, t, x, f0, h, ft)
    }

    /// The absolute tolerance of component `i`; by default `opts.atol_pos` for every component.
    fn atol(&self, i: usize, opts: &Options) -> f64 {
        let _ = i;
        opts.atol_pos
    }

    /// The name of component `i` in error messages.
    fn component_name(&self, i: usize) -> &'static str {
        let _ = i;
        "state component"
    }
}

/// The wagon: positions, velocities and friction states with their own absolute tolerances, and the linear
/// systems solved on 66 unknowns ([`ReducedLu`]). `rhs_for_output` fills `sys.observed`.
impl Problem for System {
    type Lu = ReducedLu;

    fn dim(&self) -> usize {
        N_X
    }

    fn rhs(&mut self, t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError> {
        Ok(System::rhs(self, t, x, f, false)?)
    }

    fn rhs_for_output(&mut self, t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError> {
        Ok(System::rhs(self, t, x, f, true)?)
    }

    fn lock_modes(&mut self, mode: LockMode) {
        self.set_lock_modes(mode);
    }

    fn jacobian(
        &mut self,
        t: f64,
        x: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), IntegrationError> {
        Ok(System::jacobian(self, t, x, jac)?)
    }

    fn jacobian_pattern(&self) -> Option<JacobianPattern> {
        Some(System::jacobian_pattern(self))
    }

    /// The forward difference of the default, skipped where the wagon's inputs do not change over it (straight or
    /// constant curve without irregularities): there the difference is exactly zero, and a right-hand side is saved;
    /// where only the rails move under the wheelsets, of the contact forces alone
    /// ([`System::time_derivative_rails`]).
    fn time_derivative(
        &mut self,
        t: f64,
        x: &[f64],
        f0: &[f64],
        h: f64,
        ft: &mut [f64],
    ) -> Result<usize, IntegrationError> {
        if self.same_inputs(t, t + ft_step(h)) {
            ft.fill(0.0);
            return Ok(0);
        }
        // only the rails move under the wheelsets (straight or constant curve with irregularities): their contact
        // forces alone, about a third of an evaluation of F, and not counted as one
        if System::time_derivative_rails(self, t, x, ft_step(h), ft)? {
            return Ok(0);
        }
        forward_difference(self, t, x, f0, h, ft)
    }

    fn atol(&self, i: usize, opts: &Options) -> f64 {
        if i < N_DOF {
            opts.atol_pos
        } else if i < 2 * N_DOF {
            if opts.energy_norm {
                // the velocity of coordinate j weighted by its inertia: the same kinetic energy error
                // 1/2 m_j atol_j^2 for every coordinate, atol_vel itself at a wheelset's mass (its lateral velocity,
                // the hunting output, keeps the uniform norm's tolerance)
                let m = self.mass_diag();
                let m_ref =
                    m[crate::layout::dof(crate::layout::WHEELSETS[0], crate::layout::Dof::Y)];
                opts.atol_vel * (m_ref / m[i - N_DOF]).sqrt()
            } else {
                opts.atol_vel
            }
        } else {
            opts.atol_z
        }
    }

    fn component_name(&self, i: usize) -> &'static str {
        component_name(i)
    }
}

/// The ROS2 integrator with its options and the statistics of its last integration (kept on failure too).
#[derive(Debug, Clone)]
pub struct Ros2 {
    opts: Options,
    stats: Stats,
    /// the time of the state after the last integration
    t: f64,
}

impl Ros2 {
    pub fn new(opts: Options) -> Ros2 {
        Ros2 {
            opts,
            stats: Stats::default(),
            t: 0.0,
        }
    }

    pub fn options(&self) -> &Options {
        &self.opts
    }

    /// The statistics of the last [`Ros2::integrate`], after success or failure (up to the failure).
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The time of the state `x` after the last [`Ros2::integrate`]: t1 with fixed steps; in the adaptive mode t1
    /// or a little beyond (the last step keeps the factorised h when `t1 - t` is within 20 % of it), and on
    /// failure the time of the last accepted step.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Integrates from t0 to t1, calling `observe(t, x, p)` at t0 and every `dt_out` (states inside a step
    /// interpolated linearly by the W-methods and by the cubic Hermite interpolant by the explicit methods, after
    /// [`Problem::rhs_for_output`] for that state). Returns the statistics (also in
    /// [`Ros2::stats`], which holds those until the failure when it fails; everything observed until then has been
    /// handed out). The adaptive mode may end a little beyond t1 (see [`Ros2::time`]). The output times are
    /// t0 + dt_out + dt_out + ... (summed) up to t1; the last of them within 1e-12 s of t1 may be left out, so the
    /// last output is at one of [`last_output_times`].
    pub fn integrate<P: Problem>(
        &mut self,
        p: &mut P,
        x: &mut [f64],
        t0: f64,
        t1: f64,
        dt_out: f64,
        mut observe: impl FnMut(f64, &[f64], &P),
    ) -> Result<Stats, IntegrationError> {
        self.integrate_until(p, x, t0, t1, dt_out, |t, x, p| {
            observe(t, x, p);
            ControlFlow::Continue(())
        })
    }

    /// As [`Ros2::integrate`], but `observe` may end the integration early by returning `Break`: the step that
    /// holds that output is completed (its later outputs are not observed) and the integration returns Ok, with
    /// `x` at that step's end ([`Ros2::time`]). For a run whose outcome is decided before its end (a nonlinear
    /// critical-speed run that is certain to hunt, `stability::nonlinear::hunt_run`).
    pub fn integrate_until<P: Problem>(
        &mut self,
        p: &mut P,
        x: &mut [f64],
        t0: f64,
        t1: f64,
        dt_out: f64,
        observe: impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
    ) -> Result<Stats, IntegrationError> {
        let start = Instant::now();
        self.stats = Stats::default();
        self.t = t0;
        let r = self.run(p, x, t0, t1, dt_out, observe);
        self.stats.wall_time_s = start.elapsed().as_secs_f64();
        r.map(|()| self.stats)
    }

    fn run<P: Problem>(
        &mut self,
        p: &mut P,
        x: &mut [f64],
        t0: f64,
        t1: f64,
        dt_out: f64,
        mut observe: impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
    ) -> Result<(), IntegrationError> {
        match self.opts.method {
            Method::Auto => self.run_auto(p, x, t0, t1, dt_out, observe),
            _ => {
                let mut span = Span::whole(t0, t1, dt_out, self.opts.h_init);
                self.run_span(p, x, &mut observe, &mut span)
            }
        }
    }

    /// One call of the loop of `self.opts.method` (not `Auto`) over `span`.
    fn run_span<P: Problem>(
        &mut self,
        p: &mut P,
        x: &mut [f64],
        observe: impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
        span: &mut Span,
    ) -> Result<(), IntegrationError> {
        match self.opts.method.tableau() {
            Some(tab) => self.run_explicit(tab, p, x, observe, span),
            None => self.run_w(p, x, observe, span),
        }
    }

    /// [`Method::Auto`]: ROS2 and bs32 in turns, over segments of [`AUTO_SEGMENT`] s, each segment with the one of
    /// the two that costs less by a deterministic count of the work ([`auto_cost`]), so that the results are
    /// reproducible. ROS2 runs the first segment and bs32 the second (a probe); later probes of the method not in
    /// use come [`AUTO_PROBE_EVERY`] segments after a change of method, the interval doubling after each probe
    /// that does not take over (up to [`AUTO_PROBE_MAX`]). The other method takes over whenever its last segment
    /// cost less than [`AUTO_MARGIN`] of the last one of the method in use (after a probe, or when the method in
    /// use has come to cost more). The outputs are those of the whole integration (the same output times), each
    /// segment continuing where the last one stopped with the step it ended with. A probe runs its whole segment
    /// (its cost is not capped), and a failure in any segment ends the integration. A fixed step and the
    /// friction branches' locking are ignored (with a warning; the command line and the scenario refuse them).
    fn run_auto<P: Problem>(
        &mut self,
        p: &mut P,
        x: &mut [f64],
        t0: f64,
        t1: f64,
        dt_out: f64,
        mut observe: impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
    ) -> Result<(), IntegrationError> {
        // a fixed step and the branches' locking are not auto's (the command line and the scenario refuse them)
        if self.opts.fixed_step.is_some() || self.opts.lock_modes {
            log::warn!("auto: the fixed step and the friction branches' locking are ignored");
        }
        let caller = self.opts;
        let base = Options {
            fixed_step: None,
            lock_modes: false,
            ..caller
        };
        let methods = [Method::Ros2, Method::Bs32];
        let mut span = Span::whole(t0, t1, dt_out, base.h_init);
        let mut h_of = [base.h_init; 2];
        let mut rate: [Option<f64>; 2] = [None, None];
        let (mut current, mut segment, mut t) = (0usize, 0usize, t0);
        // the segment after the first probes; a probe that does not take over doubles the interval to the next
        // one (up to AUTO_PROBE_MAX), a change of method sets it back to AUTO_PROBE_EVERY
        let (mut next_probe, mut interval) = (1usize, AUTO_PROBE_EVERY);
        // the first segment always runs: it observes the start, also of a run with nothing to step
        while segment == 0 || (t < t1 - 1e-12 && !span.stopped) {
            let probe = segment == next_probe;
            let m = if probe { 1 - current } else { current };
            // (an end that is not a number makes the segment's end too, so that nothing is stepped)
            let tb = if t1 - t >= 1.5 * AUTO_SEGMENT {
                t + AUTO_SEGMENT
            } else {
                t1
            };
            self.opts = Options {
                method: methods[m],
                ..base
            };
            span.h_start = h_of[m];
            let before = self.stats;
            (span.t0, span.t1) = (t, tb);
            let r = self.run_span(p, x, &mut observe, &mut span);
            self.opts = caller;
            r?;
            span.observe_start = false;
            h_of[m] = span.h_end;
            let t_end = self.t;
            if t_end > t {
                rate[m] = Some(auto_cost(&self.stats, &before) / (t_end - t));
            }
            log::debug!(
                "auto: segment {segment} {} {t:.3}-{t_end:.3} s, cost rate {:.0} (ros2 {:?}, bs32 {:?})",
                methods[m].name(),
                rate[m].unwrap_or(f64::NAN),
                rate[0].map(|r| r.round()),
                rate[1].map(|r| r.round())
            );
            // the other method takes over where its last segment cost less than AUTO_MARGIN of the last one of the
            // method in use: after a probe that won, or when the one in use has come to cost more than the other's
            // last (its rate then measured again)
            let other = 1 - current;
            let mut switched = false;
            if let (Some(a), Some(b)) = (rate[other], rate[current]) {
                if a < AUTO_MARGIN * b {
                    current = other;
                    switched = true;
                }
            }
            if switched {
                interval = AUTO_PROBE_EVERY;
                next_probe = segment + interval;
            } else if probe {
                interval = (2 * interval).min(AUTO_PROBE_MAX);
                next_probe = segment + interval;
            }
            t = t_end;
            segment += 1;
        }
        Ok(())
    }

    fn run_w<P: Problem>(
        &mut self,
        p: &mut P,
        x: &mut [f64],
        mut observe: impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
        span: &mut Span,
    ) -> Result<(), IntegrationError> {
        let (t0, t1) = (span.t0, span.t1);
        let opts = self.opts;
        let (st, t_state) = (&mut self.stats, &mut self.t);
        let gamma = opts.method.gamma();
        let n = p.dim();
        assert_eq!(
            x.len(),
            n,
            "state of {} components for a problem of {n}",
            x.len()
        );
        // the fixed step (t1 - t0) / (number of steps) and that number, no error control
        let fixed = opts.fixed_step.map(|hf| fixed_grid(t0, t1, hf));
        st.fixed_step = fixed.map(|(h, _)| h);
        let mut jac = DMatrix::<f64>::zeros(n, n);
        let mut lu: Option<P::Lu> = None;
        let mut pattern = p.jacobian_pattern();
        // the Jacobian changed since the last factorisation
        let mut jac_new = true;
        let (mut h_fact, mut jac_age) = (0.0, usize::MAX);
        let mut f0 = vec![0.0; n];
        let mut f1 = vec![0.0; n];
        let mut y1 = vec![0.0; n];
        let mut ynew = vec![0.0; n];
        let mut tmp = vec![0.0; n];
        let mut k1 = vec![0.0; n];
        let mut ft = vec![0.0; n];
        let mut k2 = vec![0.0; n];
        // the state at an output time inside a step
        let mut xo = vec![0.0; n];
        // ROS34PW2's stages and coefficients
        let tw = ros34pw2::transformed();
        let mut u = match opts.method {
            Method::Ros34pw2 => vec![vec![0.0; n]; 4],
            Method::Ros2 | Method::Rk4 | Method::Bs32 | Method::Auto => Vec::new(),
        };
        let expo = opts.method.error_exponent();
        let scale: Vec<f64> = (0..n).map(|i| p.atol(i, &opts)).collect();
        let mut t = t0;
        let mut h = fixed.map_or(span.h_start, |(hf, _)| hf);
        // a step's first stage records the laws' branches, its later stages take them again
        let (record, replay) = if opts.lock_modes {
            (LockMode::Record, LockMode::Replay)
        } else {
            (LockMode::Off, LockMode::Off)
        };
        // the first output, unless an earlier span observed it
        if !first_output(p, x, &mut f0, record, st, span, &mut observe)? {
            return Ok(());
        }
        let mut fresh_f0 = true;
        let mut consecutive_rejects = 0usize;
        // THREEPIECE_TRACE=1 (with RUST_LOG=threepiece::integrate=debug) logs every step; read once per run
        let trace = std::env::var_os("THREEPIECE_TRACE").is_some();
        // the step the control asked for, and whether the end cut it (a segment's next one then starts from it)
        let (mut h_free, mut cut) = (h, false);
        while t < t1 - 1e-12 {
            may_step(st, t, &opts)?;
            h_free = h.min(opts.h_max);
            h = match fixed {
                Some((hf, _)) => hf,
                None => h_free.min(t1 - t),
            };
            cut = h < h_free;
            if !fresh_f0 {
                locked(p, record, |p| p.rhs(t, x, &mut f0))?;
                st.rhs_evals += 1;
            }
            if jac_age >= opts.jac_age_max {
                p.jacobian(t, x, &mut jac)?;
                st.jac_evals += 1;
                jac_age = 0;
                jac_new = true;
            }
            let refactorise = match fixed {
                Some(_) => h != h_fact,
                None => (h / h_fact - 1.0).abs() > 0.2,
            };
            if lu.is_none() || jac_new || refactorise {
                match lu.as_mut() {
                    Some(l) => l.refactorise(&jac, gamma * h, jac_new),
                    None => {
                        let mut l = P::Lu::factorise(&jac, gamma * h);
                        // the pattern serves the next Jacobians (the first one was read whole)
                        if let Some(pt) = pattern.take() {
                            l.set_pattern(pt);
                        }
                        lu = Some(l);
                    }
                }
                jac_new = false;
                h_fact = h;
                st.factorisations += 1;
            }
            let hf = h_fact; // the step uses the factorised h
            let lu_ref = lu.as_mut().unwrap();
            // the time derivative of F (for the wagon: track geometry and irregularities move under it), the
            // non-autonomous terms of the method
            st.rhs_evals += p.time_derivative(t, x, &f0, hf, &mut ft)?;
            // the stages: `ynew`, and the error estimate into `tmp` (before its filter)
            let r = match opts.method {
                Method::Ros2 => {
                    for i in 0..n {
                        tmp[i] = f0[i] + gamma * hf * ft[i];
                    }
                    lu_ref.solve(&tmp, &mut k1);
                    for i in 0..n {
                        y1[i] = x[i] + hf * k1[i];
                    }
                    let r = locked(p, replay, |p| p.rhs(t + hf, &y1, &mut f1));
                    st.rhs_evals += 1;
                    if r.is_ok() {
                        for i in 0..n {
                            tmp[i] = f1[i] - 2.0 * k1[i] - gamma * hf * ft[i];
                        }
                        lu_ref.solve(&tmp, &mut k2);
                        // the embedded estimate h/2 (k1 + k2)
                        for i in 0..n {
                            ynew[i] = x[i] + 1.5 * hf * k1[i] + 0.5 * hf * k2[i];
                            tmp[i] = 0.5 * hf * (k1[i] + k2[i]);
                        }
                    }
                    r
                }
                Method::Ros34pw2 => {
                    let g = gamma;
                    let mut r = Ok(());
                    for s in 0..4 {
                        if s > 0 {
                            for i in 0..n {
                                y1[i] =
                                    x[i] + hf * (0..s).map(|j| tw.a[s][j] * u[j][i]).sum::<f64>();
                            }
                            r = locked(p, replay, |p| p.rhs(t + tw.alpha[s] * hf, &y1, &mut f1));
                            st.rhs_evals += 1;
                            if r.is_err() {
                                break;
                            }
                        }
                        let fs = if s == 0 { &f0 } else { &f1 };
                        for i in 0..n {
                            tmp[i] = g
                                * (fs[i]
                                    + tw.gamma_i[s] * hf * ft[i]
                                    + (0..s).map(|j| tw.c[s][j] * u[j][i]).sum::<f64>());
                        }
                        lu_ref.solve(&tmp, &mut u[s]);
                    }
                    if r.is_ok() {
                        for i in 0..n {
                            let (mut dy, mut de) = (0.0, 0.0);
                            for s in 0..4 {
                                dy += tw.m[s] * u[s][i];
                                de += tw.m_err[s] * u[s][i];
                            }
                            ynew[i] = x[i] + hf * dy;
                            tmp[i] = hf * de;
                        }
                    }
                    r
                }
                Method::Rk4 | Method::Bs32 | Method::Auto => {
                    unreachable!(
                        "the explicit methods run in run_explicit, auto's segments as ros2 or bs32"
                    )
                }
            };
            let mut err = f64::INFINITY;
            let mut worst = 0usize;
            let mut ok_eval = r.is_ok();
            if ok_eval {
                // the embedded estimate filtered through W^-1 (Shampine 1982): stiff components that the L-stable
                // method damps anyway do not cut the step
                lu_ref.solve(&tmp, &mut f1);
                (err, worst) = error_norm(&f1, x, &ynew, &scale, opts.rtol);
                if !err.is_finite() {
                    ok_eval = false;
                }
            }
            if trace {
                // the worst component's scaled estimate after the filter (in f1) and before it (in tmp): much
                // larger before where the component is stiff at this step (h gamma |lambda| > 1, where the
                // filtered estimate is O(h))
                let sc = error_scale(scale[worst], opts.rtol, x[worst], ynew[worst]);
                let (scaled, unfiltered) = if ok_eval {
                    (f1[worst] / sc, tmp[worst] / sc)
                } else {
                    (f64::NAN, f64::NAN)
                };
                log::debug!(
                    "t {t:.5} h {hf:.3e} err {err:.3e} worst {worst} {} scaled {scaled:.3e} unfiltered \
                     {unfiltered:.3e}",
                    p.component_name(worst),
                );
            }
            // a fixed step is accepted whenever F could be evaluated (a state that is not finite fails below)
            let accept = match fixed {
                Some(_) => r.is_ok(),
                None => ok_eval && err <= 1.0,
            };
            if accept {
                // accepted: outputs inside the step, interpolated linearly
                let stop =
                    step_outputs(p, t, hf, span, &mut xo, &mut tmp, &mut observe, |a, xo| {
                        for i in 0..n {
                            xo[i] = x[i] + a * (ynew[i] - x[i]);
                        }
                    });
                x.copy_from_slice(&ynew);
                st.steps += 1;
                t = time_after(t, hf, st, t0, t1, fixed);
                *t_state = t;
                consecutive_rejects = 0;
                jac_age = jac_age.saturating_add(1);
                fresh_f0 = false;
                check_finite(p, t, x)?;
                if stop {
                    span.stopped = true;
                    return Ok(());
                }
                let fac = (0.8 * err.max(1e-10).powf(expo)).clamp(0.2, 2.0);
                // keep the factorised step unless it should grow by half or shrink: a new h costs a factorisation
                h = if (1.0..1.5).contains(&fac) {
                    hf
                } else {
                    hf * fac
                };
            } else {
                st.rejected += 1;
                // f0 still holds F(t, x). A second rejection in a row renews the Jacobian before the step is
                // retried smaller; a single one only shrinks the step (new factorisation of W, same J)
                fresh_f0 = true;
                consecutive_rejects += 1;
                if consecutive_rejects >= 2 {
                    jac_age = usize::MAX;
                }
                h = hf * rejected_factor(err, expo);
                if h < opts.h_min || fixed.is_some() {
                    r?;
                    return Err(step_too_small(p, t, h, worst, ok_eval, err));
                }
            }
        }
        span.h_end = if cut { h.max(h_free) } else { h };
        Ok(())
    }

    /// The explicit methods ([`Method::Rk4`], [`Method::Bs32`]): the same outputs, failures and statistics as the
    /// W-methods (no Jacobians, no factorisations), the states at output times by the cubic Hermite interpolant of
    /// the step's ends and their derivatives (of the methods' order 3-4, where the W-methods interpolate
    /// linearly). Fixed steps ([`Options::fixed_step`]; for RK4 by default from the spectrum at the start,
    /// [`Method::Rk4`]) are all accepted; with an embedded pair and no fixed step the error control sets the step
    /// as for the W-methods (unfiltered: an explicit method has no W). A fixed-step run that diverges or throws a
    /// wheelset off the table fails with [`IntegrationError::ExplicitStep`], which names the step.
    fn run_explicit<P: Problem>(
        &mut self,
        tab: &Tableau,
        p: &mut P,
        x: &mut [f64],
        observe: impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
        span: &mut Span,
    ) -> Result<(), IntegrationError> {
        let mut h_fixed = None;
        let r = self.explicit_steps(tab, p, x, observe, &mut h_fixed, span);
        match (r, h_fixed) {
            (Err(e), Some(h))
                if matches!(
                    e,
                    IntegrationError::NotFinite { .. } | IntegrationError::System(_)
                ) =>
            {
                Err(IntegrationError::ExplicitStep {
                    method: self.opts.method.name(),
                    h_ms: 1e3 * h,
                    source: Box::new(e),
                })
            }
            (r, _) => r,
        }
    }

    /// [`Ros2::run_explicit`]'s steps; `h_fixed` receives the fixed step, when there is one.
    fn explicit_steps<P: Problem>(
        &mut self,
        tab: &Tableau,
        p: &mut P,
        x: &mut [f64],
        mut observe: impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
        h_fixed: &mut Option<f64>,
        span: &mut Span,
    ) -> Result<(), IntegrationError> {
        let (t0, t1) = (span.t0, span.t1);
        let opts = self.opts;
        let (st, t_state) = (&mut self.stats, &mut self.t);
        let n = p.dim();
        assert_eq!(
            x.len(),
            n,
            "state of {} components for a problem of {n}",
            x.len()
        );
        let stages = tab.b.len();
        // without a step given, RK4's from the spectrum of the Jacobian at the start; a step given is checked
        // against it
        let fixed_h = match tab.e {
            Some(_) => opts.fixed_step,
            None => {
                let limit = rk4_limit_at(p, t0, x)?;
                st.jac_evals += 1;
                Some(match opts.fixed_step {
                    Some(h) => {
                        if h > limit {
                            log::warn!(
                                "rk4: the step {:.3} ms is beyond RK4's stability limit at the start, {:.3} ms \
                                 (the Jacobian's eigenvalues): the run may diverge, or stay bounded and be wrong",
                                1e3 * h,
                                1e3 * limit
                            );
                        }
                        h
                    }
                    None => {
                        let h = RK4_STEP.min(RK4_STABILITY_FRACTION * limit);
                        log::info!(
                            "rk4: step {:.3} ms (the stability limit at the start {:.3} ms, times \
                             {RK4_STABILITY_FRACTION}; at most {:.3} ms)",
                            1e3 * h,
                            1e3 * limit,
                            1e3 * RK4_STEP
                        );
                        h
                    }
                })
            }
        };
        let fixed = fixed_h.map(|hf| fixed_grid(t0, t1, hf));
        *h_fixed = fixed.map(|(h, _)| h);
        st.fixed_step = *h_fixed;
        let mut k = vec![vec![0.0; n]; stages];
        // F at the step's end (the next step's first stage)
        let mut f_end = vec![0.0; n];
        let mut y = vec![0.0; n];
        let mut ynew = vec![0.0; n];
        let mut xo = vec![0.0; n];
        let mut tmp = vec![0.0; n];
        let expo = opts.method.error_exponent();
        let scale: Vec<f64> = (0..n).map(|i| p.atol(i, &opts)).collect();
        let mut t = t0;
        let mut h = fixed.map_or(span.h_start, |(hf, _)| hf);
        if !first_output(p, x, &mut k[0], LockMode::Off, st, span, &mut observe)? {
            return Ok(());
        }
        let trace = std::env::var_os("THREEPIECE_TRACE").is_some();
        let (mut err_prev, mut rejected_before) = (1.0f64, false);
        // the step the control asked for, and whether the end cut it (a segment's next one then starts from it)
        let (mut h_free, mut cut) = (h, false);
        while t < t1 - 1e-12 {
            may_step(st, t, &opts)?;
            h_free = h.min(opts.h_max);
            h = match fixed {
                Some((hf, _)) => hf,
                None => h_free.min(t1 - t),
            };
            cut = h < h_free;
            // the stages; k[0] holds F(t, x)
            let mut r = Ok(());
            for s in 1..stages {
                combine(&mut y, x, h, tab.a[s], &k);
                r = p.rhs(t + tab.c[s] * h, &y, &mut k[s]);
                st.rhs_evals += 1;
                if r.is_err() {
                    break;
                }
            }
            let mut err = 0.0;
            let mut worst = 0usize;
            if r.is_ok() {
                combine(&mut ynew, x, h, tab.b, &k);
                if let (Some(e), None) = (tab.e, fixed) {
                    tmp.fill(0.0);
                    combine_add(&mut tmp, h, e, &k);
                    (err, worst) = error_norm(&tmp, x, &ynew, &scale, opts.rtol);
                }
            }
            if trace {
                log::debug!(
                    "t {t:.5} h {h:.3e} err {err:.3e} worst {worst} {}",
                    p.component_name(worst)
                );
            }
            let accept = match fixed {
                Some(_) => {
                    if let Err(e) = r {
                        return Err(e);
                    }
                    true
                }
                None => r.is_ok() && err.is_finite() && err <= 1.0,
            };
            if accept {
                // F at the end: the last stage where it is there (FSAL), else one more evaluation, which the next
                // step takes as its first stage
                if tab.fsal {
                    std::mem::swap(&mut f_end, &mut k[stages - 1]);
                } else {
                    p.rhs(t + h, &ynew, &mut f_end)?;
                    st.rhs_evals += 1;
                }
                // the outputs inside the step: the cubic Hermite between (x, k[0]) and (ynew, f_end)
                let (f_start, f_stop) = (&k[0], &f_end);
                let stop = step_outputs(p, t, h, span, &mut xo, &mut tmp, &mut observe, |a, xo| {
                    let th = a.clamp(0.0, 1.0);
                    let (t2, t3) = (th * th, th * th * th);
                    let (h00, h10, h01, h11) = (
                        2.0 * t3 - 3.0 * t2 + 1.0,
                        t3 - 2.0 * t2 + th,
                        3.0 * t2 - 2.0 * t3,
                        t3 - t2,
                    );
                    for i in 0..n {
                        xo[i] =
                            h00 * x[i] + h10 * h * f_start[i] + h01 * ynew[i] + h11 * h * f_stop[i];
                    }
                });
                x.copy_from_slice(&ynew);
                std::mem::swap(&mut k[0], &mut f_end);
                st.steps += 1;
                t = time_after(t, h, st, t0, t1, fixed);
                *t_state = t;
                check_finite(p, t, x)?;
                if stop {
                    span.stopped = true;
                    return Ok(());
                }
                if fixed.is_none() {
                    // PI control (Gustafsson 1991, ACM TOMS 17(4), for explicit methods at their stability limit,
                    // where the I controller alone alternates accepted and rejected steps): err^(-0.7/k)
                    // err_prev^(0.4/k), k = embedded order + 1; no growth right after a rejection. Measured on
                    // case 4.2's first 200 m: 23,587 steps and 2,490 rejected against 20,526 and 8,192 with
                    // err^(-1/k) alone, 0.32 s against 0.35-0.36 s (docs/performance.md)
                    let k = -1.0 / expo;
                    let e = err.max(1e-10);
                    let mut fac = 0.9 * e.powf(-0.7 / k) * err_prev.powf(0.4 / k);
                    if rejected_before {
                        fac = fac.min(1.0);
                    }
                    h *= fac.clamp(0.2, 5.0);
                    err_prev = e;
                    rejected_before = false;
                }
            } else {
                st.rejected += 1;
                rejected_before = true;
                // at least halved, as the W-methods do. Shrinking only by what the error asks (at most 0.9, which
                // would leave the PI controller's smoothing alone at the stability limit) was measured: case 4.2's
                // 1 km in the same time (34.0 against 34.1 times real time), and case 4.1's wheel-load peak further
                // off (49 kN against 34 kN from ROS2 at rtol 1e-4; docs/performance.md)
                h *= rejected_factor(if r.is_ok() { err } else { f64::INFINITY }, expo);
                if h < opts.h_min {
                    let ok = r.is_ok();
                    r?;
                    return Err(step_too_small(p, t, h, worst, ok, err));
                }
            }
        }
        span.h_end = if cut { h.max(h_free) } else { h };
        Ok(())
    }
}

/// Where one call of an integration loop sits in the whole integration (the whole of it, or a segment of
/// [`Method::Auto`]): the next output time, carried from call to call so that the output times are those of the
/// whole integration; whether the call observes its start; the end of the outputs (the whole integration's t1, so
/// that a step beyond a segment's end outputs what it covers); the step to start from, and the one to go on with.
struct Span {
    /// the call's interval and the outputs' interval
    t0: f64,
    t1: f64,
    dt_out: f64,
    next_out: f64,
    observe_start: bool,
    out_end: f64,
    h_start: f64,
    h_end: f64,
    stopped: bool,
}

impl Span {
    fn whole(t0: f64, t1: f64, dt_out: f64, h: f64) -> Span {
        Span {
            t0,
            t1,
            dt_out,
            next_out: t0,
            observe_start: true,
            out_end: t1,
            h_start: h,
            h_end: h,
            stopped: false,
        }
    }
}

/// [`Method::Auto`]'s segment (s): 5 m at 20 m/s, a few hundred steps of either method, so that a segment's cost
/// rate is not dominated by the start of its loop (a Jacobian and a factorisation for ROS2).
pub const AUTO_SEGMENT: f64 = 0.25;
/// This many segments after a change of method [`Method::Auto`] runs one with the method not in use (its cost
/// measured), and after twice as many again while the probes lose, up to [`AUTO_PROBE_MAX`]: few probes where one
/// method keeps winning (at 5 m/s bs32 costs ten times ROS2).
pub const AUTO_PROBE_EVERY: usize = 8;
/// The longest interval between [`Method::Auto`]'s probes, in segments (16 s).
pub const AUTO_PROBE_MAX: usize = 64;
/// [`Method::Auto`] takes the other method where its segment cost less than this fraction of the last segment of
/// the one in use: a hysteresis against the variation from one segment's motion to the next.
pub const AUTO_MARGIN: f64 = 0.85;

/// The work of an integration between two statistics, in right-hand sides: a Jacobian 6.1, a factorisation 2.5,
/// and each step tried of a W-method its three solves at 0.34 and the wagon's time derivative of F where only the
/// rails move at 0.33 (not counted as a right-hand side: `System::time_derivative_rails`). ROS2 on the wagon, this
/// machine: a right-hand side 3.73 us and a Jacobian 22.9 us in `cargo bench --bench realtime`, a factorisation
/// 9 us and a solve 1.3 us from `perf` of case 4.2 (docs/performance.md, twelfth session). A count, not a clock,
/// so that [`Method::Auto`]'s choices, and so its results, are the same on every run.
pub fn auto_cost(after: &Stats, before: &Stats) -> f64 {
    let d = |a: usize, b: usize| (a - b) as f64;
    let tried = d(after.steps + after.rejected, before.steps + before.rejected);
    let w_method = after.factorisations > before.factorisations;
    let per_step = if w_method { 3.0 * 0.34 + 0.33 } else { 0.0 };
    d(after.rhs_evals, before.rhs_evals)
        + 6.1 * d(after.jac_evals, before.jac_evals)
        + 2.5 * d(after.factorisations, before.factorisations)
        + per_step * tried
}

/// `y = x + h sum_j a_j k_j` over the coefficients given (a stage's row of the tableau, or its weights).
fn combine(y: &mut [f64], x: &[f64], h: f64, a: &[f64], k: &[Vec<f64>]) {
    y.copy_from_slice(x);
    combine_add(y, h, a, k);
}

/// `y += h sum_j a_j k_j`, one vector at a time (the zero coefficients skipped).
fn combine_add(y: &mut [f64], h: f64, a: &[f64], k: &[Vec<f64>]) {
    for (&aj, kj) in a.iter().zip(k) {
        if aj != 0.0 {
            let c = h * aj;
            for (yi, &ki) in y.iter_mut().zip(kj) {
                *yi += c * ki;
            }
        }
    }
}

/// The fixed step's grid from t0 to t1: the step `(t1 - t0) / ceil((t1 - t0) / hf)` and the number of steps.
fn fixed_grid(t0: f64, t1: f64, hf: f64) -> (f64, usize) {
    let steps = ((t1 - t0) / hf - 1e-9).ceil().max(1.0);
    ((t1 - t0) / steps, steps as usize)
}

/// Refuses another step beyond the step budget, or once a signal asked the program to stop.
fn may_step(st: &Stats, t: f64, opts: &Options) -> Result<(), IntegrationError> {
    if st.steps + st.rejected >= opts.max_steps {
        return Err(IntegrationError::TooManySteps { t, steps: st.steps });
    }
    if crate::interrupt::requested() {
        return Err(IntegrationError::Interrupted {
            t,
            signal: crate::interrupt::signal_name(),
        });
    }
    Ok(())
}

/// The time after the accepted step that took `t` by `h` (counted in `st.steps` already): with fixed steps on the
/// grid t0 + k h, without the rounding of the sum, and at t1 exactly at the end.
fn time_after(t: f64, h: f64, st: &Stats, t0: f64, t1: f64, fixed: Option<(f64, usize)>) -> f64 {
    match fixed {
        Some((_, steps)) if st.steps >= steps => t1,
        Some((hf, _)) => t0 + st.steps as f64 * hf,
        None => t + h,
    }
}

/// The error estimate `est` of a step from `x` to `ynew` in the norm of the error control: the root mean square of
/// each component over its scale `atol_i + rtol max(|x_i|, |ynew_i|)`, and the component with the largest ratio.
fn error_norm(est: &[f64], x: &[f64], ynew: &[f64], atol: &[f64], rtol: f64) -> (f64, usize) {
    let (mut s2, mut wmax, mut worst) = (0.0, 0.0, 0usize);
    for i in 0..est.len() {
        let ratio = est[i] / error_scale(atol[i], rtol, x[i], ynew[i]);
        s2 += ratio * ratio;
        if ratio.abs() > wmax {
            wmax = ratio.abs();
            worst = i;
        }
    }
    ((s2 / est.len() as f64).sqrt(), worst)
}

/// One component's scale in the error norm: `atol + rtol max(|x|, |y|)` over a step from `x` to `y`.
#[inline(always)]
fn error_scale(atol: f64, rtol: f64, x: f64, y: f64) -> f64 {
    atol + rtol * x.abs().max(y.abs())
}

/// A loop's start: F at the span's start `(span.t0, x)` into `f0`, with the friction branches in `mode`, and the
/// first output where the span observes its start (after `Problem::rhs_for_output`). False where the observer
/// ended the integration.
fn first_output<P: Problem>(
    p: &mut P,
    x: &[f64],
    f0: &mut [f64],
    mode: LockMode,
    st: &mut Stats,
    span: &mut Span,
    observe: &mut impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
) -> Result<bool, IntegrationError> {
    let t = span.t0;
    st.rhs_evals += 1;
    if !span.observe_start {
        locked(p, mode, |p| p.rhs(t, x, f0))?;
        return Ok(true);
    }
    locked(p, mode, |p| p.rhs_for_output(t, x, f0))?;
    if observe(t, x, p).is_break() {
        span.stopped = true;
        return Ok(false);
    }
    span.next_out += span.dt_out;
    Ok(true)
}

/// The outputs inside an accepted step from `t` of `h`: at each output time the state `interpolate` gives (from
/// the fraction of the step) into `xo`, after `Problem::rhs_for_output` (into `tmp`). True where the observer
/// asked to end the integration.
#[allow(clippy::too_many_arguments)]
fn step_outputs<P: Problem>(
    p: &mut P,
    t: f64,
    h: f64,
    span: &mut Span,
    xo: &mut [f64],
    tmp: &mut [f64],
    observe: &mut impl FnMut(f64, &[f64], &P) -> ControlFlow<()>,
    interpolate: impl Fn(f64, &mut [f64]),
) -> bool {
    let mut stop = false;
    while !stop && span.next_out <= t + h + 1e-12 && span.next_out <= span.out_end + 1e-12 {
        let to = span.next_out;
        interpolate((to - t) / h, xo);
        if p.rhs_for_output(to, xo, tmp).is_ok() {
            stop = observe(to, xo, p).is_break();
        }
        span.next_out += span.dt_out;
    }
    stop
}

/// The factor by which a rejected step shrinks: what the error `err` asks (with the controller's exponent), at
/// least halved and by at most ten; a quarter where the step gave no error (a failed evaluation).
fn rejected_factor(err: f64, expo: f64) -> f64 {
    if err.is_finite() {
        (0.9 * err.powf(expo)).clamp(0.1, 0.5)
    } else {
        0.25
    }
}

/// The failure of a step below its floor at `t`: the step `h`, the component with the largest error and that
/// error (not a number where the step could not be evaluated, `evaluated` false).
fn step_too_small<P: Problem>(
    p: &P,
    t: f64,
    h: f64,
    worst: usize,
    evaluated: bool,
    err: f64,
) -> IntegrationError {
    IntegrationError::StepSizeTooSmall {
        t,
        h,
        worst: p.component_name(worst),
        value: if evaluated { err } else { f64::NAN },
    }
}

/// The first component of the state `x` at `t` that is not finite, as the error.
fn check_finite<P: Problem>(p: &P, t: f64, x: &[f64]) -> Result<(), IntegrationError> {
    match x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((i, v)) => Err(IntegrationError::NotFinite {
            t,
            component: p.component_name(i),
            value: *v,
        }),
        None => Ok(()),
    }
}

/// `f(p)` with the problem's discontinuous laws in `mode` ([`Problem::lock_modes`]), and `Off` again after it,
/// also when it fails.
fn locked<P: Problem, R>(p: &mut P, mode: LockMode, f: impl FnOnce(&mut P) -> R) -> R {
    p.lock_modes(mode);
    let r = f(p);
    p.lock_modes(LockMode::Off);
    r
}

/// The output times that can be the last of [`Ros2::integrate`] from t0 to t1 every `dt_out`: the last sum
/// t0 + dt_out + ... at or below t1 + 1e-12, and the one before it (the last is left out where it falls within
/// 1e-12 s beyond the end of the integration's last step). Both are t0 when t1 < t0 + dt_out.
pub fn last_output_times(t0: f64, t1: f64, dt_out: f64) -> [f64; 2] {
    if !(dt_out > 0.0 && t1.is_finite()) {
        return [t0, t0];
    }
    // the integrator's own sum, term by term, so that the times are its times bit for bit
    let (mut before, mut last, mut next) = (t0, t0, t0 + dt_out);
    while next <= t1 + 1e-12 {
        before = last;
        last = next;
        next += dt_out;
    }
    [before, last]
}

/// Integrates `p` from t0 to t1 with [`Ros2`] (see [`Ros2::integrate`]); the statistics are lost on failure (use
/// [`Ros2`] to keep them).
pub fn integrate<P: Problem>(
    p: &mut P,
    x: &mut [f64],
    t0: f64,
    t1: f64,
    dt_out: f64,
    opts: &Options,
    observe: impl FnMut(f64, &[f64], &P),
) -> Result<Stats, IntegrationError> {
    Ros2::new(*opts).integrate(p, x, t0, t1, dt_out, observe)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The eliminations (k_q, then the friction states by their 2 x 2 and 3 x 3 blocks) solve the full W k = r
    /// exactly: against a dense LU of the whole W on a random J of the system's structure.
    #[test]
    fn reduced_solve_equals_the_full_system() {
        let n = N_X;
        let nq = N_DOF;
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut jac = DMatrix::<f64>::zeros(n, n);
        for i in 0..nq {
            jac[(i, nq + i)] = 1.0;
        }
        for i in nq..n {
            for j in 0..2 * nq {
                jac[(i, j)] = 50.0 * rnd();
            }
        }
        for i in nq..2 * nq {
            for j in 2 * nq..n {
                jac[(i, j)] = 50.0 * rnd();
            }
        }
        for &(o, nb) in FRICTION_BLOCKS.iter() {
            let z = 2 * nq + o;
            for p in 0..nb {
                for q in 0..nb {
                    jac[(z + p, z + q)] = -100.0 * (rnd() + 0.6) * if p == q { 1.0 } else { 0.1 };
                }
            }
        }
        let gh = 1e-3;
        let w = DMatrix::<f64>::identity(n, n) - &jac * gh;
        let r: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let exact = w.lu().solve(&DVector::from_column_slice(&r)).unwrap();
        let mut red = ReducedLu::new(&jac, gh);
        let mut k = vec![0.0; n];
        red.solve(&r, &mut k);
        let err = (0..n).map(|i| (k[i] - exact[i]).abs()).fold(0.0, f64::max);
        let scale = exact.amax();
        assert!(
            err < 1e-12 * scale.max(1.0),
            "max error {err:e} of {scale:e}"
        );
    }
}
