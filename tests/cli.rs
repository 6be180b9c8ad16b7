//! The command-line contracts (names and formats that acceptance tests use).

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_threepiece"))
}

/// Runs `cmd` and returns its output, failing the test with its stderr when it does not succeed.
fn succeeded(cmd: &mut Command) -> std::process::Output {
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// A JSON output file, failing the test with its path when it cannot be read or parsed.
fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A built-in case printed as a scenario file (`threepiece cases --print NAME`).
fn printed_case(name: &str) -> String {
    String::from_utf8(succeeded(bin().args(["cases", "--print", name])).stdout).unwrap()
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("threepiece-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn contact_table_writes_the_promised_columns_and_plots() {
    let d = tmp("table");
    let out = d.join("sub").join("table.csv");
    let st = bin()
        .args([
            "contact-table",
            "--wheel",
            "s1002",
            "--rail",
            "uic60",
            "--out",
        ])
        .arg(&out)
        .args(["--y-step-mm", "0.5"])
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    for col in [
        "y_mm",
        "roll_rad",
        "z_mm",
        "left_radius_mm",
        "left_contact_angle_rad",
        "left_contact_y_mm",
        "right_radius_mm",
        "right_contact_angle_rad",
        "right_contact_y_mm",
        "left2_radius_mm",
    ] {
        assert!(head.contains(&col), "column {col} in {head:?}");
    }
    assert_eq!(text.lines().count(), 1 + 41);
    for p in [
        "table_delta_r.svg",
        "table_contact_angles.svg",
        "table_contact_positions.svg",
        "table_delta_r.png",
        "table_contact_positions.png",
    ] {
        assert!(d.join("sub").join(p).exists(), "{p}");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn conicity_from_a_delta_r_file_and_from_profiles() {
    let d = tmp("conicity");
    let f = d.join("dr.txt");
    // pure cones of 0.1: Delta r = 0.2 y
    let text: String = (-80..=80)
        .map(|i| format!("{} {}\n", i as f64 / 10.0, 0.02 * i as f64))
        .collect();
    std::fs::write(&f, text).unwrap();
    let o = bin()
        .args(["conicity", "--delta-r"])
        .arg(&f)
        .args(["--amplitudes-mm", "1:1:9"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let s = String::from_utf8(o.stdout).unwrap();
    let mut lines = s.lines();
    assert_eq!(lines.next(), Some("amplitude_mm,tan_gamma_e"));
    for l in lines.by_ref().take(8) {
        let v: f64 = l.split(',').nth(1).unwrap().parse().unwrap();
        assert!((v - 0.1).abs() < 1e-6, "{l}");
    }
    assert_eq!(
        lines.next(),
        Some("9.000,unreachable"),
        "beyond the data: reported, not extrapolated"
    );
    let o = bin()
        .args([
            "conicity",
            "--wheel",
            "s1002",
            "--rail",
            "uic60",
            "--amplitudes-mm",
            "3:1:3",
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    let s = String::from_utf8(o.stdout).unwrap();
    let v: f64 = s
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(v > 0.05 && v < 0.5, "S1002/UIC60 conicity at 3 mm: {v}");
    // a shipped MiniProf pair by name, with the plot: the averaged AAR wheel's 1:20 tread on the averaged high rail
    let stem = d.join("na");
    let o = bin()
        .args([
            "conicity",
            "--wheel",
            "na-avg-wheel",
            "--rail",
            "na-avg-hr",
            "--gauge-mm",
            "1435.1",
            "--gauge-depth-mm",
            "15.875",
            "--flange-back-mm",
            "1347.4",
            "--flange-back-position-mm",
            "0",
            "--amplitudes-mm",
            "3:1:5",
            "--plot",
        ])
        .arg(&stem)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8(o.stdout).unwrap();
    for l in s.lines().skip(1) {
        let v: f64 = l.split(',').nth(1).unwrap().parse().unwrap();
        assert!((v - 0.05).abs() < 0.01, "a 1:20 tread: {l}");
    }
    assert!(d.join("na.png").exists() && d.join("na.svg").exists());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn bad_input_fails_with_a_message_not_a_panic() {
    let o = bin()
        .args([
            "contact-table",
            "--wheel",
            "/no/such.prw",
            "--rail",
            "uic60",
            "--out",
            "/tmp/x.csv",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(e.contains("/no/such.prw") && !e.contains("panicked"), "{e}");
    let o = bin()
        .args(["equilibrium", "--params", "/no/such.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let o = bin().args(["no-such-command"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    // numbers that used to panic or hang: refused with a message naming the argument, quickly
    let d = tmp("badnum");
    let bad_vehicle = d.join("v5.toml");
    std::fs::write(
        &bad_vehicle,
        "case = \"x\"\nvehicle = 5\nspeed_m_s = 20.0\ndistance_m = 10.0\n",
    )
    .unwrap();
    let no_pairs = d.join("empty_pairs.toml");
    std::fs::write(
        &no_pairs,
        "case = \"x\"\nspeed_m_s = 20.0\ndistance_m = 10.0\n[friction]\nadapter = []\n",
    )
    .unwrap();
    let out = d.join("out");
    let (bv, np, od) = (
        bad_vehicle.display().to_string(),
        no_pairs.display().to_string(),
        out.display().to_string(),
    );
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["critical-speed", "4.1", "--v-max", "inf", "--out", &od],
            "--v-max",
        ),
        (
            vec!["critical-speed", "4.1", "--v-min", "0", "--out", &od],
            "--v-min",
        ),
        (
            vec![
                "conicity",
                "--wheel",
                "s1002",
                "--rail",
                "uic60",
                "--amplitudes-mm",
                "1:0.1:inf",
            ],
            "--amplitudes-mm",
        ),
        (
            vec![
                "conicity",
                "--wheel",
                "s1002",
                "--rail",
                "uic60",
                "--amplitudes-mm",
                "1:1e-9:7",
            ],
            "--amplitudes-mm",
        ),
        (vec!["eigen", "4.1", "--speed", "0"], "--speed"),
        (
            vec!["run", "4.1", "--rtol=-1", "--distance-m", "1", "--out", &od],
            "--rtol",
        ),
        (
            vec![
                "run",
                "4.1",
                "--rtol=inf",
                "--distance-m",
                "1",
                "--out",
                &od,
            ],
            "--rtol",
        ),
        (vec!["run", &bv, "--out", &od], "vehicle"),
        (vec!["run", &np, "--out", &od], "friction.adapter"),
        (
            vec!["critical-speed", &np, "--method", "nonlinear", "--out", &od],
            "friction.adapter",
        ),
    ];
    for (args, what) in cases {
        let t = std::time::Instant::now();
        let o = bin().args(&args).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains(what) && !e.contains("panicked"), "{args:?}: {e}");
        assert!(
            t.elapsed().as_secs() < 30,
            "{args:?} took {:?}",
            t.elapsed()
        );
    }
    std::fs::remove_dir_all(&d).ok();
}

/// SIGTERM (Slurm at a time limit, `kill`) stops `run` at its next step with the outputs so far written: the
/// history up to the signal and a summary that says where it stopped; exit code 1 (a run that failed).
#[test]
fn sigterm_stops_a_run_with_its_outputs_kept() {
    let d = tmp("sigterm");
    let child = bin()
        .args(["run", "4.2", "--out"])
        .arg(&d)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted at t ="), "{stderr}");
    let summary = std::fs::read_to_string(d.join("summary.json")).unwrap();
    assert!(summary.contains("by SIGTERM"), "{summary}");
    let rows = std::fs::read_to_string(d.join("history.csv"))
        .unwrap()
        .lines()
        .count();
    // 1 km at 20 m/s, a row every 0.5 m: 2001 rows when complete; some, not all
    assert!(rows > 2 && rows < 2001, "{rows} rows");
    assert!(d.join("history.parquet").exists());
    std::fs::remove_dir_all(&d).ok();
}

/// `cases --print NAME` prints a built-in case as a scenario file: saved and loaded, it is the built-in case (the
/// vehicle and the friction file resolved as built-in names); an unknown name is an error naming the known ones.
#[test]
fn a_printed_case_loads_as_the_built_in_one() {
    let d = tmp("print");
    for (name, _, _) in threepiece::scenario::BUILTIN {
        let out = bin().args(["cases", "--print", name]).output().unwrap();
        assert!(out.status.success(), "{name}");
        let file = d.join(format!("{name}.toml"));
        std::fs::write(&file, &out.stdout).unwrap();
        let printed = threepiece::scenario::Scenario::load(file.to_str().unwrap()).unwrap();
        let builtin = threepiece::scenario::Scenario::load(name).unwrap();
        assert_eq!(format!("{printed:?}"), format!("{builtin:?}"), "{name}");
    }
    let out = bin().args(["cases", "--print", "4.9"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("4.9") && err.contains("4.4-1067"), "{err}");
}

/// `critical-speed --method nonlinear --ramp` with the branches locked at the default rtol warns that its ramp-down
/// is not accurate (measured: case 4.4's hunting died 3.3 m/s early, docs/performance.md); unlocked it does not.
/// A search over 30-31 m/s keeps the runs few.
#[test]
fn a_locked_ramp_down_warns() {
    let d = tmp("ramp_lock");
    let warned = |name: &str, flags: &[&str]| -> bool {
        let o = succeeded(
            bin()
                .args(["critical-speed", "4.4", "--method", "nonlinear", "--ramp"])
                .args(["--v-min", "30", "--v-max", "31", "--v-step", "1"])
                .args(flags)
                .arg("--out")
                .arg(d.join(name)),
        );
        String::from_utf8_lossy(&o.stderr)
            .contains("ramp-down with the friction laws' branches locked")
    };
    assert!(
        warned("l", &["--lock-modes"]),
        "no warning for a locked ramp-down"
    );
    assert!(!warned("u", &[]), "a warning for the unlocked ramp-down");
}

/// `run --lock-modes`, the scenario's `[integrator] lock_modes = true` and `--no-lock-modes` choose the
/// integration: locked by the flag or by the scenario gives the same steps, and `--no-lock-modes` on the locked
/// scenario gives the unlocked run's (case 4.4's first 30 m, its first pair at 23 m/s; `summary.json`'s step
/// counts). The default integrator follows: auto unlocked, ros2 where the branches are locked (a W-method's option).
#[test]
fn lock_modes_from_the_flag_or_the_scenario() {
    let d = tmp("lock");
    let locked_file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/results/case_4.4_locked.toml"
    );
    let steps = |name: &str, case: &str, flags: &[&str]| -> (u64, u64, String) {
        let out = d.join(name);
        succeeded(
            bin()
                .args(["run", case, "--distance-m", "30"])
                .args(flags)
                .arg("--out")
                .arg(&out),
        );
        let s = read_json(&out.join("mu_0.4_0.3_v23").join("summary.json"));
        (
            s["steps"].as_u64().unwrap(),
            s["rejected_steps"].as_u64().unwrap(),
            s["integrator"].as_str().unwrap().to_string(),
        )
    };
    let unlocked = steps("u", "4.4", &[]);
    let by_flag = steps("f", "4.4", &["--lock-modes"]);
    let by_file = steps("s", locked_file, &[]);
    let file_off = steps("o", locked_file, &["--no-lock-modes"]);
    assert_eq!(by_flag, by_file);
    assert_eq!(file_off, unlocked);
    assert_eq!(unlocked.2, "auto", "the default integrator");
    assert_eq!(
        by_flag.2, "ros2",
        "the default integrator with the branches locked"
    );
    // locking changes the integration: against ROS2 unlocked, the integrator the locked run takes
    let ros2 = steps("r", "4.4", &["--integrator", "ros2"]);
    assert_eq!(ros2.2, "ros2");
    assert_ne!(
        (by_flag.0, by_flag.1),
        (ros2.0, ros2.1),
        "locking changed nothing in 30 m with switches"
    );
    let st = bin()
        .args(["run", "4.4", "--lock-modes", "--no-lock-modes"])
        .output()
        .unwrap();
    assert!(!st.status.success(), "both flags at once were accepted");
}

/// `parameter-study --integrator` reaches its searches and is recorded in `parameter_study.json` with the tolerance
/// and the locking: bs32 named, and ros2 by default with `--lock-modes` (case 4.4's empty wagon, 0.25/0.2, searched
/// over 16-18 m/s on 120 m).
#[test]
fn parameter_study_takes_the_integrator() {
    let d = tmp("ps_integrator");
    let text = printed_case("4.4");
    let short = text
        .replace("v_max_m_s = 34.0", "v_max_m_s = 18.0")
        .replace("distance_m = 300.0", "distance_m = 120.0");
    assert_ne!(short, text);
    let case = d.join("c.toml");
    std::fs::write(&case, short).unwrap();
    let study = |name: &str, flags: &[&str]| -> serde_json::Value {
        let out = d.join(name);
        succeeded(
            bin()
                .args(["parameter-study", "--case"])
                .arg(&case)
                .args(["--pairs", "0.25/0.2", "--vehicles", "empty"])
                .args(flags)
                .arg("--out")
                .arg(&out),
        );
        read_json(&out.join("parameter_study.json"))
    };
    let bs32 = study("bs32", &["--integrator", "bs32"]);
    assert_eq!(bs32["integrator"].as_str(), Some("bs32"), "{bs32}");
    assert_eq!(bs32["rtol"].as_f64(), Some(1e-3));
    assert_eq!(bs32["lock_modes"].as_bool(), Some(false));
    let locked = study("locked", &["--lock-modes"]);
    assert_eq!(locked["integrator"].as_str(), Some("ros2"), "{locked}");
    assert_eq!(locked["lock_modes"].as_bool(), Some(true));
}

/// `critical-speed --rtol` reaches the nonlinear search's runs and is recorded in `critical_speed.json` with the
/// locking: a looser tolerance takes fewer steps at every speed tried (ROS2, an error-controlled integration, the
/// same runs otherwise), the default records the scenario's 1e-3; refused with the linear method and outside (0, 0.1].
#[test]
fn critical_speed_takes_the_integrators_tolerance() {
    let d = tmp("cs_rtol");
    let search = |name: &str, flags: &[&str]| -> serde_json::Value {
        let out = d.join(name);
        succeeded(
            bin()
                .args(["critical-speed", "4.4", "--method", "nonlinear"])
                .args(["--v-min", "16", "--v-max", "18", "--v-step", "2"])
                // ROS2: auto's segments may turn to bs32 at a looser tolerance, which can take more steps
                .args(["--integrator", "ros2"])
                .args(flags)
                .arg("--out")
                .arg(&out),
        );
        read_json(&out.join("critical_speed.json"))
    };
    let steps = |j: &serde_json::Value| -> Vec<(f64, u64)> {
        j["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                (
                    r["speed_m_s"].as_f64().unwrap(),
                    r["steps"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    let (base, loose) = (search("base", &[]), search("loose", &["--rtol", "4e-3"]));
    assert_eq!(base["rtol"].as_f64(), Some(1e-3));
    assert_eq!(loose["rtol"].as_f64(), Some(4e-3));
    assert_eq!(loose["lock_modes"].as_bool(), Some(false));
    let locked = search("locked", &["--rtol", "4e-3", "--lock-modes"]);
    assert_eq!(locked["lock_modes"].as_bool(), Some(true));
    let (sb, sl) = (steps(&base), steps(&loose));
    assert!(!sb.is_empty() && sb.len() == sl.len(), "{sb:?} {sl:?}");
    for ((vb, nb), (vl, nl)) in sb.iter().zip(&sl) {
        assert_eq!(vb, vl);
        assert!(
            nl < nb,
            "{vl} m/s: {nl} steps at rtol 4e-3 against {nb} at 1e-3"
        );
    }
    for (flags, expect) in [
        (&["--rtol", "2e-3"][..], "applies to --method nonlinear"),
        (&["--method", "nonlinear", "--rtol", "0.5"][..], "(0, 0.1]"),
        (&["--method", "nonlinear", "--rtol=-1e-3"][..], "(0, 0.1]"),
    ] {
        let o = bin()
            .args(["critical-speed", "4.4"])
            .args(flags)
            .arg("--out")
            .arg(d.join("bad"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{flags:?}: {err}");
        assert!(err.contains(expect), "{flags:?}: {err}");
    }
}

/// The explicit integrators from the command line and the scenario: `run --integrator bs32|rk4`, `--step-ms`,
/// `[integrator] method`, `critical-speed --integrator`; the settings that do not apply to the chosen integrator are
/// refused with a message naming them.
#[test]
fn the_explicit_integrators_and_their_refusals() {
    let d = tmp("explicit");
    let summary =
        |out: &std::path::Path| -> serde_json::Value { read_json(&out.join("summary.json")) };
    // rk4 at a given fixed step: exactly distance / speed / step steps, none rejected, no factorisation
    let out = d.join("rk4");
    succeeded(
        bin()
            .args(["run", "4.2", "--distance-m", "4", "--integrator", "rk4"])
            .args(["--step-ms", "0.25", "--out"])
            .arg(&out),
    );
    let s = summary(&out);
    assert_eq!(
        s["steps"].as_u64(),
        Some(800),
        "4 m at 20 m/s in 0.25 ms steps"
    );
    assert_eq!(s["rejected_steps"].as_u64(), Some(0));
    assert_eq!(s["factorisations"].as_u64(), Some(0));
    assert_eq!(s["integrator"].as_str(), Some("rk4"));
    assert_eq!(s["fixed_step_ms"].as_f64(), Some(0.25));
    // bs32 chosen by the scenario: error-controlled, no factorisation
    let sc = d.join("bs32.toml");
    let text = printed_case("4.2");
    std::fs::write(&sc, format!("{text}\n[integrator]\nmethod = \"bs32\"\n")).unwrap();
    let out = d.join("bs32");
    succeeded(
        bin()
            .args(["run"])
            .arg(&sc)
            .args(["--distance-m", "4", "--out"])
            .arg(&out),
    );
    let s = summary(&out);
    assert_eq!(s["factorisations"].as_u64(), Some(0), "{s}");
    assert!(s["steps"].as_u64().unwrap() > 0);
    let bad_sc = d.join("bad.toml");
    std::fs::write(
        &bad_sc,
        format!("{text}\n[integrator]\nmethod = \"euler\"\n"),
    )
    .unwrap();
    let locked_sc = d.join("locked.toml");
    std::fs::write(
        &locked_sc,
        format!("{text}\n[integrator]\nmethod = \"rk4\"\nlock_modes = true\n"),
    )
    .unwrap();
    let (bad, locked) = (
        bad_sc.display().to_string(),
        locked_sc.display().to_string(),
    );
    for (args, expect) in [
        (
            vec!["run", "4.2", "--integrator", "rk4", "--rtol", "1e-3"],
            "--rtol",
        ),
        (
            vec!["run", "4.2", "--integrator", "rk4", "--step-ms", "0"],
            "(0, 10] ms",
        ),
        (
            vec!["run", "4.2", "--integrator", "rk4", "--step-ms", "NaN"],
            "(0, 10] ms",
        ),
        (
            vec!["run", "4.2", "--step-ms", "0.5"],
            "explicit integrators",
        ),
        (
            vec!["run", "4.2", "--integrator", "bs32", "--lock-modes"],
            "--no-lock-modes",
        ),
        (
            vec!["run", "4.2", "--integrator", "bs32", "--jac-age", "5"],
            "no Jacobian",
        ),
        (vec!["run", &bad], "integrator.method"),
        (vec!["run", &locked], "lock_modes"),
        (
            vec!["critical-speed", "4.4", "--integrator", "bs32"],
            "--method nonlinear",
        ),
        (
            vec![
                "critical-speed",
                "4.4",
                "--method",
                "nonlinear",
                "--integrator",
                "rk4",
            ],
            "integrator.method",
        ),
        (
            vec!["run", "4.2", "--integrator", "auto", "--lock-modes"],
            "--no-lock-modes",
        ),
        (
            vec!["run", "4.2", "--integrator", "auto", "--step-ms", "0.5"],
            "explicit integrators",
        ),
        (
            vec!["parameter-study", "--integrator", "rk4"],
            "integrator.method",
        ),
        (
            vec!["parameter-study", "--integrator", "auto", "--lock-modes"],
            "--no-lock-modes",
        ),
    ] {
        let o = bin()
            .args(&args)
            .arg("--out")
            .arg(d.join("refused"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(expect) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
    // a fixed step beyond RK4's stability limit: the run stops with the time, the cause and the hint, and keeps its
    // outputs so far
    let out = d.join("unstable");
    let o = bin()
        .args([
            "run",
            "4.2",
            "--distance-m",
            "40",
            "--integrator",
            "rk4",
            "--step-ms",
            "2",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("stability limit") && err.contains("--step-ms") && err.contains("t = "),
        "{err}"
    );
    let s = summary(&out);
    assert!(
        s["error"].as_str().unwrap().contains("stability limit"),
        "{s}"
    );
    assert!(out.join("history.csv").exists());
    // critical-speed records the integrator it ran
    let out = d.join("cs");
    succeeded(
        bin()
            .args([
                "critical-speed",
                "4.4",
                "--method",
                "nonlinear",
                "--integrator",
                "bs32",
            ])
            .args(["--v-min", "16", "--v-max", "18", "--v-step", "2", "--out"])
            .arg(&out),
    );
    let j = read_json(&out.join("critical_speed.json"));
    assert_eq!(j["integrator"].as_str(), Some("bs32"));
}
