//! Vehicle parameters: the TOML parameter file -> the parameter vector of the generated functions.
//!
//! A file has one table per section (`[carbody]`, `[nest]`, ...) and one key per parameter; the names, units and
//! constraints come from the model (`model/threepiece_model/params.py`, emitted into `threepiece_generated`), so
//! a new model parameter needs no runtime change. Every field must be present, none may be unknown, and every
//! value must satisfy its constraint (masses positive, stiffnesses non-negative, ...).

use std::path::{Path, PathBuf};
use threepiece_generated::{wagon as gen, Constraint, ParamInfo};

/// A parameter file that cannot be used. Every variant names the file; field errors name the field.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("{file}: cannot read the parameter file: {error}")]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error("{file}: not valid TOML: {message}")]
    Syntax { file: PathBuf, message: String },
    #[error("{file}: field `{field}` is missing ({unit}: {description})")]
    Missing {
        file: PathBuf,
        field: String,
        unit: &'static str,
        description: &'static str,
    },
    #[error("{file}: field `{field}` is not a parameter of the model (known: {known})")]
    Unknown {
        file: PathBuf,
        field: String,
        known: String,
    },
    #[error("{file}: field `{field}` must be a number in {unit}, found {found}")]
    NotANumber {
        file: PathBuf,
        field: String,
        unit: &'static str,
        found: String,
    },
    /// a value of the wrong type or a choice that is not one of the allowed values (toml's message: line,
    /// column, the line, what was found and what was expected)
    #[error("{file}: field `{field}`: {message}")]
    Field {
        file: PathBuf,
        field: String,
        message: String,
    },
    #[error("{file}: field `{field}` = {value} is not physical: expected {expected}")]
    OutOfRange {
        file: PathBuf,
        field: String,
        value: f64,
        expected: String,
    },
}

/// Built-in parameter sets, shipped in `params/` and compiled into the binary.
pub const BUILTIN: &[(&str, &str, &str)] = &[
    (
        "empty-1067",
        "params/empty_1067.toml",
        include_str!("../params/empty_1067.toml"),
    ),
    (
        "loaded",
        "params/loaded.toml",
        include_str!("../params/loaded.toml"),
    ),
    (
        "empty",
        "params/empty.toml",
        include_str!("../params/empty.toml"),
    ),
];

/// A complete, validated parameter vector for the wagon model.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Values in the order of `threepiece_generated::wagon::PARAMS`, SI units.
    pub values: Vec<f64>,
    /// Where they came from (a file path or `builtin:<name>`).
    pub source: PathBuf,
}

fn check(info: &ParamInfo, value: f64, file: &Path) -> Result<(), ParamError> {
    let bad = |expected: &str| ParamError::OutOfRange {
        file: file.to_path_buf(),
        field: info.name.to_string(),
        value,
        expected: format!("{expected} ({})", info.unit),
    };
    if !value.is_finite() {
        return Err(bad("a finite number"));
    }
    match info.constraint {
        Constraint::Positive if value <= 0.0 => Err(bad("a value greater than zero")),
        Constraint::Nonnegative if value < 0.0 => Err(bad("a value of zero or more")),
        _ => Ok(()),
    }
}

/// Reads a text file (parameters, scenario, friction); the error names the file.
pub fn read_file(path: &Path) -> Result<String, ParamError> {
    std::fs::read_to_string(path).map_err(|error| ParamError::Io {
        file: path.to_path_buf(),
        error,
    })
}

/// The dotted path (`stability.v_step_m_s`, `track[2].radius_m`) of the key or value of `text` at byte `pos`: the
/// innermost key or value whose span holds it. Empty when none does (or `text` is no TOML).
pub(crate) fn key_path_at(text: &str, pos: usize) -> String {
    use toml::de::{DeTable, DeValue};
    fn table(t: &DeTable, path: &str, pos: usize, best: &mut Option<(usize, String)>) {
        for (k, v) in t.iter() {
            let p = if path.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{path}.{}", k.get_ref())
            };
            for span in [k.span(), v.span()] {
                if span.contains(&pos) && best.as_ref().is_none_or(|b| span.len() <= b.0) {
                    *best = Some((span.len(), p.clone()));
                }
            }
            value(v.get_ref(), &p, pos, best);
        }
    }
    fn value(v: &DeValue, path: &str, pos: usize, best: &mut Option<(usize, String)>) {
        match v {
            DeValue::Table(t) => table(t, path, pos, best),
            DeValue::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    let p = format!("{path}[{i}]");
                    let span = x.span();
                    if span.contains(&pos) && best.as_ref().is_none_or(|b| span.len() < b.0) {
                        *best = Some((span.len(), p.clone()));
                    }
                    value(x.get_ref(), &p, pos, best);
                }
            }
            _ => {}
        }
    }
    let Ok(root) = DeTable::parse(text) else {
        return String::new();
    };
    let mut best = None;
    table(root.get_ref(), "", pos, &mut best);
    best.map(|b| b.1).unwrap_or_default()
}

/// Why a typed deserialisation of a TOML text failed.
pub(crate) struct TomlFailure {
    /// None for text that is no TOML at all; else the dotted path of the key at the error (empty for the top level;
    /// [`TomlFailure::shown`] names it in messages)
    pub field: Option<String>,
    /// toml's message: line, column, the line and what was expected
    pub message: String,
    /// the bare message (`unknown field ...`, `invalid type: ...`), without the place
    pub detail: String,
}

impl TomlFailure {
    /// A field path as messages name it: `(top level)` for the empty path.
    pub fn shown(field: String) -> String {
        if field.is_empty() {
            "(top level)".into()
        } else {
            field
        }
    }

    /// For an unknown key: serde's list of the keys the table takes.
    pub fn unknown_key(&self) -> Option<String> {
        self.detail.strip_prefix("unknown field ").map(|rest| {
            match rest.split_once(", expected ") {
                Some((_, known)) => known.trim_start_matches("one of ").to_string(),
                None => String::new(),
            }
        })
    }
}

/// A typed deserialisation of a TOML text (`T`, with `deny_unknown_fields` and the choices as enums).
pub(crate) fn deserialize<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, TomlFailure> {
    toml::from_str::<T>(text).map_err(|e| {
        let message = e.to_string().trim_end().to_string();
        let detail = e.message().to_string();
        if text.parse::<toml::Table>().is_err() {
            return TomlFailure {
                field: None,
                message,
                detail,
            };
        }
        let field = e
            .span()
            .map(|s| key_path_at(text, s.start))
            .unwrap_or_default();
        TomlFailure {
            field: Some(field),
            message,
            detail,
        }
    })
}

/// A parameter file as it is read: `[section]` tables of `name = number`.
type RawValues = std::collections::BTreeMap<String, std::collections::BTreeMap<String, f64>>;

/// Parses and validates a parameter file's text against a generated model's parameter list (`infos`): every
/// field known, present, a number, within its constraint; `file` names it in the errors. Values in the order of
/// `infos`, SI units.
pub fn parse_values(text: &str, file: &Path, infos: &[ParamInfo]) -> Result<Vec<f64>, ParamError> {
    let known_in = |field: &str| {
        let section = field.split('.').next().unwrap_or("");
        let mut known: Vec<&str> = infos
            .iter()
            .filter(|i| i.name.starts_with(&format!("{section}.")))
            .map(|i| i.name)
            .collect();
        if known.is_empty() {
            known = infos.iter().map(|i| i.name).collect();
        }
        known.join(", ")
    };
    let unknown = |field: String| ParamError::Unknown {
        file: file.to_path_buf(),
        known: known_in(&field),
        field,
    };
    let table: RawValues = deserialize(text).map_err(|f| match f.field {
        None => ParamError::Syntax {
            file: file.to_path_buf(),
            message: f.message,
        },
        Some(field) => match infos.iter().find(|i| i.name == field) {
            // a known parameter that is not a number
            Some(info) => ParamError::NotANumber {
                file: file.to_path_buf(),
                field,
                unit: info.unit,
                found: f.message,
            },
            // a value where a section's table belongs, or a key in no section
            None if !field.is_empty() => unknown(field),
            None => ParamError::Syntax {
                file: file.to_path_buf(),
                message: f.message,
            },
        },
    })?;
    // unknown fields first: a misspelt key then explains the "missing" one
    for (sec, t) in &table {
        if t.is_empty() && !infos.iter().any(|i| i.name.starts_with(&format!("{sec}."))) {
            return Err(unknown(sec.clone()));
        }
        for k in t.keys() {
            let field = format!("{sec}.{k}");
            if !infos.iter().any(|i| i.name == field) {
                return Err(unknown(field));
            }
        }
    }
    let mut values = Vec::with_capacity(infos.len());
    for info in infos.iter() {
        let (sec, key) = info.name.split_once('.').unwrap_or(("", info.name));
        let x = *table
            .get(sec)
            .and_then(|s| s.get(key))
            .ok_or_else(|| ParamError::Missing {
                file: file.to_path_buf(),
                field: info.name.to_string(),
                unit: info.unit,
                description: info.description,
            })?;
        check(info, x, file)?;
        values.push(x);
    }
    Ok(values)
}

impl Params {
    /// Parses a parameter file's text; `file` names it in error messages.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Params, ParamError> {
        Ok(Params {
            values: parse_values(text, file, &gen::PARAMS)?,
            source: file.to_path_buf(),
        })
    }

    /// Reads and validates a parameter file.
    pub fn load(path: &Path) -> Result<Params, ParamError> {
        let text = read_file(path)?;
        Self::from_toml_str(&text, path)
    }

    /// The built-in parameter sets' names, comma separated (for messages).
    pub fn builtin_names() -> String {
        BUILTIN.iter().map(|b| b.0).collect::<Vec<_>>().join(", ")
    }

    /// A built-in parameter set (`loaded`, `empty`), or a file path.
    pub fn builtin_or_file(name: &str) -> Result<Params, ParamError> {
        match BUILTIN.iter().find(|(n, _, _)| *n == name) {
            Some((n, _, text)) => Self::from_toml_str(text, Path::new(&format!("builtin:{n}"))),
            None => Self::load(Path::new(name)),
        }
    }

    /// The loaded hopper wagon of the paper (built in).
    pub fn loaded() -> Params {
        Self::builtin_or_file("loaded").expect("the built-in loaded parameter set is valid")
    }

    /// The empty hopper wagon of the paper (built in).
    pub fn empty() -> Params {
        Self::builtin_or_file("empty").expect("the built-in empty parameter set is valid")
    }

    fn index(&self, name: &str) -> Option<usize> {
        gen::PARAMS.iter().position(|i| i.name == name)
    }

    /// The value of parameter `name` (`section.key`), or None for an unknown name.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.index(name).map(|i| self.values[i])
    }

    /// Sets parameter `name`, checking its constraint.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let i = self.index(name).ok_or_else(|| ParamError::Unknown {
            file: self.source.clone(),
            field: name.to_string(),
            known: gen::PARAMS
                .iter()
                .map(|i| i.name)
                .collect::<Vec<_>>()
                .join(", "),
        })?;
        check(&gen::PARAMS[i], value, &self.source)?;
        self.values[i] = value;
        Ok(())
    }

    /// Total mass of the wagon (kg): car body, 2 bolsters, 4 side frames, 4 wheelsets.
    pub fn total_mass(&self) -> f64 {
        use crate::layout::param;
        let g = |i: usize| self.values[i];
        g(param::CARBODY_MASS)
            + 2.0 * g(param::BOLSTER_MASS)
            + 4.0 * g(param::SIDEFRAME_MASS)
            + 4.0 * g(param::WHEELSET_MASS)
    }
}
