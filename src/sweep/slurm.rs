//! Slurm: a sweep as a job array of its shards and a dependent merge job. `DIR/sweep.sbatch` runs shard
//! `$SLURM_ARRAY_TASK_ID` of N into `DIR/shards/<I>/` (the shard is taken from Slurm's variables,
//! [`super::Shard::from_env`]); `DIR/merge.sbatch` merges them into `DIR/` once every task has succeeded
//! (`afterok`; `--kill-on-invalid-dep` removes it when one fails, so nothing waits for ever). Slurm's own input
//! variables (`SBATCH_PARTITION`, `SBATCH_TIMELIMIT`, `SBATCH_ACCOUNT`, ...) choose the partition, time limit and
//! account. A task killed at its time limit gets SIGTERM first: its running cases stop and are marked interrupted,
//! and submitting the same sweep again resumes every shard where it stopped.

use super::{Sweep, SweepError};
use std::path::{Path, PathBuf};
use std::process::Command;

/// What was written and submitted.
#[derive(Debug, Clone)]
pub struct Submission {
    pub array_script: PathBuf,
    pub merge_script: PathBuf,
    pub array_job: String,
    pub merge_job: String,
}

/// A path as one single-quoted shell word.
fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

fn absolute(p: &Path) -> Result<PathBuf, SweepError> {
    std::path::absolute(p).map_err(|source| SweepError::ReadOutput {
        path: p.to_path_buf(),
        source,
    })
}

/// The two batch scripts of a sweep of `shards` tasks, each of `cpus` CPUs, run by the program `exe`.
pub fn scripts(
    sweep: &Sweep,
    exe: &Path,
    out: &Path,
    shards: usize,
    cpus: usize,
) -> Result<(String, String), SweepError> {
    let (file, out) = (absolute(&sweep.file)?, absolute(out)?);
    let logs = out.join("slurm");
    let array = format!(
        "#!/bin/bash\n\
         # threepiece sweep {file} as a job array: shard $SLURM_ARRAY_TASK_ID of {shards}; then the merge job\n\
         # {merge_script}, which `threepiece sweep --slurm` submits with --dependency=afterok:<this array's job id>\n\
         # --kill-on-invalid-dep=yes (by hand: sbatch --parsable this file, then that one with the same options)\n\
         #SBATCH --job-name=threepiece-sweep\n\
         #SBATCH --array=1-{shards}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task={cpus}\n\
         #SBATCH --output={log}\n\
         #SBATCH --open-mode=append\n\
         exec {exe} sweep {fileq} --out {out}/shards/\"$SLURM_ARRAY_TASK_ID\" --jobs \"${{SLURM_CPUS_PER_TASK:-{cpus}}}\"\n",
        file = file.display(),
        merge_script = out.join("merge.sbatch").display(),
        log = logs.join("shard-%a.log").display(),
        exe = quote(exe),
        fileq = quote(&file),
        out = quote(&out),
    );
    let dirs: Vec<String> = (1..=shards)
        .map(|i| quote(&out.join("shards").join(i.to_string())))
        .collect();
    let merge = format!(
        "#!/bin/bash\n\
         # threepiece merge of the {shards} shards of {file}\n\
         #SBATCH --job-name=threepiece-merge\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={log}\n\
         exec {exe} merge {dirs} --out {out}\n",
        file = file.display(),
        log = logs.join("merge.log").display(),
        exe = quote(exe),
        dirs = dirs.join(" "),
        out = quote(&out),
    );
    Ok((array, merge))
}

fn sbatch(args: &[&str], script: &Path) -> Result<String, SweepError> {
    let output = Command::new("sbatch")
        .args(args)
        .arg(script)
        .output()
        .map_err(|e| SweepError::Slurm {
            message: format!(
                "cannot run sbatch ({e}): is Slurm installed and on PATH? (scripts/slurm-local start gives a \
                 single-node cluster on this machine)"
            ),
        })?;
    let stdout = String::from_utf8_lossy(&output.stdout).trim().to_string();
    if !output.status.success() {
        return Err(SweepError::Slurm {
            message: format!(
                "sbatch {} {} failed ({}): {}",
                args.join(" "),
                script.display(),
                output.status,
                String::from_utf8_lossy(&output.stderr).trim()
            ),
        });
    }
    Ok(stdout)
}

/// Writes `out/sweep.sbatch` and `out/merge.sbatch` and submits them; with `wait`, returns when the merge job has
/// ended (its exit status is the error, with the merge log's place).
pub fn submit(
    sweep: &Sweep,
    out: &Path,
    shards: usize,
    cpus: usize,
    wait: bool,
) -> Result<Submission, SweepError> {
    if shards == 0 {
        return Err(SweepError::Slurm {
            message: "--shards 0: expected at least one shard".into(),
        });
    }
    let exe = std::env::current_exe().map_err(|e| SweepError::Slurm {
        message: format!("cannot find this program's path: {e}"),
    })?;
    // sbatch reads #SBATCH lines split on whitespace and expands % in file names: refuse such paths
    for p in [exe.as_path(), sweep.file.as_path(), out] {
        let t = absolute(p)?.display().to_string();
        if t.chars()
            .any(|c| c.is_whitespace() || c.is_control() || c == '%')
        {
            return Err(SweepError::Slurm {
                message: format!(
                    "`{t}`: a path with a space, a control character or % cannot go into a batch script's \
                     #SBATCH lines; use another folder"
                ),
            });
        }
    }
    if out.join("sweep.json").exists() {
        let m = super::exec::Manifest::read(out)?;
        if m.fingerprint != sweep.fingerprint {
            return Err(SweepError::OtherSweep {
                dir: out.to_path_buf(),
                found: m.fingerprint,
                expected: sweep.fingerprint.clone(),
            });
        }
    }
    let (array, merge) = scripts(sweep, &exe, out, shards, cpus)?;
    for d in [out.to_path_buf(), out.join("slurm"), out.join("shards")] {
        std::fs::create_dir_all(&d).map_err(|source| SweepError::Write {
            path: d.clone(),
            source,
        })?;
    }
    let write = |name: &str, text: &str| -> Result<PathBuf, SweepError> {
        let path = out.join(name);
        crate::output::write_atomic(&path, text).map_err(|source| SweepError::Write {
            path: path.clone(),
            source,
        })?;
        Ok(path)
    };
    let array_script = write("sweep.sbatch", &array)?;
    let merge_script = write("merge.sbatch", &merge)?;
    // an earlier merge's table must not pass for this one's
    for f in [
        "results.csv",
        "results.parquet",
        "results.svg",
        "results.png",
        "sweep.json",
    ] {
        let _ = std::fs::remove_file(out.join(f));
    }
    // --parsable prints "jobid" or "jobid;cluster"
    let array_job = sbatch(&["--parsable"], &array_script)?
        .split(';')
        .next()
        .unwrap_or_default()
        .to_string();
    log::info!(
        "submitted the job array {array_job} ({shards} shards of {})",
        sweep.file.display()
    );
    let dep = format!("--dependency=afterok:{array_job}");
    let merge_job = sbatch(
        &["--parsable", dep.as_str(), "--kill-on-invalid-dep=yes"],
        &merge_script,
    )
    .map_err(|e| SweepError::Slurm {
        message: format!(
            "{}; the job array {array_job} was submitted already (scancel {array_job} stops it)",
            crate::error_chain(&e)
        ),
    })?
    .split(';')
    .next()
    .unwrap_or_default()
    .to_string();
    log::info!("submitted the merge job {merge_job}, after the array");
    if wait {
        wait_for(&merge_job, out)?;
    }
    Ok(Submission {
        array_script,
        merge_script,
        array_job,
        merge_job,
    })
}

/// Waits until `job` has left the queue, then checks that it completed. (`sbatch --wait` is not used: it exits 0
/// for a job cancelled because its dependency failed, and it polls at growing intervals, up to 32 s.)
fn wait_for(job: &str, out: &Path) -> Result<(), SweepError> {
    let logs = out.join("slurm");
    let mut failures = 0;
    loop {
        if crate::interrupt::requested() {
            return Err(SweepError::Slurm {
                message: format!(
                    "interrupted while waiting for job {job}: the jobs go on (squeue shows them; scancel stops them)"
                ),
            });
        }
        let q = Command::new("squeue")
            .args(["-h", "-j", job, "-o", "%T"])
            .output();
        match q {
            Ok(o) if o.status.success() => {
                failures = 0;
                if String::from_utf8_lossy(&o.stdout).trim().is_empty() {
                    // gone from the queue
                    break;
                }
            }
            // squeue refuses the id of a job the controller has forgotten
            Ok(o) if String::from_utf8_lossy(&o.stderr).contains("Invalid job id") => break,
            // the controller did not answer: try again, for a minute at most
            Ok(o) => {
                failures += 1;
                if failures > 60 {
                    return Err(SweepError::Slurm {
                        message: format!(
                            "squeue -j {job} failed 60 times in a row: {}",
                            String::from_utf8_lossy(&o.stderr).trim()
                        ),
                    });
                }
            }
            Err(e) => {
                return Err(SweepError::Slurm {
                    message: format!("cannot run squeue ({e})"),
                })
            }
        }
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
    let show = Command::new("scontrol")
        .args(["show", "job", "-o", job])
        .output();
    let text = match show {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).to_string(),
        // the controller forgot the job (MinJobAge): the merge's own output tells
        _ => {
            return match super::exec::Manifest::read(out) {
                Ok(m) if m.shard == super::Shard::ALL && out.join("results.csv").exists() => Ok(()),
                _ => Err(SweepError::Slurm {
                    message: format!(
                        "job {job} ended and Slurm no longer knows it, and {} holds no merged result: see {}",
                        out.display(),
                        logs.display()
                    ),
                }),
            }
        }
    };
    let field = |name: &str| {
        text.split_whitespace()
            .find_map(|w| w.strip_prefix(&format!("{name}=")))
            .unwrap_or("?")
            .to_string()
    };
    let (state, code, reason) = (field("JobState"), field("ExitCode"), field("Reason"));
    if state == "COMPLETED" {
        return Ok(());
    }
    Err(SweepError::Slurm {
        message: format!(
            "the merge job {job} ended {state} (exit code {code}, reason {reason}){}; the logs: {} (merge.log, \
             shard-<I>.log)",
            if state == "CANCELLED" {
                ": a shard failed or was interrupted (a resumed sweep reruns what is missing)"
            } else {
                ""
            },
            logs.display()
        ),
    })
}
