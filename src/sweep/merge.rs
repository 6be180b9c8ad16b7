//! Merging shards: the folders of one sweep's shards (run on one machine or as a Slurm job array) into one table,
//! checked against the sweep: every case of the sweep complete in exactly one folder.

use super::exec::{read_record, write_json, Manifest};
use super::table::{CaseRecord, Status, Table};
use super::{describe, Case, Shard, SweepError};
use std::path::{Path, PathBuf};

/// `OUT/sweep.json` of a merge: the sweep's manifest and the folder each case came from.
#[derive(Debug, serde::Serialize)]
struct Merged<'a> {
    #[serde(flatten)]
    manifest: &'a Manifest,
    /// case_id -> the folder whose record it is
    sources: std::collections::BTreeMap<&'a str, PathBuf>,
}

/// Merges the shard folders `dirs` into `out` (`results.csv`, `results.parquet`, `sweep.json`); the table is the
/// whole sweep's, row for row what a sweep run whole writes.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Table, SweepError> {
    let first = dirs.first().ok_or(SweepError::NothingToMerge)?;
    // the merged table goes beside the shards, not over one of them
    let same = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    };
    if let Some(d) = dirs.iter().find(|d| same(d, out)) {
        return Err(SweepError::Argument {
            message: format!(
                "merge --out {}: it is one of the shard folders; give another folder (the shards keep their own tables)",
                d.display()
            ),
        });
    }
    let manifest = Manifest::read(first)?;
    let mut manifests = vec![manifest.clone()];
    for d in &dirs[1..] {
        let m = Manifest::read(d)?;
        if m.fingerprint != manifest.fingerprint
            || m.cases != manifest.cases
            || m.keys != manifest.keys
        {
            return Err(SweepError::OtherSweep {
                dir: d.clone(),
                found: format!("sweep {} with {} cases", m.fingerprint, m.cases.len()),
                expected: format!(
                    "sweep {} with {} cases, as in {}",
                    manifest.fingerprint,
                    manifest.cases.len(),
                    first.display()
                ),
            });
        }
        manifests.push(m);
    }
    let dir_list = dirs
        .iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let mut records: Vec<(&Case, CaseRecord)> = Vec::with_capacity(manifest.cases.len());
    let mut sources = std::collections::BTreeMap::new();
    for case in &manifest.cases {
        let mut found: Vec<(&PathBuf, CaseRecord)> = Vec::new();
        let mut incomplete = Vec::new();
        // only the folders whose shard owns the case: a folder run earlier as another shard count may hold a
        // stale record of a case that is now another shard's
        for (d, m) in dirs.iter().zip(&manifests) {
            if !m.shard.contains(case) {
                continue;
            }
            match read_record(d, case, &manifest.fingerprint)? {
                Some(r) if r.status.complete() => found.push((d, r)),
                Some(r) => incomplete.push(format!("{} in {}", r.status.name(), d.display())),
                None => {}
            }
        }
        let values = describe(&manifest.keys, &case.values);
        match found.len() {
            0 => {
                let shards: Vec<String> = manifests
                    .iter()
                    .zip(dirs)
                    .filter(|(m, _)| m.shard.contains(case))
                    .map(|(m, d)| format!("shard {} in {}", m.shard, d.display()))
                    .collect();
                let mut detail = String::new();
                if !incomplete.is_empty() {
                    detail += &format!(" ({}: resume that shard)", incomplete.join(", "));
                }
                if shards.is_empty() {
                    let n = manifests.first().map_or(1, |m| m.shard.count);
                    detail += &format!(
                        " (it belongs to shard {}, which none of the folders holds)",
                        Shard {
                            index: case.index % n + 1,
                            count: n
                        }
                    );
                }
                return Err(SweepError::Missing {
                    case_id: case.case_id.clone(),
                    values,
                    dirs: dir_list,
                    detail,
                });
            }
            1 => {
                let (d, r) = found.pop().expect("one record");
                sources.insert(case.case_id.as_str(), d.clone());
                records.push((case, r));
            }
            _ => {
                return Err(SweepError::Duplicate {
                    case_id: case.case_id.clone(),
                    values,
                    dirs: found
                        .iter()
                        .map(|(d, _)| d.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                })
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|source| SweepError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    let _lock = super::exec::DirLock::acquire(out)?;
    let rows: Vec<(&Case, Option<&CaseRecord>)> =
        records.iter().map(|(c, r)| (*c, Some(r))).collect();
    let table = Table::new(manifest.analysis, &manifest.keys, &manifest.numeric, &rows);
    std::fs::create_dir_all(out).map_err(|source| SweepError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    table.write(out)?;
    if let Err(e) = super::exec::plot(&manifest, &table, out) {
        log::warn!(
            "merge {}: no plot: {}",
            out.display(),
            crate::error_chain(&e)
        );
    }
    let whole = Manifest {
        shard: Shard::ALL,
        ..manifest.clone()
    };
    write_json(
        &out.join("sweep.json"),
        &Merged {
            manifest: &whole,
            sources,
        },
    )?;
    let failed = records
        .iter()
        .filter(|(_, r)| r.status == Status::Failed)
        .count();
    log::info!(
        "merged {} folders: {} cases ({} failed) -> {}",
        dirs.len(),
        records.len(),
        failed,
        out.display()
    );
    Ok(table)
}
