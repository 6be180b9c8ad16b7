//! Linear stability: the wagon (or any model in the same first-order form) linearised about an equilibrium, its
//! eigenvalues and labelled mode shapes, speed sweeps and the linear critical speed.
//!
//! The linear system is `x_dot = A x` with `x = [q, qd]`. `A` comes from the generated Jacobians (df/dq, df/dqd,
//! de/dq) through [`System::jacobian`] with the friction elements replaced by their linearisation
//! ([`LinearElements`]: stuck = the stick spring and damper, sliding = no stiffness and an equivalent viscous
//! damping) and the wheel/rail contact differentiated at the equilibrium (contact table slopes: rolling radius
//! difference, contact angle difference, roll; Kalker's linear creep, [`CreepLaw::Linear`]). The mass matrix is
//! diagonal and constant, so `A`'s acceleration rows are the force Jacobian rows divided by the masses: no inverse
//! is formed. The friction states (slider positions) do not enter the linear model: a stuck element's slider is
//! fixed, a sliding one's force does not depend on it.
//!
//! Eigenvalues: nalgebra's real Schur decomposition. Eigenvectors (only where asked): inverse iteration on
//! `A - lambda I` with a complex LU, two steps, which for a simple eigenvalue converges to round-off.

pub mod nonlinear;
pub mod wheelset;

use crate::contact::creep::CreepLaw;
use crate::layout::{bodies, Dof, ElementLayout, N_DOF, N_STATE};
use crate::system::{LinearElements, System, SystemConfig, SystemError, N_X};
use crate::track::{Irregularities, Track};
use nalgebra::{Complex, DMatrix, DVector};

#[derive(Debug, thiserror::Error)]
pub enum StabilityError {
    #[error(transparent)]
    System(#[from] SystemError),
    #[error("the Schur decomposition of the {n} x {n} state matrix did not converge (speed {speed} m/s); hint: a NaN or an infinite entry in the Jacobian")]
    NoConvergence { n: usize, speed: f64 },
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}

/// Stuck or sliding: how a friction element enters the linear model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ElementState {
    Stuck,
    Sliding,
}

impl std::str::FromStr for ElementState {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "stuck" => Ok(ElementState::Stuck),
            "sliding" => Ok(ElementState::Sliding),
            _ => Err(format!("`{s}`: expected `stuck` or `sliding`")),
        }
    }
}

/// The eigenvalues at one speed of a sweep.
type SpeedEigenvalues = (f64, Vec<Complex<f64>>);

/// The lowest speed (m/s) at which the wagon is linearised: Kalker's linear creep forces scale as 1/V, so at rest the
/// wheel/rail coupling is singular (and the eigen-solver did not return at zero speed).
pub const MIN_SPEED: f64 = 0.1;

/// Choices of the linearisation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LinearSettings {
    /// all eight adapters (side frame / adapter friction)
    pub adapters: ElementState,
    /// all eight wedge faces
    pub wedges: ElementState,
    /// the centre bowls' and side bearers' friction (stuck or sliding)
    pub bearings: ElementState,
    /// velocity amplitude (m/s) at which a sliding element's equivalent damping is taken: harmonic balance of
    /// a Coulomb force F = mu_k N against a sinusoidal sliding velocity of amplitude v_a gives
    /// c_eq = 4 mu_k N / (pi v_a) (the first harmonic of a square wave). Default 0.05 m/s: a 4 mm lateral
    /// wheelset oscillation at 2 Hz (2 pi x 2 x 0.004), the order of incipient hunting of a freight wagon.
    pub sliding_velocity_m_s: f64,
}

impl LinearSettings {
    /// A positive sliding velocity amplitude (the equivalent damping divides by it).
    pub fn check(&self) -> Result<(), StabilityError> {
        if self.sliding_velocity_m_s > 0.0 && self.sliding_velocity_m_s.is_finite() {
            Ok(())
        } else {
            Err(StabilityError::Invalid(format!(
                "sliding velocity amplitude {} m/s: expected a positive value",
                self.sliding_velocity_m_s
            )))
        }
    }
}

impl Default for LinearSettings {
    fn default() -> Self {
        LinearSettings {
            adapters: ElementState::Stuck,
            wedges: ElementState::Stuck,
            bearings: ElementState::Stuck,
            sliding_velocity_m_s: 0.05,
        }
    }
}

/// Whether a mode moves the lateral coordinates (lateral, roll, yaw) or the vertical ones (longitudinal,
/// vertical, pitch). On straight track left/right symmetry makes every mode one or the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModeClass {
    Lateral,
    Vertical,
}

/// One eigenvalue (one of a conjugate pair) with its derived quantities.
#[derive(Debug, Clone)]
pub struct ModeInfo {
    pub eigenvalue: Complex<f64>,
    /// damped natural frequency Im(lambda) / 2 pi (Hz)
    pub freq_hz: f64,
    /// -Re(lambda) / |lambda| (negative: unstable); 1 for a zero eigenvalue (a neutral rigid-body motion)
    pub damping_ratio: f64,
    /// "leading truck wheelsets lateral/yaw", "car body lower sway", ...; empty without eigenvectors
    pub label: String,
    pub class: Option<ModeClass>,
    /// the share of the mode's (mass-weighted) amplitude in the lateral coordinates, 0..1
    pub lateral_share: f64,
    /// the mode shape (q part then qd part), largest q component 1; None without eigenvectors
    pub shape: Option<DVector<Complex<f64>>>,
}

/// An eigenvalue below this modulus (rad/s, a time constant over 1000 s) is a neutral rigid-body motion (the
/// longitudinal position of the
/// whole wagon, on which nothing acts), never counted as unstable.
pub const NEUTRAL: f64 = 1e-3;

/// Damping ratio of an eigenvalue.
pub fn damping_ratio(l: Complex<f64>) -> f64 {
    let m = l.norm();
    if m < NEUTRAL {
        1.0
    } else {
        -l.re / m
    }
}

/// Balances `a` by a diagonal similarity D^-1 A D with powers of two (Parlett & Reinsch 1969, the scaling step
/// of LAPACK's dgebal): rows and columns of similar norm. The wagon's state matrix spans twelve orders of
/// magnitude (contact stiffness over wheelset mass against unit entries); unbalanced, the QR iteration at low speed
/// (creep damping ~ 1/V) needs hundreds of times more sweeps and loses accuracy. Eigenvalues are unchanged.
pub fn balance(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    let radix = 2.0f64;
    loop {
        let mut converged = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let (mut f, mut g) = (1.0, r / radix);
            while c < g {
                f *= radix;
                c *= radix * radix;
            }
            g = r * radix;
            while c >= g {
                f /= radix;
                c /= radix * radix;
            }
            if (c + r) / f < 0.95 * s {
                converged = false;
                // column i times f, row i divided by f
                for j in 0..n {
                    a[(i, j)] /= f;
                    a[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
}

/// All eigenvalues of `a` (one of each conjugate pair, Im >= 0), least damped first.
pub fn eigenvalues(a: &DMatrix<f64>, speed: f64) -> Result<Vec<Complex<f64>>, StabilityError> {
    let n = a.nrows();
    let mut b = a.clone();
    balance(&mut b);
    let schur = nalgebra::linalg::Schur::try_new(b, f64::EPSILON, 0)
        .ok_or(StabilityError::NoConvergence { n, speed })?;
    let mut l: Vec<Complex<f64>> = schur
        .complex_eigenvalues()
        .iter()
        .cloned()
        .filter(|l| l.im >= 0.0)
        .collect();
    if l.iter().any(|l| !l.re.is_finite() || !l.im.is_finite()) {
        return Err(StabilityError::NoConvergence { n, speed });
    }
    l.sort_by(|a, b| damping_ratio(*a).total_cmp(&damping_ratio(*b)));
    Ok(l)
}

/// The eigenvector of `a` for eigenvalue `l` by inverse iteration (two steps), scaled so that its largest
/// component among the first `n_q` (the coordinates) is 1.
pub fn eigenvector(a: &DMatrix<f64>, l: Complex<f64>, n_q: usize) -> DVector<Complex<f64>> {
    let n = a.nrows();
    let scale = 1.0 + l.norm();
    let mut v = DVector::from_fn(n, |i, _| {
        // a fixed start vector with no special structure
        let t = (i as f64 + 1.0) * 0.618_033_988_749_895;
        Complex::new(
            (t - t.floor()) - 0.5,
            0.3 - ((2.0 * t) - (2.0 * t).floor()) * 0.2,
        )
    });
    for k in 0..6 {
        let sigma = l + Complex::new(scale * 1e-10 * (k as f64 * 10.0 + 1.0), 0.0);
        let mut m = a.map(|x| Complex::new(x, 0.0));
        for i in 0..n {
            m[(i, i)] -= sigma;
        }
        let lu = m.lu();
        let mut ok = true;
        for _ in 0..2 {
            match lu.solve(&v) {
                Some(w) if w.iter().all(|c| c.re.is_finite() && c.im.is_finite()) => {
                    let nrm = w.norm();
                    if nrm == 0.0 {
                        ok = false;
                        break;
                    }
                    v = w / Complex::new(nrm, 0.0);
                }
                _ => {
                    ok = false;
                    break;
                }
            }
        }
        if ok {
            break;
        }
    }
    let imax = (0..n_q.min(n))
        .max_by(|&i, &j| v[i].norm().total_cmp(&v[j].norm()))
        .unwrap_or(0);
    let p = v[imax];
    if p.norm() > 0.0 {
        v /= p;
    }
    v
}

/// Names the dominant body group and coordinates of a mode shape.
pub trait Labeller {
    /// number of coordinates (length of q)
    fn n_q(&self) -> usize;
    /// mass or inertia of coordinate i (weights the amplitudes)
    fn weight(&self, i: usize) -> f64;
    /// (body group, coordinate) of coordinate i
    fn coordinate(&self, i: usize) -> (String, Dof);
    /// The left/right mirror of the coordinates as a signed permutation (mirrored[i] = sign[i] x[perm[i]]), when
    /// the model has bodies on both sides; None: each coordinate is lateral or vertical by its own kind.
    fn mirror(&self) -> Option<crate::layout::Mirror> {
        None
    }
    /// For a coordinate of a body with a mirror twin, the twin's index (side frames: left and right).
    fn twin(&self, i: usize) -> Option<usize> {
        self.mirror().map(|m| m.perm[i]).filter(|&j| j != i)
    }
}

/// The 11-body wagon's labels: car body, per truck (leading = 1) the bolster, the side frames, the wheelsets.
pub struct WagonLabeller {
    pub mass: [f64; N_DOF],
}

impl Labeller for WagonLabeller {
    fn n_q(&self) -> usize {
        N_DOF
    }
    fn weight(&self, i: usize) -> f64 {
        self.mass[i]
    }
    fn coordinate(&self, i: usize) -> (String, Dof) {
        let body = bodies()[i / 6];
        let truck = |n: &str| {
            if n.contains('1') {
                "leading truck"
            } else {
                "trailing truck"
            }
        };
        let group = if body == "carbody" {
            "car body".to_string()
        } else if body.starts_with("bolster") {
            format!("{} bolster", truck(body))
        } else if body.starts_with("sideframe") {
            format!("{} side frames", truck(&body[..11]))
        } else {
            let n: usize = body["wheelset_".len()..].parse().unwrap_or(1);
            format!(
                "{} wheelsets",
                if n <= 2 {
                    "leading truck"
                } else {
                    "trailing truck"
                }
            )
        };
        (group, Dof::ALL[i % 6])
    }
    fn mirror(&self) -> Option<crate::layout::Mirror> {
        Some(crate::layout::state_mirror())
    }
}

fn dof_word(d: Dof) -> &'static str {
    match d {
        Dof::X => "longitudinal",
        Dof::Y => "lateral",
        Dof::Z => "vertical",
        Dof::Roll => "roll",
        Dof::Pitch => "pitch",
        Dof::Yaw => "yaw",
    }
}

/// Label, class and lateral share of mode shape `v` (its first `n_q` entries are the coordinates).
pub fn label_mode(v: &DVector<Complex<f64>>, lab: &dyn Labeller) -> (String, ModeClass, f64) {
    let n = lab.n_q();
    let share: Vec<f64> = (0..n).map(|i| lab.weight(i) * v[i].norm_sqr()).collect();
    let total: f64 = share.iter().sum::<f64>().max(f64::MIN_POSITIVE);
    let coords: Vec<(String, Dof)> = (0..n).map(|i| lab.coordinate(i)).collect();
    // lateral = antisymmetric under the left/right mirror M: the share of (v - M v) / 2 in the weighted norm
    let mirror = lab.mirror();
    let lateral: f64 = match &mirror {
        None => {
            (0..n)
                .filter(|&i| coords[i].1.is_antisymmetric())
                .map(|i| share[i])
                .sum::<f64>()
                / total
        }
        Some(m) => {
            let anti: f64 = (0..n)
                .map(|i| {
                    let mv = v[m.perm[i]] * m.sign[i];
                    lab.weight(i) * ((v[i] - mv) * 0.5).norm_sqr()
                })
                .sum();
            anti / total
        }
    };
    let class = if lateral >= 0.5 {
        ModeClass::Lateral
    } else {
        ModeClass::Vertical
    };
    // group shares (in first-appearance order)
    let mut groups: Vec<(String, f64)> = Vec::new();
    for i in 0..n {
        match groups.iter_mut().find(|g| g.0 == coords[i].0) {
            Some(g) => g.1 += share[i],
            None => groups.push((coords[i].0.clone(), share[i])),
        }
    }
    let (group, gshare) = groups
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .cloned()
        .unwrap_or_default();
    // the same group of the other truck nearly as large: both trucks
    let other = if group.starts_with("leading truck") {
        group.replacen("leading", "trailing", 1)
    } else {
        group.replacen("trailing", "leading", 1)
    };
    let both = other != group && groups.iter().any(|g| g.0 == other && g.1 > 0.5 * gshare);
    let mut dofs: Vec<(Dof, f64, usize)> = Vec::new();
    for i in 0..n {
        if coords[i].0 == group {
            match dofs.iter_mut().find(|d| d.0 == coords[i].1) {
                Some(d) => d.1 += share[i],
                None => dofs.push((coords[i].1, share[i], i)),
            }
        }
    }
    dofs.sort_by(|a, b| b.1.total_cmp(&a.1));
    let main: Vec<(Dof, f64, usize)> = dofs
        .iter()
        .take(2)
        .filter(|d| d.1 >= 0.2 * gshare)
        .cloned()
        .collect();
    let has = |d: Dof| main.iter().find(|m| m.0 == d).map(|m| m.2);
    let label = if group == "car body" {
        match (has(Dof::Y), has(Dof::Roll)) {
            (Some(iy), Some(ir)) => {
                // roll centre height above the centre of gravity: y - z roll = 0 at z = y / roll
                let zc = (v[iy] / v[ir]).re;
                if zc < 0.0 {
                    "car body lower sway".to_string()
                } else {
                    "car body upper sway".to_string()
                }
            }
            _ => match main.first().map(|m| m.0) {
                Some(Dof::Z) => "car body bounce".to_string(),
                Some(Dof::Pitch) => "car body pitch".to_string(),
                Some(Dof::Yaw) => "car body yaw".to_string(),
                Some(Dof::Y) => "car body lateral".to_string(),
                Some(Dof::Roll) => "car body roll".to_string(),
                _ => "car body longitudinal".to_string(),
            },
        }
    } else {
        let words: Vec<&str> = main.iter().map(|m| dof_word(m.0)).collect();
        let g = if both {
            group.replacen("leading truck", "both trucks,", 1).replacen(
                "trailing truck",
                "both trucks,",
                1,
            )
        } else {
            group.clone()
        };
        let mut l = format!("{g} {}", words.join("/"));
        // a pair of bodies (side frames): do the twins move in phase or against each other?
        if let Some(&(_, _, i)) = main.first() {
            if let Some(j) = lab.twin(i) {
                if v[j].norm() > 0.0 {
                    let ph = (v[i] / v[j]).re;
                    l.push_str(if ph >= 0.0 {
                        " in phase"
                    } else {
                        " anti-phase"
                    });
                }
            }
        }
        l
    };
    (label, class, lateral)
}

/// Eigenvalues of `a` as [`ModeInfo`], with shapes and labels when `lab` is given.
pub fn modes(
    a: &DMatrix<f64>,
    speed: f64,
    lab: Option<&dyn Labeller>,
) -> Result<Vec<ModeInfo>, StabilityError> {
    let ls = eigenvalues(a, speed)?;
    Ok(ls
        .into_iter()
        .map(|l| {
            let mut m = ModeInfo {
                eigenvalue: l,
                freq_hz: l.im / (2.0 * std::f64::consts::PI),
                damping_ratio: damping_ratio(l),
                label: String::new(),
                class: None,
                lateral_share: f64::NAN,
                shape: None,
            };
            if let Some(lab) = lab {
                let v = eigenvector(a, l, lab.n_q());
                let (label, class, lat) = label_mode(&v, lab);
                m.label = if l.norm() < NEUTRAL {
                    format!("rigid body: {label}")
                } else {
                    label
                };
                m.class = Some(class);
                m.lateral_share = lat;
                m.shape = Some(v);
            }
            m
        })
        .collect())
}

/// The largest real part of the non-neutral eigenvalues (1/s) and that eigenvalue.
pub fn max_growth(ls: &[Complex<f64>]) -> (f64, Complex<f64>) {
    ls.iter()
        .filter(|l| l.norm() >= NEUTRAL)
        .map(|l| (l.re, *l))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((f64::NEG_INFINITY, Complex::new(0.0, 0.0)))
}

/// Result of a linear critical-speed search.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CriticalSpeed {
    /// lowest speed (m/s) at which a mode's damping crosses zero; None if every speed of the sweep is stable
    pub critical_speed_m_s: Option<f64>,
    /// every speed evaluated, in order, with the largest real part there (1/s)
    pub speeds_tried: Vec<f64>,
    pub max_real_part: Vec<f64>,
    /// bracket width at the end (m/s)
    pub tolerance_m_s: f64,
}

/// The lowest speed of `grid` (ascending) where `growth(speed)` (the largest real part) becomes positive,
/// bracketed on the grid and refined by bisection to `tol` (m/s).
pub fn critical_speed<E>(
    grid: &[f64],
    tol: f64,
    growth: impl FnMut(f64) -> Result<f64, E>,
) -> Result<CriticalSpeed, E> {
    critical_speed_reusing(grid, tol, &[], growth)
}

/// As [`critical_speed`], with the largest real parts at some speeds already known (`known`: (speed, growth),
/// typically the grid computed in parallel beforehand): those are taken, `growth` is called for the others.
pub fn critical_speed_reusing<E>(
    grid: &[f64],
    tol: f64,
    known: &[(f64, f64)],
    mut growth: impl FnMut(f64) -> Result<f64, E>,
) -> Result<CriticalSpeed, E> {
    let mut out = CriticalSpeed {
        critical_speed_m_s: None,
        speeds_tried: Vec::new(),
        max_real_part: Vec::new(),
        tolerance_m_s: tol,
    };
    let mut eval = |v: f64, out: &mut CriticalSpeed| -> Result<f64, E> {
        let g = match known.iter().find(|k| k.0 == v) {
            Some(k) => k.1,
            None => growth(v)?,
        };
        out.speeds_tried.push(v);
        out.max_real_part.push(g);
        Ok(g)
    };
    let mut prev: Option<f64> = None;
    for &v in grid {
        if eval(v, &mut out)? > 0.0 {
            let Some(mut lo) = prev else {
                // unstable at the lowest speed of the grid
                out.critical_speed_m_s = Some(v);
                return Ok(out);
            };
            let mut hi = v;
            while hi - lo > tol {
                let mid = 0.5 * (lo + hi);
                if eval(mid, &mut out)? > 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            out.critical_speed_m_s = Some(hi);
            return Ok(out);
        }
        prev = Some(v);
    }
    Ok(out)
}

/// The wagon linearised about its centred equilibrium on straight, perfect track.
pub struct WagonLinear {
    pub sys: System,
    pub x0: Vec<f64>,
    pub elements: LinearElements,
    pub settings: LinearSettings,
    /// normal force of each adapter at the equilibrium (N)
    pub adapter_normal: [f64; 8],
}

impl WagonLinear {
    /// Builds the linearisation of `cfg`'s vehicle (its track and irregularities are replaced by straight,
    /// perfect track; the creep law by Kalker's linear one).
    pub fn straight(
        mut cfg: SystemConfig,
        settings: LinearSettings,
    ) -> Result<WagonLinear, StabilityError> {
        settings.check()?;
        let b0 = cfg
            .params
            .get("wheelset.contact_semi_spacing")
            .unwrap_or(0.75);
        cfg.track = Track::straight(b0);
        cfg.irregularities = Irregularities::default();
        cfg.creep_law = CreepLaw::Linear;
        let (mut sys, x0) = System::new(cfg)?;
        let mut xdot = vec![0.0; N_X];
        sys.rhs(0.0, &x0, &mut xdot, true)?;
        let adapter_normal = sys.observed.adapter_normal;
        let elements = Self::elements(&sys, &settings, &adapter_normal);
        Ok(WagonLinear {
            sys,
            x0,
            elements,
            settings,
            adapter_normal,
        })
    }

    /// The wagon linearised about its steady curving state in a curve of `curvature` (1/m, positive left) with
    /// `superelevation` (m) at `speed` (m/s). The state is found by running the wagon (its own creep law,
    /// friction laws) in from straight track over a 60 m transition and 160 m of the curve, and averaging the
    /// state over the last 40 m (the leading wheelset runs in flange contact with a small oscillation there); the
    /// creep law keeps its saturation, so the contact is linearised along its tangent at the curving creepages.
    /// The linearisation holds for that speed only. Returns also the RMS of the accelerations left at the
    /// averaged state (m/s^2, rad/s^2), a measure of how steady it is.
    pub fn curving(
        mut cfg: SystemConfig,
        settings: LinearSettings,
        curvature: f64,
        superelevation: f64,
        speed: f64,
    ) -> Result<(WagonLinear, f64), StabilityError> {
        use crate::track::Section;
        settings.check()?;
        if speed.is_nan() || speed <= 0.0 {
            return Err(StabilityError::Invalid(format!(
                "curving linearisation at {speed} m/s: expected a positive speed"
            )));
        }
        let b0 = cfg
            .params
            .get("wheelset.contact_semi_spacing")
            .unwrap_or(0.75);
        let (lead_in, transition, body) = (10.0, 60.0, 160.0);
        cfg.track = Track::new(
            vec![
                Section::Straight { length: lead_in },
                Section::Transition {
                    length: transition,
                    curvature,
                    superelevation,
                },
                Section::Curve {
                    length: 1e6,
                    curvature,
                    superelevation,
                },
            ],
            b0,
        );
        cfg.irregularities = Irregularities::default();
        cfg.speed = speed;
        let (mut sys, mut x) = System::new(cfg)?;
        let dist = lead_in + transition + body;
        let avg_from = dist - 40.0;
        let mut acc = vec![0.0; N_X];
        let mut n = 0usize;
        let opts = crate::integrate::Options::default();
        crate::integrate::integrate(
            &mut sys,
            &mut x,
            0.0,
            dist / speed,
            0.1 / speed,
            &opts,
            |t, x, s| {
                if s.distance(t) >= avg_from {
                    for (a, v) in acc.iter_mut().zip(x) {
                        *a += v;
                    }
                    n += 1;
                }
            },
        )
        .map_err(|e| StabilityError::Invalid(format!("curving run: {e}")))?;
        let mut x0: Vec<f64> = acc.iter().map(|a| a / n.max(1) as f64).collect();
        // the track inputs of the curve body at t = 0 for every later evaluation
        sys.cfg.start = sys.distance(dist / speed);
        let mut residual = Self::polish(&mut sys, &mut x0)?;
        if residual > 1e-6 {
            // the average of a flange-contact oscillation can sit where Newton stalls: start again from the
            // run's last state and keep the better of the two
            let mut x1 = x.clone();
            let r1 = Self::polish(&mut sys, &mut x1)?;
            if r1 < residual {
                x0 = x1;
                residual = r1;
            }
        }
        let adapter_normal = sys.observed.adapter_normal;
        let elements = Self::elements(&sys, &settings, &adapter_normal);
        Ok((
            WagonLinear {
                sys,
                x0,
                elements,
                settings,
                adapter_normal,
            },
            residual,
        ))
    }

    /// Newton iteration (with step halving) on the accelerations at zero velocity, the friction anchors held,
    /// from the averaged curving state to the equilibrium. The wheelsets' spin angles (pitch) carry no stiffness:
    /// they are left out, their spin-rate perturbations kept from the run. Returns the RMS acceleration left.
    fn polish(sys: &mut System, x: &mut [f64]) -> Result<f64, StabilityError> {
        let pitch: Vec<usize> = (1..=4)
            .filter_map(|w| crate::layout::dof_index(&format!("wheelset_{w}"), Dof::Pitch))
            .collect();
        let free: Vec<usize> = (0..N_DOF).filter(|i| !pitch.contains(i)).collect();
        for i in 0..N_DOF {
            if !pitch.contains(&i) {
                x[N_DOF + i] = 0.0;
            }
        }
        let mut xdot = vec![0.0; N_X];
        let rms =
            |sys: &mut System, x: &[f64], xdot: &mut Vec<f64>| -> Result<f64, StabilityError> {
                sys.rhs(0.0, x, xdot, false)?;
                Ok(
                    (free.iter().map(|&i| xdot[N_DOF + i].powi(2)).sum::<f64>()
                        / free.len() as f64)
                        .sqrt(),
                )
            };
        let mut r = rms(sys, x, &mut xdot)?;
        let mut jac = DMatrix::zeros(N_X, N_X);
        for _ in 0..30 {
            if r < 1e-9 {
                break;
            }
            sys.jacobian(0.0, x, &mut jac)?;
            let nf = free.len();
            let j = DMatrix::from_fn(nf, nf, |a, b| jac[(N_DOF + free[a], free[b])]);
            let rhs = DVector::from_fn(nf, |a, _| -xdot[N_DOF + free[a]]);
            let Some(dq) = j.lu().solve(&rhs) else { break };
            let mut step = 1.0;
            let mut improved = false;
            for _ in 0..20 {
                let mut xt = x.to_vec();
                for (a, &i) in free.iter().enumerate() {
                    xt[i] += step * dq[a];
                }
                // a trial step out of the contact table's range is a failed trial, not an error
                let rt = rms(sys, &xt, &mut xdot).unwrap_or(f64::INFINITY);
                if rt < r {
                    x.copy_from_slice(&xt);
                    r = rt;
                    improved = true;
                    break;
                }
                step *= 0.5;
            }
            if !improved {
                break;
            }
            rms(sys, x, &mut xdot)?;
        }
        sys.rhs(0.0, x, &mut xdot, true)?;
        Ok(r)
    }

    /// The linear elements of `settings` at the equilibrium's adapter normal forces.
    fn elements(
        sys: &System,
        settings: &LinearSettings,
        adapter_normal: &[f64; 8],
    ) -> LinearElements {
        let fr = sys.cfg.friction;
        let c_eq =
            |mu: f64, n: f64| 4.0 * mu * n / (std::f64::consts::PI * settings.sliding_velocity_m_s);
        let mu_a = fr.adapter.coefficients().1;
        let mu_w = fr.wedge.law.coefficients().1;
        let mu_b = fr.bowl.law.map_or(0.0, |l| l.coefficients().1);
        let mu_s = fr.side_bearer.law.map_or(0.0, |l| l.coefficients().1);
        let (bowl_load, sb_load) = (sys.observed.bowl_load, sys.observed.side_bearer_load);
        let stuck_b = settings.bearings == ElementState::Stuck;
        LinearElements {
            bowl_stuck: [stuck_b; 2],
            side_bearer_stuck: [stuck_b; 4],
            bowl_sliding_damping: std::array::from_fn(|k| c_eq(mu_b, bowl_load[k])),
            side_bearer_sliding_damping: std::array::from_fn(|k| c_eq(mu_s, sb_load[k])),
            adapter_stuck: [settings.adapters == ElementState::Stuck; 8],
            wedge_stuck: [settings.wedges == ElementState::Stuck; 8],
            adapter_sliding_damping: std::array::from_fn(|k| c_eq(mu_a, adapter_normal[k])),
            wedge_sliding_damping: [c_eq(mu_w, fr.wedge.normal_force); 8],
        }
    }

    /// The state matrix A (132 x 132, x = [q, qd]) at `speed` (m/s), from [`MIN_SPEED`] on.
    pub fn matrix(&mut self, speed: f64) -> Result<DMatrix<f64>, StabilityError> {
        if !(speed.is_finite() && speed >= MIN_SPEED) {
            return Err(StabilityError::Invalid(format!(
                "speed {speed} m/s: the linearisation needs at least {MIN_SPEED} m/s (the linear creep forces grow as \
                 1/V)"
            )));
        }
        self.sys.cfg.speed = speed;
        self.sys.linear = Some(self.elements);
        let mut jac = DMatrix::zeros(N_X, N_X);
        let r = self.sys.jacobian(0.0, &self.x0, &mut jac);
        self.sys.linear = None;
        r?;
        Ok(jac.view((0, 0), (N_STATE, N_STATE)).into_owned())
    }

    pub fn labeller(&self) -> WagonLabeller {
        WagonLabeller {
            mass: *self.sys.mass_diag(),
        }
    }

    /// All modes at `speed`, labelled.
    pub fn modes(&mut self, speed: f64) -> Result<Vec<ModeInfo>, StabilityError> {
        let a = self.matrix(speed)?;
        let lab = self.labeller();
        modes(&a, speed, Some(&lab))
    }

    /// Per element its state in this linearisation, for reports: (name, "stuck"|"sliding", c_eq N s/m).
    pub fn element_report(&self) -> Vec<(String, ElementState, f64)> {
        let l = ElementLayout::new();
        let st = |s: bool| {
            if s {
                ElementState::Stuck
            } else {
                ElementState::Sliding
            }
        };
        let mut v: Vec<(String, ElementState, f64)> = l
            .adapter_names()
            .iter()
            .enumerate()
            .map(|(k, n)| {
                (
                    n.to_string(),
                    st(self.elements.adapter_stuck[k]),
                    self.elements.adapter_sliding_damping[k],
                )
            })
            .collect();
        v.extend(l.wedge_names().iter().enumerate().map(|(k, n)| {
            (
                n.to_string(),
                st(self.elements.wedge_stuck[k]),
                self.elements.wedge_sliding_damping[k],
            )
        }));
        v.extend(l.bowl_names().iter().enumerate().map(|(k, n)| {
            (
                n.to_string(),
                st(self.elements.bowl_stuck[k]),
                self.elements.bowl_sliding_damping[k],
            )
        }));
        v.extend(l.side_bearer_names().iter().enumerate().map(|(k, n)| {
            (
                n.to_string(),
                st(self.elements.side_bearer_stuck[k]),
                self.elements.side_bearer_sliding_damping[k],
            )
        }));
        v
    }
}

/// A linear critical-speed study: the sweep (root locus) and the critical speed with its mode.
#[derive(Debug, Clone)]
pub struct LinearStudy {
    pub critical: CriticalSpeed,
    /// label of the mode that goes unstable (at the critical speed); empty if none
    pub mode_label: String,
    /// its frequency at the critical speed (Hz)
    pub mode_freq_hz: Option<f64>,
    /// eigenvalues at each speed of the grid
    pub locus: Vec<(f64, Vec<Complex<f64>>)>,
    pub settings: LinearSettings,
    pub elements: Vec<(String, ElementState, f64)>,
}

/// The speed grid `v_min, v_min + step, ..., v_max` (m/s).
pub fn speed_grid(v_min: f64, v_max: f64, step: f64) -> Vec<f64> {
    let n = ((v_max - v_min) / step + 1e-9).floor() as usize;
    (0..=n).map(|k| v_min + k as f64 * step).collect()
}

/// Eigenvalues over the speed grid and the linear critical speed of the wagon on straight track (each worker
/// builds its own straight-track linearisation with `w`'s element choices).
pub fn linear_study(
    w: &mut WagonLinear,
    v_min: f64,
    v_max: f64,
    step: f64,
    tol: f64,
) -> Result<LinearStudy, StabilityError> {
    if !(step > 0.0 && tol > 0.0) {
        return Err(StabilityError::Invalid(format!(
            "speed step {step} and tolerance {tol} (m/s): expected positive values"
        )));
    }
    let grid = speed_grid(v_min, v_max, step);
    // the grid in parallel (rayon), one linearisation per worker; the bisection after it is sequential
    use rayon::prelude::*;
    let cfg = w.sys.cfg.clone();
    let settings = w.settings;
    let elements = w.elements;
    let chunk = grid
        .len()
        .div_ceil(rayon::current_num_threads().max(1))
        .max(1);
    let parts: Vec<Vec<SpeedEigenvalues>> = grid
        .par_chunks(chunk)
        .map(|speeds| -> Result<Vec<SpeedEigenvalues>, StabilityError> {
            let mut wl = WagonLinear::straight(cfg.clone(), settings)?;
            // the caller's per-element choices, not the settings' defaults
            wl.elements = elements;
            speeds
                .iter()
                .map(|&v| {
                    let a = wl.matrix(v)?;
                    Ok((v, eigenvalues(&a, v)?))
                })
                .collect()
        })
        .collect::<Result<_, _>>()?;
    let locus: Vec<(f64, Vec<Complex<f64>>)> = parts.into_iter().flatten().collect();
    // bracket on the grid already computed, then bisect
    let known: Vec<(f64, f64)> = locus.iter().map(|(v, ls)| (*v, max_growth(ls).0)).collect();
    let critical =
        critical_speed_reusing(&grid, tol, &known, |v| -> Result<f64, StabilityError> {
            let a = w.matrix(v)?;
            Ok(max_growth(&eigenvalues(&a, v)?).0)
        })?;
    let (mut mode_label, mut mode_freq_hz) = (String::new(), None);
    if let Some(vc) = critical.critical_speed_m_s {
        let a = w.matrix(vc)?;
        let ls = eigenvalues(&a, vc)?;
        let (_, l) = max_growth(&ls);
        let v = eigenvector(&a, l, N_DOF);
        mode_label = label_mode(&v, &w.labeller()).0;
        mode_freq_hz = Some(l.im / (2.0 * std::f64::consts::PI));
    }
    Ok(LinearStudy {
        critical,
        mode_label,
        mode_freq_hz,
        locus,
        settings: w.settings,
        elements: w.element_report(),
    })
}

/// Writes `critical_speed.json`, `root_locus.csv` and the plots `root_locus` and `damping_vs_speed` (SVG, PNG).
pub fn write_linear_study(
    dir: &std::path::Path,
    case: &str,
    s: &LinearStudy,
) -> Result<(), StabilityError> {
    use crate::output::{scatter_plot_svg, write_atomic, write_plot, Series};
    let io = |f: &str, e: std::io::Error| {
        StabilityError::Invalid(format!("{}: cannot write: {e}", dir.join(f).display()))
    };
    let json = serde_json::json!({
        "case": case,
        "method": "linear",
        "critical_speed_m_s": s.critical.critical_speed_m_s,
        "mode_label": s.mode_label,
        "mode_freq_hz": s.mode_freq_hz,
        "tolerance_m_s": s.critical.tolerance_m_s,
        "speeds_tried": s.critical.speeds_tried,
        "max_real_part_1_s": s.critical.max_real_part,
        "settings": s.settings,
        "elements": s.elements.iter().map(|(n, st, c)| serde_json::json!({
            "name": n, "state": st, "sliding_damping_N_s_m": c})).collect::<Vec<_>>(),
    });
    let text =
        serde_json::to_string_pretty(&json).map_err(|e| StabilityError::Invalid(e.to_string()))?;
    write_atomic(&dir.join("critical_speed.json"), &text)
        .map_err(|e| io("critical_speed.json", e))?;
    let mut csv = String::from("speed_m_s,re_1_s,im_1_s,freq_hz,damping_ratio\n");
    for (v, ls) in &s.locus {
        for l in ls {
            csv.push_str(&format!(
                "{v},{:.9e},{:.9e},{:.6},{:.6}\n",
                l.re,
                l.im,
                l.im / (2.0 * std::f64::consts::PI),
                damping_ratio(*l)
            ));
        }
    }
    write_atomic(&dir.join("root_locus.csv"), &csv).map_err(|e| io("root_locus.csv", e))?;
    // the running-dynamics range: below 20 Hz, damping ratio up to 0.5
    let mut stable = Series {
        name: "damping > 0",
        points: Vec::new(),
    };
    let mut unstable = Series {
        name: "damping < 0",
        points: Vec::new(),
    };
    let mut locus_pts = Series {
        name: "eigenvalues (all speeds)",
        points: Vec::new(),
    };
    for (v, ls) in &s.locus {
        for l in ls
            .iter()
            .filter(|l| l.im / (2.0 * std::f64::consts::PI) < 20.0 && l.norm() >= NEUTRAL)
        {
            let z = damping_ratio(*l);
            if z <= 0.5 {
                if z < 0.0 {
                    unstable.points.push((*v, z));
                } else {
                    stable.points.push((*v, z));
                }
            }
            if l.re > -30.0 {
                locus_pts
                    .points
                    .push((l.re, l.im / (2.0 * std::f64::consts::PI)));
            }
        }
    }
    let title = format!("case {case}: damping ratio of the modes below 20 Hz");
    let svg = scatter_plot_svg(
        &title,
        "speed (m/s)",
        "damping ratio (-)",
        &[stable, unstable],
    )?;
    write_plot(&dir.join("damping_vs_speed"), &svg)?;
    let title = format!(
        "case {case}: root locus, speeds {}..{} m/s",
        s.locus.first().map(|l| l.0).unwrap_or(0.0),
        s.locus.last().map(|l| l.0).unwrap_or(0.0)
    );
    let svg = scatter_plot_svg(&title, "real part (1/s)", "frequency (Hz)", &[locus_pts])?;
    write_plot(&dir.join("root_locus"), &svg)?;
    Ok(())
}
