//! The results table of a sweep: one row per case, `case_id`, one column per grid key (named by the key), `status`
//! and `error`, then the analysis' figures. Written as CSV (RFC 4180 quoting) and Parquet (numbers as optional
//! doubles, text as optional UTF-8 strings: an empty cell is null), each through a temporary file and a rename.

use super::{Analysis, Case, Cell, SweepError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How a case ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// computed; its figures are in the record
    Ok,
    /// refused or failed (numerically, or an input the analysis refused); the error says why. Not run again.
    Failed,
    /// stopped by a signal before it finished; a resumed sweep runs it again
    Interrupted,
    /// not run yet (in a table of a shard that was interrupted)
    Pending,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Failed => "failed",
            Status::Interrupted => "interrupted",
            Status::Pending => "pending",
        }
    }

    /// Complete: a resumed sweep does not run it again, and merge counts it.
    pub fn complete(self) -> bool {
        matches!(self, Status::Ok | Status::Failed)
    }
}

/// `cases/<case_id>/case.json`: how a case ended and its figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    pub case_id: String,
    pub fingerprint: String,
    /// [`super::Sweep::inputs_hash`] of the case when it ran
    #[serde(default)]
    pub inputs: String,
    pub status: Status,
    pub error: Option<String>,
    /// the analysis' figures by column name (see [`figure_columns`]); null where there is none (no critical speed
    /// in the range)
    pub figures: serde_json::Map<String, serde_json::Value>,
    /// wall time of the case (s): in the record, not in the table (the table is the same however it was run)
    pub wall_time_s: f64,
}

/// A figure column's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Num,
    Text,
}

/// The figure columns of an analysis, in table order.
pub fn figure_columns(a: Analysis) -> &'static [(&'static str, Kind)] {
    use Kind::*;
    match a {
        Analysis::CriticalSpeed => &[
            ("critical_speed_m_s", Num),
            ("mode_label", Text),
            ("mode_freq_hz", Num),
        ],
        Analysis::CriticalSpeedNonlinear => &[
            ("critical_speed_m_s", Num),
            ("highest_stable_m_s", Num),
            ("mode_label", Text),
            ("simulations", Num),
        ],
        // the run summary's scalar fields but the wall time
        Analysis::Run => &[
            ("adapter_mu_static", Num),
            ("adapter_mu_kinetic", Num),
            ("speed_m_s", Num),
            ("distance_m", Num),
            ("steps", Num),
            ("rejected_steps", Num),
            ("rhs_evaluations", Num),
            ("jacobian_evaluations", Num),
            ("factorisations", Num),
            ("max_carbody_lat_acc_m_s2", Num),
            ("mean_wheelset_1_y_m", Num),
        ],
    }
}

/// A column of the table.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    Num(Vec<Option<f64>>),
    Text(Vec<Option<String>>),
}

/// The table: named columns of equal length.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub names: Vec<String>,
    pub columns: Vec<Column>,
}

impl Table {
    /// The table of `cases` (in their order) with their records (None: pending).
    pub fn new(
        analysis: Analysis,
        keys: &[String],
        numeric: &[bool],
        rows: &[(&Case, Option<&CaseRecord>)],
    ) -> Table {
        let mut names = vec!["case_id".to_string()];
        let mut columns = vec![Column::Text(
            rows.iter().map(|(c, _)| Some(c.case_id.clone())).collect(),
        )];
        for (k, key) in keys.iter().enumerate() {
            names.push(key.clone());
            let cells = rows.iter().map(|(c, _)| c.values.get(k));
            columns.push(if numeric[k] {
                Column::Num(
                    cells
                        .map(|v| match v {
                            Some(Cell::Num(x)) => Some(*x),
                            _ => None,
                        })
                        .collect(),
                )
            } else {
                Column::Text(cells.map(|v| v.map(|v| v.to_string())).collect())
            });
        }
        names.push("status".into());
        columns.push(Column::Text(
            rows.iter()
                .map(|(_, r)| Some(r.map_or(Status::Pending, |r| r.status).name().to_string()))
                .collect(),
        ));
        names.push("error".into());
        columns.push(Column::Text(
            rows.iter()
                .map(|(_, r)| r.and_then(|r| r.error.clone()))
                .collect(),
        ));
        // a figure that is also a grid key (`speed_m_s`, `distance_m` of a run) is the grid's column
        for &(name, kind) in figure_columns(analysis)
            .iter()
            .filter(|(n, _)| !keys.iter().any(|k| k == n))
        {
            names.push(name.into());
            let get = |r: Option<&CaseRecord>| r.and_then(|r| r.figures.get(name)).cloned();
            columns.push(match kind {
                Kind::Num => Column::Num(
                    rows.iter()
                        .map(|(_, r)| get(*r).and_then(|v| v.as_f64()))
                        .collect(),
                ),
                Kind::Text => Column::Text(
                    rows.iter()
                        .map(|(_, r)| get(*r).and_then(|v| v.as_str().map(str::to_string)))
                        .collect(),
                ),
            });
        }
        Table { names, columns }
    }

    pub fn rows(&self) -> usize {
        match self.columns.first() {
            Some(Column::Num(v)) => v.len(),
            Some(Column::Text(v)) => v.len(),
            None => 0,
        }
    }

    /// CSV: a header, then a row per case; numbers in Rust's shortest round-trip form, empty for none; text quoted
    /// where it holds a comma, a quote or a line break.
    pub fn to_csv(&self) -> String {
        let quote = |s: &str| {
            if s.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        };
        let mut out = self
            .names
            .iter()
            .map(|n| quote(n))
            .collect::<Vec<_>>()
            .join(",")
            + "\n";
        for i in 0..self.rows() {
            let cells: Vec<String> = self
                .columns
                .iter()
                .map(|c| match c {
                    Column::Num(v) => v[i].map(|x| x.to_string()).unwrap_or_default(),
                    Column::Text(v) => v[i].as_deref().map(quote).unwrap_or_default(),
                })
                .collect();
            out += &(cells.join(",") + "\n");
        }
        out
    }

    /// `results.csv` and `results.parquet` in `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), SweepError> {
        let csv = dir.join("results.csv");
        crate::output::write_atomic(&csv, &self.to_csv()).map_err(|source| SweepError::Write {
            path: csv.clone(),
            source,
        })?;
        self.write_parquet(&dir.join("results.parquet"))
    }

    fn write_parquet(&self, path: &Path) -> Result<(), SweepError> {
        use crate::output::ParquetColumn;
        let columns: Vec<ParquetColumn> = self
            .columns
            .iter()
            .map(|c| match c {
                Column::Num(v) => ParquetColumn::OptionalDouble(v),
                Column::Text(v) => ParquetColumn::OptionalText(v),
            })
            .collect();
        Ok(crate::output::write_parquet_columns(
            path,
            "results",
            &self.names,
            &columns,
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_what_needs_it_and_leaves_none_empty() {
        let t = Table {
            names: vec!["a".into(), "b".into()],
            columns: vec![
                Column::Num(vec![Some(1.5), None]),
                Column::Text(vec![Some("x, \"y\"".into()), None]),
            ],
        };
        assert_eq!(t.to_csv(), "a,b\n1.5,\"x, \"\"y\"\"\"\n,\n");
    }
}
