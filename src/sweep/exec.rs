//! Running a sweep (or one shard of it) into a folder:
//!
//! ```text
//! DIR/sweep.json              the manifest: the sweep's fingerprint, keys, every case of the sweep, this shard
//! DIR/cases/<case_id>/        each case's usual outputs and case.json (its status and figures), written last
//! DIR/results.csv, .parquet   one row per case of this shard (see [`super::table`])
//! DIR/results.svg, .png       critical speed over the first numeric key (critical-speed analyses)
//! ```
//!
//! A case whose `case.json` says ok or failed is complete and is not run again, so a sweep killed by a crash or a
//! time limit resumes where it stopped. A case that fails is recorded with its error; the others go on. A signal
//! (SIGTERM, SIGINT; [`crate::interrupt`]) stops the running cases, which keep what they computed and are marked
//! interrupted, and the cases not started are left for the resumed sweep.

use super::table::{figure_columns, CaseRecord, Status, Table};
use super::{Analysis, Case, Cell, Shard, Sweep, SweepError};
use crate::study;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `DIR/sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub sweep_file: PathBuf,
    pub base: String,
    pub analysis: Analysis,
    pub fingerprint: String,
    pub keys: Vec<String>,
    pub numeric: Vec<bool>,
    /// the shard this folder holds
    pub shard: Shard,
    /// every case of the sweep (all shards)
    pub cases: Vec<Case>,
}

impl Manifest {
    pub fn of(sweep: &Sweep, shard: Shard) -> Manifest {
        Manifest {
            sweep_file: sweep.file.clone(),
            base: sweep.base.clone(),
            analysis: sweep.analysis,
            fingerprint: sweep.fingerprint.clone(),
            keys: sweep.keys.clone(),
            numeric: sweep.numeric.clone(),
            shard,
            cases: sweep.cases.clone(),
        }
    }

    /// `<analysis> over <base> from <sweep file> (<fingerprint>)`, for messages.
    fn summary(&self) -> String {
        format!(
            "{} over {} from {} ({})",
            self.analysis.name(),
            self.base,
            self.sweep_file.display(),
            self.fingerprint
        )
    }

    pub fn read(dir: &Path) -> Result<Manifest, SweepError> {
        let path = dir.join("sweep.json");
        let m: Manifest = read_json(&path)?;
        // what the table and the plot index by
        let n = m.keys.len();
        let mut ids = std::collections::HashSet::new();
        let consistent = m.numeric.len() == n
            && m.shard.index >= 1
            && m.shard.index <= m.shard.count
            && m.cases.iter().enumerate().all(|(k, c)| {
                c.index == k && c.values.len() == n && ids.insert(c.case_id.as_str())
            });
        if !consistent {
            return Err(SweepError::Record {
                path,
                message: "the keys, the cases' values and their indices do not agree (an edited or damaged \
                          manifest)"
                    .into(),
            });
        }
        Ok(m)
    }

    fn write(&self, dir: &Path) -> Result<(), SweepError> {
        write_json(&dir.join("sweep.json"), self)
    }

    /// The table of this folder's shard: every case of the shard with its record (pending if none).
    pub fn table(&self, dir: &Path) -> Result<Table, SweepError> {
        let records: Vec<(&Case, Option<CaseRecord>)> = self
            .cases
            .iter()
            .filter(|c| self.shard.contains(c))
            .map(|c| Ok((c, read_record(dir, c, &self.fingerprint)?)))
            .collect::<Result<_, SweepError>>()?;
        let rows: Vec<(&Case, Option<&CaseRecord>)> =
            records.iter().map(|(c, r)| (*c, r.as_ref())).collect();
        Ok(Table::new(self.analysis, &self.keys, &self.numeric, &rows))
    }
}

/// A JSON file of the sweep's (manifest, record).
fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, SweepError> {
    let text = std::fs::read_to_string(path).map_err(|source| SweepError::ReadOutput {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| SweepError::Record {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// As [`read_json`], None for a file that is not there.
fn read_json_if_exists<T: serde::de::DeserializeOwned>(
    path: &Path,
) -> Result<Option<T>, SweepError> {
    if path.exists() {
        read_json(path).map(Some)
    } else {
        Ok(None)
    }
}

pub(crate) fn write_json(path: &Path, v: &impl Serialize) -> Result<(), SweepError> {
    crate::output::write_atomic(path, &serde_json::to_string_pretty(v)?).map_err(|source| {
        SweepError::Write {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// The folder of a case.
pub fn case_dir(dir: &Path, case: &Case) -> PathBuf {
    dir.join("cases").join(&case.case_id)
}

/// A case's record in `dir`, if it has one of this sweep (a record of another sweep is an error).
pub fn read_record(
    dir: &Path,
    case: &Case,
    fingerprint: &str,
) -> Result<Option<CaseRecord>, SweepError> {
    let path = case_dir(dir, case).join("case.json");
    let Some(r) = read_json_if_exists::<CaseRecord>(&path)? else {
        return Ok(None);
    };
    if r.fingerprint != fingerprint || r.case_id != case.case_id {
        return Err(SweepError::OtherSweep {
            dir: path,
            found: format!("case {} of sweep {}", r.case_id, r.fingerprint),
            expected: format!("case {} of sweep {fingerprint}", case.case_id),
        });
    }
    Ok(Some(r))
}

/// An exclusive hold on an output folder (`DIR/.lock`, holding the process id and host), released when dropped: two
/// sweeps (or a sweep and a merge) writing into one folder would delete each other's cases and tables.
pub(crate) struct DirLock(PathBuf);

impl DirLock {
    pub(crate) fn acquire(dir: &Path) -> Result<DirLock, SweepError> {
        use std::io::Write;
        let path = dir.join(".lock");
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_string())
            .unwrap_or_else(|_| "unknown".into());
        let me = format!("{} {host}", std::process::id());
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    f.write_all(me.as_bytes())
                        .map_err(|source| SweepError::Write {
                            path: path.clone(),
                            source,
                        })?;
                    return Ok(DirLock(path));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    let mut it = holder.split_whitespace();
                    let (pid, h) = (it.next().and_then(|p| p.parse::<u32>().ok()), it.next());
                    // a process of this host that is gone left it: take it over
                    let gone = h == Some(host.as_str())
                        && pid.is_some_and(|p| !Path::new(&format!("/proc/{p}")).exists());
                    if gone {
                        let _ = std::fs::remove_file(&path);
                        continue;
                    }
                    return Err(SweepError::Locked {
                        dir: dir.to_path_buf(),
                        holder: holder.trim().to_string(),
                    });
                }
                Err(source) => return Err(SweepError::Write { path, source }),
            }
        }
        Err(SweepError::Locked {
            dir: dir.to_path_buf(),
            holder: "(taken again at once)".into(),
        })
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// How a sweep's shard is run.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    pub shard: Shard,
    /// cases at once (and the threads they share); None: one per core
    pub jobs: Option<usize>,
}

/// What a sweep run did.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// cases of this shard
    pub total: usize,
    /// complete before this run (not run again)
    pub reused: usize,
    /// run now
    pub ran: usize,
    pub failed: usize,
    pub table: Table,
}

/// Runs the shard's cases of `sweep` into `out` (see the module's text). `progress` counts complete cases.
pub fn run(
    sweep: &Sweep,
    out: &Path,
    opts: &RunOptions,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Outcome, SweepError> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let mk = |path: &Path| {
        std::fs::create_dir_all(path).map_err(|source| SweepError::Write {
            path: path.to_path_buf(),
            source,
        })
    };
    mk(&out.join("cases"))?;
    let _lock = DirLock::acquire(out)?;
    if out.join("sweep.json").exists() {
        let old = Manifest::read(out)?;
        if old.fingerprint != sweep.fingerprint {
            return Err(SweepError::OtherSweep {
                dir: out.to_path_buf(),
                found: old.summary(),
                expected: Manifest::of(sweep, opts.shard).summary(),
            });
        }
    }
    let manifest = Manifest::of(sweep, opts.shard);
    manifest.write(out)?;
    let share: Vec<&Case> = sweep
        .cases
        .iter()
        .filter(|c| opts.shard.contains(c))
        .collect();
    let mut pending = Vec::new();
    for c in &share {
        let h = sweep.inputs_hash(c);
        match read_record(out, c, &sweep.fingerprint)? {
            Some(r) if r.status.complete() && r.inputs == h => {}
            Some(r) if r.status.complete() => {
                log::info!(
                    "sweep case {} ({}): its inputs changed since it ran (a file it names was edited): run again",
                    c.case_id,
                    sweep.describe(c)
                );
                pending.push(*c);
            }
            _ => pending.push(*c),
        }
    }
    let reused = share.len() - pending.len();
    if let Some(pb) = progress {
        pb.set_length(share.len() as u64);
        pb.set_position(reused as u64);
    }
    log::info!(
        "sweep {}: {} cases, shard {} has {}, {} complete already, {} to run",
        sweep.file.display(),
        sweep.cases.len(),
        opts.shard,
        share.len(),
        reused,
        pending.len()
    );
    let pool = {
        let mut b = rayon::ThreadPoolBuilder::new();
        if let Some(j) = opts.jobs {
            b = b.num_threads(j.max(1));
        }
        b.build().map_err(|e| SweepError::Threads {
            message: e.to_string(),
        })?
    };
    let (ran, failed) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let write_err: std::sync::Mutex<Option<SweepError>> = std::sync::Mutex::new(None);
    pool.install(|| {
        pending.par_iter().with_max_len(1).for_each(|case| {
            if crate::interrupt::requested() {
                return;
            }
            let dir = case_dir(out, case);
            // a case that was interrupted starts again from nothing
            let _ = std::fs::remove_dir_all(&dir);
            let mut record = match mk(&dir) {
                Ok(()) => run_case(sweep, case, &dir),
                Err(e) => failed_record(sweep, case, &e, 0.0),
            };
            record.inputs = sweep.inputs_hash(case).to_string();
            if record.status == Status::Failed {
                failed.fetch_add(1, Ordering::Relaxed);
                log::warn!(
                    "sweep case {} ({}) failed: {}",
                    case.case_id,
                    sweep.describe(case),
                    record.error.as_deref().unwrap_or("")
                );
            }
            if record.status.complete() {
                ran.fetch_add(1, Ordering::Relaxed);
            }
            if let Err(e) = write_json(&dir.join("case.json"), &record) {
                write_err
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .get_or_insert(e);
            }
            if let Some(pb) = progress {
                if record.status.complete() {
                    pb.inc(1);
                }
            }
        })
    });
    if let Some(e) = write_err.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let table = manifest.table(out)?;
    table.write(out)?;
    if let Err(e) = plot(&manifest, &table, out) {
        log::warn!(
            "sweep {}: no plot: {}",
            out.display(),
            crate::error_chain(&e)
        );
    }
    let complete = reused + ran.load(Ordering::Relaxed);
    if crate::interrupt::requested() {
        return Err(SweepError::Interrupted {
            signal: crate::interrupt::signal_name(),
            complete,
            total: share.len(),
        });
    }
    Ok(Outcome {
        total: share.len(),
        reused,
        ran: ran.load(Ordering::Relaxed),
        failed: failed.load(Ordering::Relaxed),
        table,
    })
}

fn failed_record(sweep: &Sweep, case: &Case, e: &dyn std::error::Error, wall: f64) -> CaseRecord {
    CaseRecord {
        case_id: case.case_id.clone(),
        fingerprint: sweep.fingerprint.clone(),
        inputs: String::new(),
        status: Status::Failed,
        error: Some(crate::error_chain(e)),
        figures: Default::default(),
        wall_time_s: wall,
    }
}

/// Runs one case into `dir`, with its usual outputs; the record says how it ended.
fn run_case(sweep: &Sweep, case: &Case, dir: &Path) -> CaseRecord {
    let start = std::time::Instant::now();
    let result = compute(sweep, case, dir);
    let wall = start.elapsed().as_secs_f64();
    if crate::interrupt::requested() {
        return CaseRecord {
            case_id: case.case_id.clone(),
            fingerprint: sweep.fingerprint.clone(),
            inputs: String::new(),
            status: Status::Interrupted,
            error: Some(format!(
                "interrupted{}",
                crate::interrupt::signal_name()
                    .map(|s| format!(" by {s}"))
                    .unwrap_or_default()
            )),
            figures: Default::default(),
            wall_time_s: wall,
        };
    }
    match result {
        Ok(figures) => CaseRecord {
            case_id: case.case_id.clone(),
            fingerprint: sweep.fingerprint.clone(),
            inputs: String::new(),
            status: Status::Ok,
            error: None,
            figures,
            wall_time_s: wall,
        },
        Err(e) => failed_record(sweep, case, e.as_ref(), wall),
    }
}

type Figures = serde_json::Map<String, serde_json::Value>;

fn compute(
    sweep: &Sweep,
    case: &Case,
    dir: &Path,
) -> Result<Figures, Box<dyn std::error::Error + Send + Sync>> {
    let sc = sweep.scenario(case)?;
    let mut f = Figures::new();
    let mut put = |k: &str, v: serde_json::Value| {
        f.insert(k.to_string(), v);
    };
    match sweep.analysis {
        Analysis::CriticalSpeed => {
            let search = study::linear::SpeedSearch {
                v_min: sc.stability.v_min,
                v_max: sc.stability.v_max,
                step: sweep.settings.v_step_m_s,
                tol: sweep.settings.tol_m_s,
            };
            let choice = sweep.settings.linear();
            let report = study::linear::critical_speed(&sc, &choice, &search)?;
            crate::stability::write_linear_study(dir, &sc.case, &report)?;
            put(
                "critical_speed_m_s",
                report.critical.critical_speed_m_s.into(),
            );
            put("mode_label", report.mode_label.clone().into());
            put("mode_freq_hz", report.mode_freq_hz.into());
        }
        Analysis::CriticalSpeedNonlinear => {
            let report = study::nonlinear::critical_speed(&sc, false, dir, |_, _| {
                indicatif::ProgressBar::hidden()
            })?;
            report.write(dir)?;
            let c = &report.first.critical;
            put("critical_speed_m_s", c.critical_speed_m_s.into());
            put("highest_stable_m_s", c.highest_stable_m_s.into());
            put("mode_label", c.mode_label.clone().into());
            put("simulations", c.simulations.into());
        }
        Analysis::Run => {
            let settings = study::run::RunSettings {
                distance_m: sc.distance,
                options: study::nonlinear::options(&sc),
            };
            let report = study::run::run(&sc, &settings, dir, |_, _, _| {
                indicatif::ProgressBar::hidden()
            })?;
            let s = serde_json::to_value(&report.summaries[0])?;
            for &(name, _) in figure_columns(Analysis::Run) {
                put(
                    name,
                    s.get(name).cloned().unwrap_or(serde_json::Value::Null),
                );
            }
        }
    }
    Ok(f)
}

/// The critical speed against the first numeric grid key, a line per combination of the other keys.
pub(crate) fn plot(m: &Manifest, t: &Table, out: &Path) -> Result<(), SweepError> {
    use super::table::Column;
    if m.analysis == Analysis::Run {
        return Ok(());
    }
    let Some(kx) = m.numeric.iter().position(|&n| n) else {
        return Ok(());
    };
    let col = |name: &str| {
        t.names
            .iter()
            .position(|n| n == name)
            .map(|i| &t.columns[i])
    };
    let (Some(Column::Num(vc)), Some(Column::Text(ids))) =
        (col("critical_speed_m_s"), col("case_id"))
    else {
        return Ok(());
    };
    let by_id: std::collections::HashMap<&str, &Case> =
        m.cases.iter().map(|c| (c.case_id.as_str(), c)).collect();
    // the keys with more than one value name the lines
    let varies: Vec<bool> = (0..m.keys.len())
        .map(|k| m.cases.iter().any(|c| c.values[k] != m.cases[0].values[k]))
        .collect();
    let mut lines: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (i, id) in ids.iter().enumerate() {
        let (Some(id), Some(v)) = (id, vc[i]) else {
            continue;
        };
        let Some(c) = by_id.get(id.as_str()) else {
            continue;
        };
        let Cell::Num(x) = c.values[kx] else { continue };
        let others: Vec<String> = m
            .keys
            .iter()
            .zip(&c.values)
            .enumerate()
            .filter(|(k, _)| *k != kx && varies[*k])
            .map(|(_, (key, v))| format!("{key} = {v}"))
            .collect();
        let name = if others.is_empty() {
            "critical speed".into()
        } else {
            others.join(", ")
        };
        crate::output::push_named(&mut lines, name, (x, v));
    }
    if lines.is_empty() {
        return Ok(());
    }
    for l in &mut lines {
        l.1.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let series = crate::output::named_series(&lines);
    let svg = crate::output::line_plot_svg(
        &format!("{} over {}: {}", m.analysis.name(), m.base, m.keys[kx]),
        &m.keys[kx],
        "critical speed [m/s]",
        &series,
    )?;
    crate::output::write_plot(&out.join("results"), &svg)?;
    Ok(())
}
