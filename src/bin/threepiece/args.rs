//! The command line's arguments (clap), and their conversion into the library's typed inputs with the checks that
//! name the argument.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use threepiece::contact::table::TableOptions;
use threepiece::stability::ElementState;
use threepiece::study::linear::{Curve, LinearChoice};
use threepiece::trucktest::RigTest;

/// Dynamics of freight wagons on three-piece trucks (the C66 model of Xia, Cole & Wolfs).
///
/// With no command, runs the paper's built-in cases (4.1, 4.2, 4.3, 4.4) into out/<case>.
#[derive(Parser)]
#[command(version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand)]
pub enum Command {
    /// Static equilibrium on straight level track (wheel/rail contact and adapter friction as linear stand-ins).
    Equilibrium {
        /// Parameter set: `loaded`, `empty` (built in) or the path of a TOML parameter file.
        #[arg(long, default_value = "loaded")]
        params: String,
        /// Folder for equilibrium_<name>.csv.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
    /// Print the state layout, the element layout and the parameters of a parameter set.
    Info {
        #[arg(long, default_value = "loaded")]
        params: String,
    },
    /// Contact table (the paper's WRKIN) of a wheel and a rail profile, written as CSV with SVG plots of Delta-r,
    /// contact angles and contact positions beside it (TABLE_delta_r.svg, ...).
    ///
    /// W and R are profile files (.prw/.prr SIMPACK, else two columns y z in mm, SIMPACK axes: y to the field
    /// side, z down) or the built-in names `s1002` (the shipped Manchester benchmark S1002), `s1002-analytic`
    /// (EN 13715 definition) and `uic60` (the shipped Manchester UIC60, already inclined 1:40).
    ContactTable(ContactTableArgs),
    /// Run a built-in case (see `cases`) or a scenario file: time histories (history.csv, history.parquet), plots
    /// (SVG, PNG) and summary.json in --out. A case with several adapter friction pairs (or speeds) runs each, in
    /// parallel, into its own sub-folder (mu_<static>_<kinetic>, or mu_<static>_<kinetic>_v<speed>) and puts the
    /// first one's outputs, and a summary of all, in --out.
    Run(RunArgs),
    /// List the built-in cases; with --print NAME, print that case's scenario file (TOML) instead, to start a
    /// scenario of one's own from it.
    Cases {
        /// a built-in case's name
        #[arg(long, value_name = "NAME")]
        print: Option<String>,
    },
    /// Eigenvalues of the wagon linearised about its centred equilibrium on straight track (or, with
    /// --curve-radius-m, about its steady curving state) at --speed, as CSV
    /// `re,im,freq_hz,damping_ratio,label` on standard output, one row per eigenvalue (one of each conjugate
    /// pair), least damped first. re, im in 1/s; label: the body group and coordinates that dominate the mode.
    Eigen(EigenArgs),
    /// Critical speed: `linear` (default) = the lowest speed at which an eigenvalue's damping crosses zero
    /// (bracketed on a speed grid, bisection to 0.01 m/s); `nonlinear` = simulation over the sinusoidal
    /// alignment of the paper's Fig. 21 then perfect track, at grid speeds in parallel until the leading
    /// wheelset's oscillation does not decay, refined by a parallel section search (--ramp adds the ramp-down
    /// procedure). Writes critical_speed.json (and plots) into --out.
    CriticalSpeed(CriticalArgs),
    /// Parameter study: the nonlinear critical speed (the procedure of `critical-speed --method nonlinear`) over a
    /// grid of adapter friction pairs, for the empty and the loaded wagon, on the track of a case (default 4.4).
    /// Writes parameter_study.csv, parameter_study.json and the plot parameter_study.svg/.png into --out.
    ParameterStudy(StudyArgs),
    /// Equivalent conicity (EN 15302, linear regression method) against amplitude, as CSV
    /// `amplitude_mm,tan_gamma_e`, from a Delta-r file (--delta-r) or from profiles (--wheel, --rail).
    Conicity(ConicityArgs),
    /// Virtual truck tests on a rig: `warp` (the bolster yawed against its side frames: the wedges' warp loop) or
    /// `rotation` (the truck yawed under the car body on its centre bowl and side bearers: EN 14363's bogie
    /// rotational resistance), through the quasi-static cycle 0 -> +A -> -A -> +A. Writes warp.csv / rotation.csv
    /// (`angle_rad,moment_Nm`), summary.json and a plot of the loop into --out.
    TruckTest(TruckTestArgs),
    /// List the shipped wheel and rail profiles (usable by name as --wheel / --rail) with their source and licence,
    /// as CSV `name,kind,file,source,licence,description`.
    Profiles,
    /// Parameter sweep: the cases of a sweep file (a base case, an analysis, a grid of values; see
    /// `threepiece::sweep`) over all cores, each into --out/cases/<case_id>/ with its usual outputs, and the table
    /// --out/results.csv / results.parquet (one row per case). Resumable: a complete case is not run again. With
    /// --slurm, writes and submits a Slurm job array of --shards tasks and a dependent merge instead.
    Sweep(SweepArgs),
    /// Sensitivity of the linear critical speed to every vehicle parameter: sensitivity.csv
    /// (`parameter,unit,value,dvc_dp,elasticity`, ranked by |elasticity|), sensitivity.json and a tornado plot of
    /// the ten largest (sensitivity.svg/.png) in --out. With --speed V, the least damped mode's damping ratio at V
    /// instead (`dzeta_dp`). From one eigen-analysis: d lambda/dp = w^H (dA/dp) v / (w^H v).
    Sensitivity(SensitivityArgs),
    /// Merge the folders of a sweep's shards into one table (--out/results.csv, results.parquet), checking that
    /// every case of the sweep is complete in exactly one of them.
    Merge(MergeArgs),
}

#[derive(clap::Args)]
pub struct SweepArgs {
    /// the sweep file (TOML)
    pub file: PathBuf,
    /// output folder
    #[arg(long)]
    pub out: PathBuf,
    /// run only shard I of N (1-based: 1/4 ... 4/4; case k goes to shard k mod N + 1). Default: from
    /// SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT when set, else the whole sweep
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// cases at once (threads), default one per core; with --slurm, the CPUs of each array task (default 1)
    #[arg(long, value_name = "J")]
    pub jobs: Option<usize>,
    /// submit the sweep to Slurm as a job array (sbatch must be on PATH) instead of running it here
    #[arg(long, requires = "shards")]
    pub slurm: bool,
    /// with --slurm: the number of array tasks (shards)
    #[arg(long, value_name = "N")]
    pub shards: Option<usize>,
    /// with --slurm: wait for the merge job and print the merged table's summary
    #[arg(long, requires = "slurm")]
    pub wait: bool,
}

#[derive(clap::Args)]
pub struct SensitivityArgs {
    /// built-in case name or scenario file (TOML)
    pub case: String,
    /// output folder
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// the parameters, comma separated, as named in the parameter files (`nest.ky,carbody.mass`); default all
    #[arg(long)]
    pub params: Option<String>,
    /// the damping ratio's sensitivity at this speed (m/s) instead of the critical speed's
    #[arg(long)]
    pub speed: Option<f64>,
    /// speed range of the critical speed search (m/s): lowest, highest, grid step (default: the scenario's
    /// [stability] range, step 1)
    #[arg(long)]
    pub v_min: Option<f64>,
    #[arg(long)]
    pub v_max: Option<f64>,
    #[arg(long)]
    pub v_step: Option<f64>,
    /// bisection tolerance of the search (m/s), default 0.01
    #[arg(long)]
    pub tol: Option<f64>,
    /// relative step in each parameter (of the tangent, or of the differences). Default 1e-3: measured on case 4.4,
    /// 1e-4 leaves the round-off of the contact Jacobian's own differences visible (4e-4 of the car body mass's
    /// dV_c/dp) and 1e-2 the curvature (1e-4 of the axle half spacing's)
    #[arg(long, default_value_t = 1e-3)]
    pub rel_step: f64,
    /// how dA/dp is taken: `generated` (the generated parameter derivatives with the equilibrium's implicit-function
    /// derivative; differences only through the runtime's element and contact laws) or `differences` (the whole
    /// linearisation rebuilt at each stepped value: the independent check)
    #[arg(long, default_value = "generated")]
    pub derivatives: threepiece::study::sensitivity::Derivatives,
    #[command(flatten)]
    pub linear: LinearArgs,
}

#[derive(clap::Args)]
pub struct MergeArgs {
    /// the shards' output folders
    #[arg(required = true, num_args = 1..)]
    pub dirs: Vec<PathBuf>,
    /// folder for the merged results.csv, results.parquet and sweep.json
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(clap::Args)]
pub struct TruckTestArgs {
    /// the test
    #[arg(value_enum)]
    pub test: RigTest,
    /// vehicle parameters: `loaded`, `empty` (built in) or a TOML parameter file
    #[arg(long, default_value = "empty")]
    pub params: String,
    /// friction parameter file (default: the built-in params/friction.toml)
    #[arg(long)]
    pub friction: Option<PathBuf>,
    /// amplitude of the imposed angle (mrad); default 5 (warp), 30 (rotation)
    #[arg(long)]
    pub amplitude_mrad: Option<f64>,
    /// which truck: 1 (leading) or 2 (trailing)
    #[arg(long, default_value_t = 1)]
    pub truck: usize,
    /// output folder
    #[arg(long, default_value = "out/truck-test")]
    pub out: PathBuf,
}

#[derive(clap::Args)]
pub struct RunArgs {
    /// built-in case name (`threepiece cases`) or scenario file (TOML)
    pub case: String,
    /// output folder
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// run only this far (m) instead of the scenario's distance
    #[arg(long)]
    pub distance_m: Option<f64>,
    /// relative tolerance of the integrator (default: the scenario's, 1e-3)
    #[arg(long)]
    pub rtol: Option<f64>,
    /// steps between Jacobian evaluations of the integrator (default 20)
    #[arg(long)]
    pub jac_age: Option<usize>,
    /// velocity tolerances weighted by each coordinate's inertia (an error norm in kinetic energy): about 1.7 times
    /// fewer steps, 1.4-1.6 times larger differences from a tight run (docs/performance.md)
    #[arg(long)]
    pub energy_norm: bool,
    #[command(flatten)]
    pub lock: LockArgs,
    /// the integrator: `auto` (the default: ros2 and bs32 in turns, each 0.25 s segment with the one that costs
    /// less by a count of the work; 2.4 times as fast as ros2 on case 4.2), the Rosenbrock W-methods `ros2` (2
    /// stages, order 2, error control; the default with --lock-modes) or `ros34pw2` (4 stages, order 3), or the
    /// explicit `bs32` (Bogacki-Shampine 3(2), error control; 2.5 times as fast as ros2 on case 4.2, slower on
    /// quiet track and at low speed: docs/performance.md) or `rk4` (classical Runge-Kutta, order 4, fixed steps of
    /// --step-ms and no error control: it misses case 4.1's wheel-load peaks). Default: the scenario's
    /// `[integrator] method`, else auto (ros2 where the friction branches are locked)
    #[arg(long)]
    pub integrator: Option<threepiece::integrate::Method>,
    /// the fixed step (ms) of an explicit integrator: rk4's (by default 0.75 of the stability limit that the
    /// Jacobian's eigenvalues give at the start, the wheelsets' creep damping, and at most 0.5 ms), or bs32's
    /// without error control
    #[arg(long)]
    pub step_ms: Option<f64>,
}

/// The integrator's discontinuity locking of the friction laws' branches, over the scenario's `[integrator]
/// lock_modes`.
#[derive(clap::Args, Default)]
pub struct LockArgs {
    /// lock the friction laws' branches (slip, or stick / static limit) over each step: a step's later stages take
    /// the branches of its start, so that a switch takes effect at the step's end instead of cutting the step (as the
    /// scenario's `[integrator] lock_modes = true`; measured in docs/performance.md; not for `--ramp` at an rtol
    /// above 5e-4, where the ramp-down loses its hysteresis). A W-method's option: where no integrator is named
    /// (`--integrator` or the scenario's `[integrator] method`) it takes ros2 instead of the default auto
    #[arg(long, conflicts_with = "no_lock_modes")]
    pub lock_modes: bool,
    /// take each element's own branch in every stage, also where the scenario locks them (where no integrator is
    /// named, the default auto then runs instead of ros2)
    #[arg(long)]
    pub no_lock_modes: bool,
}

impl LockArgs {
    /// The locking to use, given the scenario's.
    pub fn apply(&self, scenario: bool) -> bool {
        (scenario || self.lock_modes) && !self.no_lock_modes
    }
}

#[derive(clap::Args)]
pub struct LinearArgs {
    /// adapters in the linear model: `stuck` (stick spring and damper) or `sliding` (equivalent damping)
    #[arg(long, default_value = "stuck")]
    pub adapters: ElementState,
    /// wedge faces in the linear model: `stuck` or `sliding`
    #[arg(long, default_value = "stuck")]
    pub wedges: ElementState,
    /// centre bowls and side bearers in the linear model: `stuck` or `sliding`
    #[arg(long, default_value = "stuck")]
    pub bearings: ElementState,
    /// sliding velocity amplitude (m/s) for the equivalent damping 4 mu_k N / (pi v) of sliding elements
    #[arg(long, default_value_t = 0.05)]
    pub sliding_velocity: f64,
    /// which of the scenario's adapter friction pairs (0 = the first)
    #[arg(long, default_value_t = 0)]
    pub pair: usize,
    /// single elements to treat as sliding, comma separated (`adapter_1L,wedge_2R_front,bowl_1,sidebearer_1L`),
    /// whatever --adapters, --wedges and --bearings say
    #[arg(long)]
    pub sliding_elements: Option<String>,
}

#[derive(clap::Args)]
pub struct EigenArgs {
    /// built-in case name (`threepiece cases`) or scenario file (TOML): its vehicle and friction
    pub case: String,
    /// forward speed (m/s)
    #[arg(long)]
    pub speed: f64,
    #[command(flatten)]
    pub curve: CurveArgs,
    #[command(flatten)]
    pub linear: LinearArgs,
}

#[derive(clap::Args)]
pub struct CurveArgs {
    /// linearise about the steady curving state in a curve of this radius (m) instead of straight track
    #[arg(long)]
    pub curve_radius_m: Option<f64>,
    /// the curve's superelevation (mm), with --curve-radius-m
    #[arg(long, default_value_t = 0.0)]
    pub cant_mm: f64,
    /// the curve's direction, with --curve-radius-m
    #[arg(long, value_enum, default_value_t = CurveDirection::Left)]
    pub curve_direction: CurveDirection,
}

impl CurveArgs {
    /// The curve, or None for straight track.
    pub fn curve(&self) -> Result<Option<Curve>> {
        let Some(r) = self.curve_radius_m else {
            return Ok(None);
        };
        anyhow::ensure!(
            r > 0.0,
            "--curve-radius-m {r}: expected a radius greater than zero (m)"
        );
        anyhow::ensure!(
            self.cant_mm >= 0.0,
            "--cant-mm {}: expected zero or more",
            self.cant_mm
        );
        let sign = match self.curve_direction {
            CurveDirection::Left => 1.0,
            CurveDirection::Right => -1.0,
        };
        Ok(Some(Curve {
            curvature_1_m: sign / r,
            superelevation_m: 1e-3 * self.cant_mm,
        }))
    }
}

#[derive(clap::Args)]
pub struct CriticalArgs {
    /// built-in case name or scenario file (TOML)
    pub case: String,
    /// `linear` (eigenvalues) or `nonlinear` (simulation)
    #[arg(long, value_enum, default_value_t = Method::Linear)]
    pub method: Method,
    /// output folder
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// speed range searched (m/s): lowest, highest, grid step (default: the scenario's [stability] table, else
    /// 2, 60 and 1 (linear) or 2 (nonlinear))
    #[arg(long)]
    pub v_min: Option<f64>,
    #[arg(long)]
    pub v_max: Option<f64>,
    #[arg(long)]
    pub v_step: Option<f64>,
    /// bracket tolerance (m/s); default 0.01 (linear), the scenario's (0.25) for nonlinear
    #[arg(long)]
    pub tol: Option<f64>,
    /// nonlinear: also run the ramp-down procedure from --v-max down to --v-min for comparison
    #[arg(long)]
    pub ramp: bool,
    /// nonlinear: the runs' discontinuity locking
    #[command(flatten)]
    pub lock: LockArgs,
    /// nonlinear: relative tolerance of the integrator (default: the scenario's, 1e-3). 2e-3 searches case 4.4 in
    /// about 0.7 of the time with the default auto (0.4 with ros2); its onsets then move within their spread over
    /// tolerances (docs/performance.md)
    #[arg(long)]
    pub rtol: Option<f64>,
    /// nonlinear: the runs' integrator (`ros2`, `ros34pw2`, `bs32` or `auto`, as `run --integrator`; rk4 is
    /// refused for a search; default the scenario's `[integrator] method`, else auto, or ros2 where the friction
    /// branches are locked). `auto` searches case 4.4 in 0.8 of ROS2's time
    #[arg(long)]
    pub integrator: Option<threepiece::integrate::Method>,
    /// linear only: the critical speed in a curve (a steady curving state at every speed tried)
    #[command(flatten)]
    pub curve: CurveArgs,
    #[command(flatten)]
    pub linear: LinearArgs,
}

#[derive(clap::Args)]
pub struct StudyArgs {
    /// the case whose track, irregularity and [stability] search are used
    #[arg(long, default_value = "4.4")]
    pub case: String,
    /// adapter friction pairs static/kinetic, comma separated
    #[arg(long, default_value = "0.5/0.4,0.4/0.3,0.3/0.25,0.25/0.2")]
    pub pairs: String,
    /// vehicles: built-in `empty`, `loaded` or parameter files, comma separated
    #[arg(long, default_value = "empty,loaded")]
    pub vehicles: String,
    #[command(flatten)]
    pub lock: LockArgs,
    /// the searches' integrator (`ros2`, `ros34pw2`, `bs32` or `auto`, as `critical-speed --integrator`; rk4 is
    /// refused for a search; default the scenario's `[integrator] method`, else auto, or ros2 where the friction
    /// branches are locked)
    #[arg(long)]
    pub integrator: Option<threepiece::integrate::Method>,
    /// output folder
    #[arg(long, default_value = "out/parameter_study")]
    pub out: PathBuf,
}

#[derive(clap::Args)]
pub struct ProfileArgs {
    /// track gauge (mm), measured --gauge-depth-mm below the rail top
    #[arg(long, default_value_t = 1435.0)]
    pub gauge_mm: f64,
    /// depth below the rail top at which the gauge is measured (mm)
    #[arg(long, default_value_t = 14.0)]
    pub gauge_depth_mm: f64,
    /// distance between the flange backs of the two wheels (mm)
    #[arg(long, default_value_t = 1360.0)]
    pub flange_back_mm: f64,
    /// lateral position of the flange back in the wheel file's coordinates (mm)
    #[arg(long, default_value_t = -70.0, allow_negative_numbers = true)]
    pub flange_back_position_mm: f64,
    /// nominal rolling radius (mm): the wheel radius at the profile's z = 0
    #[arg(long, default_value_t = 460.0)]
    pub r0_mm: f64,
    /// rail inclination applied to the rail profile, as an angle in rad or as `1:N`; 0 when the file is inclined
    #[arg(long, default_value = "0")]
    pub rail_inclination: String,
    /// largest wheelset shift (mm)
    #[arg(long, default_value_t = 10.0)]
    pub y_max_mm: f64,
    /// step of the wheelset shift (mm)
    #[arg(long, default_value_t = 0.1)]
    pub y_step_mm: f64,
}

#[derive(clap::Args)]
pub struct ContactTableArgs {
    /// wheel profile: file or built-in name
    #[arg(long)]
    pub wheel: String,
    /// rail profile: file or built-in name
    #[arg(long)]
    pub rail: String,
    /// output CSV
    #[arg(long)]
    pub out: PathBuf,
    /// add a yaw dimension: rows for every shift at every yaw from -Y to +Y mrad (with --yaw-step-mrad), a
    /// `yaw_rad` column first and `left_contact_x_mm`, `right_contact_x_mm` (the contact points ahead of the wheels'
    /// centres) last
    #[arg(long, requires = "yaw_step_mrad")]
    pub yaw_max_mrad: Option<f64>,
    /// step of the yaw angles (mrad)
    #[arg(long, requires = "yaw_max_mrad")]
    pub yaw_step_mrad: Option<f64>,
    #[command(flatten)]
    pub geometry: ProfileArgs,
}

#[derive(clap::Args)]
pub struct ConicityArgs {
    /// two columns: lateral shift y (mm), Delta r = r_left - r_right (mm); whitespace or comma separated
    #[arg(long, conflicts_with_all = ["wheel", "rail"])]
    pub delta_r: Option<PathBuf>,
    /// wheel profile (with --rail): the Delta-r function comes from their contact table
    #[arg(long, requires = "rail")]
    pub wheel: Option<String>,
    #[arg(long, requires = "wheel")]
    pub rail: Option<String>,
    /// amplitudes as FROM:STEP:TO (mm); the amplitude is half the peak-to-peak lateral motion
    #[arg(long, default_value = "1:0.1:7")]
    pub amplitudes_mm: String,
    /// also write the curve as a plot, STEM.svg and STEM.png (the CSV still goes to standard output)
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub geometry: ProfileArgs,
}

/// The critical-speed method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// eigenvalues of the linearised wagon
    Linear,
    /// time simulation
    Nonlinear,
}

/// A curve's direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CurveDirection {
    Left,
    Right,
}

impl LinearArgs {
    /// The library's linearisation choices.
    pub fn choice(&self) -> LinearChoice {
        LinearChoice {
            settings: threepiece::stability::LinearSettings {
                adapters: self.adapters,
                wedges: self.wedges,
                bearings: self.bearings,
                sliding_velocity_m_s: self.sliding_velocity,
            },
            pair: self.pair,
            sliding_elements: self
                .sliding_elements
                .as_deref()
                .map(|l| l.split(',').map(|n| n.trim().to_string()).collect())
                .unwrap_or_default(),
        }
    }
}

/// A rail inclination given as an angle in rad or as `1:N`.
pub fn parse_inclination(s: &str) -> Result<f64> {
    if let Some((a, b)) = s.split_once(':') {
        let (a, b): (f64, f64) = (a.trim().parse()?, b.trim().parse()?);
        anyhow::ensure!(
            b > 0.0 && a >= 0.0,
            "--rail-inclination `{s}`: expected 1:N with N > 0"
        );
        Ok((a / b).atan())
    } else {
        s.trim()
            .parse::<f64>()
            .with_context(|| format!("--rail-inclination `{s}`: expected an angle in rad or 1:N"))
    }
}

/// FROM:STEP:TO (mm) as the list of values, at most 100000 of them.
pub fn parse_range(s: &str) -> Result<Vec<f64>> {
    let p: Vec<f64> = s
        .split(':')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("--amplitudes-mm `{s}`: expected FROM:STEP:TO in mm"))?;
    anyhow::ensure!(
        p.len() == 3 && p.iter().all(|x| x.is_finite()) && p[1] > 0.0 && p[2] >= p[0] && p[0] > 0.0,
        "--amplitudes-mm `{s}`: expected FROM:STEP:TO, finite, with 0 < FROM <= TO and STEP > 0"
    );
    let n = ((p[2] - p[0]) / p[1] + 1e-9).floor();
    // each amplitude is a search for its oscillation's centre (about 10 ms)
    anyhow::ensure!(
        n < 500.0,
        "--amplitudes-mm `{s}`: {} amplitudes; at most 500",
        n + 1.0
    );
    let n = n as usize;
    Ok((0..=n).map(|k| p[0] + k as f64 * p[1]).collect())
}

/// Adapter friction pairs `static/kinetic`, comma separated.
pub fn parse_pairs(s: &str) -> Result<Vec<(f64, f64)>> {
    s.split(',')
        .map(|p| {
            let (a, b) = p.trim().split_once('/').ok_or_else(|| {
                anyhow::anyhow!("--pairs: `{p}` is not static/kinetic (e.g. 0.4/0.3)")
            })?;
            let (a, b): (f64, f64) = (a.trim().parse()?, b.trim().parse()?);
            anyhow::ensure!(
                (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b) && a >= b,
                "--pairs: `{p}`: expected coefficients in [0, 1] with static not below kinetic"
            );
            Ok((a, b))
        })
        .collect()
}

impl ProfileArgs {
    /// The table generator's options (SI units).
    pub fn options(&self) -> Result<TableOptions> {
        for (name, v) in [
            ("--gauge-mm", self.gauge_mm),
            ("--r0-mm", self.r0_mm),
            ("--y-step-mm", self.y_step_mm),
            ("--flange-back-mm", self.flange_back_mm),
        ] {
            anyhow::ensure!(
                v.is_finite() && v > 0.0,
                "{name} = {v}: expected a positive length in mm"
            );
        }
        anyhow::ensure!(
            self.y_max_mm >= 0.0 && self.gauge_depth_mm >= 0.0,
            "--y-max-mm and --gauge-depth-mm must not be negative"
        );
        Ok(TableOptions {
            gauge: self.gauge_mm * 1e-3,
            gauge_depth: self.gauge_depth_mm * 1e-3,
            flange_back: self.flange_back_mm * 1e-3,
            flange_back_position: self.flange_back_position_mm * 1e-3,
            r0: self.r0_mm * 1e-3,
            rail_inclination: parse_inclination(&self.rail_inclination)?,
            y_max: self.y_max_mm * 1e-3,
            y_step: self.y_step_mm * 1e-3,
            ..TableOptions::default()
        })
    }
}
