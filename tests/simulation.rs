//! The wagon running on track: equilibrium on perfect track, steady curving against the cant deficiency and
//! mirror symmetry, integration accuracy against a 100 times tighter tolerance, and every built-in case end to end.

use std::process::Command;
use threepiece::integrate::{Method, Options};
use threepiece::scenario::Scenario;
use threepiece::simulate::{self, History};
use threepiece::track::{Section, Track};

/// The default options with ROS2 alone, the W-method (the default before the fourteenth session; auto since).
fn ros2() -> Options {
    Options {
        method: Method::Ros2,
        ..Options::default()
    }
}

fn table() -> threepiece::contact::table::ContactTable {
    simulate::default_table(0.425).unwrap()
}

/// The default table with a yaw dimension of +-4 mrad in 1 mrad steps.
fn yaw_table() -> threepiece::contact::table::ContactTable {
    simulate::scenario_table(&scenario(
        "case = \"yawed\"\nspeed_m_s = 20.0\ndistance_m = 10.0\n[contact]\nyaw_max_mrad = 4.0\nyaw_step_mrad = 1.0\n",
    ))
    .unwrap()
}

fn run(sc: &Scenario, distance: f64, opts: &Options) -> (History, simulate::RunSummary) {
    simulate::run_variant(sc, sc.adapter_pairs[0], &table(), distance, opts, None)
        .map_err(|e| e.2)
        .unwrap()
}

fn scenario(text: &str) -> Scenario {
    Scenario::from_toml_str(
        text,
        std::path::Path::new("test.toml"),
        std::path::Path::new("."),
    )
    .unwrap()
}

#[test]
fn perfect_straight_track_keeps_the_equilibrium() {
    let sc = scenario("case = \"still\"\nspeed_m_s = 20.0\ndistance_m = 20.0\n");
    let (h, s) = run(&sc, 20.0, &Options::default());
    for w in 1..=4 {
        let y = h.column(&format!("wheelset_{w}_y_m")).unwrap();
        assert!(
            y.iter().all(|v| v.abs() < 1e-9),
            "wheelset {w} drifts: {:e}",
            y.iter().fold(0.0f64, |m, v| m.max(v.abs()))
        );
    }
    for a in &s.adapters {
        assert_eq!(a.stuck_fraction, 1.0, "{}: no spurious sliding", a.name);
        assert!(
            a.max_rel_disp_lat_m < 1e-6 && a.max_rel_disp_long_m < 1e-5,
            "{a:?}"
        );
    }
}

/// Steady curving in the curve of case 4.3 (R 500 m, 100 mm cant, 60 m transition, 20 m/s), entered gently from
/// the straight-track equilibrium; 140 m of the curve body.
fn steady_curve(direction: f64) -> History {
    let mut sc = scenario(
        "case = \"curve\"\nspeed_m_s = 20.0\ndistance_m = 210.0\noutput_interval_m = 0.25\n",
    );
    sc.track = Track::new(
        vec![
            Section::Straight { length: 10.0 },
            Section::Transition {
                length: 60.0,
                curvature: direction / 500.0,
                superelevation: 0.1,
            },
            Section::Curve {
                length: 1e5,
                curvature: direction / 500.0,
                superelevation: 0.1,
            },
        ],
        0.75,
    );
    run(&sc, 210.0, &Options::default()).0
}

/// Mean over the last third of the run (3.5 s, in the curve body): the car body keeps a small roll/sway vibration
/// on its locked suspension, which the mean averages out.
fn tail_mean(v: &[f64]) -> f64 {
    let n = v.len() / 3;
    v[v.len() - n..].iter().sum::<f64>() / n as f64
}

#[test]
fn steady_curving_meets_the_cant_deficiency_and_mirrors() {
    let left = steady_curve(1.0);
    let right = steady_curve(-1.0);
    // car body lateral acceleration in the track plane: V^2/R - g h / (2 b0)
    let b0 = 0.75;
    let expected = 20.0f64.powi(2) / 500.0 - threepiece::GRAVITY * 0.1 / (2.0 * b0);
    let acc_l = tail_mean(&left.column("carbody_lat_acc_m_s2").unwrap());
    let acc_r = tail_mean(&right.column("carbody_lat_acc_m_s2").unwrap());
    assert!(
        (acc_l - expected).abs() < 0.1 * expected,
        "left curve: {acc_l} m/s^2, cant deficiency {expected}"
    );
    assert!(
        (acc_r + expected).abs() < 0.1 * expected,
        "right curve: {acc_r} m/s^2"
    );
    // mirror image: wheelset shifts and adapter forces change sign / swap sides. The two runs are mirror images to
    // round-off at first and drift apart slowly where the stick-slip switching amplifies round-off: 10 %
    for w in 1..=4 {
        let (yl, yr) = (
            tail_mean(&left.column(&format!("wheelset_{w}_y_m")).unwrap()),
            tail_mean(&right.column(&format!("wheelset_{w}_y_m")).unwrap()),
        );
        assert!(
            (yl + yr).abs() < 0.1 * yl.abs() + 5e-5,
            "wheelset {w}: {yl} vs {yr}"
        );
    }
    // the steady curving wheel forces: Y of the outer and inner leading wheels swap sides and change sign
    for (wl, wr) in [
        ("wheel_1R_Y_N", "wheel_1L_Y_N"),
        ("wheel_1L_Y_N", "wheel_1R_Y_N"),
    ] {
        let (a, b) = (
            tail_mean(&left.column(wl).unwrap()),
            -tail_mean(&right.column(wr).unwrap()),
        );
        assert!(
            (a - b).abs() < 0.1 * a.abs().max(b.abs()) + 200.0,
            "{wl} {a} vs {wr} {b}"
        );
    }
    // the stuck adapters' forces are statically indeterminate (they keep what the transition left in the stick
    // springs) and the leading wheelset runs in flange contact with a small impact oscillation that amplifies the
    // round-off between the two runs: their mirror agreement is judged against the scale that decides stick or
    // slip, 2 % of the kinetic limit mu_k N (0.3 x 84 kN), on top of 10 %
    let limit = 0.3 * 84e3;
    for (al, ar, sign) in [
        ("adapter_1R_flong_N", "adapter_1L_flong_N", 1.0),
        ("adapter_1R_flat_N", "adapter_1L_flat_N", -1.0),
    ] {
        let fl = tail_mean(&left.column(al).unwrap());
        let fr = sign * tail_mean(&right.column(ar).unwrap());
        assert!(
            (fl - fr).abs() < 0.1 * fl.abs().max(fr.abs()) + 0.02 * limit,
            "{al} (left curve) {fl} vs {ar} (right curve) {fr}"
        );
    }
}

#[test]
fn default_tolerance_agrees_with_a_100_times_tighter_one() {
    // the irregularity starts ahead of the leading wheelset (6 m ahead of the car body centre at t = 0)
    let text = "case = \"tol\"\nspeed_m_s = 20.0\ndistance_m = 12.0\noutput_interval_m = 0.1\n[irregularity]\ntype = \"sinusoidal\"\ncomponent = \"crosslevel\"\namplitude_mm = 10.0\nwavelength_m = 15.0\nstart_m = 10.0\ncycles = 2\n";
    let sc = scenario(text);
    // the default (auto since the fourteenth session) and ROS2 alone (the default before), each against the same
    // ROS2 run 100 times tighter
    let o = Options::default();
    let ros2 = ros2();
    let (b, _) = run(&sc, 12.0, &ros2.tighter(100.0));
    // stated bound: displacements within 2 % of their range over the run, forces (which carry the
    // high-frequency content of the stick springs and the contact) within 15 %; measured 0.5 %, 7 % and 11 % (ROS2)
    for opts in [o, ros2] {
        let (a, _) = run(&sc, 12.0, &opts);
        for (col, frac, floor) in [
            ("wheelset_1_y_m", 0.02, 1e-6),
            ("adapter_1R_flat_N", 0.15, 100.0),
            ("wheel_1R_Q_N", 0.15, 100.0),
        ] {
            let (diff, range) = (largest_difference(&a, &b, col), range_of(&b, col));
            assert!(
                diff <= frac * range + floor,
                "{}: {col}: largest difference {diff:e} over a range of {range:e}",
                opts.method.name()
            );
        }
    }
}

/// The explicit methods agree with the same 100 times tighter ROS2 run within the default tolerance's bounds
/// above: RK4 at its default fixed step (integrate::RK4_STEP), the Bogacki-Shampine pair and `auto` (the two in
/// turns) at the default tolerance (a validation against a converged solution, with the same stated bounds).
#[test]
fn the_explicit_methods_agree_with_a_tight_run() {
    let text = "case = \"tol\"\nspeed_m_s = 20.0\ndistance_m = 12.0\noutput_interval_m = 0.1\n[irregularity]\ntype = \"sinusoidal\"\ncomponent = \"crosslevel\"\namplitude_mm = 10.0\nwavelength_m = 15.0\nstart_m = 10.0\ncycles = 2\n";
    let sc = scenario(text);
    let o = ros2();
    let (b, _) = run(&sc, 12.0, &o.tighter(100.0));
    for method in [Method::Rk4, Method::Bs32, Method::Auto] {
        let (a, sa) = run(&sc, 12.0, &Options { method, ..o });
        if method == Method::Auto {
            // its first segment is ROS2's
            assert!(sa.factorisations > 0, "{sa:?}");
        } else {
            assert_eq!(
                sa.factorisations, 0,
                "{method:?}: an explicit method solves nothing"
            );
        }
        if method == Method::Rk4 {
            assert_eq!(
                sa.jacobian_evaluations, 1,
                "one Jacobian, at the start, for the step's stability limit"
            );
            assert_eq!(sa.rejected_steps, 0, "fixed steps");
            // the step is at most 0.5 ms, below the stability limit from the start's spectrum
            let h = 1e-3 * sa.fixed_step_ms.expect("rk4 records its step");
            assert!(h <= threepiece::integrate::RK4_STEP * (1.0 + 1e-12), "{h}");
            assert_eq!(
                sa.steps,
                (0.6 / h - 1e-9).ceil() as usize,
                "0.6 s in steps of {h}"
            );
            assert_eq!(sa.integrator, "rk4");
        } else if method == Method::Bs32 {
            assert_eq!(sa.jacobian_evaluations, 0);
        }
        for (col, frac, floor) in [
            ("wheelset_1_y_m", 0.02, 1e-6),
            ("adapter_1R_flat_N", 0.15, 100.0),
            ("wheel_1R_Q_N", 0.15, 100.0),
        ] {
            let (diff, range) = (largest_difference(&a, &b, col), range_of(&b, col));
            eprintln!("{method:?} {col}: largest difference {diff:e} over a range of {range:e}");
            assert!(
                diff <= frac * range + floor,
                "{method:?} {col}: largest difference {diff:e} over a range of {range:e}"
            );
        }
    }
}

#[test]
fn every_built_in_case_runs_and_writes_its_outputs() {
    let root = std::env::temp_dir().join(format!("threepiece-cases-{}", std::process::id()));
    for case in ["4.1", "4.2", "4.3", "4.4"] {
        let out = root.join(case);
        let st = Command::new(env!("CARGO_BIN_EXE_threepiece"))
            .args(["run", case, "--out"])
            .arg(&out)
            .args(["--distance-m", "15"])
            .status()
            .unwrap();
        assert!(st.success(), "case {case}");
        for f in [
            "history.csv",
            "summary.json",
            "friction_forces.svg",
            "resultant_friction.svg",
            "relative_displacement.svg",
            "wheelset_lateral.svg",
            "friction_forces.png",
            "wheelset_lateral.png",
        ] {
            assert!(out.join(f).exists(), "case {case}: {f}");
        }
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        for k in ["case", "speed_m_s", "distance_m", "wall_time_s", "steps"] {
            assert!(s.get(k).is_some(), "case {case}: summary.json has {k}");
        }
        let ad = s["adapters"].as_array().unwrap();
        assert_eq!(ad.len(), 8);
        for k in [
            "name",
            "stuck_fraction",
            "max_rel_disp_long_m",
            "max_rel_disp_lat_m",
            "hit_stop",
        ] {
            assert!(ad[0].get(k).is_some(), "adapter field {k}");
        }
        // stick, static limit and slip partition the run, for adapters and wedges; the travel is a length
        let wd = s["wedges"].as_array().unwrap();
        assert_eq!(wd.len(), 8);
        for e in ad.iter().chain(wd) {
            let f = |k: &str| e[k].as_f64().unwrap();
            let sum = f("stuck_fraction") + f("static_limit_fraction") + f("slip_fraction");
            assert!(
                (sum - 1.0).abs() < 1e-12,
                "case {case} {}: fractions sum to {sum}",
                e["name"]
            );
            assert!(f("slider_travel_m") >= 0.0);
        }
        let head = std::fs::read_to_string(out.join("history.csv")).unwrap();
        let head = head.lines().next().unwrap();
        for c in [
            "adapter_1R_flong_N",
            "adapter_1R_fstatic_N",
            "adapter_1R_state",
            "adapter_1R_dx_m",
            "wheelset_1_y_m",
            "wheelset_1_yaw_rad",
            "wheel_1R_Y_N",
            "wheel_1R_Q_N",
            "wheel_1R_YQ",
        ] {
            assert!(head.split(',').any(|h| h == c), "case {case}: column {c}");
        }
    }
    // 4.1 has two friction pairs, each in its own folder, and both in the summary
    assert!(root
        .join("4.1")
        .join("mu_0.25_0.2")
        .join("history.csv")
        .exists());
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("4.1").join("summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(s["variants"].as_array().unwrap().len(), 2);
    // 4.4: both pairs at both speeds, and the leading wheelsets of all four in one plot (Figs. 22-23)
    for d in ["mu_0.4_0.3_v26", "mu_0.25_0.2_v23"] {
        assert!(
            root.join("4.4")
                .join(d)
                .join("wheelset_lateral.svg")
                .exists(),
            "4.4/{d}"
        );
    }
    assert!(root
        .join("4.4")
        .join("wheelset_1_lateral_all_variants.png")
        .exists());
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("4.4").join("summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(s["variants"].as_array().unwrap().len(), 4);
    let o = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .arg("cases")
        .output()
        .unwrap();
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.contains("4.1")
            && text.contains("4.2")
            && text.contains("4.3")
            && text.contains("4.4")
    );
    let o = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args(["run", "no-such-case", "--out"])
        .arg(root.join("x"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8(o.stderr)
        .unwrap()
        .contains("unknown case"));
    std::fs::remove_dir_all(&root).ok();
}

/// The loaded wagon at 20 m/s before a cross-level wave of 12 mm and 8 m from 10 m (4 cycles): the system and its
/// equilibrium.
fn cross_level_system() -> (threepiece::system::System, Vec<f64>) {
    cross_level_system_with(table())
}

/// [`cross_level_system`] with the contact table `table`.
fn cross_level_system_with(
    table: threepiece::contact::table::ContactTable,
) -> (threepiece::system::System, Vec<f64>) {
    loaded_system_on(
        "[irregularity]\ntype = \"sinusoidal\"\ncomponent = \"crosslevel\"\namplitude_mm = 12.0\nwavelength_m = 8.0\nstart_m = 10.0\ncycles = 4\n",
        table,
    )
}

/// The loaded wagon at 20 m/s on straight track with the irregularity of the scenario text `irregularity` (its
/// `[irregularity]` table), with the contact table `table`: the system and its equilibrium.
fn loaded_system_on(
    irregularity: &str,
    table: threepiece::contact::table::ContactTable,
) -> (threepiece::system::System, Vec<f64>) {
    use threepiece::contact::creep::CreepLaw;
    use threepiece::system::{System, SystemConfig};
    let text = format!("case = \"jac\"\nspeed_m_s = 20.0\ndistance_m = 30.0\n{irregularity}");
    let sc = scenario(&text);
    let cfg = SystemConfig {
        params: sc.params.clone(),
        friction: sc.friction,
        table,
        creep_law: CreepLaw::ShenHedrickElkins,
        wheel_rail_mu: 0.3,
        track: sc.track.clone(),
        irregularities: sc.irregularities.clone(),
        speed: sc.speed,
        start: 0.0,
        contact_damping: simulate::CONTACT_DAMPING,
    };
    System::new(cfg).unwrap()
}

/// The empty wagon of case 4.4 at 32 m/s (it hunts there: the nonlinear critical speed of this pair is 30.4 m/s), with the first friction pair: the system and its
/// equilibrium.
fn empty_wagon_at_32() -> (threepiece::system::System, Vec<f64>) {
    let sc = Scenario::load("4.4").unwrap();
    let mut cfg = simulate::system_config(&sc, sc.adapter_pairs[0], &table());
    cfg.speed = 32.0;
    threepiece::system::System::new(cfg).unwrap()
}

#[test]
fn system_jacobian_equals_finite_differences_of_the_right_hand_side() {
    use threepiece::system::{System, N_X};
    // a state with every element loaded: 1 s into a cross-level irregularity
    let (mut sys, mut x) = cross_level_system();
    let t1 = 0.6;
    threepiece::integrate::integrate(
        &mut sys,
        &mut x,
        0.0,
        t1,
        1.0,
        &Options::default(),
        |_, _, _| {},
    )
    .unwrap();
    let mut j = nalgebra::DMatrix::zeros(N_X, N_X);
    sys.jacobian(t1, &x, &mut j).unwrap();
    let (mut fp, mut fm) = (vec![0.0; N_X], vec![0.0; N_X]);
    let mut worst: f64 = 0.0;
    // the branch of every friction element (adapters, wedge column faces and slopes, bowls, side bearers)
    let modes = |sys: &System| {
        let o = &sys.observed;
        (
            o.adapter_mode,
            o.wedge_mode,
            o.wedge_slope,
            o.bowl_mode,
            o.side_bearer_mode,
        )
    };
    sys.rhs(t1, &x, &mut fp, true).unwrap();
    let base = modes(&sys);
    let mut skipped = 0;
    for c in 0..N_X {
        let h = 1e-7 * x[c].abs().max(1e-3);
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[c] += h;
        xm[c] -= h;
        sys.rhs(t1, &xp, &mut fp, true).unwrap();
        let mp = modes(&sys);
        sys.rhs(t1, &xm, &mut fm, true).unwrap();
        let mm = modes(&sys);
        // skip columns where a friction element switches branch inside the difference: there the law is not
        // differentiable and the difference quotient measures the jump
        if mp != base || mm != base {
            skipped += 1;
            continue;
        }
        for r in 0..N_X {
            let fd = (fp[r] - fm[r]) / (2.0 * h);
            let scale = j.row(r).amax().max(fd.abs()).max(1.0);
            worst = worst.max((fd - j[(r, c)]).abs() / scale);
        }
    }
    // the assembled Jacobian leaves out the dG/dq terms (element forces times the change of the element
    // kinematics' Jacobian): relative to each row's largest entry they stay within 2 %. The friction and smooth
    // parts are analytic, so this checks them; the wheel/rail rows are themselves central differences of the same
    // contact code, so for them this is a regression guard of the assembly, not an independent check
    assert!(
        skipped < N_X / 10,
        "{skipped} of {N_X} columns switch a friction branch"
    );
    assert!(
        worst < 0.02,
        "largest relative difference {worst:e} ({skipped} columns skipped)"
    );
}

/// The largest difference between the wheel/rail part of the Jacobian by the chain rule and by differences
/// (relative to each row's largest entry, over the wheelsets' rows and columns), after checking that the rest of
/// the matrix is the same.
fn contact_jacobian_difference(sys: &mut threepiece::system::System, t: f64, x: &[f64]) -> f64 {
    use threepiece::system::N_X;
    let mut chain = nalgebra::DMatrix::zeros(N_X, N_X);
    let mut diff = nalgebra::DMatrix::zeros(N_X, N_X);
    sys.contact_jacobian_by_differences = false;
    sys.jacobian(t, x, &mut chain).unwrap();
    sys.contact_jacobian_by_differences = true;
    sys.jacobian(t, x, &mut diff).unwrap();
    sys.contact_jacobian_by_differences = false;
    let (mut worst, mut largest) = (0.0f64, 0.0f64);
    let (mut rest, mut rest_d) = (chain.clone(), diff.clone());
    // the wheelsets' rows and their columns
    for &b in &threepiece::layout::WHEELSETS {
        for r in (66 + 6 * b)..(66 + 6 * b + 6) {
            let scale = diff.row(r).amax().max(1.0);
            for c in (6 * b..6 * b + 6).chain(66 + 6 * b..66 + 6 * b + 6) {
                worst = worst.max((chain[(r, c)] - diff[(r, c)]).abs() / scale);
                largest = largest.max(diff[(r, c)].abs() / scale);
                rest[(r, c)] = 0.0;
                rest_d[(r, c)] = 0.0;
            }
        }
        // the velocity columns (contact damping and creep), relative to each column's largest entry in the block:
        // the rows' scale is the Hertz stiffness, which would hide them
        for c in 66 + 6 * b..66 + 6 * b + 6 {
            let rows = (66 + 6 * b)..(66 + 6 * b + 6);
            let scale = rows.clone().map(|r| diff[(r, c)].abs()).fold(0.0, f64::max);
            if scale > 0.0 {
                for r in rows {
                    worst = worst.max((chain[(r, c)] - diff[(r, c)]).abs() / scale);
                }
            }
        }
    }
    assert!(largest > 0.5, "the compared block is empty");
    assert_eq!(rest, rest_d, "the Jacobian outside the contact block");
    worst
}

/// The wheel/rail part of the Jacobian by the chain rule (the contact law's own derivatives: Hertz slope, contact
/// damping, creepages, creep law in (xi, N)) equals central differences of the same contact forces, in each
/// wheelset's 10 coordinates that hold the contact table: at the loaded wagon's equilibrium, 0.6 s into a
/// cross-level irregularity (both within 1e-6 of each row's largest entry), and on the empty wagon hunting at
/// 32 m/s (case 4.4, flange contact, creep forces saturated; within 2e-4, the differences' truncation error).
#[test]
fn contact_jacobian_by_the_chain_rule_equals_its_differences() {
    let (mut sys, x0) = cross_level_system();
    let worst = contact_jacobian_difference(&mut sys, 0.0, &x0);
    eprintln!("equilibrium: largest relative difference {worst:.3e}");
    assert!(worst < 1e-6, "equilibrium: {worst:e}");
    let mut x = x0.clone();
    // ROS2: the integration these checks were measured on (the states visited depend on the integrator)
    let opts = ros2();
    threepiece::integrate::integrate(&mut sys, &mut x, 0.0, 0.6, 1.0, &opts, |_, _, _| {}).unwrap();
    let worst = contact_jacobian_difference(&mut sys, 0.6, &x);
    eprintln!("cross-level: largest relative difference {worst:.3e}");
    assert!(worst < 1e-6, "cross-level: {worst:e}");
    // the same with a table in shift and yaw (the contact damping's rate takes the table's slopes in the yaw)
    let (mut sys_yaw, mut x) = cross_level_system_with(yaw_table());
    threepiece::integrate::integrate(&mut sys_yaw, &mut x, 0.0, 0.6, 1.0, &opts, |_, _, _| {})
        .unwrap();
    let worst = contact_jacobian_difference(&mut sys_yaw, 0.6, &x);
    eprintln!("cross-level, yaw table: largest relative difference {worst:.3e}");
    assert!(worst < 1e-6, "cross-level, yaw table: {worst:e}");
    // hunting, reached with each stage on its own friction branches, explicitly (the integration this check was
    // measured on; the Jacobian does not depend on the integration's locking, only the states visited do: with the
    // branches locked one of the ten states has a wheel unloaded further in flange contact, and the differences'
    // truncation error below reaches 2.0e-4)
    let opts = Options {
        lock_modes: false,
        ..ros2()
    };
    let (mut sys, mut x) = empty_wagon_at_32();
    let mut worst_hunting = 0.0f64;
    let mut largest_y = 0.0f64;
    let mut t = 0.0;
    for k in 1..=10 {
        let t1 = 4.0 + 0.05 * k as f64;
        threepiece::integrate::integrate(&mut sys, &mut x, t, t1, 1.0, &opts, |_, _, _| {})
            .unwrap();
        t = t1;
        largest_y = largest_y.max(x[6 * threepiece::layout::WHEELSETS[0] + 1].abs());
        worst_hunting = worst_hunting.max(contact_jacobian_difference(&mut sys, t, &x));
    }
    eprintln!(
        "hunting (leading wheelset up to {:.2} mm): largest relative difference {worst_hunting:.3e}",
        1e3 * largest_y
    );
    assert!(largest_y > 4e-3, "not hunting: {largest_y}");
    // measured 3.8e-6 (6.5e-5 at 30 m/s, where it hunted before the damping took the approach rate), consistent with the differences' truncation
    // error h^2 N'''/6, which grows as a wheel unloads in flange contact (N ~ base^1.5, N''' ~ base^-1.5); the chain
    // rule takes the Hertz slope in closed form
    assert!(worst_hunting < 2e-4, "hunting: {worst_hunting:e}");
}

/// The contact damping acts on the normal approach of wheel and rail: each wheel's penetration rate is the time
/// derivative of its penetration along the motion (central differences of the penetration at t -+ eps, q -+ eps qd),
/// which moves with the rails under the wheelset (the speed times their slopes) and with the rigid contact's height
/// and roll along the shift (the table's slopes), and with a yaw table along the yaw against the rails' turning
/// direction. Checked 0.6 s into the cross-level wave and 1 s into FRA class 5 track (alignment, vertical and
/// cross-level: the rails move under the wheels in every direction) with the state's velocities and with an added
/// lateral, vertical, roll and yaw motion of every wheelset, within 1e-6 of the largest rate, with the plain table and
/// with a table in shift and yaw. A wheel's own vertical velocity, which the damping took before, misses the rate by
/// over 100 times the tolerance in every case (up to some 0.1 m/s in the wave).
#[test]
fn contact_damping_takes_the_penetration_rate_along_the_motion() {
    use threepiece::layout::N_DOF;
    let fra = "[irregularity]\ntype = \"fra\"\nclass = 5\nseed = 1\nstart_m = 0.0\nend_m = 200.0\n";
    let wave = "[irregularity]\ntype = \"sinusoidal\"\ncomponent = \"crosslevel\"\namplitude_mm = 12.0\nwavelength_m = 8.0\nstart_m = 10.0\ncycles = 4\n";
    let b0 = 0.75; // params/loaded.toml: wheelset.contact_semi_spacing
    for (track_name, irr, t) in [("cross-level wave", wave, 0.6), ("FRA class 5", fra, 1.0)] {
        for (table_name, tab) in [("plain table", table()), ("yaw table", yaw_table())] {
            let (mut sys, mut x) = loaded_system_on(irr, tab);
            let opts = Options::default();
            threepiece::integrate::integrate(&mut sys, &mut x, 0.0, t, 1.0, &opts, |_, _, _| {})
                .unwrap();
            let mut moved = x.clone();
            for (k, &b) in threepiece::layout::WHEELSETS.iter().enumerate() {
                moved[N_DOF + 6 * b + 1] += 0.05 * (k as f64 + 1.0);
                moved[N_DOF + 6 * b + 2] -= 0.01 * (k as f64 + 1.0);
                moved[N_DOF + 6 * b + 3] += 0.003;
                moved[N_DOF + 6 * b + 5] += 0.02;
            }
            for (state_name, state) in [("state", &x), ("moved", &moved)] {
                let name = format!("{track_name}, {table_name}, {state_name}");
                let at = |sys: &mut threepiece::system::System, dt: f64| {
                    let mut xs = state.clone();
                    for i in 0..N_DOF {
                        xs[i] += dt * state[N_DOF + i];
                    }
                    sys.wheel_penetrations(t + dt, &xs).unwrap()
                };
                let eps = 1e-6;
                let (p0, pp, pm) = (at(&mut sys, 0.0), at(&mut sys, eps), at(&mut sys, -eps));
                let largest = p0.iter().map(|w| w[1].abs()).fold(0.0, f64::max);
                let (mut worst, mut own) = (0.0f64, 0.0f64);
                for w in 0..8 {
                    let fd = (pp[w][0] - pm[w][0]) / (2.0 * eps);
                    worst = worst.max((p0[w][1] - fd).abs());
                    // the wheel's own vertical velocity along the normal, which is not the approach
                    let b = threepiece::layout::WHEELSETS[w / 2];
                    let sgn = if w % 2 == 0 { 1.0 } else { -1.0 };
                    own = own.max(
                        ((state[N_DOF + 6 * b + 2] + sgn * b0 * state[N_DOF + 6 * b + 3]) + fd)
                            .abs(),
                    );
                }
                eprintln!(
                    "{name}: largest penetration rate {largest:.3e} m/s, largest difference {worst:.3e}, the \
                     wheel's own vertical velocity misses it by up to {own:.3e} m/s"
                );
                assert!(largest > 1e-4, "{name}: the rates are all near zero");
                assert!(worst < 1e-6 * largest, "{name}: {worst:e} of {largest:e}");
                assert!(
                    own > 100.0 * 1e-6 * largest,
                    "{name}: the wheel's own velocity is the rate here ({own:e})"
                );
            }
        }
    }
}

/// Where only the rails move under the wheelsets (the cross-level wave on straight track), the time derivative of F
/// from the contact forces alone (`System::time_derivative_rails`) is the forward difference of the whole F, within
/// 1e-6 of its largest entry (the round-off of a difference over 1e-6 s); it declines where it does not apply: after
/// a right-hand side at another state, and where the track's inputs change (case 4.3's transition).
#[test]
fn time_derivative_of_the_rails_alone_is_the_whole_difference() {
    use threepiece::system::N_X;
    let (mut sys, mut x) = cross_level_system();
    let opts = Options::default();
    let t = 0.6;
    threepiece::integrate::integrate(&mut sys, &mut x, 0.0, t, 1.0, &opts, |_, _, _| {}).unwrap();
    let d = 1e-6;
    let (mut f0, mut f1, mut ft) = (vec![0.0; N_X], vec![0.0; N_X], vec![0.0; N_X]);
    sys.rhs(t, &x, &mut f1, false).unwrap();
    sys.rhs(t + d, &x, &mut f1, false).unwrap();
    sys.rhs(t, &x, &mut f0, false).unwrap();
    assert!(sys.time_derivative_rails(t, &x, d, &mut ft).unwrap());
    let full: Vec<f64> = (0..N_X).map(|i| (f1[i] - f0[i]) / d).collect();
    let largest = full.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let worst = (0..N_X).fold(0.0f64, |a, i| a.max((ft[i] - full[i]).abs()));
    eprintln!("largest entry {largest:.3e}, largest difference {worst:.3e}");
    assert!(largest > 1.0, "the rails do not move: {largest:e}");
    assert!(worst < 1e-6 * largest, "{worst:e} of {largest:e}");
    // after a right-hand side elsewhere it declines, and leaves ft as it was
    let mut y = x.clone();
    y[0] += 1e-3;
    sys.rhs(t, &y, &mut f1, false).unwrap();
    let before = ft.clone();
    assert!(!sys.time_derivative_rails(t, &x, d, &mut ft).unwrap());
    assert_eq!(ft, before);
    // in a transition the track's inputs change with time
    let sc = Scenario::load("4.3").unwrap();
    let cfg = simulate::system_config(&sc, sc.adapter_pairs[0], &table());
    let (mut sys, x) = threepiece::system::System::new(cfg).unwrap();
    let t = 70.0 / sc.speed;
    sys.rhs(t, &x, &mut f0, false).unwrap();
    assert!(!sys.time_derivative_rails(t, &x, d, &mut ft).unwrap());
}

/// Every nonzero of the Jacobian lies in `System::jacobian_pattern` (which `ReducedLu` reads instead of the whole
/// matrix): the velocity rows' q, qd and friction-state columns, and the friction states' rows; at the loaded
/// wagon's equilibrium and in the curve of case 4.3, and on the empty wagon hunting at 32 m/s (flange contact,
/// elements sliding). The pattern is also far from full.
#[test]
fn the_jacobian_pattern_holds_every_nonzero() {
    use threepiece::system::{System, FRICTION_BLOCKS, N_X};
    let check = |sys: &mut System, t: f64, x: &[f64], what: &str| {
        let p = sys.jacobian_pattern();
        let mut j = nalgebra::DMatrix::zeros(N_X, N_X);
        sys.jacobian(t, x, &mut j).unwrap();
        let nq = 66;
        let block_of = |z: usize| {
            FRICTION_BLOCKS
                .iter()
                .position(|&(o, n)| z >= o && z < o + n)
                .unwrap()
        };
        let mut nonzeros = 0;
        for r in nq..N_X {
            for c in 0..N_X {
                if j[(r, c)] == 0.0 {
                    continue;
                }
                nonzeros += 1;
                let ok = match (r < 2 * nq, c) {
                    (true, c) if c < nq => p.a[r - nq].binary_search(&c).is_ok(),
                    (true, c) if c < 2 * nq => p.b[r - nq].binary_search(&(c - nq)).is_ok(),
                    (true, c) => p.blocks[block_of(c - 2 * nq)]
                        .binary_search(&(r - nq))
                        .is_ok(),
                    (false, c) if c < nq => p.d[r - 2 * nq].binary_search(&c).is_ok(),
                    (false, c) if c < 2 * nq => p.d[r - 2 * nq].binary_search(&(c - nq)).is_ok(),
                    (false, c) => block_of(c - 2 * nq) == block_of(r - 2 * nq),
                };
                assert!(
                    ok,
                    "{what}: J[{r}, {c}] = {:e} is outside the pattern",
                    j[(r, c)]
                );
            }
        }
        let stored: usize = p.a.iter().chain(&p.b).chain(&p.d).map(Vec::len).sum();
        eprintln!("{what}: {nonzeros} nonzeros, pattern {stored} entries of A, B, D");
        assert!(nonzeros > 500, "{what}: {nonzeros} nonzeros");
        // a quarter of the dense blocks (3,216 of 12,144 entries)
        assert!(
            stored < (2 * nq + 52) * nq / 3,
            "{what}: pattern of {stored}"
        );
    };
    let opts = Options::default();
    // the loaded wagon at its equilibrium and in the curve of case 4.3
    let sc = Scenario::load("4.3").unwrap();
    let (mut sys, x0) =
        System::new(simulate::system_config(&sc, sc.adapter_pairs[0], &table())).unwrap();
    check(&mut sys, 0.0, &x0, "equilibrium");
    let mut x = x0.clone();
    let t1 = 250.0 / sc.speed;
    threepiece::integrate::integrate(&mut sys, &mut x, 0.0, t1, t1, &opts, |_, _, _| {}).unwrap();
    check(&mut sys, t1, &x, "curve");
    // the empty wagon hunting
    let (mut sys, mut x) = empty_wagon_at_32();
    threepiece::integrate::integrate(&mut sys, &mut x, 0.0, 4.3, 4.3, &opts, |_, _, _| {}).unwrap();
    check(&mut sys, 4.3, &x, "hunting");
}

/// history.parquet holds the same columns and values as history.csv: read back with the parquet crate's reader,
/// and, where `THREEPIECE_PYARROW=1` (CI installs pyarrow), with pandas/pyarrow, an independent implementation.
#[test]
fn parquet_history_matches_the_csv() {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let out = std::env::temp_dir().join(format!("threepiece-pq-{}", std::process::id()));
    let st = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args(["run", "4.3", "--distance-m", "5", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let csv = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let f = std::fs::File::open(out.join("history.parquet")).unwrap();
    let r = SerializedFileReader::new(f).unwrap();
    let schema = r.metadata().file_metadata().schema_descr();
    assert_eq!(schema.num_columns(), header.len());
    for (j, h) in header.iter().enumerate() {
        assert_eq!(schema.column(j).name(), *h);
    }
    let mut n = 0;
    for (i, row) in r.get_row_iter(None).unwrap().enumerate() {
        let row = row.unwrap();
        for (j, (_, v)) in row.get_column_iter().enumerate() {
            let x = match v {
                parquet::record::Field::Double(x) => *x,
                other => panic!("column {}: {other:?} is not a double", header[j]),
            };
            // the CSV prints shortest round-trip floats
            assert_eq!(x, rows[i][j], "row {i} column {}", header[j]);
        }
        n += 1;
    }
    assert_eq!(n, rows.len());
    if std::env::var("THREEPIECE_PYARROW").as_deref() == Ok("1") {
        let script = format!(
            "import pandas as pd, sys\na = pd.read_parquet(r'{}')\nb = pd.read_csv(r'{}', float_precision='round_trip')\n\
             assert list(a.columns) == list(b.columns)\nassert (a.values == b.values).all()\nprint(len(a))",
            out.join("history.parquet").display(),
            out.join("history.csv").display()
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
    std::fs::remove_dir_all(&out).ok();
}

/// The narrow-gauge case: its contact table (1067 mm gauge, 992 mm back-to-back) puts the wheels' tread contacts
/// where the vehicle file's contact semi-spacing says (b0 = 0.569 m), and a bad `[contact]` value is refused by name.
#[test]
fn narrow_gauge_case_is_consistent_with_its_vehicle() {
    let sc = Scenario::load("4.4-1067").unwrap();
    assert!((sc.contact.gauge - 1.067).abs() < 1e-12);
    let table = simulate::scenario_table(&sc).unwrap();
    let centre = |t: &threepiece::contact::table::ContactTable| {
        t.rows
            .iter()
            .min_by(|a, b| a.y.abs().total_cmp(&b.y.abs()))
            .unwrap()
            .clone()
    };
    let row = centre(&table);
    let b0 = sc.params.get("wheelset.contact_semi_spacing").unwrap();
    assert!(
        (row.left.y - b0).abs() < 1e-3 && (row.right.y + b0).abs() < 1e-3,
        "{} {}",
        row.left.y,
        b0
    );
    // the standard-gauge default is the same pair 368 mm wider
    let std_row = centre(&simulate::default_table(0.425).unwrap());
    assert!((std_row.left.y - row.left.y - 0.184).abs() < 1e-4);
    for (from, to, what) in [
        ("gauge_mm = 1067.0", "gauge_mm = 3000.0", "contact.gauge_mm"),
        ("rail = \"uic60\"", "rail = \"ri60\"", "contact.rail"),
        (
            "flange_back_mm = 992.0",
            "flange_back_mm = 1100.0",
            "contact.flange_back_mm",
        ),
    ] {
        let text = include_str!("../src/scenario.rs");
        let i = text.find("const CASE_4_4_1067").unwrap();
        let body = &text[i..];
        let start = body.find("r#\"").unwrap() + 3;
        let end = body.find("\"#;").unwrap();
        let case = body[start..end]
            .replace("empty-1067", "empty")
            .replacen(from, to, 1);
        let err = Scenario::from_toml_str(
            &case,
            std::path::Path::new("n.toml"),
            std::path::Path::new("."),
        )
        .expect_err(what)
        .to_string();
        assert!(
            err.contains(what) && err.contains("n.toml"),
            "{what}: {err}"
        );
    }
}

/// A contact table of a cone on a flat inclined rail: every shift has the same contact angle `delta`, rolling radius,
/// contact position `+-y_c` and ellipse (those of the default table at the centre).
fn cone_table(delta: f64, y_c: f64) -> threepiece::contact::table::ContactTable {
    use threepiece::contact::table::{ContactTable, TableRow};
    let base = simulate::default_table(0.425).unwrap();
    let mid = base
        .rows
        .iter()
        .min_by(|a, b| a.y.abs().total_cmp(&b.y.abs()))
        .unwrap()
        .clone();
    let mut left = mid.left;
    left.angle = delta;
    left.radius = 0.425;
    left.y = y_c;
    let mut right = left;
    right.y = -y_c;
    ContactTable {
        rows: (-12..=12)
            .map(|k| TableRow {
                y: k as f64 * 1e-3,
                roll: 0.0,
                z: 0.0,
                left,
                right,
                left2: None,
                right2: None,
            })
            .collect(),
        yaw: None,
    }
}

/// Paper eq. 14 along the contact normal: a wheelset lowered by dz into a cone-on-inclined-rail contact (angle delta)
/// approaches the rail by dz cos(delta) along the normal, N = (N_0^(2/3) + K_h^(2/3) dz cos delta)^(3/2) with the
/// static normal load N_0 = Q_0 / cos(delta) (closed form). With contact points offset laterally by eps from the nominal
/// +-b0, the normal forces' moment about the wheelset's centre changes by eps (N_left - N_right) (the lever of the
/// table's contact point).
#[test]
fn wheel_normal_force_acts_along_the_normal_at_the_contact_point() {
    use threepiece::system::{System, N_X};
    let sc = scenario("case = \"cone\"\nspeed_m_s = 1.0\ndistance_m = 1.0\n");
    let delta: f64 = 0.35;
    let b0 = sc.params.get("wheelset.contact_semi_spacing").unwrap();
    let ws = threepiece::layout::dof_index("wheelset_1", threepiece::layout::Dof::Z).unwrap();
    let normal = |table: &threepiece::contact::table::ContactTable, dz: f64, droll: f64| {
        let cfg = simulate::system_config(&sc, (0.4, 0.3), table);
        let (mut sys, mut x) = System::new(cfg).unwrap();
        let q0 = sys.observed.wheel_q; // not yet observed: zeros
        assert_eq!(q0, [0.0; 8]);
        x[ws] += dz;
        x[ws + 1] += droll;
        let mut xd = vec![0.0; N_X];
        sys.rhs(0.0, &x, &mut xd, true).unwrap();
        let n: Vec<f64> = (0..2)
            .map(|k| {
                let sgn = if k == 0 { 1.0 } else { -1.0 };
                let (y, q) = (sys.observed.wheel_y[k], sys.observed.wheel_q[k]);
                q * delta.cos() - sgn * y * delta.sin()
            })
            .collect();
        let q = [sys.observed.wheel_q[0], sys.observed.wheel_q[1]];
        (
            n,
            xd[threepiece::layout::N_DOF + ws + 1],
            sys.mass_diag()[ws + 1],
            q,
        )
    };
    // the static load first (no displacement), then lowered by 20 um
    let table = cone_table(delta, b0);
    let (n0, _, _, _) = normal(&table, 0.0, 0.0);
    let (n1, _, _, _) = normal(&table, -2e-5, 0.0);
    let approach = table.rows[0].left.approach;
    let k_h = threepiece::contact::table::N_REF / approach.powf(1.5);
    let (expected, _) = threepiece::contact::hertz::normal_force(n0[0], k_h, 2e-5 * delta.cos());
    assert!(
        (n1[0] - expected).abs() <= 1e-6 * expected,
        "N {} against the closed form {expected} (the vertical measure would give {})",
        n1[0],
        threepiece::contact::hertz::normal_force(n0[0], k_h, 2e-5).0
    );
    // the lever: contact points eps further out, wheelset rolled so that the two normal forces differ
    let eps = 4e-3;
    let (na, acc_a, i_roll, qa) = normal(&cone_table(delta, b0), -1e-5, 2e-5);
    let (nb, acc_b, _, _) = normal(&cone_table(delta, b0 + eps), -1e-5, 2e-5);
    assert!((na[0] - nb[0]).abs() < 1e-9 * na[0] && (na[0] - na[1]).abs() > 100.0);
    // the wheel forces' vertical parts Q at levers y_c - y = +-(b0 + eps) instead of +-b0 (the radius is r0 in both):
    // the extra roll moment is eps (Q_L - Q_R)
    let moment = eps * (qa[0] - qa[1]);
    let got = (acc_b - acc_a) * i_roll;
    assert!(
        (got - moment).abs() <= 1e-3 * moment.abs(),
        "roll moment change {got} N m against {moment} N m"
    );
}

/// A scenario whose contact table has a yaw dimension: at zero yaw the lookups are the table without yaw, so a wagon
/// on perfect track (no yaw) runs exactly as without it; between yaw levels the values are linear in the yaw, with
/// the interval's slopes; a yaw beyond the table is refused by name.
#[test]
fn a_yaw_table_is_the_plain_table_at_zero_yaw() {
    let plain = scenario("case = \"plain\"\nspeed_m_s = 20.0\ndistance_m = 10.0\n");
    let yawed = scenario(
        "case = \"yawed\"\nspeed_m_s = 20.0\ndistance_m = 10.0\n[contact]\nyaw_max_mrad = 4.0\nyaw_step_mrad = 2.0\n",
    );
    let (ta, tb) = (
        simulate::scenario_table(&plain).unwrap(),
        simulate::scenario_table(&yawed).unwrap(),
    );
    let yt = tb.yaw.as_ref().expect("a yaw dimension");
    assert_eq!(yt.yaws.len(), 5);
    assert_eq!(ta.rows, tb.rows, "the rows at zero yaw");
    let c = threepiece::contact::wheel::WheelContact::new(
        &tb,
        threepiece::contact::creep::CreepLaw::ShenHedrickElkins,
        0.3,
        threepiece::contact::hertz::Material::STEEL,
    );
    let (p, q) = (
        c.table_at(3e-3, 0.0).unwrap(),
        ta.interpolate(3e-3).unwrap(),
    );
    // the same values; the yaw table also has slopes in the yaw
    assert_eq!(
        threepiece::contact::table::Interpolated {
            yaw_slopes: Default::default(),
            ..p
        },
        q
    );
    // between two yaw levels: linear in yaw, with the slope of that interval
    let (a, b, m) = (
        c.table_at(3e-3, 0.0).unwrap(),
        c.table_at(3e-3, 2e-3).unwrap(),
        c.table_at(3e-3, 1e-3).unwrap(),
    );
    assert!((m.left.x.0 - 0.5 * (a.left.x.0 + b.left.x.0)).abs() < 1e-15);
    let s = m.yaw_slopes;
    for (slope, (va, vb)) in [
        (s.z, (a.z.0, b.z.0)),
        (s.roll, (a.roll.0, b.roll.0)),
        (s.left_angle, (a.left.angle.0, b.left.angle.0)),
        (s.right_angle, (a.right.angle.0, b.right.angle.0)),
    ] {
        assert!((slope - (vb - va) / 2e-3).abs() <= 1e-9 * slope.abs().max(1e-6));
    }
    assert!(s.left_angle != 0.0, "a yaw changes the contact angle");
    assert!(
        b.left.x.0 > 0.0,
        "the contact leads at positive yaw on the left wheel shifted left"
    );
    let err = c.table_at(0.0, 5e-3).unwrap_err().to_string();
    assert!(err.contains("yaw") && err.contains("mrad"), "{err}");
    let go = |sc: &Scenario, t: &threepiece::contact::table::ContactTable| {
        // ROS2: with auto, the default, the two runs' round-off differences grew to 0.08 N in an adapter's force
        // over the 10 m (measured when auto became the default), beyond this test's 1e-9 of 1 kN
        let ros2 = ros2();
        simulate::run_variant(sc, sc.adapter_pairs[0], t, 10.0, &ros2, None)
            .map_err(|e| e.2)
            .unwrap()
            .0
    };
    let (ha, hb) = (go(&plain, &ta), go(&yawed, &tb));
    assert_eq!(ha.rows.len(), hb.rows.len());
    // the wheelsets' yaw stays at round-off level (1e-19 rad): the runs agree to round-off (relative to the column's
    // largest value, at least 1 in its unit; for forces at least 1 kN: a force below a micronewton is round-off
    // beside wheel loads of 1e5 N)
    for c in 0..ha.header.len() {
        let floor: f64 = if ha.header[c].ends_with("_N") {
            1e3
        } else {
            1.0
        };
        let scale = ha.rows.iter().fold(floor, |m, r| m.max(r[c].abs()));
        let diff = ha
            .rows
            .iter()
            .zip(&hb.rows)
            .fold(0.0f64, |m, (a, b)| m.max((a[c] - b[c]).abs()));
        assert!(
            diff <= 1e-9 * scale,
            "column {}: {diff:e} of {scale:e}",
            ha.header[c]
        );
    }
}

/// The energy-weighted error norm (`--energy-norm`): every velocity's absolute tolerance gives the same kinetic
/// energy error `1/2 m_j atol_j^2` as a wheelset's lateral velocity at `atol_vel`; the uniform norm (the default) is
/// `atol_vel` throughout; positions and friction states are not weighted.
#[test]
fn energy_norm_gives_every_velocity_the_same_kinetic_energy_tolerance() {
    use threepiece::integrate::Problem;
    use threepiece::layout::{dof, Dof, N_DOF, WHEELSETS};
    let sc = Scenario::load("4.2").unwrap();
    let t = table();
    let (sys, _) =
        threepiece::system::System::new(simulate::system_config(&sc, sc.adapter_pairs[0], &t))
            .unwrap();
    let u = Options::default();
    assert!(!u.energy_norm, "the default is the uniform norm");
    let o = Options {
        energy_norm: true,
        ..u
    };
    let m = *sys.mass_diag();
    let e_ref = 0.5 * m[dof(WHEELSETS[0], Dof::Y)] * o.atol_vel * o.atol_vel;
    for (j, &mj) in m.iter().enumerate() {
        let a = sys.atol(N_DOF + j, &o);
        assert!(
            (0.5 * mj * a * a - e_ref).abs() < 1e-12 * e_ref,
            "coordinate {j}"
        );
        assert_eq!(sys.atol(N_DOF + j, &u), o.atol_vel);
        assert_eq!(sys.atol(j, &o), o.atol_pos);
    }
    assert_eq!(sys.atol(2 * N_DOF, &o), o.atol_z);
}

/// The largest difference of column `col` between two histories of the same run (sampled at the same stations).
fn largest_difference(a: &History, b: &History, col: &str) -> f64 {
    let (x, y) = (a.column(col).unwrap(), b.column(col).unwrap());
    assert_eq!(x.len(), y.len(), "{col}: histories of different lengths");
    x.iter()
        .zip(&y)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max)
}

/// The number of samples of column `col` and how many of them differ by more than `bound` between `a` and `b`.
fn samples_beyond(a: &History, b: &History, col: &str, bound: f64) -> (usize, usize) {
    let (x, y) = (a.column(col).unwrap(), b.column(col).unwrap());
    assert_eq!(x.len(), y.len(), "{col}: histories of different lengths");
    let beyond = x
        .iter()
        .zip(&y)
        .filter(|(p, q)| (*p - *q).abs() > bound)
        .count();
    (x.len(), beyond)
}

/// The range (largest less smallest value) of column `col`.
fn range_of(h: &History, col: &str) -> f64 {
    let y = h.column(col).unwrap();
    y.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - y.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// Discontinuity locking (`Options::lock_modes`): where no friction element changes branch (the equilibrium on
/// perfect straight track), replaying the branches recorded at a step's start is the unlocked integration bit for
/// bit, step for step.
#[test]
fn locked_branches_change_nothing_without_a_switch() {
    let sc = scenario("case = \"still\"\nspeed_m_s = 20.0\ndistance_m = 20.0\n");
    // ROS2: locking is an option of the W-methods (auto, the default, ignores it)
    let unlocked = ros2();
    let locked = Options {
        lock_modes: true,
        ..unlocked
    };
    let (a, sa) = run(&sc, 20.0, &unlocked);
    let (b, sb) = run(&sc, 20.0, &locked);
    assert_eq!((sa.steps, sa.rejected_steps), (sb.steps, sb.rejected_steps));
    assert_eq!(a.to_csv(), b.to_csv(), "the histories differ");
}

/// Discontinuity locking converges to the solution of the unlocked integration where the elements do switch: case
/// 4.1 with adapter friction 0.25/0.2, whose adapters slide on the cross-level wave (60 m). A switch then takes
/// effect at the end of the step it falls in, so the switch times carry an error of up to a step, which shrinks with
/// the tolerance; the error estimate does not see it. Checked: locked at rtol 1e-5 against unlocked at 1e-4 (which
/// is within 1.8 um of unlocked 1e-5 in the leading wheelset's lateral displacement), and the default tolerance
/// locked against the same reference within the bounds of `default_tolerance_agrees_with_a_100_times_tighter_one`
/// but for isolated samples at the adapters' switches (below).
#[test]
fn locked_branches_converge_to_the_unlocked_solution() {
    let sc = Scenario::load("4.1").unwrap();
    let pair = sc.adapter_pairs[1];
    assert_eq!(pair, (0.25, 0.2), "case 4.1's second pair");
    let go = |opts: &Options| {
        simulate::run_variant(&sc, pair, &table(), 60.0, opts, None)
            .map_err(|e| e.2)
            .unwrap()
    };
    // ROS2: locking is an option of the W-methods (auto, the default, ignores it)
    let unlocked = ros2();
    let locked = Options {
        lock_modes: true,
        ..unlocked
    };
    let (reference, sr) = go(&unlocked.tighter(10.0));
    let (tight, st) = go(&locked.tighter(100.0));
    let (default, sd) = go(&locked);
    let y = "wheelset_1_y_m";
    let d_tight = largest_difference(&tight, &reference, y);
    let d_default = largest_difference(&default, &reference, y);
    let range = range_of(&reference, y);
    eprintln!(
        "steps: unlocked 1e-4 {} ({} rejected), locked 1e-5 {} ({}), locked 1e-3 {} ({}); lateral range {range:.3e} m, \
         locked 1e-5 {d_tight:.3e} m, locked 1e-3 {d_default:.3e} m",
        sr.steps, sr.rejected_steps, st.steps, st.rejected_steps, sd.steps, sd.rejected_steps
    );
    // stated bounds, the default's those of `default_tolerance_agrees_with_a_100_times_tighter_one` (displacements
    // within 2 % of their range, forces within 15 % but for isolated samples, below), the tight run's 20 and 5 times
    // tighter; measured 0.03 % and 0.3 % (lateral), 0.4-1.7 % (the tight run's forces) and, for the default's
    // forces, 5.4-12.9 % before the thirteenth session and 30 % in one sample after it (below)
    assert!(
        d_tight <= 1e-3 * range,
        "locked at 1e-5: lateral {d_tight:e} of {range:e}"
    );
    assert!(
        d_default <= 0.02 * range,
        "locked at 1e-3: lateral {d_default:e} of {range:e}"
    );
    assert!(
        d_tight < 0.2 * d_default,
        "no convergence: {d_tight:e} against {d_default:e}"
    );
    for col in ["adapter_1R_flat_N", "adapter_1R_flong_N", "wheel_1R_Q_N"] {
        let r = range_of(&reference, col);
        let (dt, dd) = (
            largest_difference(&tight, &reference, col),
            largest_difference(&default, &reference, col),
        );
        eprintln!("{col}: range {r:.3e}, locked 1e-5 {dt:.3e}, locked 1e-3 {dd:.3e}");
        assert!(dt <= 0.03 * r, "{col}: locked at 1e-5 {dt:e} of {r:e}");
        // At the default tolerance, all but isolated samples within the default's 15 %, and every one within half
        // the range. A sample at a near-threshold event can take the other branch (a brief slip where the
        // reference stays stuck). Measured on adapter 1R's lateral force: one sample 30 % of the range off at rtol
        // 1e-3; 1-3 samples beyond 15 % at 8e-4, 1.1e-3 and 1.2e-3 (18, 29 and 30 % at most), none at 9e-4; the
        // unlocked ROS2 alike (23 % at 9e-4, 18 % at 1.2e-3). Which tolerance shows one moves with the round-off
        // (docs/performance.md, thirteenth session), so the allowance is 4 of the run's 241 samples, above the 3
        // seen.
        let (n, beyond) = samples_beyond(&default, &reference, col, 0.15 * r);
        assert!(
            beyond <= 4,
            "{col}: locked at 1e-3 {beyond} of {n} samples beyond 15 % of {r:e}"
        );
        assert!(dd <= 0.5 * r, "{col}: locked at 1e-3 {dd:e} of {r:e}");
    }
    // the adapters' stick fractions (0.98-0.99 here): within one sample at 1e-5, within a point at 1e-3 (the
    // fractions, so samples that differ in opposite senses cancel). One sample, not none: where an adapter is held
    // at the threshold's sliding mode (src/friction/xia.rs) its branch alternates from step to step, and a sample
    // there is stuck or slipping by chance. Measured: the reference (unlocked, 1e-4) and the unlocked run at 1e-5
    // differ in one sample of adapter 3L; the locked run at 1e-5 and the reference in one sample each of 1L and 3L
    // and in two of 4L, one stuck and one slipping in each run, so 4L's fractions agree (2.3-2.9 s; thirteenth
    // session)
    let one_sample = 100.0 / reference.column("t_s").unwrap().len() as f64;
    for (name, h, points) in [
        ("locked 1e-5", &tight, one_sample),
        ("locked 1e-3", &default, 1.0),
    ] {
        for k in ["1L", "1R", "2L", "2R", "3L", "3R", "4L", "4R"] {
            let col = format!("adapter_{k}_state");
            let stuck = |h: &History| {
                let s = h.column(&col).unwrap();
                s.iter().filter(|&&v| v == 0.0).count() as f64 / s.len() as f64
            };
            let (a, b) = (100.0 * stuck(h), 100.0 * stuck(&reference));
            assert!(
                (a - b).abs() <= points + 1e-9,
                "{name} {col}: stuck {a:.2} % against {b:.2} %"
            );
        }
    }
}
