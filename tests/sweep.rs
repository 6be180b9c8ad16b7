//! Sweeps (`src/sweep/`): the grid against direct runs with the same values, a whole sweep against its shards
//! merged, resumption after a real SIGTERM, bad sweep files refused naming the key, merge's checks, and the Slurm
//! path on the local single-node cluster (`scripts/slurm-local`; required when THREEPIECE_SLURM_TEST=1, as in CI).

use std::path::{Path, PathBuf};
use std::process::Command;
use threepiece::scenario::Scenario;
use threepiece::study::linear::{self, SpeedSearch};
use threepiece::sweep::exec::{self, RunOptions};
use threepiece::sweep::merge::merge;
use threepiece::sweep::table::Status;
use threepiece::sweep::{Cell, Shard, Sweep, SweepError};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_threepiece"))
}

/// A scratch folder, removed when the test ends (kept when it fails, for a look).
struct Tmp(PathBuf);

impl std::ops::Deref for Tmp {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Tmp {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn tmp(name: &str) -> Tmp {
    let d = std::env::temp_dir().join(format!("threepiece-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Tmp(d)
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The linear critical speed of the empty wagon with sliding centre bowls and side bearers (the stuck model has
/// none up to 80 m/s): about 40 m/s, 0.2 s a case.
const LINEAR: &str = r#"
base = "4.4"
analysis = "critical-speed"
[settings]
bearings = "sliding"
v_step_m_s = 2.0
[grid]
"params.nest.ky" = [0.8e6, 1.4e6]
"stability.v_min_m_s" = [30.0]
"stability.v_max_m_s" = [50.0]
"friction.adapter" = [[0.4, 0.3], [0.25, 0.2]]
"#;

fn run(sweep: &Sweep, out: &Path, shard: Shard, jobs: usize) -> exec::Outcome {
    try_run(sweep, out, shard, jobs).unwrap()
}

/// [`exec::run`] of a shard on `jobs` workers, without progress bars.
fn try_run(
    sweep: &Sweep,
    out: &Path,
    shard: Shard,
    jobs: usize,
) -> Result<exec::Outcome, SweepError> {
    exec::run(
        sweep,
        out,
        &RunOptions {
            shard,
            jobs: Some(jobs),
        },
        None,
    )
}

#[test]
fn the_grid_is_applied_as_a_direct_run_with_the_same_values() {
    let d = tmp("applied");
    let sweep = Sweep::load(&write(&d, "s.toml", LINEAR)).unwrap();
    assert_eq!(sweep.cases.len(), 4);
    let o = run(&sweep, &d.join("out"), Shard::ALL, 2);
    assert_eq!((o.total, o.ran, o.failed), (4, 4, 0));
    // the direct study: the base case with the parameter and the pair set by hand
    let choice = sweep.settings.linear();
    let direct = |k: f64, pair: (f64, f64)| {
        let mut sc = Scenario::load("4.4").unwrap();
        sc.params.set("nest.ky", k).unwrap();
        sc.adapter_pairs = vec![pair];
        let search = SpeedSearch {
            v_min: 30.0,
            v_max: 50.0,
            step: 2.0,
            tol: 0.01,
        };
        linear::critical_speed(&sc, &choice, &search)
            .unwrap()
            .critical
            .critical_speed_m_s
            .unwrap()
    };
    let key = |name: &str| sweep.keys.iter().position(|k| k == name).unwrap();
    let (ky, fa) = (key("params.nest.ky"), key("friction.adapter"));
    let mut seen = Vec::new();
    for c in &sweep.cases {
        let r = exec::read_record(&d.join("out"), c, &sweep.fingerprint)
            .unwrap()
            .unwrap();
        assert_eq!(r.status, Status::Ok);
        let Cell::Num(k) = c.values[ky] else {
            panic!("{c:?}")
        };
        let pair = match &c.values[fa] {
            Cell::Text(t) if t == "[0.4, 0.3]" => (0.4, 0.3),
            Cell::Text(t) if t == "[0.25, 0.2]" => (0.25, 0.2),
            other => panic!("{other:?}"),
        };
        let v = r.figures["critical_speed_m_s"].as_f64().unwrap();
        assert_eq!(v, direct(k, pair), "nest.ky = {k}, adapters {pair:?}");
        seen.push((k, v));
    }
    // the parameter changes the result (a grid that were not applied would give one value)
    let at = |k: f64| seen.iter().find(|s| s.0 == k).unwrap().1;
    assert!(at(1.4e6) - at(0.8e6) > 0.1, "{seen:?}");
}

#[test]
fn a_sweep_run_whole_equals_its_shards_merged() {
    let d = tmp("shards");
    let sweep = Sweep::load(&write(&d, "s.toml", LINEAR)).unwrap();
    let whole = run(&sweep, &d.join("whole"), Shard::ALL, 2);
    let mut dirs = Vec::new();
    for i in 1..=3 {
        let dir = d.join(format!("shard{i}"));
        let o = run(&sweep, &dir, Shard { index: i, count: 3 }, 1);
        assert_eq!(o.total, [2, 1, 1][i - 1]);
        dirs.push(dir);
    }
    let merged = merge(&dirs, &d.join("merged")).unwrap();
    assert_eq!(merged, whole.table);
    assert_eq!(
        std::fs::read(d.join("merged/results.csv")).unwrap(),
        std::fs::read(d.join("whole/results.csv")).unwrap()
    );
    assert_eq!(
        std::fs::read(d.join("merged/results.parquet")).unwrap(),
        std::fs::read(d.join("whole/results.parquet")).unwrap()
    );
    // merge's checks: a shard missing, a shard twice, a folder of another sweep
    match merge(&dirs[..2], &d.join("m2")) {
        Err(SweepError::Missing {
            case_id, detail, ..
        }) => {
            assert!(sweep.cases.iter().any(|c| c.case_id == case_id));
            assert!(detail.contains("shard 3/3"), "{detail}");
        }
        other => panic!("{other:?}"),
    }
    // not over one of the shards
    assert!(matches!(
        merge(&dirs, &dirs[1]),
        Err(SweepError::Argument { .. })
    ));
    let twice = [dirs.clone(), vec![dirs[0].clone()]].concat();
    assert!(matches!(
        merge(&twice, &d.join("m3")),
        Err(SweepError::Duplicate { .. })
    ));
    let other = Sweep::load(&write(
        &d,
        "o.toml",
        &LINEAR
            .replace("0.8e6", "0.9e6")
            .replace("v_step_m_s = 2.0", "v_step_m_s = 2.5"),
    ))
    .unwrap();
    run(&other, &d.join("other"), Shard::ALL, 2);
    let mixed = [dirs.clone(), vec![d.join("other")]].concat();
    assert!(matches!(
        merge(&mixed, &d.join("m4")),
        Err(SweepError::OtherSweep { .. })
    ));
}

#[test]
fn a_resumed_sweep_runs_only_the_cases_not_complete() {
    let d = tmp("resume");
    let sweep = Sweep::load(&write(&d, "s.toml", LINEAR)).unwrap();
    let out = d.join("out");
    let first = run(&sweep, &out, Shard::ALL, 2);
    // as if stopped: two cases without a record, one marked interrupted
    for c in &sweep.cases[..2] {
        std::fs::remove_dir_all(exec::case_dir(&out, c)).unwrap();
    }
    let rec = exec::case_dir(&out, &sweep.cases[3]).join("case.json");
    let text = std::fs::read_to_string(&rec)
        .unwrap()
        .replace("\"ok\"", "\"interrupted\"");
    std::fs::write(&rec, text).unwrap();
    let again = run(&sweep, &out, Shard::ALL, 2);
    assert_eq!((again.reused, again.ran), (1, 3));
    assert_eq!(again.table, first.table);
    // complete: nothing runs
    let third = run(&sweep, &out, Shard::ALL, 2);
    assert_eq!((third.reused, third.ran), (4, 0));
    // a grid extended with a value reuses every case already run
    let more = Sweep::load(&write(
        &d,
        "more.toml",
        &LINEAR.replace("[0.8e6, 1.4e6]", "[0.8e6, 1.4e6, 1.1e6]"),
    ))
    .unwrap();
    let ext = run(&more, &out, Shard::ALL, 2);
    assert_eq!((ext.total, ext.reused, ext.ran), (6, 4, 2));
    // a folder in use by a live process is refused (this test's own process holds it)
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    std::fs::write(
        out.join(".lock"),
        format!("{} {}", std::process::id(), host.trim()),
    )
    .unwrap();
    let e = try_run(&more, &out, Shard::ALL, 1).unwrap_err();
    assert!(matches!(e, SweepError::Locked { .. }), "{e}");
    // one left by a process that is gone is taken over
    std::fs::write(
        out.join(".lock"),
        format!("{} {}", u32::MAX - 1, host.trim()),
    )
    .unwrap();
    let again = run(&more, &out, Shard::ALL, 1);
    assert_eq!(again.ran, 0);
    assert!(!out.join(".lock").exists(), "released");
    // another sweep into the same folder is refused
    let other = Sweep::load(&write(
        &d,
        "o.toml",
        &LINEAR.replace("bearings", "wedges = \"sliding\"\nbearings"),
    ))
    .unwrap();
    let e = try_run(&other, &out, Shard::ALL, 1).unwrap_err();
    assert!(matches!(e, SweepError::OtherSweep { .. }), "{e}");
}

/// A real SIGTERM (what Slurm sends at a time limit) to `threepiece sweep` of short runs: the running case keeps
/// its history so far and is marked interrupted, the command fails; the same command then runs only what is not
/// complete, and the table equals a sweep run in one go.
#[test]
fn sigterm_keeps_the_outputs_and_the_sweep_resumes() {
    let d = tmp("sigterm");
    let file = write(
        &d,
        "run.toml",
        r#"
base = "4.1"
analysis = "run"
[grid]
"friction.adapter" = [[0.4, 0.3], [0.25, 0.2]]
"distance_m" = [250.0, 270.0]
"#,
    );
    // long enough that the next case is still running 400 ms after the first one ended: on a faster machine (eighth
    // session) 100 m took 0.4 s, and the next case could finish before the signal
    let out = d.join("out");
    let child = bin()
        .args(["sweep"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--jobs", "1"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let sweep = Sweep::load(&file).unwrap();
    // wait for the first complete case and a little more (the next case under way), then send SIGTERM
    let t0 = std::time::Instant::now();
    let done = |c: &threepiece::sweep::Case| exec::case_dir(&out, c).join("case.json").exists();
    while !sweep.cases.iter().any(done) {
        assert!(t0.elapsed().as_secs() < 120, "no case finished");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(400));
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted by SIGTERM"), "{stderr}");
    let fp = &sweep.fingerprint;
    let records: Vec<_> = sweep
        .cases
        .iter()
        .map(|c| exec::read_record(&out, c, fp).unwrap())
        .collect();
    let interrupted: Vec<_> = sweep
        .cases
        .iter()
        .zip(&records)
        .filter(|(_, r)| r.as_ref().is_some_and(|r| r.status == Status::Interrupted))
        .collect();
    assert_eq!(interrupted.len(), 1, "{records:?}");
    // its history so far, and a summary that says where it stopped
    let dir = exec::case_dir(&out, interrupted[0].0);
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(summary.contains("interrupted at t ="), "{summary}");
    assert!(
        std::fs::read_to_string(dir.join("history.csv"))
            .unwrap()
            .lines()
            .count()
            > 2
    );
    let table = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(
        table.contains(",interrupted,interrupted by SIGTERM,"),
        "{table}"
    );
    let complete = records
        .iter()
        .filter(|r| r.as_ref().is_some_and(|r| r.status.complete()))
        .count();
    assert!((1..4).contains(&complete));
    // resumed: only the rest runs
    let again = bin()
        .args(["sweep"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "({complete} complete before, {} run now, 0 failed)",
            4 - complete
        )),
        "{stderr}"
    );
    let fresh = d.join("fresh");
    let st = bin()
        .args(["sweep"])
        .arg(&file)
        .arg("--out")
        .arg(&fresh)
        .output()
        .unwrap();
    assert!(st.status.success());
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv")).unwrap(),
        std::fs::read_to_string(fresh.join("results.csv")).unwrap()
    );
}

/// Every bad sweep file is refused before anything runs, and the message names the key (or field) and what was
/// expected.
#[test]
fn bad_sweep_files_are_refused_naming_the_key() {
    let d = tmp("bad");
    let head = "base = \"4.4\"\nanalysis = \"critical-speed\"\n";
    let one = "\"friction.adapter\" = [[0.4, 0.3]]\n";
    let cases: &[(&str, String, &[&str])] = &[
        ("unknown parameter", format!("{head}[grid]\n{one}\"params.nest.kq\" = [1.0]\n"), &["params.nest.kq", "nest.ky"]),
        ("unknown section", format!("{head}[grid]\n{one}\"params.spring.k\" = [1.0]\n"), &["params.spring.k", "sections"]),
        ("parameter not a number", format!("{head}[grid]\n{one}\"params.nest.ky\" = [\"stiff\"]\n"), &["params.nest.ky", "expected a number"]),
        ("parameter out of range", format!("{head}[grid]\n{one}\"params.nest.ky\" = [-1.0]\n"), &["params.nest.ky", "-1"]),
        ("unknown scenario key", format!("{head}[grid]\n{one}\"friction.wheel_rial\" = [0.3]\n"), &["friction.wheel_rial", "unknown field"]),
        ("scenario value of the wrong type", format!("{head}[grid]\n{one}\"speed_m_s\" = [\"fast\"]\n"), &["speed_m_s", "invalid type"]),
        ("scenario value out of range", format!("{head}[grid]\n{one}\"friction.wheel_rail\" = [0.3, 1.5]\n"), &["friction.wheel_rail", "1.5", "[0, 1]"]),
        ("empty list", format!("{head}[grid]\n{one}\"speed_m_s\" = []\n"), &["speed_m_s", "empty list"]),
        ("not a list", format!("{head}[grid]\n{one}\"speed_m_s\" = 20.0\n"), &["speed_m_s", "expected a list"]),
        ("empty grid", format!("{head}[grid]\n"), &["grid", "empty"]),
        ("no grid", head.to_string(), &["grid", "missing"]),
        ("unknown analysis", "base = \"4.4\"\nanalysis = \"hunting\"\n[grid]\nspeed_m_s = [1.0]\n".into(), &["analysis", "critical-speed-nonlinear"]),
        ("unknown top-level key", format!("{head}speeds = 3\n[grid]\n{one}"), &["speeds", "unknown field"]),
        ("unknown base", "base = \"4.9\"\nanalysis = \"run\"\n[grid]\nspeed_m_s = [1.0]\n".into(), &["4.9", "built-in cases"]),
        ("several variants", format!("{head}[grid]\n\"params.nest.ky\" = [1e6]\n"), &["2 adapter friction pairs", "`friction.adapter`"]),
        ("index out of range", format!("{head}[grid]\n{one}\"track[3].radius_m\" = [500.0]\n"), &["track[3].radius_m", "no list `track`"]),
        ("bad path", format!("{head}[grid]\n{one}\"friction..wedge\" = [0.3]\n"), &["friction..wedge", "dotted path"]),
        ("repeated value", format!("{head}[grid]\n{one}\"speed_m_s\" = [20.0, 20]\n"), &["speed_m_s", "same values"]),
        ("bad setting", format!("{head}[settings]\ntol_m_s = 0.0\n[grid]\n{one}"), &["settings.tol_m_s", "greater than zero"]),
        ("bad element state", format!("{head}[settings]\nbearings = \"loose\"\n[grid]\n{one}"), &["settings.bearings", "stuck"]),
        ("combination refused", format!("{head}[grid]\n{one}\"stability.v_min_m_s\" = [20.0, 30.0]\n\"stability.v_max_m_s\" = [25.0]\n"), &["case", "stability.v_min_m_s = 30", "stability.v_max_m_s"]),
        ("no TOML", "base = \n".into(), &["not valid TOML"]),
        ("settings for a run", "base = \"4.2\"\nanalysis = \"run\"\n[settings]\ntol_m_s = 0.1\n[grid]\nspeed_m_s = [20.0]\n".into(), &["settings", "linear analysis"]),
        ("a tolerance the bisection cannot reach", format!("{head}[settings]\ntol_m_s = 1e-15\n[grid]\n{one}"), &["settings.tol_m_s", "1e-9"]),
        ("a speed range too wide", format!("{head}[grid]\n{one}\"stability.v_max_m_s\" = [1e12]\n"), &["stability.v_max_m_s", "200"]),
        ("the linear analysis' step in [stability]", format!("{head}[grid]\n{one}\"stability.v_step_m_s\" = [1.0]\n"), &["stability.v_step_m_s", "[settings]"]),
        ("too many cases", format!("{head}[grid]\n{one}\"speed_m_s\" = [{}]\n\"friction.wheel_rail\" = [{}]\n", (1..=400).map(|k| format!("{k}.0")).collect::<Vec<_>>().join(", "), (1..=300).map(|k| format!("{}", k as f64 / 1000.0)).collect::<Vec<_>>().join(", ")), &["grid", "300 x 400", "100000"]),
    ];
    for (what, text, needles) in cases {
        let file = write(&d, "bad.toml", text);
        let e = match Sweep::load(&file) {
            Err(e) => e,
            Ok(_) => panic!("{what}: accepted"),
        };
        let msg = threepiece::error_chain(&e);
        assert!(msg.contains(&file.display().to_string()), "{what}: {msg}");
        for n in *needles {
            assert!(msg.contains(n), "{what}: `{n}` not in: {msg}");
        }
        // the command line: exit 1, the message on stderr, nothing written
        let out = d.join("never");
        let o = bin()
            .args(["sweep"])
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{what}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(needles[0]),
            "{what}"
        );
        assert!(!out.exists(), "{what}: wrote {}", out.display());
    }
    let file = write(&d, "ok.toml", &format!("{head}[grid]\n{one}"));
    for bad in ["0/2", "3/2", "x"] {
        let o = bin()
            .args(["sweep"])
            .arg(&file)
            .args(["--out", "/nonexistent/x", "--shard", bad])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "--shard {bad}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("--shard"),
            "--shard {bad}"
        );
    }
    let o = bin()
        .args(["sweep"])
        .arg(&file)
        .args(["--out", "/nonexistent/x"])
        .env("SLURM_ARRAY_TASK_ID", "7")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("SLURM_ARRAY_TASK_ID=7"));
}

/// Whether the local Slurm answers; required (a failure, not a skip) when THREEPIECE_SLURM_TEST=1.
fn slurm_available() -> bool {
    let required = std::env::var("THREEPIECE_SLURM_TEST").is_ok_and(|v| v == "1");
    let up = Command::new("sinfo")
        .arg("-h")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        up || !required,
        "THREEPIECE_SLURM_TEST=1 but sinfo does not answer: run scripts/slurm-local start"
    );
    if !up {
        eprintln!("skipped: no Slurm here (scripts/slurm-local start gives one; CI sets THREEPIECE_SLURM_TEST=1)");
    }
    up
}

/// The whole Slurm path for real: `sweep --slurm --shards 3 --wait` submits a job array and a dependent merge to
/// the local cluster; the merged table equals the same sweep run here, value for value.
#[test]
fn a_sweep_on_slurm_equals_the_same_sweep_run_here() {
    if !slurm_available() {
        return;
    }
    let d = tmp("slurm");
    let file = write(&d, "s.toml", LINEAR);
    let out = d.join("cluster");
    let o = bin()
        .args(["sweep"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--slurm", "--shards", "3", "--wait"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let merged = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(String::from_utf8_lossy(&o.stdout), merged);
    for i in 1..=3 {
        assert!(out.join(format!("shards/{i}/sweep.json")).exists());
        assert!(out.join(format!("slurm/shard-{i}.log")).exists());
    }
    let local = d.join("local");
    let st = bin()
        .args(["sweep"])
        .arg(&file)
        .arg("--out")
        .arg(&local)
        .output()
        .unwrap();
    assert!(st.status.success());
    assert_eq!(
        merged,
        std::fs::read_to_string(local.join("results.csv")).unwrap()
    );
    assert_eq!(merged.lines().count(), 5);
    assert!(!merged.contains(",failed,") && !merged.contains(",pending,"));
}

/// results.parquet holds the table's values, nulls where the CSV is empty: read back with the parquet crate's
/// record reader and, where THREEPIECE_PYARROW=1 (CI), with pandas against the CSV.
#[test]
fn the_parquet_table_holds_the_csv_values() {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    use threepiece::sweep::table::Column;
    let d = tmp("parquet");
    // a failed case too (its figures are null): no vertical nest stiffness, which the parameter file allows but the
    // static equilibrium cannot be found with
    let text = LINEAR.replace("[0.8e6, 1.4e6]", "[0.8e6]") + "\"params.nest.kz\" = [0.0, 2.0e6]\n";
    let sweep = Sweep::load(&write(&d, "s.toml", &text)).unwrap();
    let o = run(&sweep, &d.join("out"), Shard::ALL, 2);
    // the failed cases are recorded with their error, the others computed
    assert_eq!((o.total, o.failed), (4, 2));
    let csv = std::fs::read_to_string(d.join("out/results.csv")).unwrap();
    assert_eq!(csv.matches(",failed,").count(), 2, "{csv}");
    assert_eq!(csv.matches(",ok,,").count(), 2, "{csv}");
    let path = d.join("out/results.parquet");
    let r = SerializedFileReader::new(std::fs::File::open(&path).unwrap()).unwrap();
    assert_eq!(
        r.metadata().file_metadata().num_rows() as usize,
        o.table.rows()
    );
    for (i, row) in r.get_row_iter(None).unwrap().enumerate() {
        let row = row.unwrap();
        for (j, (name, v)) in row.get_column_iter().enumerate() {
            assert_eq!(name, &o.table.names[j]);
            match (&o.table.columns[j], v) {
                (Column::Num(c), Field::Double(x)) => assert_eq!(c[i], Some(*x), "{name}"),
                (Column::Num(c), Field::Null) => assert_eq!(c[i], None, "{name}"),
                (Column::Text(c), Field::Str(s)) => {
                    assert_eq!(c[i].as_deref(), Some(s.as_str()), "{name}")
                }
                (Column::Text(c), Field::Null) => assert_eq!(c[i], None, "{name}"),
                (_, other) => panic!("{name}: {other:?}"),
            }
        }
    }
    if std::env::var("THREEPIECE_PYARROW").as_deref() == Ok("1") {
        let script = format!(
            "import pandas as pd\na = pd.read_parquet(r'{}')\nb = pd.read_csv(r'{}', float_precision='round_trip', \
             keep_default_na=False, na_values=[''])\nassert list(a.columns) == list(b.columns)\n\
             pd.testing.assert_frame_equal(a, b, check_dtype=False)\nprint(len(a))",
            path.display(),
            d.join("out/results.csv").display()
        );
        let o = Command::new("python3")
            .args(["-c", &script])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "pandas: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

/// A case whose inputs changed since it ran (a vehicle file the base names, edited) runs again; the others are
/// reused.
#[test]
fn an_edited_input_file_reruns_its_cases() {
    let d = tmp("inputs");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("params/empty.toml"),
        d.join("wagon.toml"),
    )
    .unwrap();
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("params/empty.toml"))
            .unwrap();
    write(&d, "base.toml", "case = \"b\"\nvehicle = \"wagon.toml\"\nspeed_m_s = 20.0\ndistance_m = 100.0\n[friction]\nadapter = [[0.4, 0.3]]\n[stability]\nv_min_m_s = 30.0\nv_max_m_s = 50.0\n");
    let file = write(
        &d,
        "s.toml",
        "base = \"base.toml\"\nanalysis = \"critical-speed\"\n[settings]\nbearings = \"sliding\"\nv_step_m_s = 2.0\n[grid]\n\"vehicle\" = [\"wagon.toml\", \"empty\"]\n",
    );
    let out = d.join("out");
    let first = run(&Sweep::load(&file).unwrap(), &out, Shard::ALL, 2);
    assert_eq!(first.ran, 2);
    // a heavier car body in the file: the case that reads it runs again, the built-in one does not
    std::fs::write(
        d.join("wagon.toml"),
        base.replace("mass = 8100.0", "mass = 9100.0"),
    )
    .unwrap();
    let again = run(&Sweep::load(&file).unwrap(), &out, Shard::ALL, 2);
    assert_eq!((again.reused, again.ran), (1, 1));
    assert_ne!(again.table, first.table);
}

/// Merge takes a case only from the folder whose shard owns it: a folder run earlier as another shard count keeps a
/// stale record of a case that is now another shard's, which is not a duplicate.
#[test]
fn merge_ignores_records_outside_a_folders_shard() {
    let d = tmp("reshard");
    let sweep = Sweep::load(&write(&d, "s.toml", LINEAR)).unwrap();
    // shard 1 of 2 holds cases 0 and 2; then the folders are run as 3 shards (case 2 is shard 3/3's)
    run(&sweep, &d.join("1"), Shard { index: 1, count: 2 }, 1);
    let dirs: Vec<PathBuf> = (1..=3).map(|i| d.join(i.to_string())).collect();
    for (i, dir) in dirs.iter().enumerate() {
        run(
            &sweep,
            dir,
            Shard {
                index: i + 1,
                count: 3,
            },
            1,
        );
    }
    let merged = merge(&dirs, &d.join("merged")).unwrap();
    let whole = run(&sweep, &d.join("whole"), Shard::ALL, 2);
    assert_eq!(merged, whole.table);
    // a damaged manifest is refused, not a panic
    let m = d.join("2/sweep.json");
    let text =
        std::fs::read_to_string(&m)
            .unwrap()
            .replacen("\"numeric\": [", "\"numeric\": [true, ", 1);
    std::fs::write(&m, text).unwrap();
    assert!(matches!(
        merge(&dirs, &d.join("m2")),
        Err(SweepError::Record { .. })
    ));
}

/// The integrator is a scenario key like any other (`integrator.method`): each case runs with its own (the explicit
/// one factorises nothing), and the two are different inputs for resumption.
#[test]
fn the_integrator_is_a_grid_key() {
    let d = tmp("integrator");
    write(
        &d,
        "base.toml",
        "case = \"b\"\nspeed_m_s = 20.0\ndistance_m = 4.0\n[friction]\nadapter = [[0.4, 0.3]]\n",
    );
    let file = write(
        &d,
        "s.toml",
        "base = \"base.toml\"\nanalysis = \"run\"\n[grid]\n\"integrator.method\" = [\"ros2\", \"bs32\"]\n",
    );
    let sweep = Sweep::load(&file).unwrap();
    assert_eq!(sweep.cases.len(), 2);
    assert_ne!(
        sweep.inputs_hash(&sweep.cases[0]),
        sweep.inputs_hash(&sweep.cases[1]),
        "ros2 and bs32 are different inputs"
    );
    let out = d.join("out");
    let o = run(&sweep, &out, Shard::ALL, 2);
    assert_eq!((o.total, o.ran, o.failed), (2, 2, 0));
    let key = sweep
        .keys
        .iter()
        .position(|k| k == "integrator.method")
        .unwrap();
    for c in &sweep.cases {
        let r = exec::read_record(&out, c, &sweep.fingerprint)
            .unwrap()
            .unwrap();
        assert_eq!(r.status, Status::Ok);
        let fact = r.figures["factorisations"].as_f64().unwrap();
        match &c.values[key] {
            Cell::Text(t) if t == "bs32" => assert_eq!(fact, 0.0, "{r:?}"),
            Cell::Text(t) if t == "ros2" => assert!(fact > 0.0, "{r:?}"),
            other => panic!("{other:?}"),
        }
    }
    let again = run(&sweep, &out, Shard::ALL, 2);
    assert_eq!((again.reused, again.ran), (2, 0));
    // the linear analysis integrates nothing: an integrator key there is refused, naming it
    let linear = write(
        &d,
        "l.toml",
        "base = \"base.toml\"\nanalysis = \"critical-speed\"\n[grid]\n\"integrator.method\" = [\"ros2\", \"bs32\"]\n",
    );
    match Sweep::load(&linear) {
        Err(e @ SweepError::Key { .. }) => {
            assert!(e.to_string().contains("integrator.method"), "{e}")
        }
        other => panic!("{other:?}"),
    }
}
