//! Scenarios: what to simulate, in TOML, and the paper's built-in cases.
//!
//! ```toml
//! case = "my-run"
//! description = "..."
//! vehicle = "loaded"            # built-in "loaded" / "empty" / "empty-1067" or a parameter file
//! speed_m_s = 20.0
//! distance_m = 150.0            # run length (car body centre)
//! output_interval_m = 0.25
//! [friction]                    # any of these override params/friction.toml
//! file = "my_friction.toml"     # a friction parameter file instead of params/friction.toml (then the keys below)
//! adapter = [[0.4, 0.3], [0.25, 0.2]]   # (static, kinetic) pairs: one run (variant) each
//! wedge = 0.4
//! wheel_rail = 0.3
//! [[track]]                     # sections in order; straight after the last
//! type = "straight"             # straight | transition | curve
//! length_m = 50.0
//! [[track]]
//! type = "transition"; length_m = 60.0; radius_m = 500.0; direction = "left"; superelevation_mm = 100.0
//! [irregularity]
//! type = "sinusoidal"           # none | sinusoidal | fra | measured
//! component = "crosslevel"      # alignment | crosslevel | vertical (gauge is refused: the contact does not take it)
//! amplitude_mm = 10.0; wavelength_m = 15.0; start_m = 20.0; cycles = 6
//! # fra: class = 4; seed = 1; start_m = 0.0; end_m = 1000.0   (its gauge component is synthesised, not used)
//! # measured: file = "irregularities.csv"   (a gauge column is read and warned about, not used)
//! [integrator]
//! rtol = 1e-3
//! lock_modes = false            # the friction laws' branches locked over a step (see `integrate::Options`)
//! method = "auto"               # ros2 | ros34pw2 | rk4 | bs32 | auto (`integrate::Method`; `run --integrator` overrides;
//!                               # default auto, or ros2 with lock_modes = true)
//! [contact]                     # the contact table (default: S1002 on the benchmark UIC60 1:40, 1435 mm)
//! gauge_mm = 1067.0; flange_back_mm = 992.0; rail = "uic60"   # or "uic60_true"
//! rail_inclination_1_in = 40.0  # a further tilt of the rail profile
//! yaw_max_mrad = 20.0; yaw_step_mrad = 2.0   # a yaw dimension, interpolated in the wheelsets' yaw
//! ```

use crate::check::FieldCheck;
use crate::friction::{FrictionLaw, FrictionParams};
use crate::params::{ParamError, Params};
use crate::track::irregularity::{Component, IrregularityError, Measured, Sinusoid};
use crate::track::{Irregularities, Section, Track};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A scenario that cannot be used. Every variant but `UnknownCase` names the file; field errors name the field by its
/// dotted path (`stability.v_step_m_s`, `track[1].radius_m`), the value and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// the vehicle or friction parameter file named by the scenario
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error("unknown case `{name}`: the built-in cases are {known}; or give the path of a scenario file")]
    UnknownCase { name: String, known: String },
    /// the text is no TOML
    #[error("{file}: not valid TOML: {message}")]
    Syntax { file: PathBuf, message: String },
    /// an unknown key, a value of the wrong type or a choice that is not one of the allowed values; `message` is
    /// toml's (line, column, the line, what was found and what was expected)
    #[error("{file}: field `{field}`: {message}")]
    Field {
        file: PathBuf,
        field: String,
        message: String,
    },
    #[error("{file}: field `{field}` is missing: expected {expected}")]
    Missing {
        file: PathBuf,
        field: String,
        expected: String,
    },
    /// a number that is not finite or not within its range
    #[error("{file}: field `{field}` = {value}: expected {expected}")]
    OutOfRange {
        file: PathBuf,
        field: String,
        value: f64,
        expected: String,
    },
    #[error("{file}: field `{field}` is an empty list: expected {expected}")]
    EmptyList {
        file: PathBuf,
        field: String,
        expected: String,
    },
    /// a field of another kind of track section or irregularity (`radius_m` on a straight)
    #[error("{file}: field `{field}` does not belong to {kind}, which takes {allowed}")]
    NotForKind {
        file: PathBuf,
        field: String,
        kind: String,
        allowed: String,
    },
    /// a choice that the rest of the scenario does not allow (`friction.wedge_law` over a friction file whose
    /// wedge law is not xia)
    #[error("{file}: field `{field}` = \"{value}\": expected {expected}")]
    Choice {
        file: PathBuf,
        field: String,
        value: String,
        expected: String,
    },
    /// the measured irregularity file named by `irregularity.file`
    #[error("{file}: irregularity.file: {error}")]
    Irregularity {
        file: PathBuf,
        error: IrregularityError,
    },
}

/// A scenario, ready to run (one or more variants of adapter friction).
#[derive(Debug, Clone)]
pub struct Scenario {
    pub case: String,
    pub description: String,
    pub params: Params,
    pub friction: FrictionParams,
    /// (static, kinetic) adapter friction pairs, one run each
    pub adapter_pairs: Vec<(f64, f64)>,
    pub wheel_rail_mu: f64,
    pub speed: f64,
    pub distance: f64,
    pub output_interval: f64,
    pub track: Track,
    pub irregularities: Irregularities,
    pub rtol: f64,
    /// `[integrator] lock_modes`: discontinuity locking of the friction laws' branches
    /// ([`crate::integrate::Options::lock_modes`]); false by default
    pub lock_modes: bool,
    /// `[integrator] method`: the integrator of `run` and of the nonlinear critical-speed search
    /// ([`crate::integrate::Method`]); None where the file names none, for the default that [`Scenario::method`]
    /// gives (auto, or ros2 with `lock_modes`)
    pub method: Option<crate::integrate::Method>,
    /// speeds at which `run` simulates every pair (m/s); the first is `speed`
    pub speeds: Vec<f64>,
    pub stability: StabilitySettings,
    pub contact: ContactSettings,
}

/// The wheel/rail pair and track gauge of a scenario's contact table (`[contact]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ContactSettings {
    /// track gauge (m), measured 14 mm below the rail top
    pub gauge: f64,
    /// wheelset back-to-back distance (m)
    pub flange_back: f64,
    /// the rail profile: the Manchester benchmark UIC60 (already inclined 1:40) or the upright UIC60
    pub rail: RailChoice,
    /// inclination applied to the rail profile (rad)
    pub rail_inclination: f64,
    /// a yaw dimension of the contact table: largest yaw and step (rad); 0 for none
    pub yaw_max: f64,
    pub yaw_step: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RailChoice {
    /// `uic60`: data/profiles/MBench_UIC60_v3.prr, inclined 1:40 in the file
    Uic60Benchmark,
    /// `uic60_true`: data/profiles/uic60_true.prr, upright (give `rail_inclination`)
    Uic60True,
}

impl Default for ContactSettings {
    fn default() -> Self {
        ContactSettings {
            gauge: 1.435,
            flange_back: 1.360,
            rail: RailChoice::Uic60Benchmark,
            rail_inclination: 0.0,
            yaw_max: 0.0,
            yaw_step: 0.0,
        }
    }
}

/// The critical-speed search of a scenario (`[stability]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StabilitySettings {
    /// speed grid searched (m/s)
    pub v_min: f64,
    pub v_max: f64,
    pub v_step: f64,
    /// bracket width at which the nonlinear search stops (m/s)
    pub tolerance: f64,
    /// half peak-to-peak lateral displacement of the leading wheelset (m) above which, in the last window of a
    /// run, the motion counts as hunting (when it is not decaying either)
    pub hunting_amplitude: f64,
    /// length of the two windows at the end of a run that are compared (m)
    pub window: f64,
    /// deceleration of the ramp-down procedure (m/s^2)
    pub ramp_deceleration: f64,
}

impl Default for StabilitySettings {
    fn default() -> Self {
        StabilitySettings {
            v_min: 2.0,
            v_max: 60.0,
            v_step: 2.0,
            tolerance: 0.25,
            // 4 mm: flange-to-flange hunting. Below it the default S1002/UIC60 1:40 pair sustains small limit
            // cycles (1-3.6 mm in case 4.4) set by its contact jump at +-0.3 mm; flange-root contact starts at 5 mm
            hunting_amplitude: 4e-3,
            window: 50.0,
            ramp_deceleration: 0.25,
        }
    }
}

/// Built-in cases: (name, description, TOML).
pub const BUILTIN: &[(&str, &str, &str)] = &[
    ("4.1", "straight track, sinusoidal cross-level, 20 m/s, adapter friction 0.4/0.3 and 0.25/0.2 (paper 4.1)", CASE_4_1),
    ("4.2", "straight track, FRA class 5 random irregularities, 1 km at 20 m/s, adapter friction 0.4/0.3 (paper 4.2)", CASE_4_2),
    ("4.3", "500 m curve, 100 mm cant, 60 m transitions, 20 m/s, adapter friction 0.4/0.3 (paper 4.3)", CASE_4_3),
    ("4.4", "empty wagon over a sinusoidal alignment then perfect track, 23 and 26 m/s, adapter friction 0.4/0.3 and 0.25/0.2 (paper 4.4); `critical-speed 4.4 --method nonlinear` searches 16-34 m/s", CASE_4_4),
    ("4.4-1067", "case 4.4 on 1067 mm gauge (params/empty_1067.toml; S1002 on UIC60 1:40, 992 mm back-to-back, stand-ins for ANZR-1 on AS 60 kg/m)", CASE_4_4_1067),
];

/// Paper 4.1. The paper gives neither amplitude nor wavelength. Chosen after a sweep (README): 12 mm semi-amplitude
/// and 8 m (2.5 Hz at 20 m/s) over 11 wavelengths from 20 m to 108 m, the stretch where the paper sees the adapters
/// slide at 0.25/0.2. At 10 mm and 15 m (near the car body roll) neither pair slides at all in this model.
const CASE_4_1: &str = r#"
case = "4.1"
vehicle = "loaded"
speed_m_s = 20.0
distance_m = 150.0
output_interval_m = 0.25
[friction]
adapter = [[0.4, 0.3], [0.25, 0.2]]
wheel_rail = 0.3
[irregularity]
type = "sinusoidal"
component = "crosslevel"
amplitude_mm = 12.0
wavelength_m = 8.0
start_m = 20.0
cycles = 11
"#;

/// Paper 4.2. FRA class (not in the paper): 5, good main-line track; seed 1. With class 4 (60 mph freight lines)
/// this model's loaded wagon climbs a flange and leaves the contact table at 440 m (see README).
const CASE_4_2: &str = r#"
case = "4.2"
vehicle = "loaded"
speed_m_s = 20.0
distance_m = 1000.0
output_interval_m = 0.5
[friction]
adapter = [[0.4, 0.3]]
wheel_rail = 0.3
[irregularity]
type = "fra"
class = 5
seed = 1
start_m = 10.0
end_m = 1010.0
"#;

/// Paper 4.3: 50 m straight, 60 m transition, 200 m of 500 m curve with 100 mm cant, 60 m transition, straight.
const CASE_4_3: &str = r#"
case = "4.3"
vehicle = "loaded"
speed_m_s = 20.0
distance_m = 420.0
output_interval_m = 0.5
[friction]
adapter = [[0.4, 0.3]]
wheel_rail = 0.3
[[track]]
type = "straight"
length_m = 50.0
[[track]]
type = "transition"
length_m = 60.0
radius_m = 500.0
direction = "left"
superelevation_mm = 100.0
[[track]]
type = "curve"
length_m = 200.0
radius_m = 500.0
direction = "left"
superelevation_mm = 100.0
[[track]]
type = "transition"
length_m = 60.0
radius_m = 0.0
superelevation_mm = 0.0
[irregularity]
type = "none"
"#;

/// Paper 4.4: the empty wagon over "a sinusoidal alignment irregularity" (Fig. 21, whose amplitude and length the
/// text does not give), then perfect track. Chosen: one full wave of 20 m wavelength and 5 mm semi-amplitude from
/// 20 m (a lateral kink that brings the wheelsets near flange contact at these speeds), then 280 m of perfect
/// track, long enough for two 50 m windows after the transient. `run` simulates both pairs at the paper's two
/// speeds, 23 and 26 m/s (Figs. 22-23); `critical-speed --method nonlinear` searches 16-34 m/s in 2 m/s steps,
/// refined to 0.25 m/s. Hunting: the leading wheelset's half peak-to-peak lateral motion over the last 50 m above
/// 4 mm and not decaying (flange-to-flange motion; see `StabilitySettings`).
const CASE_4_4: &str = r#"
case = "4.4"
vehicle = "empty"
speed_m_s = 23.0
speeds_m_s = [23.0, 26.0]
distance_m = 300.0
output_interval_m = 0.25
[friction]
adapter = [[0.4, 0.3], [0.25, 0.2]]
wheel_rail = 0.3
[irregularity]
type = "sinusoidal"
component = "alignment"
amplitude_mm = 5.0
wavelength_m = 20.0
start_m = 20.0
cycles = 1
[stability]
v_min_m_s = 16.0
v_max_m_s = 34.0
v_step_m_s = 2.0
tolerance_m_s = 0.25
hunting_amplitude_mm = 4.0
window_m = 50.0
ramp_deceleration_m_s2 = 0.25
"#;

/// Case 4.4 on narrow gauge: the paper's adapters (b_w 0.8 m) and wheelset yaw inertia fit 1067 mm gauge. Gauge 1067 mm
/// (Queensland, South Africa, Japan); back-to-back 992 mm, which keeps S1002's flangeway clearance of standard gauge
/// (1435 - 1360 = 1067 - 992 = 75 mm); S1002 and the benchmark UIC60 at 1:40 stand in for the ANZR-1 wheel and AS 60
/// kg/m rail, which are not public. Australian track inclines its rails 1:20, for the ANZR-1 wheel made for it; S1002 is
/// made for 1:40, and on a 1:20 rail it touches far out on its tread (conicity 0.009): so the pair stays at its own
/// 1:40 here.
const CASE_4_4_1067: &str = r#"
case = "4.4-1067"
vehicle = "empty-1067"
speed_m_s = 23.0
speeds_m_s = [23.0, 26.0]
distance_m = 300.0
output_interval_m = 0.25
[friction]
adapter = [[0.4, 0.3], [0.25, 0.2]]
wheel_rail = 0.3
[irregularity]
type = "sinusoidal"
component = "alignment"
amplitude_mm = 5.0
wavelength_m = 20.0
start_m = 20.0
cycles = 1
[stability]
v_min_m_s = 16.0
v_max_m_s = 34.0
v_step_m_s = 2.0
tolerance_m_s = 0.25
hunting_amplitude_mm = 4.0
window_m = 50.0
ramp_deceleration_m_s2 = 0.25
[contact]
gauge_mm = 1067.0
flange_back_mm = 992.0
rail = "uic60"
"#;

/// The text of a built-in case or a scenario file, with the name that messages give it (`builtin:4.1` or the path)
/// and the folder its relative file names start from.
#[derive(Debug, Clone)]
pub struct Source {
    pub text: String,
    pub file: PathBuf,
    pub base: PathBuf,
}

impl Source {
    /// A built-in case by name, else the file `dir/name_or_file`.
    pub fn find(name_or_file: &str, dir: &Path) -> Result<Source, ScenarioError> {
        if let Some((n, _, text)) = BUILTIN.iter().find(|(n, _, _)| *n == name_or_file) {
            return Ok(Source {
                text: text.to_string(),
                file: PathBuf::from(format!("builtin:{n}")),
                base: PathBuf::from("."),
            });
        }
        let path = dir.join(name_or_file);
        if !path.exists() {
            return Err(ScenarioError::UnknownCase {
                name: path.display().to_string(),
                known: BUILTIN.iter().map(|b| b.0).collect::<Vec<_>>().join(", "),
            });
        }
        let text = crate::params::read_file(&path)?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Ok(Source {
            text,
            file: path,
            base,
        })
    }
}

impl Scenario {
    /// The integrator of `run` and of the nonlinear critical-speed search: the one `[integrator] method` (or the
    /// command line) names, else the default for the scenario's locking ([`crate::integrate::Method::default_for`]:
    /// auto, or ros2 where the friction branches are locked, which only the W-methods do).
    pub fn method(&self) -> crate::integrate::Method {
        self.method
            .unwrap_or(crate::integrate::Method::default_for(self.lock_modes))
    }

    /// A built-in case by name, or a scenario file.
    pub fn load(name_or_file: &str) -> Result<Scenario, ScenarioError> {
        let src = Source::find(name_or_file, Path::new(""))?;
        Self::from_toml_str(&src.text, &src.file, &src.base)
    }

    pub fn from_toml_str(text: &str, file: &Path, base: &Path) -> Result<Scenario, ScenarioError> {
        let raw: RawScenario = crate::params::deserialize(text).map_err(|f| match f.field {
            None => ScenarioError::Syntax {
                file: file.to_path_buf(),
                message: f.message,
            },
            Some(field) => ScenarioError::Field {
                file: file.to_path_buf(),
                field: crate::params::TomlFailure::shown(field),
                message: f.message,
            },
        })?;
        Check { file }.scenario(raw, file, base)
    }
}

// The file format, as read: one struct per table, every key optional (absent keys take their defaults in the
// validation below, which also checks every number), unknown keys refused, choices as enums.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    case: Option<String>,
    description: Option<String>,
    vehicle: Option<Vehicle>,
    speed_m_s: Option<f64>,
    speeds_m_s: Option<Vec<f64>>,
    distance_m: Option<f64>,
    output_interval_m: Option<f64>,
    friction: Option<RawFriction>,
    track: Option<Vec<RawSection>>,
    irregularity: Option<RawIrregularity>,
    integrator: Option<RawIntegrator>,
    stability: Option<RawStability>,
    contact: Option<RawContact>,
}

/// `vehicle`: a built-in parameter set or a parameter file (text; the error lists the built-in sets).
#[derive(Debug)]
struct Vehicle(String);

impl<'de> Deserialize<'de> for Vehicle {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Vehicle;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(
                    f,
                    "text: a built-in vehicle ({}) or the path of a parameter file",
                    Params::builtin_names()
                )
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Vehicle, E> {
                Ok(Vehicle(v.to_string()))
            }
        }
        d.deserialize_str(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFriction {
    file: Option<String>,
    adapter: Option<Vec<[f64; 2]>>,
    wedge: Option<f64>,
    wedge_law: Option<WedgeLaw>,
    wheel_rail: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum WedgeLaw {
    Xia,
    Vampire,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSection {
    #[serde(rename = "type")]
    kind: Option<SectionKind>,
    length_m: Option<f64>,
    radius_m: Option<f64>,
    direction: Option<Direction>,
    superelevation_mm: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum SectionKind {
    Straight,
    Transition,
    Curve,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Direction {
    Left,
    Right,
}

/// `[irregularity]`: the fields of every kind; the validation refuses those of another kind than `type`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIrregularity {
    #[serde(rename = "type")]
    kind: Option<IrregularityKind>,
    component: Option<RawComponent>,
    amplitude_mm: Option<f64>,
    wavelength_m: Option<f64>,
    start_m: Option<f64>,
    cycles: Option<f64>,
    class: Option<f64>,
    seed: Option<f64>,
    end_m: Option<f64>,
    file: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum IrregularityKind {
    None,
    Sinusoidal,
    Fra,
    Measured,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum RawComponent {
    Alignment,
    Crosslevel,
    Vertical,
    Gauge,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIntegrator {
    rtol: Option<f64>,
    lock_modes: Option<bool>,
    method: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStability {
    v_min_m_s: Option<f64>,
    v_max_m_s: Option<f64>,
    v_step_m_s: Option<f64>,
    tolerance_m_s: Option<f64>,
    hunting_amplitude_mm: Option<f64>,
    window_m: Option<f64>,
    ramp_deceleration_m_s2: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawContact {
    gauge_mm: Option<f64>,
    flange_back_mm: Option<f64>,
    rail: Option<RawRail>,
    rail_inclination_1_in: Option<f64>,
    yaw_max_mrad: Option<f64>,
    yaw_step_mrad: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
enum RawRail {
    /// the benchmark UIC60, inclined 1:40 in its file
    #[serde(rename = "uic60")]
    Uic60,
    /// the upright UIC60
    #[serde(rename = "uic60_true")]
    Uic60True,
}

/// The longest run of a scenario (m): 100 km, some hours of computing (the paper's cases run 150 m to 1 km).
pub const MAX_DISTANCE: f64 = 100e3;

/// The longest stretch of FRA random irregularities (m): they are sampled every 0.05 m.
pub const FRA_MAX_LENGTH: f64 = 50_000.0;

/// The validation of the raw structs: errors name the file and the field.
struct Check<'a> {
    file: &'a Path,
}

impl FieldCheck for Check<'_> {
    type Error = ScenarioError;

    fn missing(&self, field: &str, unit: &'static str, expected: &str) -> ScenarioError {
        ScenarioError::Missing {
            file: self.file.to_path_buf(),
            field: field.to_string(),
            expected: format!("{expected} ({unit})"),
        }
    }

    fn out_of_range(&self, field: &str, value: f64, expected: String) -> ScenarioError {
        ScenarioError::OutOfRange {
            file: self.file.to_path_buf(),
            field: field.to_string(),
            value,
            expected,
        }
    }
}

impl Check<'_> {
    /// Refuses the fields `given` (name, present) that do not belong to `kind`, which takes `allowed`.
    fn only(
        &self,
        prefix: &str,
        kind: &str,
        given: &[(&str, bool)],
        allowed: &[&str],
    ) -> Result<(), ScenarioError> {
        match given
            .iter()
            .find(|(k, present)| *present && !allowed.contains(k))
        {
            Some((k, _)) => Err(ScenarioError::NotForKind {
                file: self.file.to_path_buf(),
                field: format!("{prefix}.{k}"),
                kind: kind.to_string(),
                allowed: if allowed.is_empty() {
                    "no other field".into()
                } else {
                    allowed.join(", ")
                },
            }),
            None => Ok(()),
        }
    }

    fn scenario(
        &self,
        raw: RawScenario,
        file: &Path,
        base: &Path,
    ) -> Result<Scenario, ScenarioError> {
        let case = raw.case.unwrap_or_else(|| file.display().to_string());
        let description = raw.description.unwrap_or_default();
        let vehicle = raw.vehicle.map(|v| v.0).unwrap_or_else(|| "loaded".into());
        let params = if crate::params::BUILTIN.iter().any(|(n, _, _)| *n == vehicle) {
            Params::builtin_or_file(&vehicle)?
        } else {
            let path = base.join(&vehicle);
            if !path.is_file() {
                // neither a built-in set nor a file: the scenario's field is wrong, not a parameter file
                return Err(ScenarioError::Field {
                    file: self.file.to_path_buf(),
                    field: "vehicle".into(),
                    message: format!(
                        "`{vehicle}` is neither a built-in vehicle ({}) nor a parameter file ({} is not a file)",
                        Params::builtin_names(),
                        path.display()
                    ),
                });
            }
            Params::load(&path)?
        };
        let pos = |x: f64| x > 0.0;
        let speed = self.req(
            "speed_m_s",
            raw.speed_m_s,
            "m/s",
            "a speed greater than zero",
            pos,
        )?;
        let distance = self.req(
            "distance_m",
            raw.distance_m,
            "m",
            &format!("a distance greater than zero and at most {MAX_DISTANCE}"),
            |x| x > 0.0 && x <= MAX_DISTANCE,
        )?;
        let output_interval = self.opt(
            "output_interval_m",
            raw.output_interval_m,
            0.5,
            "m",
            "a distance greater than zero",
            pos,
        )?;
        let mut friction = FrictionParams::builtin();
        let mut adapter_pairs = vec![friction.adapter.coefficients()];
        let mut wheel_rail_mu = 0.3;
        if let Some(f) = raw.friction {
            if let Some(name) = &f.file {
                friction = FrictionParams::load(&base.join(name))?;
                adapter_pairs = vec![friction.adapter.coefficients()];
            }
            let coef = |x: f64| (0.0..=1.0).contains(&x);
            let expected = "a friction coefficient in [0, 1]";
            wheel_rail_mu = self.opt(
                "friction.wheel_rail",
                f.wheel_rail,
                0.3,
                "-",
                expected,
                coef,
            )?;
            let w = self.opt(
                "friction.wedge",
                f.wedge,
                friction.wedge.law.coefficients().0,
                "-",
                expected,
                coef,
            )?;
            let wedge_law = f.wedge_law.unwrap_or(WedgeLaw::Xia);
            friction.wedge.law =
                match (wedge_law, friction.wedge.law) {
                    (WedgeLaw::Xia, FrictionLaw::Xia(mut x)) => {
                        x.mu_static = w;
                        x.mu_kinetic = w;
                        FrictionLaw::Xia(x)
                    }
                    (WedgeLaw::Vampire, FrictionLaw::Xia(x)) => {
                        FrictionLaw::Vampire(crate::friction::Vampire {
                            mu: w,
                            stick_stiffness: x.stick_stiffness,
                            stick_damping: x.stick_damping,
                        })
                    }
                    (other, _) => return Err(ScenarioError::Choice {
                        file: file.to_path_buf(),
                        field: "friction.wedge_law".into(),
                        value: format!("{other:?}").to_lowercase(),
                        expected:
                            "xia or vampire over a friction file whose wedge_friction.law is xia"
                                .into(),
                    }),
                };
            if let Some(pairs) = f.adapter {
                if pairs.is_empty() {
                    return Err(ScenarioError::EmptyList {
                        file: file.to_path_buf(),
                        field: "friction.adapter".into(),
                        expected: "at least one [static, kinetic] pair".into(),
                    });
                }
                adapter_pairs.clear();
                for (i, [s, k]) in pairs.into_iter().enumerate() {
                    let s = self.num(
                        &format!("friction.adapter[{i}][0]"),
                        s,
                        "-",
                        "a static coefficient in [0, 1]",
                        coef,
                    )?;
                    let k = self.num(
                        &format!("friction.adapter[{i}][1]"),
                        k,
                        "-",
                        "a kinetic coefficient in [0, 1]",
                        coef,
                    )?;
                    if s < k {
                        return Err(self.out_of_range(
                            &format!("friction.adapter[{i}][0]"),
                            s,
                            format!("a static coefficient not below the kinetic {k}"),
                        ));
                    }
                    adapter_pairs.push((s, k));
                }
            }
        }
        let b0 = params.values[crate::layout::param::WHEELSET_CONTACT_SEMI_SPACING];
        let mut sections = Vec::new();
        for (i, sec) in raw.track.unwrap_or_default().into_iter().enumerate() {
            let name = format!("track[{i}]");
            let kind = sec.kind.ok_or_else(|| ScenarioError::Missing {
                file: file.to_path_buf(),
                field: format!("{name}.type"),
                expected: "straight, transition or curve".into(),
            })?;
            let length = self.req(
                &format!("{name}.length_m"),
                sec.length_m,
                "m",
                "a length greater than zero",
                pos,
            )?;
            let given = [
                ("radius_m", sec.radius_m.is_some()),
                ("direction", sec.direction.is_some()),
                ("superelevation_mm", sec.superelevation_mm.is_some()),
            ];
            let s = match kind {
                SectionKind::Straight => {
                    self.only(&name, "a straight section", &given, &[])?;
                    Section::Straight { length }
                }
                SectionKind::Transition | SectionKind::Curve => {
                    let radius = self.req(
                        &format!("{name}.radius_m"),
                        sec.radius_m,
                        "m",
                        "a radius of zero (straight) or more",
                        |x| x >= 0.0,
                    )?;
                    let sign = match sec.direction.unwrap_or(Direction::Left) {
                        Direction::Left => 1.0,
                        Direction::Right => -1.0,
                    };
                    let h = self.opt(
                        &format!("{name}.superelevation_mm"),
                        sec.superelevation_mm,
                        0.0,
                        "mm",
                        "a superelevation of zero or more",
                        |x| x >= 0.0,
                    )? * 1e-3;
                    let curvature = if radius > 0.0 { sign / radius } else { 0.0 };
                    if kind == SectionKind::Curve {
                        if radius == 0.0 {
                            return Err(self.out_of_range(
                                &format!("{name}.radius_m"),
                                radius,
                                "a curve's radius greater than zero (m)".into(),
                            ));
                        }
                        Section::Curve {
                            length,
                            curvature,
                            superelevation: h,
                        }
                    } else {
                        Section::Transition {
                            length,
                            curvature,
                            superelevation: h,
                        }
                    }
                }
            };
            sections.push(s);
        }
        let track = Track::new(sections, b0);
        let irregularities = match raw.irregularity {
            None => Irregularities::default(),
            Some(ir) => self.irregularity(ir, distance, base)?,
        };
        let lock_modes = raw
            .integrator
            .as_ref()
            .and_then(|it| it.lock_modes)
            .unwrap_or(false);
        let method: Option<crate::integrate::Method> =
            match raw.integrator.as_ref().and_then(|it| it.method.as_deref()) {
                None => None,
                Some(m) => Some(m.parse().map_err(|_| ScenarioError::Choice {
                    file: file.to_path_buf(),
                    field: "integrator.method".into(),
                    value: m.to_string(),
                    expected: "ros2, ros34pw2, rk4, bs32 or auto".into(),
                })?),
            };
        if let Some(method) = method.filter(|m| !m.takes_locking() && lock_modes) {
            return Err(ScenarioError::Choice {
                file: file.to_path_buf(),
                field: "integrator.method".into(),
                value: method.name().into(),
                expected: "a W-method (ros2 or ros34pw2) with `lock_modes = true`: an explicit method (and auto, \
                           which runs one in turns) evaluates each stage's own friction branches"
                    .into(),
            });
        }
        let rtol = match raw.integrator {
            None => 1e-3,
            Some(it) => self.opt(
                "integrator.rtol",
                it.rtol,
                1e-3,
                "-",
                "a tolerance in (0, 0.1]",
                |x| x > 0.0 && x <= 0.1,
            )?,
        };
        // speeds at which `run` simulates every friction pair (default: speed_m_s alone)
        let speeds = match raw.speeds_m_s {
            None => vec![speed],
            Some(list) if list.is_empty() => {
                return Err(ScenarioError::EmptyList {
                    file: file.to_path_buf(),
                    field: "speeds_m_s".into(),
                    expected: "at least one speed greater than zero (m/s)".into(),
                })
            }
            Some(list) => list
                .into_iter()
                .enumerate()
                .map(|(i, v)| {
                    self.num(
                        &format!("speeds_m_s[{i}]"),
                        v,
                        "m/s",
                        "a speed greater than zero",
                        pos,
                    )
                })
                .collect::<Result<_, _>>()?,
        };
        let mut stability = StabilitySettings::default();
        if let Some(st) = raw.stability {
            let d = StabilitySettings::default();
            let f = |k: &str| format!("stability.{k}");
            stability.v_min = self.opt(
                &f("v_min_m_s"),
                st.v_min_m_s,
                d.v_min,
                "m/s",
                "a speed greater than zero",
                pos,
            )?;
            let v_min = stability.v_min;
            stability.v_max = self.opt(
                &f("v_max_m_s"),
                st.v_max_m_s,
                d.v_max,
                "m/s",
                &format!("a speed greater than v_min_m_s = {v_min}"),
                |x| x > v_min,
            )?;
            stability.v_step = self.opt(
                &f("v_step_m_s"),
                st.v_step_m_s,
                d.v_step,
                "m/s",
                "a step greater than zero",
                pos,
            )?;
            stability.tolerance = self.opt(
                &f("tolerance_m_s"),
                st.tolerance_m_s,
                d.tolerance,
                "m/s",
                "a tolerance greater than zero",
                pos,
            )?;
            stability.hunting_amplitude = 1e-3
                * self.opt(
                    &f("hunting_amplitude_mm"),
                    st.hunting_amplitude_mm,
                    1e3 * d.hunting_amplitude,
                    "mm",
                    "an amplitude greater than zero",
                    pos,
                )?;
            stability.window = self.opt(
                &f("window_m"),
                st.window_m,
                d.window,
                "m",
                "a length greater than zero",
                pos,
            )?;
            stability.ramp_deceleration = self.opt(
                &f("ramp_deceleration_m_s2"),
                st.ramp_deceleration_m_s2,
                d.ramp_deceleration,
                "m/s^2",
                "a deceleration greater than zero",
                pos,
            )?;
        }
        let mut contact = ContactSettings::default();
        if let Some(c) = raw.contact {
            contact.gauge = 1e-3
                * self.opt(
                    "contact.gauge_mm",
                    c.gauge_mm,
                    1435.0,
                    "mm",
                    "a gauge between 600 and 1700 mm",
                    |x| (600.0..=1700.0).contains(&x),
                )?;
            let gauge = contact.gauge;
            contact.flange_back = 1e-3
                * self.opt(
                    "contact.flange_back_mm",
                    c.flange_back_mm,
                    1360.0,
                    "mm",
                    "a back-to-back distance between 500 mm and the gauge",
                    |x| x >= 500.0 && x < 1e3 * gauge,
                )?;
            contact.rail = match c.rail.unwrap_or(RawRail::Uic60) {
                RawRail::Uic60 => RailChoice::Uic60Benchmark,
                RawRail::Uic60True => RailChoice::Uic60True,
            };
            let n = self.opt(
                "contact.rail_inclination_1_in",
                c.rail_inclination_1_in,
                f64::INFINITY,
                "-",
                "N of an inclination 1:N, N >= 5",
                |x| x >= 5.0,
            )?;
            contact.rail_inclination = if n.is_finite() { (1.0 / n).atan() } else { 0.0 };
            contact.yaw_max = 1e-3
                * self.opt(
                    "contact.yaw_max_mrad",
                    c.yaw_max_mrad,
                    0.0,
                    "mrad",
                    "a yaw of 0 to 200 mrad",
                    |x| (0.0..=200.0).contains(&x),
                )?;
            let yaw_max = contact.yaw_max;
            contact.yaw_step = 1e-3
                * self.opt(
                    "contact.yaw_step_mrad",
                    c.yaw_step_mrad,
                    1.0,
                    "mrad",
                    "a step above 0, at most 100 steps to yaw_max_mrad",
                    |x| x > 0.0 && 1e-3 * x >= yaw_max / 100.0,
                )?;
        }
        Ok(Scenario {
            contact,
            speeds,
            stability,
            case,
            description,
            params,
            friction,
            adapter_pairs,
            wheel_rail_mu,
            speed,
            distance,
            output_interval,
            track,
            irregularities,
            rtol,
            lock_modes,
            method,
        })
    }

    fn irregularity(
        &self,
        ir: RawIrregularity,
        distance: f64,
        base: &Path,
    ) -> Result<Irregularities, ScenarioError> {
        let f = |k: &str| format!("irregularity.{k}");
        let given = [
            ("component", ir.component.is_some()),
            ("amplitude_mm", ir.amplitude_mm.is_some()),
            ("wavelength_m", ir.wavelength_m.is_some()),
            ("start_m", ir.start_m.is_some()),
            ("cycles", ir.cycles.is_some()),
            ("class", ir.class.is_some()),
            ("seed", ir.seed.is_some()),
            ("end_m", ir.end_m.is_some()),
            ("file", ir.file.is_some()),
        ];
        let mut out = Irregularities::default();
        match ir.kind.unwrap_or(IrregularityKind::None) {
            IrregularityKind::None => self.only("irregularity", "type = \"none\"", &given, &[])?,
            IrregularityKind::Sinusoidal => {
                self.only(
                    "irregularity",
                    "type = \"sinusoidal\"",
                    &given,
                    &[
                        "component",
                        "amplitude_mm",
                        "wavelength_m",
                        "start_m",
                        "cycles",
                    ],
                )?;
                let component = match ir.component.unwrap_or(RawComponent::Crosslevel) {
                    RawComponent::Alignment => Component::Alignment,
                    RawComponent::Crosslevel => Component::CrossLevel,
                    RawComponent::Vertical => Component::Vertical,
                    // the contact table is read at the wheelset's shift against the track centreline (the
                    // alignment): a gauge variation would not act, so it is refused rather than ignored
                    RawComponent::Gauge => {
                        return Err(ScenarioError::Field {
                            file: self.file.to_path_buf(),
                            field: f("component"),
                            message: "`gauge`: the gauge's variation does not enter the wheel/rail contact (the \
                                      contact table is read at the wheelset's shift against the track centreline); \
                                      expected alignment, crosslevel or vertical"
                                .into(),
                        })
                    }
                };
                out.sinusoids.push(Sinusoid {
                    component,
                    amplitude: self.req(
                        &f("amplitude_mm"),
                        ir.amplitude_mm,
                        "mm",
                        "an amplitude of zero or more",
                        |x| x >= 0.0,
                    )? * 1e-3,
                    wavelength: self.req(
                        &f("wavelength_m"),
                        ir.wavelength_m,
                        "m",
                        "a wavelength greater than zero",
                        |x| x > 0.0,
                    )?,
                    start: self.opt(&f("start_m"), ir.start_m, 0.0, "m", "a distance", |_| true)?,
                    cycles: self.opt(
                        &f("cycles"),
                        ir.cycles,
                        1.0,
                        "-",
                        "a number of wavelengths greater than zero",
                        |x| x > 0.0,
                    )?,
                });
            }
            IrregularityKind::Fra => {
                self.only(
                    "irregularity",
                    "type = \"fra\"",
                    &given,
                    &["class", "seed", "start_m", "end_m"],
                )?;
                let class = self.req(
                    &f("class"),
                    ir.class,
                    "-",
                    "an FRA track class 1 to 6",
                    |x| (1.0..=6.0).contains(&x) && x.fract() == 0.0,
                )? as usize;
                let seed = self.opt(
                    &f("seed"),
                    ir.seed,
                    1.0,
                    "-",
                    "a whole number of zero or more",
                    |x| x >= 0.0 && x.fract() == 0.0,
                )? as u64;
                let start =
                    self.opt(&f("start_m"), ir.start_m, 0.0, "m", "a distance", |_| true)?;
                let end = self.opt(
                    &f("end_m"),
                    ir.end_m,
                    start + distance + 20.0,
                    "m",
                    &format!("a distance beyond start_m = {start}"),
                    |x| x > start,
                )?;
                // sampled every 0.05 m from 1000 harmonics per component: bound the work (50 km: 1e6 samples)
                if end - start > FRA_MAX_LENGTH {
                    return Err(self.out_of_range(
                        &f("end_m"),
                        end,
                        format!(
                            "at most {FRA_MAX_LENGTH} m beyond start_m = {start} (m; without end_m: start_m + \
                             distance_m + 20 m)"
                        ),
                    ));
                }
                out = Irregularities::fra(class, seed, start, end);
            }
            IrregularityKind::Measured => {
                self.only("irregularity", "type = \"measured\"", &given, &["file"])?;
                let name = ir.file.ok_or_else(|| ScenarioError::Missing {
                    file: self.file.to_path_buf(),
                    field: f("file"),
                    expected: "the path of a measured irregularity file (CSV)".into(),
                })?;
                let m = Measured::read(&base.join(&name)).map_err(|error| {
                    ScenarioError::Irregularity {
                        file: self.file.to_path_buf(),
                        error,
                    }
                })?;
                if m.values.iter().any(|v| v[3] != 0.0) {
                    log::warn!(
                        "{}: the gauge column of {} is not used: the gauge's variation does not enter the \
                         wheel/rail contact (the contact table is read at the track centreline's alignment)",
                        self.file.display(),
                        base.join(name).display()
                    );
                }
                out.measured = Some(m);
            }
        }
        Ok(out)
    }
}
