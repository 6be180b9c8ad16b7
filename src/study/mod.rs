//! The studies the command line runs, as library functions: each takes typed inputs, returns a typed report
//! (`serde::Serialize`) and knows how to write it. The command line (`src/main.rs`) parses arguments and
//! dispatches; nothing here prints.
//!
//! - [`contact`]: the contact table of a profile pair with its plots, the equivalent conicity curve;
//! - [`linear`]: eigenvalues and the linear critical speed, on straight track or about a steady curving state;
//! - [`nonlinear`]: the nonlinear critical speed by simulation (and the ramp-down procedure);
//! - [`parameter`]: the nonlinear critical speed over a grid of adapter friction pairs and vehicles;
//! - [`run`]: time simulations of a case's variants (friction pairs, speeds) with their outputs;
//! - [`truck`]: the virtual rig tests (warp, rotation) with their outputs.

pub mod contact;
pub mod linear;
pub mod nonlinear;
pub mod parameter;
pub mod run;
pub mod sensitivity;
pub mod truck;

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    #[error(transparent)]
    Params(#[from] crate::params::ParamError),
    #[error(transparent)]
    Table(#[from] crate::contact::table::TableError),
    #[error(transparent)]
    Stability(#[from] crate::stability::StabilityError),
    #[error(transparent)]
    Run(#[from] Box<crate::simulate::RunError>),
    #[error(transparent)]
    TruckTest(#[from] crate::trucktest::TruckTestError),
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error("cannot serialise the report")]
    Json(#[from] serde_json::Error),
    #[error("{}: cannot write", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// an input of the study out of its range (named as on the command line)
    #[error("{name} {value}: expected {expected}")]
    Argument {
        name: &'static str,
        value: String,
        expected: String,
    },
    /// a signal asked the program to stop ([`crate::interrupt`]) before the study was complete
    #[error("case {case}: interrupted{} before the study was complete", signal.map(|s| format!(" by {s}")).unwrap_or_default())]
    Interrupted {
        case: String,
        signal: Option<&'static str>,
    },
    /// a study that computed part of its results: they are written, the error says where
    #[error("case {case}: outputs so far are in {}", out.display())]
    Partial {
        case: String,
        out: PathBuf,
        #[source]
        source: Box<crate::simulate::RunError>,
    },
}

impl From<crate::simulate::RunError> for StudyError {
    fn from(e: crate::simulate::RunError) -> Self {
        StudyError::Run(Box::new(e))
    }
}

/// `Err(Interrupted)` once a signal asked the program to stop.
pub(crate) fn check_interrupt(case: &str) -> Result<(), StudyError> {
    if crate::interrupt::requested() {
        Err(StudyError::Interrupted {
            case: case.to_string(),
            signal: crate::interrupt::signal_name(),
        })
    } else {
        Ok(())
    }
}

/// Creates `dir` (and its parents).
pub(crate) fn create_dir(dir: &Path) -> Result<(), StudyError> {
    std::fs::create_dir_all(dir).map_err(|source| StudyError::Io {
        path: dir.to_path_buf(),
        source,
    })
}

/// Writes `text` to `path` atomically (a temporary file, then a rename).
pub(crate) fn write_text(path: &Path, text: &str) -> Result<(), StudyError> {
    crate::output::write_atomic(path, text).map_err(|source| StudyError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `value` as pretty JSON to `path` atomically.
pub(crate) fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), StudyError> {
    write_text(path, &serde_json::to_string_pretty(value)?)
}

/// `Some(v)` as `v m/s` with two decimals, None as `none up to V_MAX m/s`: how logs name a critical speed.
pub fn speed_or_none(v: Option<f64>, v_max: f64) -> String {
    v.map(|v| format!("{v:.2} m/s"))
        .unwrap_or_else(|| format!("none up to {v_max} m/s"))
}
