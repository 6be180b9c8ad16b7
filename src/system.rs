//! The whole wagon on its track: the generated model with the element laws (adapter friction and clearance stops,
//! friction wedges, wheel/rail contact), the track geometry and irregularities, as a first-order system
//! `x_dot = F(t, x)` with its Jacobian. Time simulation and linear stability both use this one assembly.
//!
//! State x (length [`N_X`]): q (66), qd (66), then the friction states: per adapter its slider position in (dx, dy)
//! (16), per wedge its column slider in (dy, dz) and its slope travel u (24), per centre bowl its slider on the
//! friction circle (4), per side bearer its top face's slider in (dx, dy) (8). [`FRICTION_BLOCKS`] lists each
//! element's states: the integrator eliminates them block by block.
//!
//! Wheel/rail contact, per wheel: the wheelset's shift relative to the track centreline (its y minus the
//! alignment) looks up the contact table (the rigid contact roll, height, radius, angle, ellipse); the dynamic
//! penetration is the wheel's vertical position below the rigid contact configuration (vertical profile and
//! cross-level included), measured from the static equilibrium, so that the normal force is the static load there
//! (paper eq. 14). The normal force acts along the contact normal, the creep forces (Fx along x, Fy in the contact
//! plane) and the spin moment at the wheel's contact point through the generated contact kinematics.

use crate::contact::creep::CreepLaw;
use crate::contact::table::{ContactTable, TableError};
use crate::contact::wheel::{Side, WheelContact, WheelInput, WheelOutput};
use crate::equilibrium::{self, EquilibriumError, StandIns};
use crate::friction::{ElementJac, FrictionEval, FrictionLaw, FrictionParams, Mode, Vec2};
use crate::layout::{comp, param, ElementLayout, N_DOF, N_ELEMENTS, N_PARAMS};
use crate::params::Params;
use crate::track::{Irregularities, Track};
use crate::wagon::{Sparse, TrackInputs, Wagon};
use nalgebra::DMatrix;

/// Number of friction states.
pub const N_Z: usize = 52;
/// Length of the state vector.
pub const N_X: usize = 2 * N_DOF + N_Z;
const Z0: usize = 2 * N_DOF;
/// First state of each group: adapters (2 each), wedges (3 each), bowls (2 each), side bearers (2 each).
pub const Z_ADAPTER: usize = Z0;
pub const Z_WEDGE: usize = Z0 + 16;
pub const Z_BOWL: usize = Z_WEDGE + 24;
pub const Z_SIDE_BEARER: usize = Z_BOWL + 4;
/// The friction states element by element: (first index relative to the first friction state, count). The states
/// of different elements are not coupled to one another directly (only through q and qd).
pub const FRICTION_BLOCKS: [(usize, usize); 22] = {
    let mut b = [(0, 0); 22];
    let mut k = 0;
    while k < 8 {
        b[k] = (2 * k, 2);
        b[8 + k] = (16 + 3 * k, 3);
        k += 1;
    }
    b[16] = (40, 2);
    b[17] = (42, 2);
    let mut j = 0;
    while j < 4 {
        b[18 + j] = (44 + 2 * j, 2);
        j += 1;
    }
    b
};

#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    #[error("wheel/rail contact: {error} (wheelset {wheelset} at t = {t:.4} s); hint: the wheelset left the table's lateral range (derailment or a table too narrow: raise --y-max-mm)")]
    Contact {
        /// the table's error, shown in the message (not as a separate cause)
        error: TableError,
        wheelset: usize,
        t: f64,
    },
    #[error(transparent)]
    Equilibrium(#[from] EquilibriumError),
    #[error("side_bearer_friction.kind = \"gapped\" needs the vehicle file's side_bearer.kz and side_bearer.preload at 0 (the gapped bearer's stop acts in the runtime), found kz = {kz} N/m, preload = {preload} N")]
    GappedSideBearerWithSpring { kz: f64, preload: f64 },
}

/// Everything a simulation is made of.
#[derive(Debug, Clone)]
pub struct SystemConfig {
    pub params: Params,
    pub friction: FrictionParams,
    pub table: ContactTable,
    pub creep_law: CreepLaw,
    /// wheel/rail friction coefficient (paper: 0.3)
    pub wheel_rail_mu: f64,
    pub track: Track,
    pub irregularities: Irregularities,
    /// forward speed (m/s)
    pub speed: f64,
    /// track position of the car body centre at t = 0 (m)
    pub start: f64,
    /// viscous damping of each wheel/rail normal contact (N s/m), on the penetration rate
    pub contact_damping: f64,
}

/// What the outputs need from one evaluation.
#[derive(Debug, Clone, Default)]
pub struct Observed {
    /// per adapter: friction force (long, lat) (N), normal force (N), relative displacement (dx, dy) (m), mode
    pub adapter_force: [[f64; 2]; 8],
    pub adapter_normal: [f64; 8],
    pub adapter_disp: [[f64; 2]; 8],
    pub adapter_mode: [Option<Mode>; 8],
    pub adapter_stop: [bool; 8],
    /// per wedge: column friction force (lat, vert) (N), column normal force at the inner and outer edge (N), the
    /// column face's mode, the wedge on its slope, its slope travel (m)
    pub wedge_force: [[f64; 2]; 8],
    pub wedge_normal: [[f64; 2]; 8],
    pub wedge_mode: [Option<Mode>; 8],
    pub wedge_slope: [Option<crate::friction::SlopeMode>; 8],
    pub wedge_travel: [f64; 8],
    /// per centre bowl: friction moment (N m), plate load (N), mode
    pub bowl_moment: [f64; 2],
    pub bowl_load: [f64; 2],
    pub bowl_mode: [Option<Mode>; 2],
    /// per side bearer: vertical load (N), top face friction force (long, lat) (N), mode
    pub side_bearer_load: [f64; 4],
    pub side_bearer_force: [[f64; 2]; 4],
    pub side_bearer_mode: [Option<Mode>; 4],
    /// per wheel: lateral force Y (+ left) and vertical force Q on the wheel from the rail (N)
    pub wheel_y: [f64; 8],
    pub wheel_q: [f64; 8],
    /// car body lateral acceleration in its track frame (m/s^2)
    pub carbody_lat_acc: f64,
}

/// How the linearisation (issue 6) treats each friction element: stuck (its stick spring and damper) or sliding
/// (no stiffness, an equivalent viscous damping). Set in [`System::linear`], it replaces the element laws in
/// [`System::jacobian`] and leaves the friction states out of the coupling (their columns and rows are zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearElements {
    /// per adapter (layout order): stuck (true) or sliding
    pub adapter_stuck: [bool; 8],
    /// per wedge face (layout order): stuck or sliding
    pub wedge_stuck: [bool; 8],
    /// equivalent viscous damping of a sliding adapter / wedge face (N s/m)
    pub adapter_sliding_damping: [f64; 8],
    pub wedge_sliding_damping: [f64; 8],
    /// centre bowls and side bearers: stuck or sliding, and their equivalent damping (N s/m on the friction circle /
    /// the top face)
    pub bowl_stuck: [bool; 2],
    pub side_bearer_stuck: [bool; 4],
    pub bowl_sliding_damping: [f64; 2],
    pub side_bearer_sliding_damping: [f64; 4],
}

/// The linearised element: stuck (k, c of the stick spring and damper) or sliding (equivalent damping only).
fn linear_eval(
    stuck: bool,
    law: &crate::friction::FrictionLaw,
    c_sliding: f64,
) -> crate::friction::FrictionEval {
    let id = nalgebra::Matrix2::identity();
    let mut e = crate::friction::FrictionEval::zero(if stuck { Mode::Stick } else { Mode::Slip });
    if stuck {
        let (k, c) = law.stuck_stiffness_damping();
        e.df_dd = k * id;
        e.df_dv = c * id;
    } else {
        e.df_dv = c_sliding * id;
    }
    e
}

/// A speed ramp: the frame decelerates at a constant rate from `cfg.speed` down to `final_speed` (the ramp-down
/// procedure of the nonlinear critical speed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    /// m/s^2, positive
    pub deceleration: f64,
    /// m/s
    pub final_speed: f64,
}

/// The wagon on its track, split three ways:
/// - the configuration and the run's options (`cfg`, `ramp`, `linear`), and the generated model with its
///   parameters (`wagon`);
/// - [`Model`]: the constants that [`System::new`] derives once (the contact, the layouts, the stations and the
///   sparsity rows of G) and that the starting point fixes ([`System::place_at`]: the static loads and references);
/// - [`Workspace`]: the buffers one evaluation writes, allocated once and reused (no evaluation allocates,
///   `tests/no_alloc.rs`);
///
/// and `observed`, the outputs' quantities, which only [`System::rhs`] with `observe` computes: at output times.
pub struct System {
    pub cfg: SystemConfig,
    /// when set, the speed falls along this ramp
    pub ramp: Option<Ramp>,
    /// when set, [`System::jacobian`] linearises the friction elements this way instead of evaluating their laws
    pub linear: Option<LinearElements>,
    /// [`System::jacobian`] takes the wheel/rail forces' derivatives by central differences in all 12 of each
    /// wheelset's coordinates (false, the default: by the chain rule in all but the shift and the yaw, whose
    /// contact table moves); the independent check of the chain rule
    pub contact_jacobian_by_differences: bool,
    wagon: Wagon,
    model: Model,
    ws: Workspace,
    pub observed: Observed,
}

/// What the equations are, once built and placed (see [`System`]).
struct Model {
    contact: WheelContact,
    layout: ElementLayout,
    stations: [f64; 11],
    /// static load of each wheel's contact to the power 2/3 ([`WheelInput::load_23`], the Hertz force's reference),
    /// equilibrium reference (z, roll) of each wheelset, and the table's values at zero shift
    static_load_23: [f64; 8],
    eq_ref: [(f64, f64); 4],
    table_ref: (f64, f64),
    /// looked up once: body index of each wheelset, whether each wedge is at a front face, b0 and r0 (m)
    wheelset_body: [usize; 4],
    wedge_front: [bool; 8],
    b0: f64,
    r0: f64,
    /// per row of G: (column, index into its values)
    g_rows: Vec<Vec<(usize, usize)>>,
    /// per adapter (0..8) and wedge (8..16) element: the columns where its rows of G are structurally nonzero
    fr_cols: Vec<Vec<usize>>,
    /// per column of G, the indices into its values whose rows are [`friction_force_rows`] (in the column's order)
    /// with those rows, and their starts: `-G' fe` over these alone skips the zero rows of `fe` and gives the same
    /// sums
    g_fe_start: Vec<usize>,
    g_fe: Vec<(u32, u32)>,
    /// whether each element row is one of [`friction_force_rows`]
    fe_row: [bool; N_ELEMENTS],
}

/// The buffers of one evaluation (see [`System`]).
struct Workspace {
    f: [f64; N_DOF],
    e: [f64; N_ELEMENTS],
    e_dot: [f64; N_ELEMENTS],
    g: Sparse,
    /// dense G for the Jacobian's element products
    gd: DMatrix<f64>,
    df_dq: Sparse,
    df_dqd: Sparse,
    /// the wheel/rail generalised forces of the last right-hand side that completed, at (`contact_t`,
    /// `contact_x`); [`System::time_derivative_rails`] differences them
    contact: [f64; N_DOF],
    contact_t: f64,
    contact_x: [f64; N_X],
    contact_valid: bool,
    /// the inputs (q, qd, the track) at which `e`, `e_dot` and `g` were last evaluated, when they are current for
    /// the model (the setters of the generated terms drop them): [`System::element_kinematics`] there is a lookup
    kin_at: Option<KinematicsInputs>,
    /// the friction laws' branches for the integrator's discontinuity locking
    lock: ModeLock,
}

/// The friction elements whose branches [`ModeLock`] holds: the 8 adapters, the 8 wedges' column faces, the 2
/// bowls and the 4 side bearers, in that order (their slots).
const LOCKED_ELEMENTS: usize = 22;

/// The branches of eq. 9's elements in a right-hand side ([`crate::integrate::Options::lock_modes`]), one per
/// element (its slot): under `Record` the branch (slip or not) of the element's evaluation, under `Replay` that
/// branch again for every evaluation of the element. A wedge evaluates its column face's law several times while it
/// finds its slope travel rate; the last of them is the one it keeps, so the last one's branch is recorded. Cells:
/// the element laws take their law as a `Fn` closure.
struct ModeLock {
    mode: std::cell::Cell<crate::integrate::LockMode>,
    recorded: [std::cell::Cell<Option<bool>>; LOCKED_ELEMENTS],
}

impl Default for ModeLock {
    fn default() -> Self {
        ModeLock {
            mode: Default::default(),
            recorded: std::array::from_fn(|_| std::cell::Cell::new(None)),
        }
    }
}

impl ModeLock {
    fn set(&self, mode: crate::integrate::LockMode) {
        self.mode.set(mode);
        if mode == crate::integrate::LockMode::Record {
            self.recorded.iter().for_each(|r| r.set(None));
        }
    }

    /// Whether the next right-hand sides record or replay branches (the right-hand side then evaluates its friction
    /// elements through [`ModeLock::eval`], and otherwise as without a lock).
    fn active(&self) -> bool {
        self.mode.get() != crate::integrate::LockMode::Off
    }

    /// `law` at (d, v, z, n) for the element of `slot`, on the branch the lock's mode gives. Not inlined: the
    /// right-hand side without a lock stays the code it was.
    #[inline(never)]
    fn eval(
        &self,
        slot: usize,
        law: &FrictionLaw,
        d: Vec2,
        v: Vec2,
        z: Vec2,
        n: f64,
    ) -> FrictionEval {
        let Some(rec) = self.recorded.get(slot) else {
            return law.eval(d, v, z, n);
        };
        match self.mode.get() {
            crate::integrate::LockMode::Record => {
                let (e, slip) = law.eval_decided(d, v, z, n, None);
                rec.set(Some(slip));
                e
            }
            _ => law.eval_decided(d, v, z, n, rec.get()).0,
        }
    }
}

/// The inputs of the element kinematics ([`Workspace::kin_at`]).
struct KinematicsInputs {
    q: [f64; N_DOF],
    qd: [f64; N_DOF],
    track: TrackInputs,
}

impl KinematicsInputs {
    /// Whether these are (q, qd, ti) bit for bit (a signed zero or a NaN payload may change the outputs' bits).
    fn are(&self, q: &[f64; N_DOF], qd: &[f64; N_DOF], ti: &TrackInputs) -> bool {
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        same(&self.q, q) && same(&self.qd, qd) && same(&self.track.0, &ti.0)
    }
}

/// Adds one element's part of the Jacobian from its local derivatives `ej`: `-M^-1 G_f' dF` in the qd rows (forces
/// on the element rows `frows`, with respect to q and qd through G of the input rows `irows`, and to the element's
/// states at `zc..zc + NS`), and the rows of its states. `cols`: the columns where any of the element's rows of G
/// is structurally nonzero; all others are zero.
#[allow(clippy::too_many_arguments)]
fn element_block<const NF: usize, const NI: usize, const NS: usize>(
    jac: &mut DMatrix<f64>,
    gd: &DMatrix<f64>,
    m: &[f64; N_DOF],
    frows: [usize; NF],
    irows: [usize; NI],
    zc: usize,
    ej: &ElementJac<NF, NI, NS>,
    cols: &[usize],
) {
    for &j in cols {
        let gi: [f64; NI] = std::array::from_fn(|k| gd[(irows[k], j)]);
        let mut dfq = [0.0; NF];
        let mut dfv = [0.0; NF];
        for r in 0..NF {
            for k in 0..NI {
                dfq[r] += ej.f_d[(r, k)] * gi[k];
                dfv[r] += ej.f_v[(r, k)] * gi[k];
            }
        }
        for s in 0..NS {
            let (mut a, mut b) = (0.0, 0.0);
            for k in 0..NI {
                a += ej.s_d[(s, k)] * gi[k];
                b += ej.s_v[(s, k)] * gi[k];
            }
            jac[(zc + s, j)] += a;
            jac[(zc + s, N_DOF + j)] += b;
        }
        for &i in cols {
            let (mut aq, mut av) = (0.0, 0.0);
            for r in 0..NF {
                let g = gd[(frows[r], i)];
                aq += g * dfq[r];
                av += g * dfv[r];
            }
            jac[(N_DOF + i, j)] -= aq / m[i];
            jac[(N_DOF + i, N_DOF + j)] -= av / m[i];
        }
    }
    for s in 0..NS {
        for t in 0..NS {
            jac[(zc + s, zc + t)] += ej.s_s[(s, t)];
        }
    }
    for &i in cols {
        for t in 0..NS {
            let mut a = 0.0;
            for r in 0..NF {
                a += gd[(frows[r], i)] * ej.f_s[(r, t)];
            }
            jac[(N_DOF + i, zc + t)] -= a / m[i];
        }
    }
}

/// The local derivatives of an adapter: inputs (dx, dy, normal_force), forces on (dx, dy), its slider's two states;
/// `stop` adds a clearance stop's stiffness and damping in parallel.
fn adapter_jac(
    ev: &crate::friction::FrictionEval,
    stop: Option<(nalgebra::Matrix2<f64>, nalgebra::Matrix2<f64>)>,
) -> ElementJac<2, 3, 2> {
    let (sdd, sdv) = stop.unwrap_or((nalgebra::Matrix2::zeros(), nalgebra::Matrix2::zeros()));
    let mut j = ElementJac::<2, 3, 2>::zeros();
    for a in 0..2 {
        for b in 0..2 {
            j.f_d[(a, b)] = ev.df_dd[(a, b)] + sdd[(a, b)];
            j.f_v[(a, b)] = ev.df_dv[(a, b)] + sdv[(a, b)];
            j.f_s[(a, b)] = ev.df_dz[(a, b)];
            j.s_d[(a, b)] = ev.dzdot_dd[(a, b)];
            j.s_v[(a, b)] = ev.dzdot_dv[(a, b)];
            j.s_s[(a, b)] = ev.dzdot_dz[(a, b)];
        }
        j.f_d[(a, 2)] = ev.df_dn[a];
        j.s_d[(a, 2)] = ev.dzdot_dn[a];
    }
    j
}

/// What both wheels of a wheelset share at a state ([`System`]'s `wheelset_state`): the table at its shift and
/// yaw, the frame's speed, the shift and the yaw rate against the rails, the vertical approach and roll against the
/// rigid contact, and their rates.
#[derive(Debug, Clone, Copy)]
struct WheelsetState {
    tab: crate::contact::table::Interpolated,
    speed: f64,
    y_rel: f64,
    y_rel_rate: f64,
    yaw_rate: f64,
    dz: f64,
    droll: f64,
    dz_rate: f64,
    droll_rate: f64,
}

/// One wheel's contact evaluated at a state ([`System`]'s `wheelset_wheels`): the contact law's outputs, the
/// contact's geometry from the table (held in the Jacobian's analytic columns) and the normal force with damping.
#[derive(Debug, Clone, Copy)]
struct WheelEval {
    /// the wheel's first element row
    base: usize,
    /// +1 left, -1 right
    sgn: f64,
    /// the penetration rate's derivatives in the wheel's vertical approach `dz + sgn b0 droll` (through the
    /// contact angle's change) and in the wheelset's lateral velocity (the table's slopes), at the state
    pen_rate_dapproach: f64,
    pen_rate_dshift_rate: f64,
    /// and in the wheelset's yaw rate (a yaw table's slopes in the yaw; zero without a yaw dimension)
    pen_rate_dyaw_rate: f64,
    /// the penetration along the normal (m) and its rate (m/s), on which the contact damping acts
    pen: f64,
    pen_rate: f64,
    /// sin and cos of the table's contact angle: cos projects the vertical approach on the normal, and both turn the
    /// contact frame's forces into the track frame
    sd: f64,
    cd: f64,
    speed: f64,
    /// the normal force with the contact damping, not below 0
    normal: f64,
    /// the Hertz force (`o.normal`) is positive: the damping acts
    hertz_contact: bool,
    /// the contact point's offset from the nominal one (track frame)
    arm: [f64; 3],
    /// the contact law's outputs, with the Hertz normal force that the creep forces take
    o: WheelOutput,
}

impl WheelEval {
    /// The force on the wheel in the track frame: normal + creep (Fx along x, Fy along the contact lateral).
    fn force(&self) -> [f64; 3] {
        let f = &self.o.forces;
        [
            f.fx,
            f.fy * self.cd - self.normal * self.sgn * self.sd,
            self.normal * self.cd + f.fy * self.sgn * self.sd,
        ]
    }

    /// The derivatives of [`WheelEval::force`] and of the spin moment along a change of the state that leaves the
    /// contact table where it is (not the shift, not the yaw when the table has a yaw dimension): `dpen` and
    /// `dpen_rate` of the penetration and its rate, `dv` of the wheel's (vx, vy) at the contact, `dyaw` and
    /// `dyaw_rate` of the wheelset's yaw. The chain rule through the Hertz slope, the contact damping, the
    /// creepages (linear in these velocities and the yaw, [`crate::contact::creep::WheelKinematics::creepages`])
    /// and the creep law's derivatives in (xi_x, xi_y, spin, N).
    fn derivative(
        &self,
        dpen: f64,
        dpen_rate: f64,
        dv: [f64; 2],
        dyaw: f64,
        dyaw_rate: f64,
        contact_damping: f64,
    ) -> ([f64; 3], f64) {
        let dn_hertz = self.o.dnormal_dpen * dpen;
        let dn = if self.normal > 0.0 {
            dn_hertz + contact_damping * dpen_rate * self.hertz_contact as u8 as f64
        } else {
            0.0
        };
        let v = self.speed;
        let ca = self.cd;
        let dxi = nalgebra::Vector4::new(
            dv[0] / v,
            (dv[1] - v * dyaw) / (v * ca),
            dyaw_rate * ca / v,
            dn_hertz,
        );
        let df = self.o.forces.jac * dxi;
        (
            [
                df[0],
                df[1] * self.cd - dn * self.sgn * self.sd,
                dn * self.cd + df[1] * self.sgn * self.sd,
            ],
            df[2],
        )
    }
}

/// The positions q and velocities qd of a state x.
fn positions_and_velocities(x: &[f64]) -> (&[f64; N_DOF], &[f64; N_DOF]) {
    (
        x[..N_DOF].try_into().unwrap(),
        x[N_DOF..2 * N_DOF].try_into().unwrap(),
    )
}

/// The rows a wedge's forces act on, relative to its first component, in the order of `WedgeEval::force` (and of its
/// inputs).
const WEDGE_FORCE_ROWS: [usize; 4] = [
    comp::WEDGE_DX_INNER,
    comp::WEDGE_DX_OUTER,
    comp::WEDGE_DY,
    comp::WEDGE_DZ,
];

/// The element rows on which the right-hand side puts friction element forces (`fe` in [`System::rhs`]): each
/// adapter's dx and dy, each wedge's [`WEDGE_FORCE_ROWS`], each bowl's yaw and each side bearer's dx, dy and dz.
/// The other rows of `fe` stay zero, so `-G' fe` reads only these (`Model::g_fe`).
fn friction_force_rows(layout: &ElementLayout) -> Vec<usize> {
    let mut rows: Vec<usize> = layout
        .adapters
        .iter()
        .flat_map(|&a| [a + comp::ADAPTER_DX, a + comp::ADAPTER_DY])
        .chain(
            layout
                .wedges
                .iter()
                .flat_map(|&wd| WEDGE_FORCE_ROWS.map(|r| wd + r)),
        )
        .chain(layout.bowls.iter().map(|&b| b + comp::BOWL_YAW))
        .chain(layout.side_bearers.iter().flat_map(|&b| {
            [
                b + comp::SIDE_BEARER_DX,
                b + comp::SIDE_BEARER_DY,
                b + comp::SIDE_BEARER_DZ,
            ]
        }))
        .collect();
    rows.sort_unstable();
    rows
}

/// A wedge's inputs (dx_inner, dx_outer, dy, dz) from the element vector (or their rates from e_dot).
pub(crate) fn wedge_inputs(e: &[f64; N_ELEMENTS], wd: usize) -> [f64; 4] {
    WEDGE_FORCE_ROWS.map(|r| e[wd + r])
}

/// A side bearer's inputs (dx, dy, dz, normal_force).
pub(crate) fn side_bearer_inputs(e: &[f64; N_ELEMENTS], b: usize) -> [f64; 4] {
    [
        e[b + comp::SIDE_BEARER_DX],
        e[b + comp::SIDE_BEARER_DY],
        e[b + comp::SIDE_BEARER_DZ],
        e[b + comp::SIDE_BEARER_NORMAL_FORCE],
    ]
}

impl System {
    /// Builds the system and its equilibrium state on the track at t = 0 (straight and level there).
    pub fn new(cfg: SystemConfig) -> Result<(System, Vec<f64>), SystemError> {
        let wagon = Wagon::new(&cfg.params);
        log::debug!(
            "generated right-hand side terms: {}",
            if wagon.is_fixed() {
                "the fixed-model build (the parameters are its values)"
            } else {
                "parametric"
            }
        );
        let p = &cfg.params;
        if let crate::friction::SideBearerKind::Gapped { .. } = cfg.friction.side_bearer.kind {
            let (kz, pre) = (
                p.values[param::SIDE_BEARER_KZ],
                p.values[param::SIDE_BEARER_PRELOAD],
            );
            if kz != 0.0 || pre != 0.0 {
                return Err(SystemError::GappedSideBearerWithSpring { kz, preload: pre });
            }
        }
        let (ab, af) = (
            p.values[param::GEOMETRY_TRUCK_SEMI_SPACING],
            p.values[param::GEOMETRY_AXLE_HALF_SPACING],
        );
        let stations = [
            0.0,
            ab,
            -ab,
            ab,
            ab,
            -ab,
            -ab,
            ab + af,
            ab - af,
            -ab + af,
            -ab - af,
        ];
        let contact = WheelContact::new(
            &cfg.table,
            cfg.creep_law,
            cfg.wheel_rail_mu,
            crate::contact::hertz::Material::STEEL,
        );
        let b0 = p.values[param::WHEELSET_CONTACT_SEMI_SPACING];
        let r0 = p.values[param::WHEELSET_WHEEL_RADIUS];
        let wheelset_body: [usize; 4] = crate::layout::WHEELSETS;
        let layout = ElementLayout::new();
        let wedge_front: [bool; 8] =
            std::array::from_fn(|k| layout.wedge_names()[k].ends_with("front"));
        let g = wagon.new_de_dq();
        let mut g_rows = vec![Vec::new(); N_ELEMENTS];
        for c in 0..g.ncol {
            for k in g.colind[c]..g.colind[c + 1] {
                g_rows[g.row[k]].push((c, k));
            }
        }
        let mut fe_row = [false; N_ELEMENTS];
        for r in friction_force_rows(&layout) {
            fe_row[r] = true;
        }
        let mut g_fe_start = vec![0];
        let mut g_fe = Vec::new();
        for c in 0..g.ncol {
            g_fe.extend(
                (g.colind[c]..g.colind[c + 1])
                    .filter(|&k| fe_row[g.row[k]])
                    .map(|k| (k as u32, g.row[k] as u32)),
            );
            g_fe_start.push(g_fe.len());
        }
        let (df_dq, df_dqd) = (wagon.new_df_dq(), wagon.new_df_dqd());
        let union = |rows: &[usize]| -> Vec<usize> {
            let mut c: Vec<usize> = rows
                .iter()
                .flat_map(|&r| g_rows[r].iter().map(|&(c, _)| c))
                .collect();
            c.sort_unstable();
            c.dedup();
            c
        };
        let mut fr_cols: Vec<Vec<usize>> = layout
            .adapters
            .iter()
            .map(|&a| {
                union(&[
                    a + comp::ADAPTER_DX,
                    a + comp::ADAPTER_DY,
                    a + comp::ADAPTER_NORMAL_FORCE,
                ])
            })
            .collect();
        fr_cols.extend(layout.wedges.iter().map(|&w| {
            union(&[
                w + comp::WEDGE_DX_INNER,
                w + comp::WEDGE_DX_OUTER,
                w + comp::WEDGE_DY,
                w + comp::WEDGE_DZ,
            ])
        }));
        fr_cols.extend(
            layout
                .bowls
                .iter()
                .map(|&b| union(&[b + comp::BOWL_YAW, b + comp::BOWL_NORMAL_FORCE])),
        );
        fr_cols.extend(layout.side_bearers.iter().map(|&b| {
            union(&[
                b + comp::SIDE_BEARER_DX,
                b + comp::SIDE_BEARER_DY,
                b + comp::SIDE_BEARER_DZ,
                b + comp::SIDE_BEARER_NORMAL_FORCE,
            ])
        }));
        let mut sys = System {
            cfg,
            linear: None,
            ramp: None,
            contact_jacobian_by_differences: false,
            wagon,
            model: Model {
                contact,
                layout,
                stations,
                static_load_23: [0.0; 8],
                eq_ref: [(0.0, 0.0); 4],
                table_ref: (0.0, 0.0),
                wheelset_body,
                wedge_front,
                b0,
                r0,
                g_rows,
                fr_cols,
                g_fe_start,
                g_fe,
                fe_row,
            },
            ws: Workspace {
                f: [0.0; N_DOF],
                e: [0.0; N_ELEMENTS],
                e_dot: [0.0; N_ELEMENTS],
                g,
                gd: DMatrix::zeros(N_ELEMENTS, N_DOF),
                df_dq,
                df_dqd,
                contact: [0.0; N_DOF],
                contact_t: f64::NAN,
                contact_x: [0.0; N_X],
                contact_valid: false,
                kin_at: None,
                lock: ModeLock::default(),
            },
            observed: Observed::default(),
        };
        // static equilibrium with linear stand-ins (vertical wheel springs, stuck adapters)
        let stand = StandIns::default();
        let eq = equilibrium::solve(&mut sys.wagon, &TrackInputs::straight(), 0.0, &stand)?;
        let x = sys.place(&eq.q, &eq.e, &eq.wheel_loads)?;
        Ok((sys, x))
    }

    /// Takes `q` as the point the run starts from (and the linearisation is taken about): each wheel's static load
    /// (the Hertz reference) from `wheel_loads`, each wheelset's reference height and roll, and the friction anchors
    /// where the elements stand unloaded at the element kinematics `e`. Returns the state x there (velocities zero).
    fn place(
        &mut self,
        q: &[f64; N_DOF],
        e: &[f64; N_ELEMENTS],
        wheel_loads: &[f64; 8],
    ) -> Result<Vec<f64>, SystemError> {
        let sys = self;
        // the model's constants change: the last right-hand side's contact forces no longer hold
        sys.ws.contact_valid = false;
        let t0 = sys
            .contact_table_at(0.0)
            .map_err(|error| SystemError::Contact {
                error,
                wheelset: 0,
                t: 0.0,
            })?;
        sys.model.table_ref = t0;
        let angle0 = sys
            .cfg
            .table
            .interpolate(0.0)
            .map(|i| (i.left.angle.0, i.right.angle.0))
            .unwrap_or((0.0, 0.0));
        for (w, load) in wheel_loads.iter().enumerate() {
            let a = if w % 2 == 0 { angle0.0 } else { angle0.1 };
            // the static load along the contact normal
            sys.model.static_load_23[w] = WheelInput::load_23(load / a.cos());
        }
        for ws in 0..4 {
            let b = sys.model.wheelset_body[ws];
            sys.model.eq_ref[ws] = (q[6 * b + 2], q[6 * b + 3]);
        }
        let mut x = vec![0.0; N_X];
        x[..N_DOF].copy_from_slice(q);
        // friction anchors where the elements stand unloaded
        for (k, &a) in sys.model.layout.adapters.iter().enumerate() {
            let d = Vec2::new(e[a + comp::ADAPTER_DX], e[a + comp::ADAPTER_DY]);
            let z = sys.cfg.friction.adapter.initial_state(d);
            x[Z0 + 2 * k] = z[0];
            x[Z0 + 2 * k + 1] = z[1];
        }
        for (k, &wd) in sys.model.layout.wedges.iter().enumerate() {
            let z = sys.cfg.friction.wedge.initial_state(wedge_inputs(e, wd));
            x[Z_WEDGE + 3 * k..Z_WEDGE + 3 * k + 3].copy_from_slice(&z);
        }
        for (k, &b) in sys.model.layout.bowls.iter().enumerate() {
            let z = sys.cfg.friction.bowl.initial_state(e[b + comp::BOWL_YAW]);
            x[Z_BOWL + 2 * k] = z[0];
            x[Z_BOWL + 2 * k + 1] = z[1];
        }
        for (k, &b) in sys.model.layout.side_bearers.iter().enumerate() {
            let z = sys
                .cfg
                .friction
                .side_bearer
                .initial_state(e[b + comp::SIDE_BEARER_DX], e[b + comp::SIDE_BEARER_DY]);
            x[Z_SIDE_BEARER + 2 * k] = z[0];
            x[Z_SIDE_BEARER + 2 * k + 1] = z[1];
        }
        Ok(x)
    }

    /// Moves the starting (linearisation) point to `q` on straight level track without solving for the
    /// equilibrium: the wheels' static loads are the stand-in springs' loads there, as [`System::new`] takes them
    /// from its equilibrium, and the anchors are placed as it places them. With [`System::set_param_tangent`], the
    /// point of the sensitivity study's tangent `(q0 + dq, p + dp)`. Returns the state x.
    pub fn place_at(&mut self, q: &[f64; N_DOF]) -> Result<Vec<f64>, SystemError> {
        let (mut e, mut e_dot) = ([0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
        self.wagon.elements(
            q,
            &[0.0; N_DOF],
            &TrackInputs::straight(),
            &mut e,
            &mut e_dot,
        );
        let wheel_loads = StandIns::default().wheel_loads(&self.model.layout, &e);
        self.place(q, &e, &wheel_loads)
    }

    /// The generated terms with the parameters stepped by `dp` to first order (None: the parameters themselves);
    /// see [`Wagon::set_param_tangent`].
    pub fn set_param_tangent(&mut self, dp: Option<&[f64; N_PARAMS]>) {
        self.wagon.set_param_tangent(dp);
        self.ws.contact_valid = false;
        self.ws.kin_at = None;
    }

    fn contact_table_at(&self, y: f64) -> Result<(f64, f64), TableError> {
        let i = self.cfg.table.interpolate(y)?;
        Ok((i.z.0, i.roll.0))
    }

    /// The diagonal mass matrix (kg, kg m^2), in the order of q.
    pub fn mass_diag(&self) -> &[f64; N_DOF] {
        self.wagon.mass_diag()
    }

    /// Forward speed at time t (m/s): `cfg.speed`, or on a [`Ramp`] falling from it at a constant rate.
    #[inline]
    pub fn speed_at(&self, t: f64) -> f64 {
        match &self.ramp {
            None => self.cfg.speed,
            Some(r) => (self.cfg.speed - r.deceleration * t).max(r.final_speed),
        }
    }

    /// Distance travelled by the moving frame since t = 0 (m).
    #[inline]
    fn travelled(&self, t: f64) -> f64 {
        match &self.ramp {
            None => self.cfg.speed * t,
            Some(r) => {
                let v0 = self.cfg.speed;
                let t_end = ((v0 - r.final_speed) / r.deceleration).max(0.0);
                let te = t.min(t_end);
                v0 * te - 0.5 * r.deceleration * te * te + (t - te).max(0.0) * r.final_speed
            }
        }
    }

    /// Track position of body j at time t (m).
    pub fn station(&self, j: usize, t: f64) -> f64 {
        self.cfg.start + self.travelled(t) + self.model.stations[j]
    }

    /// Track position of the car body centre (m).
    pub fn distance(&self, t: f64) -> f64 {
        self.station(0, t)
    }

    fn track_inputs(&self, t: f64) -> TrackInputs {
        let mut ti = TrackInputs::straight();
        for j in 0..11 {
            let p = self.cfg.track.at(self.station(j, t));
            ti.0[4 * j] = p.curvature;
            ti.0[4 * j + 1] = p.cant;
            ti.0[4 * j + 2] = p.cant_rate;
            ti.0[4 * j + 3] = p.torsion;
        }
        ti
    }

    /// Selects the fixed-model build of the right-hand side's generated terms (when the vehicle's parameters are its
    /// values; returns whether it is used) or the parametric code ([`Wagon::set_fixed`]).
    pub fn set_fixed_model(&mut self, on: bool) -> bool {
        self.ws.contact_valid = false;
        self.ws.kin_at = None;
        self.wagon.set_fixed(on)
    }

    /// The element kinematics e, e_dot and their Jacobian G at (q, qd) into the workspace, unless they are there
    /// (the last right-hand side's, which the integrator's Jacobian and time derivative take at its point).
    fn element_kinematics(&mut self, q: &[f64; N_DOF], qd: &[f64; N_DOF], ti: &TrackInputs) {
        if self.ws.kin_at.as_ref().is_some_and(|k| k.are(q, qd, ti)) {
            return;
        }
        self.wagon
            .elements(q, qd, ti, &mut self.ws.e, &mut self.ws.e_dot);
        self.wagon.elements_jac(q, ti, &mut self.ws.g);
        self.kinematics_evaluated_at(q, qd, ti);
    }

    /// Records the inputs of the element kinematics just written into the workspace.
    fn kinematics_evaluated_at(&mut self, q: &[f64; N_DOF], qd: &[f64; N_DOF], ti: &TrackInputs) {
        self.ws.kin_at = Some(KinematicsInputs {
            q: *q,
            qd: *qd,
            track: *ti,
        });
    }

    /// `ft = dF/dt` by a forward difference over `d` when only the rails under the wheelsets move between `t` and
    /// `t + d` (the track inputs at every body's station and the frame's speed are the same), and the last
    /// right-hand side was evaluated at (t, x): then F changes only in the wheelsets' velocity rows, through their
    /// contact forces, so those are evaluated again at `t + d` (the elements and G at x, which are not changed by the
    /// time) and differenced against the last ones. Returns false, with `ft` untouched, where this does not apply
    /// (the caller differences the whole F). The same difference as the whole F's, within round-off. For the
    /// integrator, right after its right-hand side at (t, x): a change of `cfg` in between is not seen (the model's
    /// setters, `place_at`, `set_param_tangent` and `set_fixed_model`, drop the last contact forces).
    pub fn time_derivative_rails(
        &mut self,
        t: f64,
        x: &[f64],
        d: f64,
        ft: &mut [f64],
    ) -> Result<bool, SystemError> {
        let t1 = t + d;
        if !(self.ws.contact_valid && self.ws.contact_t == t && self.ws.contact_x[..] == x[..]) {
            return Ok(false);
        }
        let Some(ti) = self.same_body_inputs(t, t1) else {
            return Ok(false);
        };
        let (q, qd) = positions_and_velocities(x);
        self.element_kinematics(q, qd, &ti);
        let contact = self.contact_forces(t1, &ti, q, qd, false)?;
        let m = self.wagon.mass_diag();
        ft.fill(0.0);
        for i in 0..N_DOF {
            ft[N_DOF + i] = (contact[i] - self.ws.contact[i]) / m[i] / d;
        }
        Ok(true)
    }

    /// Each wheel's penetration along the contact normal (m) and its rate (m/s), the normal approach of wheel and
    /// rail on which the contact damping acts, at state `x` and time `t` (wheels in the order of the outputs:
    /// wheelset 1 left, right, wheelset 2 left, ...).
    pub fn wheel_penetrations(&mut self, t: f64, x: &[f64]) -> Result<[[f64; 2]; 8], SystemError> {
        let (q, qd) = positions_and_velocities(x);
        let ti = self.track_inputs(t);
        self.element_kinematics(q, qd, &ti);
        let mut out = [[0.0; 2]; 8];
        for ws in 0..4 {
            for (k, w) in self
                .wheelset_wheels(t, ws, &ti, q, qd, None)?
                .iter()
                .enumerate()
            {
                out[2 * ws + k] = [w.pen, w.pen_rate];
            }
        }
        Ok(out)
    }

    /// The track inputs at the bodies' stations when they and the frame's speed are the same at `t0` and `t1` (what
    /// F takes in time but the rails under the wheelsets), else None.
    fn same_body_inputs(&self, t0: f64, t1: f64) -> Option<TrackInputs> {
        let ti = self.track_inputs(t0);
        (self.speed_at(t0) == self.speed_at(t1) && ti.0 == self.track_inputs(t1).0).then_some(ti)
    }

    /// The wheel/rail generalised forces of all four wheelsets (length N_DOF); uses self.ws.e / self.ws.e_dot /
    /// self.ws.g, which must be current for that q.
    fn contact_forces(
        &mut self,
        t: f64,
        ti: &TrackInputs,
        q: &[f64; N_DOF],
        qd: &[f64; N_DOF],
        observe: bool,
    ) -> Result<[f64; N_DOF], SystemError> {
        let mut contact = [0.0; N_DOF];
        for ws in 0..4 {
            self.wheelset_contact(t, ws, ti, q, qd, &mut contact, observe, None)?;
        }
        Ok(contact)
    }

    /// True when F(t1, x) = F(t0, x) for every x: F depends on time only through the track inputs at the bodies'
    /// stations, the rail irregularities under the wheelsets (offsets, slopes and second derivatives) and the
    /// frame's speed, so when these are the same at both times (straight or constant curve, no irregularity there,
    /// no ramp) the system is autonomous between them.
    pub fn same_inputs(&self, t0: f64, t1: f64) -> bool {
        if self.same_body_inputs(t0, t1).is_none() {
            return false;
        }
        // the rails' offsets, slopes and second derivatives (the contact damping takes their velocities, a yaw
        // table their direction and its turn)
        self.model.wheelset_body.iter().all(|&b| {
            self.cfg.irregularities.rails_jet(self.station(b, t0))
                == self.cfg.irregularities.rails_jet(self.station(b, t1))
        })
    }

    /// The contact table of wheelset `ws`, read at its shift against the rails' centreline and, with a yaw
    /// dimension, at its yaw against the rails' direction (`rails`: the rails' offsets, slopes and second
    /// derivatives under the wheelset at `t`, [`crate::track::irregularity::Irregularities::rails_jet`]).
    fn wheelset_table(
        &self,
        ws: usize,
        t: f64,
        rails: &[crate::track::irregularity::RailOffsets; 3],
        q: &[f64],
    ) -> Result<crate::contact::table::Interpolated, SystemError> {
        let b = self.model.wheelset_body[ws];
        self.model
            .contact
            .table_at(
                q[6 * b + 1] - rails[0].alignment(),
                q[6 * b + 5] - rails[1].alignment(),
            )
            .map_err(|error| SystemError::Contact {
                error,
                wheelset: ws + 1,
                t,
            })
    }

    /// Both wheels of wheelset `ws` evaluated at its coordinates: the contact law's outputs and what the generalised
    /// forces and their derivatives need. Uses self.ws.e / self.ws.e_dot, which must be current for that q.
    #[allow(clippy::too_many_arguments)] // the state and the track of one evaluation
    fn wheelset_wheels(
        &self,
        t: f64,
        ws: usize,
        ti: &TrackInputs,
        q: &[f64],
        qd: &[f64],
        table: Option<&crate::contact::table::Interpolated>,
    ) -> Result<[WheelEval; 2], SystemError> {
        let at = self.wheelset_state(t, ws, q, qd, table)?;
        Ok([
            self.wheel_eval(&at, ws, 0, ti, q),
            self.wheel_eval(&at, ws, 1, ti, q),
        ])
    }

    /// What both wheels of wheelset `ws` share: the table at its shift and yaw (unless given), its vertical approach
    /// and roll against the rigid contact and their rates.
    fn wheelset_state(
        &self,
        t: f64,
        ws: usize,
        q: &[f64],
        qd: &[f64],
        table: Option<&crate::contact::table::Interpolated>,
    ) -> Result<WheelsetState, SystemError> {
        let b = self.model.wheelset_body[ws];
        let qd_ws = &qd[6 * b..6 * b + 6];
        let s_ws = self.station(b, t);
        let jet = self.cfg.irregularities.rails_jet(s_ws);
        let [rails, slopes, turns] = jet;
        let speed = self.speed_at(t);
        let y_rel = q[6 * b + 1] - rails.alignment();
        // the shift's rate against the rails, which move under the wheelset at the speed times their slope
        let y_rel_rate = qd_ws[1] - speed * slopes.alignment();
        // the table at the wheelset's shift and yaw, unless the caller has it (the Jacobian's differences in the
        // other coordinates)
        let tab = match table {
            Some(t) => *t,
            None => self.wheelset_table(ws, t, &jet, q)?,
        };
        let b0 = self.model.b0;
        let (eqz, eqr) = self.model.eq_ref[ws];
        let dz = (q[6 * b + 2] - eqz) - (tab.z.0 - self.model.table_ref.0) - rails.vertical();
        let droll = (q[6 * b + 3] - eqr)
            - (tab.roll.0 - self.model.table_ref.1)
            - rails.cross_level() / (2.0 * b0);
        // their rates: the wheelset's own velocities less the rigid contact's (the table's slopes in the shift, the
        // rails' motion)
        let ys = tab.yaw_slopes;
        // the yaw's rate against the rails' direction, which turns under the wheelset at the speed times the
        // alignment's second derivative (the yaw table is read at the yaw against the rails)
        let yaw_rate = qd_ws[5] - speed * turns.alignment();
        let dz_rate = qd_ws[2] - tab.z.1 * y_rel_rate - ys.z * yaw_rate - speed * slopes.vertical();
        let droll_rate = qd_ws[3]
            - tab.roll.1 * y_rel_rate
            - ys.roll * yaw_rate
            - speed * slopes.cross_level() / (2.0 * b0);
        Ok(WheelsetState {
            tab,
            speed,
            y_rel,
            y_rel_rate,
            yaw_rate,
            dz,
            droll,
            dz_rate,
            droll_rate,
        })
    }

    /// Wheel `k` (0 left, 1 right) of wheelset `ws` at its wheelset's state `at`.
    #[inline(always)]
    fn wheel_eval(
        &self,
        at: &WheelsetState,
        ws: usize,
        k: usize,
        ti: &TrackInputs,
        q: &[f64],
    ) -> WheelEval {
        let b = self.model.wheelset_body[ws];
        let (b0, r0) = (self.model.b0, self.model.r0);
        let tab = &at.tab;
        let ys = tab.yaw_slopes;
        let (side, sgn) = if k == 0 {
            (Side::Left, 1.0)
        } else {
            (Side::Right, -1.0)
        };
        let w = 2 * ws + k;
        let base = self.model.layout.wheels[w];
        // the dynamic penetration along the contact normal (paper eq. 14): the wheel's vertical position below
        // its rigid contact configuration, projected on the normal (a vertical approach dz closes the normal gap
        // by dz cos(delta))
        let (angle, angle_yaw) = if k == 0 {
            (tab.left.angle, ys.left_angle)
        } else {
            (tab.right.angle, ys.right_angle)
        };
        let (sin_d, cos_d) = libm::sincos(angle.0);
        let approach = at.dz + sgn * b0 * at.droll;
        let pen = -approach * cos_d;
        // the penetration's rate, on which the contact damping acts: the normal approach of wheel and rail.
        // Not the wheel's own vertical velocity: a wheelset that follows the rails' irregularity, or rises and
        // rolls on its profiles as it shifts (and yaws, with a yaw table), does not approach the rail. With the
        // angle's change, d(cos)/dt = -sin (angle' y_rel_rate + angle_yaw yaw_rate).
        let pen_rate = -(at.dz_rate + sgn * b0 * at.droll_rate) * cos_d
            + approach * sin_d * (angle.1 * at.y_rel_rate + angle_yaw * at.yaw_rate);
        let inp = WheelInput {
            side,
            y: at.y_rel,
            static_load_23: self.model.static_load_23[w],
            penetration: pen,
            speed: at.speed,
            r0,
            vx: self.ws.e_dot[base + comp::WHEEL_CX],
            vy: self.ws.e_dot[base + comp::WHEEL_CY],
            yaw: self.ws.e[base + comp::WHEEL_YAW],
            yaw_rate: self.ws.e_dot[base + comp::WHEEL_YAW],
            curvature: ti.0[4 * b],
            contact_y: sgn * b0 + q[6 * b + 1],
        };
        // the table was looked up for this wheelset at its shift and yaw (inp.y, inp.yaw) above
        let o = self.model.contact.eval_at_with(&inp, tab, (sin_d, cos_d));
        // the Hertz force o.normal (which the creep forces take) plus the contact damping while in contact
        let hertz_contact = o.normal > 0.0;
        let normal =
            (o.normal + self.cfg.contact_damping * pen_rate * hertz_contact as u8 as f64).max(0.0);
        WheelEval {
            base,
            sgn,
            pen,
            pen_rate,
            pen_rate_dapproach: sin_d * (angle.1 * at.y_rel_rate + angle_yaw * at.yaw_rate),
            pen_rate_dshift_rate: (tab.z.1 + sgn * b0 * tab.roll.1) * cos_d
                + approach * sin_d * angle.1,
            pen_rate_dyaw_rate: (ys.z + sgn * b0 * ys.roll) * cos_d + approach * sin_d * angle_yaw,
            // the table's contact angle (o.contact is the table's side)
            sd: sin_d,
            cd: cos_d,
            speed: at.speed,
            normal,
            hertz_contact,
            // the force acts at the table's contact point, not at the nominal one (+-b0, -r0) whose rows of G
            // carry it: the offset (0, dy, -(r - r0)) in the track frame (small wheelset angles), and with a
            // yaw table ahead of the wheel's centre by the flange lead x
            arm: [
                o.contact.x.0,
                (o.contact.y.0 - at.y_rel) - sgn * b0,
                -(o.contact.radius.0 - r0),
            ],
            o,
        }
    }

    /// Adds one wheel's generalised forces into `out` (length N_DOF) for the force on the wheel `fvec` in the
    /// track frame (creep Fx along x; lateral and vertical from the normal force and the creep Fy along the contact
    /// lateral) and the spin moment `mz` about the contact normal; linear in (fvec, mz) at the wheel's geometry, so
    /// it also adds their derivatives.
    fn add_wheel_forces(&self, b: usize, w: &WheelEval, fvec: [f64; 3], mz: f64, out: &mut [f64]) {
        // G' F on the rows of the contact point
        for (c, fc) in fvec.iter().enumerate() {
            self.g_row_t_add(w.base + c, *fc, out);
        }
        // spin moment about the contact normal: yaw and pitch components
        out[6 * b + 5] += mz * w.cd;
        out[6 * b + 4] += -mz * w.sgn * w.sd;
        // the moment of the contact point's offset to roll, spin (pitch) and yaw
        let [dx_c, dy_c, dz_c] = w.arm;
        out[6 * b + 3] += dy_c * fvec[2] - dz_c * fvec[1];
        out[6 * b + 4] += dz_c * fvec[0] - dx_c * fvec[2];
        out[6 * b + 5] += dx_c * fvec[1] - dy_c * fvec[0];
    }

    /// The wheel/rail generalised forces of wheelset `ws` (both wheels) at its coordinates, added into `out`
    /// (length N_DOF); uses self.ws.e / self.ws.e_dot / self.ws.g, which must be current for that q.
    #[allow(clippy::too_many_arguments)] // the state, the track and the output buffer of one evaluation
    fn wheelset_contact(
        &mut self,
        t: f64,
        ws: usize,
        ti: &TrackInputs,
        q: &[f64],
        qd: &[f64],
        out: &mut [f64],
        observe: bool,
        table: Option<&crate::contact::table::Interpolated>,
    ) -> Result<(), SystemError> {
        let b = self.model.wheelset_body[ws];
        let at = self.wheelset_state(t, ws, q, qd, table)?;
        for k in 0..2 {
            // one wheel at a time, used where it is made (an array of both cost copies)
            let w = &self.wheel_eval(&at, ws, k, ti, q);
            let fvec = w.force();
            self.add_wheel_forces(b, w, fvec, w.o.forces.mz, out);
            if observe {
                self.observed.wheel_y[2 * ws + k] = fvec[1];
                self.observed.wheel_q[2 * ws + k] = fvec[2];
            }
        }
        Ok(())
    }

    /// out += alpha * (row `row` of G)'
    #[inline]
    fn g_row_t_add(&self, row: usize, alpha: f64, out: &mut [f64]) {
        for &(c, k) in &self.model.g_rows[row] {
            out[c] += alpha * self.ws.g.values[k];
        }
    }

    /// x_dot = F(t, x). With `observe`, the outputs' quantities are stored in `self.observed`.
    pub fn rhs(
        &mut self,
        t: f64,
        x: &[f64],
        xdot: &mut [f64],
        observe: bool,
    ) -> Result<(), SystemError> {
        let (q, qd) = positions_and_velocities(x);
        let ti = self.track_inputs(t);
        let speed = self.speed_at(t);
        self.wagon.forces_elements(
            q,
            qd,
            &ti,
            speed,
            &mut self.ws.f,
            &mut self.ws.e,
            &mut self.ws.e_dot,
            &mut self.ws.g,
        );
        self.kinematics_evaluated_at(q, qd, &ti);
        let mut gen = self.ws.f;
        if let Some(r) = &self.ramp {
            if speed > r.final_speed {
                // the decelerating frame: every body feels its mass times the deceleration forwards
                let m = self.wagon.mass_diag();
                for b in 0..11 {
                    gen[6 * b] += m[6 * b] * r.deceleration;
                }
            }
        }
        // element forces, collected per element row, then -G' f
        let mut fe = [0.0; N_ELEMENTS];
        // the friction elements, with their branches recorded or replayed when the integrator locks them (one
        // instance each: with the lock's branches beside each element in one body, the unlocked right-hand side
        // took 7 % more instructions)
        if self.ws.lock.active() {
            self.friction_forces_locked(x, xdot, &mut fe, observe);
        } else {
            self.friction_forces::<false>(x, xdot, &mut fe, observe);
        }
        if observe {
            // at the outputs' times: the rows read below are the only ones written
            if let Some(r) = (0..N_ELEMENTS).find(|&r| fe[r] != 0.0 && !self.model.fe_row[r]) {
                panic!("element row {r} has a friction force but is not in friction_force_rows");
            }
        }
        // -G' fe over the friction rows (the same sums as over all rows: the others add zeros)
        let g = &self.ws.g;
        for (c, w) in self.model.g_fe_start.windows(2).enumerate() {
            let mut s = 0.0;
            for &(k, r) in &self.model.g_fe[w[0]..w[1]] {
                s += g.values[k as usize] * fe[r as usize];
            }
            gen[c] += -s; // = -1.0 * s, as G's mul_t_add(-1.0, ..) takes it
        }
        self.ws.contact_valid = false;
        let contact = self.contact_forces(t, &ti, q, qd, observe)?;
        self.ws.contact = contact;
        self.ws.contact_t = t;
        self.ws.contact_x.copy_from_slice(x);
        self.ws.contact_valid = true;
        let m = *self.wagon.mass_diag();
        for i in 0..N_DOF {
            xdot[i] = qd[i];
            xdot[N_DOF + i] = (gen[i] + contact[i]) / m[i];
        }
        if observe {
            // what an accelerometer on the car body reads laterally in the track plane: the suspension's force over
            // the mass, i.e. the relative acceleration plus the centrifugal and gravity terms of the canted frame
            let (kappa, cant) = (ti.0[0], ti.0[1]);
            self.observed.carbody_lat_acc =
                xdot[N_DOF + 1] + speed * speed * kappa * cant.cos() + crate::GRAVITY * cant.sin();
        }
        Ok(())
    }

    /// Where [`System::jacobian`] writes: the generated sparsity of df/dq and df/dqd, each friction element's
    /// coordinates (`fr_cols`: the columns of its rows of G) in its velocity rows, its states' rows and columns,
    /// and each wheelset's 6 x 12 contact block. The velocities' identity rows are not in it.
    pub fn jacobian_pattern(&self) -> crate::integrate::JacobianPattern {
        let nz = N_X - 2 * N_DOF;
        let mut a = vec![Vec::new(); N_DOF];
        let mut b = vec![Vec::new(); N_DOF];
        let mut d = vec![Vec::new(); nz];
        self.ws.df_dq.for_each(|r, c, _| a[r].push(c));
        self.ws.df_dqd.for_each(|r, c, _| b[r].push(c));
        for (k, cols) in self.model.fr_cols.iter().enumerate() {
            for &i in cols {
                a[i].extend_from_slice(cols);
                b[i].extend_from_slice(cols);
            }
            let (o, n) = FRICTION_BLOCKS[k];
            for row in &mut d[o..o + n] {
                row.extend_from_slice(cols);
            }
        }
        for &wb in &self.model.wheelset_body {
            for i in 6 * wb..6 * wb + 6 {
                a[i].extend(6 * wb..6 * wb + 6);
                b[i].extend(6 * wb..6 * wb + 6);
            }
        }
        for row in a.iter_mut().chain(b.iter_mut()).chain(d.iter_mut()) {
            row.sort_unstable();
            row.dedup();
        }
        crate::integrate::JacobianPattern {
            a,
            b,
            d,
            blocks: self.model.fr_cols.clone(),
        }
    }

    /// The friction elements' forces into `fe` (their rows) and their states' rates into `xdot`, each law on its
    /// own branch or, with `LOCKED`, on the branch the lock records or replays ([`ModeLock`]).
    #[inline(always)]
    fn friction_forces<const LOCKED: bool>(
        &mut self,
        x: &[f64],
        xdot: &mut [f64],
        fe: &mut [f64; N_ELEMENTS],
        observe: bool,
    ) {
        let fr = &self.cfg.friction;
        for k in 0..8 {
            let a = self.model.layout.adapters[k];
            let d = Vec2::new(
                self.ws.e[a + comp::ADAPTER_DX],
                self.ws.e[a + comp::ADAPTER_DY],
            );
            let v = Vec2::new(
                self.ws.e_dot[a + comp::ADAPTER_DX],
                self.ws.e_dot[a + comp::ADAPTER_DY],
            );
            let z = Vec2::new(x[Z0 + 2 * k], x[Z0 + 2 * k + 1]);
            let n = self.ws.e[a + comp::ADAPTER_NORMAL_FORCE];
            let ev = if LOCKED {
                self.ws.lock.eval(k, &fr.adapter, d, v, z, n)
            } else {
                fr.adapter.eval(d, v, z, n)
            };
            let st = fr.clearance.eval(d, v);
            fe[a + comp::ADAPTER_DX] = ev.force[0] + st.force[0];
            fe[a + comp::ADAPTER_DY] = ev.force[1] + st.force[1];
            xdot[Z0 + 2 * k] = ev.z_dot[0];
            xdot[Z0 + 2 * k + 1] = ev.z_dot[1];
            if observe {
                let o = &mut self.observed;
                o.adapter_force[k] = [ev.force[0], ev.force[1]];
                o.adapter_normal[k] = n.max(0.0);
                o.adapter_disp[k] = [d[0], d[1]];
                o.adapter_mode[k] = Some(ev.mode);
                o.adapter_stop[k] = st.hit[0] || st.hit[1];
            }
        }
        let trig = fr.wedge.trig();
        for k in 0..8 {
            let wd = self.model.layout.wedges[k];
            let zc = Z_WEDGE + 3 * k;
            let st = [x[zc], x[zc + 1], x[zc + 2]];
            let (xi, xd) = (
                wedge_inputs(&self.ws.e, wd),
                wedge_inputs(&self.ws.e_dot, wd),
            );
            let front = self.model.wedge_front[k];
            let ev = if LOCKED {
                let lock = &self.ws.lock;
                fr.wedge
                    .eval_trig_dyn(&trig, front, xi, xd, st, &|d, v, z, n| {
                        lock.eval(8 + k, &fr.wedge.law, d, v, z, n)
                    })
            } else {
                fr.wedge.eval_trig(&trig, front, xi, xd, st)
            };
            for (r, f) in WEDGE_FORCE_ROWS.iter().zip(ev.force) {
                fe[wd + r] = f;
            }
            xdot[zc..zc + 3].copy_from_slice(&ev.state_rate);
            if observe {
                let o = &mut self.observed;
                o.wedge_force[k] = [ev.force[2], ev.force[3]];
                o.wedge_normal[k] = ev.normal;
                o.wedge_mode[k] = Some(ev.column.mode);
                o.wedge_slope[k] = Some(ev.slope);
                o.wedge_travel[k] = st[2];
            }
        }
        for k in 0..2 {
            let b = self.model.layout.bowls[k];
            let zc = Z_BOWL + 2 * k;
            let (psi, rate, n) = (
                self.ws.e[b + comp::BOWL_YAW],
                self.ws.e_dot[b + comp::BOWL_YAW],
                self.ws.e[b + comp::BOWL_NORMAL_FORCE],
            );
            let z = Vec2::new(x[zc], x[zc + 1]);
            let ev = match (&fr.bowl.law, LOCKED) {
                (Some(l), true) => {
                    let lock = &self.ws.lock;
                    fr.bowl.eval_dyn(psi, rate, n, z, &|d, v, z, n| {
                        lock.eval(16 + k, l, d, v, z, n)
                    })
                }
                _ => fr.bowl.eval(psi, rate, n, z),
            };
            fe[b + comp::BOWL_YAW] = ev.moment;
            xdot[zc] = ev.z_dot[0];
            xdot[zc + 1] = ev.z_dot[1];
            if observe {
                let o = &mut self.observed;
                o.bowl_moment[k] = ev.moment;
                o.bowl_load[k] = self.ws.e[b + comp::BOWL_NORMAL_FORCE].max(0.0);
                o.bowl_mode[k] = Some(ev.mode);
            }
        }
        for k in 0..4 {
            let b = self.model.layout.side_bearers[k];
            let zc = Z_SIDE_BEARER + 2 * k;
            let (xi, xd) = (
                side_bearer_inputs(&self.ws.e, b),
                side_bearer_inputs(&self.ws.e_dot, b),
            );
            let z = Vec2::new(x[zc], x[zc + 1]);
            let ev = match (&fr.side_bearer.law, LOCKED) {
                (Some(l), true) => {
                    let lock = &self.ws.lock;
                    fr.side_bearer
                        .eval_dyn(xi, xd, z, &|d, v, z, n| lock.eval(18 + k, l, d, v, z, n))
                }
                _ => fr.side_bearer.eval(xi, xd, z),
            };
            for (r, f) in ev.force.iter().enumerate() {
                fe[b + r] = *f;
            }
            xdot[zc] = ev.z_dot[0];
            xdot[zc + 1] = ev.z_dot[1];
            if observe {
                let o = &mut self.observed;
                o.side_bearer_load[k] = ev.normal;
                o.side_bearer_force[k] = [ev.force[0], ev.force[1]];
                o.side_bearer_mode[k] = Some(ev.mode);
            }
        }
    }

    /// [`System::friction_forces`] with the lock, out of line.
    #[inline(never)]
    fn friction_forces_locked(
        &mut self,
        x: &[f64],
        xdot: &mut [f64],
        fe: &mut [f64; N_ELEMENTS],
        observe: bool,
    ) {
        self.friction_forces::<true>(x, xdot, fe, observe);
    }

    /// The friction laws' branches in the next right-hand sides (the integrator's discontinuity locking,
    /// [`crate::integrate::Options::lock_modes`]); the Jacobian always takes each element's own branch.
    pub fn set_lock_modes(&mut self, mode: crate::integrate::LockMode) {
        self.ws.lock.set(mode);
    }

    /// Jacobian dF/dx (dense), from the generated df/dq, df/dqd, the element derivatives through G, and each
    /// wheelset's contact forces in its own 12 coordinates: central differences in the shift and the yaw (the
    /// contact table moves), the chain rule in the others.
    pub fn jacobian(
        &mut self,
        t: f64,
        x: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), SystemError> {
        jac.as_mut_slice().fill(0.0);
        let q: [f64; N_DOF] = x[..N_DOF].try_into().unwrap();
        let qd: [f64; N_DOF] = x[N_DOF..2 * N_DOF].try_into().unwrap();
        let ti = self.track_inputs(t);
        self.wagon.forces_jac(
            &q,
            &qd,
            &ti,
            self.speed_at(t),
            &mut self.ws.df_dq,
            &mut self.ws.df_dqd,
        );
        self.element_kinematics(&q, &qd, &ti);
        let m = *self.wagon.mass_diag();
        for i in 0..N_DOF {
            jac[(i, N_DOF + i)] = 1.0;
        }
        // smooth part
        self.ws
            .df_dq
            .for_each(|r, c, v| jac[(N_DOF + r, c)] += v / m[r]);
        self.ws
            .df_dqd
            .for_each(|r, c, v| jac[(N_DOF + r, N_DOF + c)] += v / m[r]);
        // dense copy of G for the element products (112 x 66), into a buffer kept between calls
        let mut gd = std::mem::take(&mut self.ws.gd);
        gd.as_mut_slice().fill(0.0);
        self.ws.g.for_each(|r, c, v| gd[(r, c)] = v);
        let fr = self.cfg.friction;
        for k in 0..8 {
            let a = self.model.layout.adapters[k];
            let rows = [a + comp::ADAPTER_DX, a + comp::ADAPTER_DY];
            let d = Vec2::new(self.ws.e[rows[0]], self.ws.e[rows[1]]);
            let v = Vec2::new(self.ws.e_dot[rows[0]], self.ws.e_dot[rows[1]]);
            let zc = Z_ADAPTER + 2 * k;
            let z = Vec2::new(x[zc], x[zc + 1]);
            let n = self.ws.e[a + comp::ADAPTER_NORMAL_FORCE];
            let ej = match &self.linear {
                Some(l) => adapter_jac(
                    &linear_eval(
                        l.adapter_stuck[k],
                        &fr.adapter,
                        l.adapter_sliding_damping[k],
                    ),
                    None,
                ),
                None => {
                    let st = fr.clearance.eval(d, v);
                    adapter_jac(&fr.adapter.eval(d, v, z, n), Some((st.df_dd, st.df_dv)))
                }
            };
            element_block(
                jac,
                &gd,
                &m,
                rows,
                [rows[0], rows[1], a + comp::ADAPTER_NORMAL_FORCE],
                zc,
                &ej,
                &self.model.fr_cols[k],
            );
        }
        for k in 0..8 {
            let wd = self.model.layout.wedges[k];
            let zc = Z_WEDGE + 3 * k;
            let st = [x[zc], x[zc + 1], x[zc + 2]];
            let (xi, xd) = (
                wedge_inputs(&self.ws.e, wd),
                wedge_inputs(&self.ws.e_dot, wd),
            );
            let front = self.model.wedge_front[k];
            let ev = match &self.linear {
                Some(l) => {
                    let lin =
                        linear_eval(l.wedge_stuck[k], &fr.wedge.law, l.wedge_sliding_damping[k]);
                    fr.wedge
                        .eval_with(&fr.wedge.trig(), front, xi, xd, st, false, &|_, _, _, _| {
                            lin
                        })
                }
                None => fr.wedge.eval(front, xi, xd, st),
            };
            let rows = WEDGE_FORCE_ROWS.map(|r| wd + r);
            element_block(
                jac,
                &gd,
                &m,
                rows,
                rows,
                zc,
                &ev.jac,
                &self.model.fr_cols[8 + k],
            );
        }
        for k in 0..2 {
            let b = self.model.layout.bowls[k];
            let zc = Z_BOWL + 2 * k;
            let (psi, rate, n) = (
                self.ws.e[b + comp::BOWL_YAW],
                self.ws.e_dot[b + comp::BOWL_YAW],
                self.ws.e[b + comp::BOWL_NORMAL_FORCE],
            );
            let z = Vec2::new(x[zc], x[zc + 1]);
            let ev = match (&self.linear, &fr.bowl.law) {
                (Some(l), Some(law)) => {
                    let lin = linear_eval(l.bowl_stuck[k], law, l.bowl_sliding_damping[k]);
                    fr.bowl.eval_with(psi, rate, n, z, &|_, _, _, _| lin)
                }
                _ => fr.bowl.eval(psi, rate, n, z),
            };
            element_block(
                jac,
                &gd,
                &m,
                [b + comp::BOWL_YAW],
                [b + comp::BOWL_YAW, b + comp::BOWL_NORMAL_FORCE],
                zc,
                &ev.jac,
                &self.model.fr_cols[16 + k],
            );
        }
        for k in 0..4 {
            let b = self.model.layout.side_bearers[k];
            let zc = Z_SIDE_BEARER + 2 * k;
            let (xi, xd) = (
                side_bearer_inputs(&self.ws.e, b),
                side_bearer_inputs(&self.ws.e_dot, b),
            );
            let z = Vec2::new(x[zc], x[zc + 1]);
            let ev = match (&self.linear, &fr.side_bearer.law) {
                (Some(l), Some(law)) => {
                    let lin = linear_eval(
                        l.side_bearer_stuck[k],
                        law,
                        l.side_bearer_sliding_damping[k],
                    );
                    fr.side_bearer.eval_with(xi, xd, z, &|_, _, _, _| lin)
                }
                _ => fr.side_bearer.eval(xi, xd, z),
            };
            let rows = [
                b + comp::SIDE_BEARER_DX,
                b + comp::SIDE_BEARER_DY,
                b + comp::SIDE_BEARER_DZ,
            ];
            element_block(
                jac,
                &gd,
                &m,
                rows,
                [
                    rows[0],
                    rows[1],
                    rows[2],
                    b + comp::SIDE_BEARER_NORMAL_FORCE,
                ],
                zc,
                &ev.jac,
                &self.model.fr_cols[18 + k],
            );
        }
        // wheel/rail contact, in each wheelset's 12 coordinates. G is held at the state (the term dG/dq' f_e, the
        // geometric stiffness of the contact forces' directions, is left out, as in the equilibrium's Jacobian).
        // - the shift and the yaw move the contact table: central differences of the contact forces alone. The
        //   wheel elements move with G's columns (e_dot = G qd holds exactly in qd, e to first order in q), so the
        //   wagon's elements are not evaluated again;
        // - the other 10 hold the table: the chain rule ([`WheelEval::derivative`]) from one evaluation.
        let (e0, ed0) = (self.ws.e, self.ws.e_dot);
        let damping = self.cfg.contact_damping;
        for ws in 0..4 {
            let b = self.model.wheelset_body[ws];
            // the table at the state: the differences in any coordinate but the shift and the yaw look up the same
            let rails = self.cfg.irregularities.rails_jet(self.station(b, t));
            let tab0 = self.wheelset_table(ws, t, &rails, &q)?;
            let at_state = self.wheelset_wheels(t, ws, &ti, &q, &qd, Some(&tab0))?;
            for col in (6 * b..6 * b + 6).chain(N_DOF + 6 * b..N_DOF + 6 * b + 6) {
                let moves_table = col == 6 * b + 1 || col == 6 * b + 5;
                let gcol = if col < N_DOF { col } else { col - N_DOF };
                if !moves_table && !self.contact_jacobian_by_differences {
                    // the direction's unit change of y, z, roll and yaw, and of the wheel rows through G's column
                    let (uy, uz, ur, uyaw) = (
                        (gcol == 6 * b + 1) as u8 as f64,
                        (gcol == 6 * b + 2) as u8 as f64,
                        (gcol == 6 * b + 3) as u8 as f64,
                        (gcol == 6 * b + 5) as u8 as f64,
                    );
                    let mut d = [0.0; N_DOF];
                    for w in &at_state {
                        let dapproach = uz + w.sgn * self.model.b0 * ur;
                        let dgap = -dapproach * w.cd;
                        let g = |c: usize| gd[(w.base + c, gcol)];
                        let (df, dmz) = if col < N_DOF {
                            w.derivative(
                                dgap,
                                dapproach * w.pen_rate_dapproach,
                                [0.0; 2],
                                g(comp::WHEEL_YAW),
                                0.0,
                                damping,
                            )
                        } else {
                            w.derivative(
                                0.0,
                                dgap + uy * w.pen_rate_dshift_rate + uyaw * w.pen_rate_dyaw_rate,
                                [g(comp::WHEEL_CX), g(comp::WHEEL_CY)],
                                0.0,
                                g(comp::WHEEL_YAW),
                                damping,
                            )
                        };
                        self.add_wheel_forces(b, w, df, dmz, &mut d);
                    }
                    for i in 6 * b..6 * b + 6 {
                        jac[(N_DOF + i, col)] += d[i] / m[i];
                    }
                    continue;
                }
                let h = if col < N_DOF { 1e-7 } else { 1e-6 };
                let mut fp = [0.0; N_DOF];
                let mut fm = [0.0; N_DOF];
                for (sgn, out) in [(1.0, &mut fp), (-1.0, &mut fm)] {
                    let mut xq = q;
                    let mut xqd = qd;
                    for w in at_state.iter().map(|w| w.base) {
                        for r in w..w + comp::WHEEL_COMPONENTS {
                            let d = sgn * h * gd[(r, gcol)];
                            if col < N_DOF {
                                self.ws.e[r] = e0[r] + d;
                                self.ws.e_dot[r] = ed0[r];
                            } else {
                                self.ws.e[r] = e0[r];
                                self.ws.e_dot[r] = ed0[r] + d;
                            }
                        }
                    }
                    if col < N_DOF {
                        xq[col] += sgn * h;
                    } else {
                        xqd[col - N_DOF] += sgn * h;
                    }
                    self.wheelset_contact(
                        t,
                        ws,
                        &ti,
                        &xq,
                        &xqd,
                        out,
                        false,
                        (!moves_table).then_some(&tab0),
                    )?;
                }
                for i in 6 * b..6 * b + 6 {
                    jac[(N_DOF + i, col)] += (fp[i] - fm[i]) / (2.0 * h) / m[i];
                }
            }
        }
        self.ws.e = e0;
        self.ws.e_dot = ed0;
        self.ws.gd = gd;
        Ok(())
    }
}
