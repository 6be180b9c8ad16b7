//! Parameter sweeps: a sweep file names a base case, an analysis and a grid of values; its cases are the Cartesian
//! product of the grid, each with a stable `case_id` computed from its values. [`exec`] runs a sweep (or one shard of
//! it) into a folder, resumably; [`merge`] joins shards' folders into one table; [`slurm`] writes and submits a Slurm
//! job array of the shards and a dependent merge.
//!
//! ```toml
//! base = "4.1"                 # a built-in case or a scenario file (relative to the sweep file)
//! analysis = "critical-speed"  # "run" | "critical-speed" (linear) | "critical-speed-nonlinear"
//! [settings]                   # optional, the linear analysis' (defaults as `threepiece critical-speed`):
//! v_step_m_s = 1.0             # the search's grid step and bisection tolerance (m/s)
//! tol_m_s = 0.01
//! adapters = "stuck"           # how the friction elements enter the linear model: "stuck" or "sliding"
//! wedges = "stuck"
//! bearings = "stuck"           # centre bowls and side bearers
//! sliding_velocity_m_s = 0.05  # the velocity amplitude of a sliding element's equivalent damping
//! [grid]                       # the Cartesian product of these lists
//! "params.nest.kx" = [1.1e6, 2.2e6]
//! "friction.adapter" = [[0.4, 0.3], [0.25, 0.2]]
//! "speed_m_s" = [18.0, 20.0]
//! ```
//!
//! Grid keys: `params.<section>.<name>` sets a vehicle parameter (as named in the parameter files, checked against
//! its constraint); any other key is a scenario key by its dotted path (`speed_m_s`, `friction.wheel_rail`,
//! `irregularity.amplitude_mm`, `stability.v_max_m_s`, `track[1].radius_m`), set in the base's TOML before the
//! scenario is read, so the scenario's own checks apply. Two conveniences: a value of `friction.adapter` that is one
//! pair `[static, kinetic]` is that one variant; a grid over `speed_m_s` drops the base's `speeds_m_s` list. A sweep
//! case is one variant: a case whose scenario still has several adapter friction pairs or speeds is refused, naming
//! the key to put in the grid. Everything is checked when the file is read, before anything runs.

pub mod exec;
pub mod merge;
pub mod slurm;
pub mod table;

use crate::params::ParamError;
use crate::scenario::{Scenario, ScenarioError};
use crate::stability::{ElementState, LinearSettings};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A sweep that cannot be read, run or merged. Every variant names the file, folder, key or case concerned.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{}: cannot read the sweep file: {source}", file.display())]
    Read {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not valid TOML: {message}", file.display())]
    Syntax { file: PathBuf, message: String },
    /// a top-level key or value of the sweep file itself (`analysis = "guess"`, an unknown key)
    #[error("{}: field `{field}`: {message}", file.display())]
    Field {
        file: PathBuf,
        field: String,
        message: String,
    },
    #[error("{}: the base case `{base}` cannot be used", file.display())]
    Base {
        file: PathBuf,
        base: String,
        #[source]
        source: Box<ScenarioError>,
    },
    #[error("{}: grid key `{key}`: {expected}", file.display())]
    Key {
        file: PathBuf,
        key: String,
        expected: String,
    },
    /// a grid value the scenario or the vehicle refuses (the source says why, naming the scenario field)
    #[error("{}: grid key `{key}` = {value}", file.display())]
    Value {
        file: PathBuf,
        key: String,
        value: String,
        #[source]
        source: Box<ScenarioOrParam>,
    },
    /// a combination of grid values the scenario refuses (each value alone is fine)
    #[error("{}: case {case_id} ({values})", file.display())]
    Case {
        file: PathBuf,
        case_id: String,
        values: String,
        #[source]
        source: Box<ScenarioOrParam>,
    },
    #[error("{}: case {case} has {count} variants ({what}); a sweep case runs one: put {hint} in the grid", file.display())]
    Variants {
        file: PathBuf,
        /// `<case_id> (<key> = <value>, ...)`
        case: String,
        count: usize,
        what: String,
        hint: String,
    },

    #[error("--shard {value}: expected I/N with 1 <= I <= N (1-based, e.g. 2/4){from_env}")]
    Shard { value: String, from_env: String },
    #[error("{}: cannot write", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: cannot read", path.display())]
    ReadOutput {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a sweep record: {message}", path.display())]
    Record { path: PathBuf, message: String },
    #[error("{}: holds another sweep ({found}); this one is {expected}: give another --out or remove the folder", dir.display())]
    OtherSweep {
        dir: PathBuf,
        found: String,
        expected: String,
    },
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error("cannot serialise the sweep's records")]
    Json(#[from] serde_json::Error),
    #[error("interrupted{}: {complete} of {total} cases of this shard are complete; the same command resumes (the interrupted cases run again)", signal.map(|s| format!(" by {s}")).unwrap_or_default())]
    Interrupted {
        signal: Option<&'static str>,
        complete: usize,
        total: usize,
    },
    /// another sweep or merge is writing into the folder
    #[error("{}: in use by process {holder}; if that process is gone, remove {}", dir.display(), dir.join(".lock").display())]
    Locked { dir: PathBuf, holder: String },
    #[error("merge: no folders given")]
    NothingToMerge,
    #[error("merge: case {case_id} ({values}) is missing: not complete in any of {dirs}{detail}")]
    Missing {
        case_id: String,
        values: String,
        dirs: String,
        detail: String,
    },
    #[error("merge: case {case_id} ({values}) is in more than one folder: {dirs}")]
    Duplicate {
        case_id: String,
        values: String,
        dirs: String,
    },
    #[error("slurm: {message}")]
    Slurm { message: String },
    /// an argument of the sweep or merge command that cannot be used (`merge --out` onto a shard's folder)
    #[error("{message}")]
    Argument { message: String },
    #[error("cannot start the sweep's worker threads: {message}")]
    Threads { message: String },
}

/// The scenario's error or the vehicle parameters' (a grid value is checked by whichever it belongs to).
#[derive(Debug, thiserror::Error)]
pub enum ScenarioOrParam {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Param(#[from] ParamError),
}

/// What every case of a sweep computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Analysis {
    /// a time simulation (`threepiece run`): the run's summary
    Run,
    /// the linear critical speed on straight track (`threepiece critical-speed`)
    CriticalSpeed,
    /// the nonlinear critical speed by simulation (`threepiece critical-speed --method nonlinear`)
    CriticalSpeedNonlinear,
}

impl Analysis {
    pub fn name(self) -> &'static str {
        match self {
            Analysis::Run => "run",
            Analysis::CriticalSpeed => "critical-speed",
            Analysis::CriticalSpeedNonlinear => "critical-speed-nonlinear",
        }
    }
}

/// `[settings]`: the linear analysis' search (grid step, bisection tolerance) and element states, with the command
/// line's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    #[serde(default = "default_v_step")]
    pub v_step_m_s: f64,
    #[serde(default = "default_tol")]
    pub tol_m_s: f64,
    #[serde(default = "stuck")]
    pub adapters: ElementState,
    #[serde(default = "stuck")]
    pub wedges: ElementState,
    #[serde(default = "stuck")]
    pub bearings: ElementState,
    #[serde(default = "default_sliding_velocity")]
    pub sliding_velocity_m_s: f64,
}

fn stuck() -> ElementState {
    ElementState::Stuck
}
fn default_sliding_velocity() -> f64 {
    LinearSettings::default().sliding_velocity_m_s
}

impl Settings {
    /// The linear model's choice of element states.
    pub fn linear(&self) -> crate::study::linear::LinearChoice {
        crate::study::linear::LinearChoice {
            settings: LinearSettings {
                adapters: self.adapters,
                wedges: self.wedges,
                bearings: self.bearings,
                sliding_velocity_m_s: self.sliding_velocity_m_s,
            },
            ..Default::default()
        }
    }
}

fn default_v_step() -> f64 {
    1.0
}
fn default_tol() -> f64 {
    0.01
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            v_step_m_s: default_v_step(),
            tol_m_s: default_tol(),
            adapters: stuck(),
            wedges: stuck(),
            bearings: stuck(),
            sliding_velocity_m_s: default_sliding_velocity(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    base: String,
    analysis: Analysis,
    settings: Option<Settings>,
    grid: toml::Table,
}

/// One grid value as it appears in the results: a number, or the TOML text of anything else (`[0.4, 0.3]`,
/// `"empty"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Cell {
    Num(f64),
    Text(String),
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Cell::Num(x) => write!(f, "{x}"),
            Cell::Text(t) => f.write_str(t),
        }
    }
}

/// One case: its values, one per grid key, in the sweep's key order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    pub case_id: String,
    /// position in the enumeration (0-based): the order of the results table and what shards split
    pub index: usize,
    pub values: Vec<Cell>,
}

/// A sweep, read and checked.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub file: PathBuf,
    /// the base as written (a built-in case's name or a path)
    pub base: String,
    pub analysis: Analysis,
    pub settings: Settings,
    /// grid keys, in the order of the table's columns (sorted)
    pub keys: Vec<String>,
    /// each key's values as given
    values: Vec<Vec<toml::Value>>,
    /// whether every value of a key is a number (a numeric column)
    pub numeric: Vec<bool>,
    base_text: String,
    base_file: PathBuf,
    base_dir: PathBuf,
    /// identifies the sweep's meaning: base text, analysis, settings and grid keys (not the values, so a grid
    /// extended with more values reuses the cases already run)
    pub fingerprint: String,
    pub cases: Vec<Case>,
    /// per case (by index), [`inputs_hash`] of its scenario as read
    inputs: Vec<String>,
}

/// The most cases a sweep may have (each is built and checked when the file is read).
pub const MAX_CASES: usize = 100_000;

/// FNV-1a (64 bit): a short stable identifier (not a security hash).
pub(crate) fn fnv64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// A canonical text of a value for the case id: numbers as f64 (so `20` and `20.0` are the same case).
fn canonical(v: &toml::Value) -> String {
    match v {
        toml::Value::Integer(i) => format!("{:?}", *i as f64),
        toml::Value::Float(x) => format!("{x:?}"),
        toml::Value::String(s) => format!("{s:?}"),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Datetime(d) => d.to_string(),
        toml::Value::Array(a) => format!(
            "[{}]",
            a.iter().map(canonical).collect::<Vec<_>>().join(",")
        ),
        toml::Value::Table(t) => format!(
            "{{{}}}",
            t.iter()
                .map(|(k, v)| format!("{k}={}", canonical(v)))
                .collect::<Vec<_>>()
                .join(",")
        ),
    }
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(x) => Some(*x),
        _ => None,
    }
}

/// A value's text in messages and text columns: a number as a number, a string as itself, anything else in TOML's
/// inline form (`[0.4, 0.3]`).
fn shown(v: &toml::Value) -> String {
    match (number(v), v) {
        (Some(x), _) => x.to_string(),
        (None, toml::Value::String(s)) => s.clone(),
        (None, v) => v.to_string(),
    }
}

/// The case id of these (key, value) pairs: 16 hex digits of FNV-1a over the pairs sorted by key.
pub fn case_id(pairs: &[(&str, &toml::Value)]) -> String {
    let mut p: Vec<_> = pairs.to_vec();
    p.sort_by(|a, b| a.0.cmp(b.0));
    let text: String = p
        .iter()
        .map(|(k, v)| format!("{k}={}\n", canonical(v)))
        .collect();
    format!("{:016x}", fnv64(text.as_bytes()))
}

/// One segment of a scenario key's path: a table key, optionally indexed into an array of tables (`track[1]`).
fn segments(key: &str) -> Option<Vec<(String, Option<usize>)>> {
    key.split('.')
        .map(|seg| match seg.split_once('[') {
            None if !seg.is_empty() => Some((seg.to_string(), None)),
            None => None,
            Some((name, rest)) => {
                let idx = rest.strip_suffix(']')?.parse().ok()?;
                (!name.is_empty()).then(|| (name.to_string(), Some(idx)))
            }
        })
        .collect()
}

/// Sets `key` (a dotted path with optional indices) to `value` in `root`, creating tables on the way.
fn set_path(root: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let segs = segments(key).ok_or_else(|| {
        "expected a dotted path of TOML keys, e.g. `friction.wheel_rail` or `track[1].radius_m`"
            .to_string()
    })?;
    let mut table = root;
    for (k, (name, idx)) in segs.iter().enumerate() {
        let last = k + 1 == segs.len();
        match (idx, last) {
            (None, true) => {
                table.insert(name.clone(), value);
                return Ok(());
            }
            (None, false) => {
                let entry = table
                    .entry(name.clone())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                table = entry
                    .as_table_mut()
                    .ok_or_else(|| format!("`{name}` of the base is not a table"))?;
            }
            (Some(i), _) => {
                let arr = table
                    .get_mut(name)
                    .and_then(|v| v.as_array_mut())
                    .ok_or_else(|| format!("the base has no list `{name}` to index"))?;
                let len = arr.len();
                let item = arr.get_mut(*i).ok_or_else(|| {
                    format!(
                        "`{name}` of the base has {len} entries (indices 0 to {})",
                        len.max(1) - 1
                    )
                })?;
                if last {
                    *item = value;
                    return Ok(());
                }
                table = item
                    .as_table_mut()
                    .ok_or_else(|| format!("`{name}[{i}]` of the base is not a table"))?;
            }
        }
    }
    Ok(())
}

impl Sweep {
    /// Reads and checks a sweep file.
    pub fn load(file: &Path) -> Result<Sweep, SweepError> {
        let text = std::fs::read_to_string(file).map_err(|source| SweepError::Read {
            file: file.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, file)
    }

    /// Reads and checks a sweep file's text; `file` names it in messages and anchors a relative base path.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Sweep, SweepError> {
        let raw: RawSweep = crate::params::deserialize(text).map_err(|f| match f.field {
            None => SweepError::Syntax {
                file: file.to_path_buf(),
                message: f.message,
            },
            Some(field) => SweepError::Field {
                file: file.to_path_buf(),
                field: crate::params::TomlFailure::shown(field),
                message: f.message,
            },
        })?;
        let dir = file.parent().unwrap_or(Path::new("."));
        let crate::scenario::Source {
            text: base_text,
            file: base_file,
            base: base_dir,
        } = crate::scenario::Source::find(&raw.base, dir).map_err(|e| SweepError::Base {
            file: file.to_path_buf(),
            base: raw.base.clone(),
            source: Box::new(e),
        })?;
        if raw.settings.is_some() && raw.analysis != Analysis::CriticalSpeed {
            return Err(SweepError::Field {
                file: file.to_path_buf(),
                field: "settings".into(),
                message: format!(
                    "is for the linear analysis (critical-speed) only; {} does not use it (its search is the \
                     scenario's [stability], e.g. grid key stability.v_step_m_s)",
                    raw.analysis.name()
                ),
            });
        }
        let settings = raw.settings.unwrap_or_default();
        for (field, v) in [
            ("settings.v_step_m_s", settings.v_step_m_s),
            ("settings.tol_m_s", settings.tol_m_s),
            (
                "settings.sliding_velocity_m_s",
                settings.sliding_velocity_m_s,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SweepError::Field {
                    file: file.to_path_buf(),
                    field: field.into(),
                    message: format!("{v}: expected a finite speed greater than zero (m/s)"),
                });
            }
        }
        if raw.grid.is_empty() {
            return Err(SweepError::Field {
                file: file.to_path_buf(),
                field: "grid".into(),
                message: "is empty: expected at least one key with a list of values".into(),
            });
        }
        let mut keys = Vec::new();
        let mut values = Vec::new();
        for (k, v) in &raw.grid {
            if k.starts_with("integrator.") && raw.analysis == Analysis::CriticalSpeed {
                return Err(SweepError::Key {
                    file: file.to_path_buf(),
                    key: k.clone(),
                    expected: "is the integrator's, which the linear analysis (critical-speed) does not use: \
                               expected analysis = \"run\" or \"critical-speed-nonlinear\""
                        .into(),
                });
            }
            let list = match v {
                toml::Value::Array(a) if !a.is_empty() => a.clone(),
                toml::Value::Array(_) => {
                    return Err(SweepError::Key {
                        file: file.to_path_buf(),
                        key: k.clone(),
                        expected: "is an empty list: expected at least one value".into(),
                    })
                }
                other => {
                    return Err(SweepError::Key {
                        file: file.to_path_buf(),
                        key: k.clone(),
                        expected: format!(
                            "is {}: expected a list of values, e.g. [{}]",
                            other.type_str(),
                            shown(other)
                        ),
                    })
                }
            };
            keys.push(k.clone());
            values.push(list);
        }
        // the number of cases, bounded before anything is enumerated
        let total = values
            .iter()
            .try_fold(1usize, |n, l| n.checked_mul(l.len()))
            .filter(|&n| n <= MAX_CASES);
        if total.is_none() {
            return Err(SweepError::Field {
                file: file.to_path_buf(),
                field: "grid".into(),
                message: format!(
                    "{} lists of {} values make more than {MAX_CASES} cases: split the sweep",
                    values.len(),
                    values
                        .iter()
                        .map(|l| l.len().to_string())
                        .collect::<Vec<_>>()
                        .join(" x ")
                ),
            });
        }
        let numeric = values
            .iter()
            .map(|l| l.iter().all(|v| number(v).is_some()))
            .collect();
        let fp_text = format!(
            "threepiece {}\n{}\n{base_text}\n{:?}\n{}",
            env!("CARGO_PKG_VERSION"),
            raw.analysis.name(),
            settings,
            keys.join("\n")
        );
        let mut sweep = Sweep {
            file: file.to_path_buf(),
            base: raw.base,
            analysis: raw.analysis,
            settings,
            keys,
            values,
            numeric,
            base_text,
            base_file,
            base_dir,
            fingerprint: format!("{:016x}", fnv64(fp_text.as_bytes())),
            cases: Vec::new(),
            inputs: Vec::new(),
        };
        // the base alone, then every value alone (an error names its key), then every case
        sweep.scenario_with(&[]).map_err(|e| SweepError::Base {
            file: file.to_path_buf(),
            base: sweep.base.clone(),
            source: Box::new(match *e {
                ScenarioOrParam::Scenario(s) => s,
                ScenarioOrParam::Param(p) => p.into(),
            }),
        })?;
        for (k, key) in sweep.keys.iter().enumerate() {
            sweep.check_key(key, &sweep.values[k])?;
            for v in &sweep.values[k] {
                sweep
                    .scenario_with(&[(key.as_str(), v)])
                    .map_err(|source| SweepError::Value {
                        file: file.to_path_buf(),
                        key: key.clone(),
                        value: shown(v),
                        source,
                    })?;
            }
        }
        sweep.cases = sweep.enumerate();
        let mut seen = std::collections::HashMap::new();
        for c in &sweep.cases {
            if let Some(other) = seen.insert(c.case_id.clone(), c.index) {
                return Err(SweepError::Key {
                    file: file.to_path_buf(),
                    key: sweep.keys.join(", "),
                    expected: format!(
                        "cases {} and {} have the same values ({}): a value is repeated in a list",
                        other + 1,
                        c.index + 1,
                        sweep.describe(c)
                    ),
                });
            }
        }
        for k in 0..sweep.cases.len() {
            let c = &sweep.cases[k];
            let sc = sweep.scenario(c)?;
            sweep.check_variants(c, &sc)?;
            sweep.check_search(c, &sc)?;
            let h = inputs_hash(&sc, sweep.analysis != Analysis::CriticalSpeed);
            sweep.inputs.push(h);
        }
        Ok(sweep)
    }

    /// The checks of a key that need no scenario: a vehicle parameter's name and that its values are numbers.
    fn check_key(&self, key: &str, values: &[toml::Value]) -> Result<(), SweepError> {
        let err = |expected: String| SweepError::Key {
            file: self.file.clone(),
            key: key.to_string(),
            expected,
        };
        if self.analysis == Analysis::CriticalSpeed
            && matches!(key, "stability.v_step_m_s" | "stability.tolerance_m_s")
        {
            return Err(err(
                "the linear analysis takes its grid step and tolerance from [settings] (v_step_m_s, tol_m_s), \
                 not from the scenario's [stability]"
                    .into(),
            ));
        }
        if let Some(name) = key.strip_prefix("params.") {
            let infos = &threepiece_generated::wagon::PARAMS;
            if !infos.iter().any(|i| i.name == name) {
                let section = name.split('.').next().unwrap_or("");
                let near: Vec<&str> = infos
                    .iter()
                    .filter(|i| i.name.starts_with(&format!("{section}.")))
                    .map(|i| i.name)
                    .collect();
                return Err(err(format!(
                    "`{name}` is not a vehicle parameter ({})",
                    if near.is_empty() {
                        format!("sections: {}", section_names().join(", "))
                    } else {
                        format!("section {section} has {}", near.join(", "))
                    }
                )));
            }
            if let Some(v) = values.iter().find(|v| number(v).is_none()) {
                return Err(err(format!(
                    "value {} is {}: expected a number",
                    shown(v),
                    v.type_str()
                )));
            }
        } else if segments(key).is_none() {
            return Err(err(
                "expected `params.<section>.<name>` or a scenario key by its dotted path, e.g. `speed_m_s`, \
                 `friction.wheel_rail`, `track[1].radius_m`"
                    .into(),
            ));
        }
        Ok(())
    }

    fn enumerate(&self) -> Vec<Case> {
        let total: usize = self.values.iter().map(|v| v.len()).product();
        (0..total)
            .map(|index| {
                let pairs = self.values_at(index);
                Case {
                    case_id: case_id(&pairs),
                    index,
                    values: pairs
                        .iter()
                        .zip(&self.numeric)
                        .map(|((_, v), &num)| match (num, number(v)) {
                            (true, Some(x)) => Cell::Num(x),
                            _ => Cell::Text(shown(v)),
                        })
                        .collect(),
                }
            })
            .collect()
    }

    /// `key = value, ...` of a case, for messages.
    pub fn describe(&self, case: &Case) -> String {
        describe(&self.keys, &case.values)
    }

    /// The (key, value) pairs of the case at enumeration position `index`: the last key varies fastest.
    fn values_at(&self, index: usize) -> Vec<(&str, &toml::Value)> {
        let mut pick = vec![0; self.keys.len()];
        let mut rest = index;
        for k in (0..self.keys.len()).rev() {
            pick[k] = rest % self.values[k].len();
            rest /= self.values[k].len();
        }
        self.keys
            .iter()
            .enumerate()
            .map(|(k, key)| (key.as_str(), &self.values[k][pick[k]]))
            .collect()
    }

    /// The hash of what `case` computes from, beyond the sweep's fingerprint (see [`inputs_hash`]), taken when the
    /// sweep was read.
    pub fn inputs_hash(&self, case: &Case) -> &str {
        &self.inputs[case.index]
    }

    /// The scenario of a case: the base with the case's values.
    pub fn scenario(&self, case: &Case) -> Result<Scenario, SweepError> {
        self.scenario_with(&self.values_at(case.index))
            .map_err(|source| SweepError::Case {
                file: self.file.clone(),
                case_id: case.case_id.clone(),
                values: self.describe(case),
                source,
            })
    }

    fn scenario_with(
        &self,
        pairs: &[(&str, &toml::Value)],
    ) -> Result<Scenario, Box<ScenarioOrParam>> {
        let mut root: toml::Table = self.base_text.parse().map_err(|e: toml::de::Error| {
            ScenarioOrParam::from(ScenarioError::Syntax {
                file: self.base_file.clone(),
                message: e.to_string(),
            })
        })?;
        let mut params = Vec::new();
        for &(key, value) in pairs {
            if let Some(name) = key.strip_prefix("params.") {
                params.push((name, value));
                continue;
            }
            let mut value = value.clone();
            if key == "friction.adapter" {
                if let toml::Value::Array(a) = &value {
                    if a.iter().all(|x| number(x).is_some()) {
                        value = toml::Value::Array(vec![value.clone()]);
                    }
                }
            }
            if key == "speed_m_s" && !pairs.iter().any(|p| p.0 == "speeds_m_s") {
                root.remove("speeds_m_s");
            }
            set_path(&mut root, key, value).map_err(|message| {
                ScenarioOrParam::from(ScenarioError::Field {
                    file: self.base_file.clone(),
                    field: key.to_string(),
                    message,
                })
            })?;
        }
        let text = toml::to_string(&root).map_err(|e| {
            ScenarioOrParam::from(ScenarioError::Syntax {
                file: self.base_file.clone(),
                message: e.to_string(),
            })
        })?;
        let mut sc =
            Scenario::from_toml_str(&text, &self.base_file, &self.base_dir).map_err(|e| {
                // the text read is the base rewritten with the grid's values: its line and column are not the base
                // file's, so only toml's bare message (the last line) is kept
                ScenarioOrParam::from(match e {
                    ScenarioError::Field {
                        file,
                        field,
                        message,
                    } => ScenarioError::Field {
                        file,
                        field,
                        message: message
                            .lines()
                            .rev()
                            .find(|l| !l.trim().is_empty())
                            .unwrap_or_default()
                            .to_string(),
                    },
                    e => e,
                })
            })?;
        for (name, v) in params {
            // numbers were checked by check_key
            let x = number(v).unwrap_or(f64::NAN);
            sc.params.set(name, x).map_err(ScenarioOrParam::from)?;
        }
        Ok(sc)
    }

    /// The speed search of a critical-speed case: the range (from `MIN_SPEED` to 200 m/s) and a step and tolerance
    /// that give at most 100000 grid points and a bisection that ends (at least 1e-9 m/s), as the command line's.
    fn check_search(&self, case: &Case, sc: &Scenario) -> Result<(), SweepError> {
        let st = &sc.stability;
        let (step, tol, names) = match self.analysis {
            Analysis::Run => return Ok(()),
            Analysis::CriticalSpeed => (
                self.settings.v_step_m_s,
                self.settings.tol_m_s,
                ("settings.v_step_m_s", "settings.tol_m_s"),
            ),
            Analysis::CriticalSpeedNonlinear => (
                st.v_step,
                st.tolerance,
                ("stability.v_step_m_s", "stability.tolerance_m_s"),
            ),
        };
        use crate::stability::{
            grid_step_ok, speed_range_ok, tolerance_ok, MAX_GRID_SPEEDS, MAX_SPEED, MIN_SPEED,
            MIN_TOLERANCE,
        };
        let span = st.v_max - st.v_min;
        let problem = if !speed_range_ok(st.v_min, st.v_max) {
            Some(format!(
                "stability.v_min_m_s {} / v_max_m_s {}: expected {MIN_SPEED} <= v_min < v_max <= {MAX_SPEED} m/s",
                st.v_min, st.v_max
            ))
        } else if !grid_step_ok(span, step) {
            Some(format!(
                "{} {step}: more than {MAX_GRID_SPEEDS} speeds over the range",
                names.0
            ))
        } else if !tolerance_ok(span, tol) {
            Some(format!(
                "{} {tol}: expected at least {MIN_TOLERANCE:e} m/s",
                names.1
            ))
        } else {
            None
        };
        match problem {
            None => Ok(()),
            Some(expected) => Err(SweepError::Key {
                file: self.file.clone(),
                key: format!("case {} ({})", case.case_id, self.describe(case)),
                expected,
            }),
        }
    }

    /// A sweep case is one variant: one adapter friction pair (and for a run, one speed).
    fn check_variants(&self, case: &Case, sc: &Scenario) -> Result<(), SweepError> {
        let pairs = sc.adapter_pairs.len();
        let speeds = if self.analysis == Analysis::Run {
            sc.speeds.len()
        } else {
            1
        };
        if pairs * speeds == 1 {
            return Ok(());
        }
        let mut what = Vec::new();
        let mut hint = Vec::new();
        if pairs > 1 {
            what.push(format!("{pairs} adapter friction pairs"));
            hint.push("`friction.adapter`");
        }
        if speeds > 1 {
            what.push(format!("{speeds} speeds in `speeds_m_s`"));
            hint.push("`speed_m_s`");
        }
        Err(SweepError::Variants {
            file: self.file.clone(),
            case: format!("{} ({})", case.case_id, self.describe(case)),
            count: pairs * speeds,
            what: what.join(" x "),
            hint: hint.join(" and "),
        })
    }
}

/// A hash of what a case computes from, beyond the sweep's fingerprint: the scenario as read, with the contents of
/// the files it names (vehicle and friction parameters, a measured irregularity). A record made from other inputs (a
/// parameter file edited since) is run again. Paths are left out, so a moved folder is the same case.
fn inputs_hash(sc: &Scenario, integrates: bool) -> String {
    let text = format!(
        "{:?}|{:?}|{:?}|{}|{}|{}|{}|{:?}|{:?}|{}|{:?}|{:?}|{:?}",
        sc.params.values,
        sc.friction,
        sc.adapter_pairs,
        sc.wheel_rail_mu,
        sc.speed,
        sc.distance,
        sc.output_interval,
        sc.track,
        sc.irregularities,
        sc.rtol,
        sc.speeds,
        sc.stability,
        sc.contact,
    );
    // only when set, so that the hashes of the records made before the option existed stay valid
    let text = if sc.lock_modes {
        text + "|lock_modes"
    } else {
        text
    };
    // likewise the integrator of an analysis that integrates, when it is not ROS2 (the default before the fourteenth
    // session: a record made with it then has no integrator in its hash, so that records made today with another
    // integrator are not reused; the linear analysis integrates nothing, and its records stay valid)
    let text = if integrates && sc.method() != crate::integrate::Method::Ros2 {
        format!("{text}|method={}", sc.method().name())
    } else {
        text
    };
    format!("{:016x}", fnv64(text.as_bytes()))
}

/// `key = value, ...`.
pub fn describe(keys: &[String], values: &[Cell]) -> String {
    keys.iter()
        .zip(values)
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn section_names() -> Vec<&'static str> {
    let mut s: Vec<&str> = threepiece_generated::wagon::PARAMS
        .iter()
        .filter_map(|i| i.name.split('.').next())
        .collect();
    s.dedup();
    s
}

/// Which cases a process runs: shard `index` of `count` (1-based, as cargo-nextest's partitions) takes the cases
/// whose enumeration index `k` has `k mod count == index - 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// `I/N`.
    pub fn parse(text: &str) -> Result<Shard, SweepError> {
        Self::parse_from(text, "")
    }

    fn parse_from(text: &str, from_env: &str) -> Result<Shard, SweepError> {
        let bad = || SweepError::Shard {
            value: text.to_string(),
            from_env: from_env.to_string(),
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// From Slurm's job array variables, when set: task `SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1` of
    /// `SLURM_ARRAY_TASK_COUNT`. None outside a job array.
    pub fn from_env() -> Result<Option<Shard>, SweepError> {
        let get = |k: &str| std::env::var(k).ok();
        let (Some(id), Some(count)) = (get("SLURM_ARRAY_TASK_ID"), get("SLURM_ARRAY_TASK_COUNT"))
        else {
            return Ok(None);
        };
        let min = get("SLURM_ARRAY_TASK_MIN").unwrap_or_else(|| "1".into());
        let from_env = format!(
            " (from SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_MIN={min}, SLURM_ARRAY_TASK_COUNT={count})"
        );
        let parse = |s: &str| s.trim().parse::<i64>().ok();
        let text = match (parse(&id), parse(&min)) {
            (Some(i), Some(m)) => format!("{}/{count}", i - m + 1),
            _ => format!("{id}/{count}"),
        };
        Self::parse_from(&text, &from_env).map(Some)
    }

    pub fn contains(&self, case: &Case) -> bool {
        case.index % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_with_indices_are_set_in_place() {
        let mut t: toml::Table =
            "[[track]]\ntype = \"straight\"\n[[track]]\ntype = \"curve\"\nradius_m = 500.0\n"
                .parse()
                .unwrap();
        set_path(&mut t, "track[1].radius_m", toml::Value::Float(800.0)).unwrap();
        set_path(&mut t, "friction.wheel_rail", toml::Value::Float(0.2)).unwrap();
        assert_eq!(t["track"][1]["radius_m"].as_float(), Some(800.0));
        assert_eq!(t["friction"]["wheel_rail"].as_float(), Some(0.2));
        assert!(set_path(&mut t, "track[2].radius_m", toml::Value::Float(1.0)).is_err());
        assert!(segments("a..b").is_none() && segments("a[x]").is_none());
    }

    #[test]
    fn case_ids_depend_on_the_values_not_on_their_order_or_spelling() {
        let (a, b) = (toml::Value::Integer(20), toml::Value::Float(20.0));
        let c = toml::Value::Float(0.3);
        assert_eq!(
            case_id(&[("v", &a), ("mu", &c)]),
            case_id(&[("mu", &c), ("v", &b)])
        );
        assert_ne!(case_id(&[("v", &a)]), case_id(&[("v", &c)]));
        assert_ne!(case_id(&[("v", &a)]), case_id(&[("w", &a)]));
    }

    #[test]
    fn shards_partition_the_cases() {
        let cases: Vec<Case> = (0..10)
            .map(|index| Case {
                case_id: index.to_string(),
                index,
                values: vec![],
            })
            .collect();
        let shards: Vec<Shard> = (1..=3)
            .map(|i| Shard::parse(&format!("{i}/3")).unwrap())
            .collect();
        for c in &cases {
            assert_eq!(shards.iter().filter(|s| s.contains(c)).count(), 1);
        }
        for bad in ["0/3", "4/3", "1", "a/b", "1/0"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }
}
