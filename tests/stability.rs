//! Linear stability against theory: the single wheelset of `model/threepiece_model/wheelset.py` (closed-form
//! critical speed, Klingel's kinematic frequency, the roots of its characteristic polynomial), and the wagon's
//! left/right symmetry on straight track.

use nalgebra::{Complex, DMatrix};
use threepiece::scenario::Scenario;
use threepiece::simulate::{default_table, system_config};
use threepiece::stability::wheelset::SingleWheelset;
use threepiece::stability::{
    self, critical_speed, eigenvalues, max_growth, speed_grid, LinearSettings, ModeClass,
    WagonLinear,
};

/// Characteristic polynomial coefficients of `a` (monic, highest first) by the Faddeev-LeVerrier recursion.
fn char_poly(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut c = vec![1.0];
    let mut m = DMatrix::<f64>::zeros(n, n);
    for k in 1..=n {
        m = a * &m + DMatrix::identity(n, n) * c[k - 1];
        let ck = -(a * &m).trace() / k as f64;
        c.push(ck);
    }
    c
}

/// All roots of a monic polynomial by the Durand-Kerner (Weierstrass) iteration.
fn poly_roots(c: &[f64]) -> Vec<Complex<f64>> {
    let n = c.len() - 1;
    let eval = |z: Complex<f64>| {
        c.iter()
            .fold(Complex::new(0.0, 0.0), |acc, &ci| acc * z + ci)
    };
    let scale = c
        .iter()
        .skip(1)
        .map(|x| x.abs())
        .fold(0.0f64, f64::max)
        .max(1.0);
    let mut z: Vec<Complex<f64>> = (0..n)
        .map(|k| {
            Complex::from_polar(
                scale.powf(1.0 / n as f64),
                0.4 + k as f64 * 2.0 * std::f64::consts::PI / n as f64,
            )
        })
        .collect();
    for _ in 0..2000 {
        for i in 0..n {
            let mut den = Complex::new(1.0, 0.0);
            for j in 0..n {
                if j != i {
                    den *= z[i] - z[j];
                }
            }
            let step = eval(z[i]) / den;
            z[i] -= step;
        }
    }
    z
}

#[test]
fn wheelset_critical_speed_matches_the_closed_form_for_large_creep_coefficients() {
    // f11, f22 -> infinity: the closed form is the limit. With 1000 x realistic coefficients the eigenvalue
    // critical speed must agree within 0.5 %; with the realistic ones it lies above it.
    // The closed form is the limit for equal coefficients f11 = f22 -> infinity (Wickens' analysis).
    for factor in [1.0, 1000.0] {
        let mut w = SingleWheelset::builtin();
        if factor > 1.0 {
            let f = w.get("creep.f22").unwrap() * factor;
            assert!(w.set("creep.f11", f) && w.set("creep.f22", f));
        }
        let vc_theory = w.closed_form_critical_speed();
        let grid = speed_grid(1.0, 200.0, 1.0);
        let cs = critical_speed(&grid, 0.01, |v| -> Result<f64, stability::StabilityError> {
            Ok(max_growth(&eigenvalues(&w.matrix(v)?, v)?).0)
        })
        .unwrap();
        let vc = cs.critical_speed_m_s.expect("unstable within 200 m/s");
        let rel = (vc - vc_theory) / vc_theory;
        eprintln!(
            "creep x{factor}: eigen V_c = {vc:.3} m/s, closed form {vc_theory:.3} m/s ({:+.3} %)",
            100.0 * rel
        );
        if factor > 1.0 {
            assert!(rel.abs() < 1e-3, "{vc} vs {vc_theory}");
        } else {
            assert!(vc > 0.9 * vc_theory && vc.is_finite());
        }
        // the bisection's bracket is within its tolerance: unstable at V_c, stable at a speed tried within 0.01 m/s
        // below it, and every speed tried below the bracket's grid cell stable
        let tried: Vec<(f64, f64)> = cs
            .speeds_tried
            .iter()
            .cloned()
            .zip(cs.max_real_part.iter().cloned())
            .collect();
        let at_vc = tried
            .iter()
            .find(|(t, _)| (t - vc).abs() < 1e-12)
            .expect("V_c was tried")
            .1;
        assert!(at_vc >= 0.0, "unstable at V_c: {at_vc}");
        assert!(
            tried
                .iter()
                .any(|&(t, r)| t < vc && vc - t <= 0.01 + 1e-9 && r < 0.0),
            "creep x{factor}: no stable speed within 0.01 m/s below {vc}"
        );
        assert!(tried.iter().all(|&(t, r)| t >= vc - 1.0 - 1e-9 || r < 0.0));
    }
}

#[test]
fn wheelset_kinematic_mode_at_low_speed_has_klingel_frequency() {
    let w = SingleWheelset::builtin();
    let lambda = w.klingel_wavelength();
    for v in [0.5, 1.0, 2.0] {
        let ls = eigenvalues(&w.matrix(v).unwrap(), v).unwrap();
        // the kinematic mode: the oscillatory eigenvalue of lowest frequency
        let f = ls
            .iter()
            .filter(|l| l.im > 0.0)
            .map(|l| l.im / (2.0 * std::f64::consts::PI))
            .fold(f64::INFINITY, f64::min);
        let f_klingel = v / lambda;
        eprintln!("V = {v} m/s: kinematic mode {f:.5} Hz, Klingel V/lambda {f_klingel:.5} Hz");
        assert!(
            (f - f_klingel).abs() / f_klingel < 0.02,
            "{f} vs {f_klingel}"
        );
    }
}

#[test]
fn wheelset_eigenvalues_equal_the_roots_of_the_characteristic_polynomial() {
    let w = SingleWheelset::builtin();
    for v in [5.0, 30.0, 80.0] {
        let a = w.matrix(v).unwrap();
        let ls = eigenvalues(&a, v).unwrap();
        let roots = poly_roots(&char_poly(&a));
        // every eigenvalue (and its conjugate) is a root
        for l in &ls {
            for l in [*l, l.conj()] {
                let d = roots
                    .iter()
                    .map(|r| (r - l).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    d < 1e-7 * (1.0 + l.norm()),
                    "V {v}: eigenvalue {l} not a root (distance {d})"
                );
            }
        }
        let n_total: usize = ls.iter().map(|l| if l.im > 0.0 { 2 } else { 1 }).sum();
        assert_eq!(n_total, 4);
    }
}

#[test]
fn critical_speed_bisection_reaches_its_tolerance() {
    // an exact crossing at 17.3456 m/s
    let grid = speed_grid(1.0, 40.0, 1.0);
    let cs = critical_speed(&grid, 0.01, |v| -> Result<f64, ()> { Ok(v - 17.3456) }).unwrap();
    let vc = cs.critical_speed_m_s.unwrap();
    assert!(vc >= 17.3456 && vc - 17.3456 <= 0.01, "{vc}");
    let stable = critical_speed(&grid, 0.01, |_| -> Result<f64, ()> { Ok(-1.0) }).unwrap();
    assert!(stable.critical_speed_m_s.is_none());
}

fn wagon(case: &str) -> WagonLinear {
    let sc = Scenario::load(case).unwrap();
    let table = default_table(sc.params.get("wheelset.wheel_radius").unwrap()).unwrap();
    WagonLinear::straight(
        system_config(&sc, sc.adapter_pairs[0], &table),
        LinearSettings::default(),
    )
    .unwrap()
}

#[test]
fn wagon_modes_on_straight_track_are_either_lateral_or_vertical_and_stable_at_1_m_s() {
    let mut w = wagon("4.1");
    for v in [1.0, 20.0] {
        let a = w.matrix(v).unwrap();
        let modes = w.modes(v).unwrap();
        let n_total: usize = modes
            .iter()
            .map(|m| if m.eigenvalue.im > 0.0 { 2 } else { 1 })
            .sum();
        assert_eq!(n_total, 132);
        let mut worst_mix = 0.0f64;
        let (mut nl, mut nv) = (0, 0);
        for m in &modes {
            let s = m.lateral_share;
            worst_mix = worst_mix.max(s.min(1.0 - s));
            if s.min(1.0 - s) > 1e-6 {
                eprintln!("  mixed: {} {} share {s}", m.eigenvalue, m.label);
            }
            match m.class.unwrap() {
                ModeClass::Lateral => nl += 1,
                ModeClass::Vertical => nv += 1,
            }
            // the mode shape is an eigenvector: |A v - lambda v| small against |A| |v|
            let v_ = m.shape.as_ref().unwrap();
            let ac = a.map(|x| Complex::new(x, 0.0));
            let r = (&ac * v_ - v_ * m.eigenvalue).norm() / (a.norm() * v_.norm());
            assert!(r < 1e-9, "V {v}: residual {r} of {}", m.label);
        }
        eprintln!("V = {v} m/s: {nl} lateral, {nv} vertical modes, worst lateral/vertical mixing {worst_mix:.2e}");
        assert!(worst_mix < 1e-6, "mixing {worst_mix}");
        if v == 1.0 {
            let (g, l) = max_growth(&modes.iter().map(|m| m.eigenvalue).collect::<Vec<_>>());
            assert!(g < 0.0, "unstable at 1 m/s: {l}");
        }
    }
}

#[test]
fn eigen_and_critical_speed_commands_keep_their_contract() {
    use std::process::Command;
    let o = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args(["eigen", "4.1", "--speed", "20"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "re,im,freq_hz,damping_ratio,label");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.splitn(5, ',').collect()).collect();
    // one row per eigenvalue, one of each conjugate pair: 132 states
    let n: usize = rows
        .iter()
        .map(|r| {
            if r[1].parse::<f64>().unwrap() > 0.0 {
                2
            } else {
                1
            }
        })
        .sum();
    assert_eq!(n, 132);
    for r in &rows {
        let (re, im, f, z): (f64, f64, f64, f64) = (
            r[0].parse().unwrap(),
            r[1].parse().unwrap(),
            r[2].parse().unwrap(),
            r[3].parse().unwrap(),
        );
        assert!(im >= 0.0 && (f - im / (2.0 * std::f64::consts::PI)).abs() < 1e-5 * (1.0 + f));
        let m = re.hypot(im);
        if m > 1e-3 {
            assert!((z + re / m).abs() < 1e-5, "damping ratio {z} of {re} {im}");
        }
        assert!(!r[4].is_empty(), "label");
    }
    let out = std::env::temp_dir().join(format!("threepiece-cs-{}", std::process::id()));
    let st = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args([
            "critical-speed",
            "4.1",
            "--method",
            "linear",
            "--v-min",
            "10",
            "--v-max",
            "60",
            "--bearings",
            "sliding",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("critical_speed.json")).unwrap())
            .unwrap();
    assert_eq!(j["method"], "linear");
    let vc = j["critical_speed_m_s"]
        .as_f64()
        .expect("a critical speed in 10-60 m/s");
    assert!(!j["mode_label"].as_str().unwrap().is_empty());
    let tried: Vec<f64> = j["speeds_tried"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(tried.len() > 5 && tried.iter().any(|&v| (v - vc).abs() < 1e-12));
    for f in [
        "root_locus.csv",
        "root_locus.svg",
        "root_locus.png",
        "damping_vs_speed.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // bad input: an unknown method, a negative speed
    let o = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args(["critical-speed", "4.1", "--method", "guess", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    // a choice not among the listed ones is a bad command line (clap's ValueEnum): exit 2, naming the value and the
    // choices
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("guess")
            && e.contains("--method")
            && e.contains("linear")
            && e.contains("nonlinear"),
        "{e}"
    );
    let o = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args(["eigen", "4.1", "--speed=-3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    // one element sliding: reported in critical_speed.json; an unknown element name is refused
    let st = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args([
            "critical-speed",
            "4.1",
            "--v-min",
            "10",
            "--v-max",
            "12",
            "--sliding-elements",
            "adapter_1L",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("critical_speed.json")).unwrap())
            .unwrap();
    let states: Vec<(String, String)> = j["elements"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["name"].as_str().unwrap().to_string(),
                e["state"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert_eq!(
        states.len(),
        22,
        "8 adapters, 8 wedge faces, 2 bowls, 4 side bearers"
    );
    for (n, s) in &states {
        assert_eq!(
            s,
            if n == "adapter_1L" {
                "sliding"
            } else {
                "stuck"
            },
            "{n}"
        );
    }
    let o = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args([
            "eigen",
            "4.1",
            "--speed",
            "20",
            "--sliding-elements",
            "adapter_9Q",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("adapter_9Q"));
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_wheelset_parameter_file_is_validated() {
    let bad = "[wheelset]\nmass = -1.0\n";
    let e = SingleWheelset::from_toml_str(bad, std::path::Path::new("ws.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ws.toml") && e.contains("wheelset.mass"), "{e}");
}

#[test]
fn curving_linearisation_finds_an_equilibrium_and_mirrors_its_modes() {
    // R 500 m, 100 mm cant, 20 m/s (case 4.3's curve). The stuck adapters' anchors depend on the path into the curve,
    // so left and right curves end at slightly different equilibria: their least damped modes agree in kind and
    // within 20 % in frequency (not to round-off)
    let sc = Scenario::load("4.3").unwrap();
    let table = default_table(0.425).unwrap();
    let mut found = Vec::new();
    for dir in [1.0, -1.0] {
        let cfg = system_config(&sc, sc.adapter_pairs[0], &table);
        let (mut w, residual) =
            WagonLinear::curving(cfg, LinearSettings::default(), dir / 500.0, 0.1, 20.0).unwrap();
        assert!(residual < 1e-6, "Newton left {residual}");
        let modes = w.modes(20.0).unwrap();
        let n: usize = modes
            .iter()
            .map(|m| if m.eigenvalue.im > 0.0 { 2 } else { 1 })
            .sum();
        assert_eq!(n, 132);
        found.push((modes[0].freq_hz, modes[0].label.clone()));
    }
    eprintln!("least damped: left {:?}, right {:?}", found[0], found[1]);
    assert_eq!(found[0].1, found[1].1);
    assert!((found[0].0 - found[1].0).abs() < 0.2 * found[0].0);
}

/// The paper's direction (section 4.4): lower adapter friction does not raise the nonlinear critical speed beyond
/// the search's resolution (its final bracket, 1 m/s here). A reduced grid study on case 4.4's track and empty
/// wagon (speeds 20-28 m/s in 2 m/s steps; `threepiece parameter-study` runs the full one). With the truck's
/// friction physics (wedges with their slope statics, bowl and side bearer friction) 0.25/0.2 hunts inside the
/// grid and 0.4/0.3 hunts at a higher speed or not at all below 28 m/s (the paper: stable at 26 m/s with 0.4/0.3,
/// hunting at 23 m/s with 0.25/0.2). A regression guard of this model's result, not a validation.
#[test]
fn lower_adapter_friction_does_not_raise_the_nonlinear_critical_speed() {
    use threepiece::stability::nonlinear::nonlinear_critical_speed;
    let mut sc = Scenario::load("4.4").unwrap();
    sc.stability.v_min = 20.0;
    sc.stability.v_max = 28.0;
    sc.stability.v_step = 2.0;
    sc.stability.tolerance = 1.0;
    let table = default_table(0.425).unwrap();
    let opts = threepiece::integrate::Options::default();
    let mut vc = Vec::new();
    for pair in [(0.4, 0.3), (0.25, 0.2)] {
        let r = nonlinear_critical_speed(&sc, pair, &table, &opts, None);
        eprintln!(
            "{pair:?}: nonlinear critical speed {:?} m/s ({} simulations)",
            r.critical_speed_m_s, r.simulations
        );
        assert!(r.runs.iter().all(|x| x.error.is_none()), "a run failed");
        vc.push(r.critical_speed_m_s.unwrap_or(f64::INFINITY));
    }
    assert!(vc[1].is_finite(), "0.25/0.2 hunts within 20-28 m/s");
    assert!(
        vc[1] <= vc[0] + sc.stability.tolerance,
        "lower friction raised the critical speed: {vc:?}"
    );
}

/// The hunting criterion on constructed histories: a sustained 6 mm oscillation hunts, one decaying by 30 % per
/// 50 m does not, a sustained 2 mm one is below the 4 mm amplitude, and a constant 5 mm offset is no oscillation.
#[test]
fn hunting_criterion_on_exact_histories() {
    use threepiece::simulate::History;
    use threepiece::stability::nonlinear::judge;
    let sc = Scenario::load("4.4").unwrap();
    let make = |f: &dyn Fn(f64) -> f64| {
        let mut h = History {
            header: vec!["t_s".into(), "s_m".into(), "wheelset_1_y_m".into()],
            rows: Vec::new(),
        };
        for k in 0..=3000 {
            let s = 0.1 * k as f64;
            h.rows.push(vec![s / 25.0, s, f(s)]);
        }
        h
    };
    let w = 2.0 * std::f64::consts::PI / 7.0; // 7 m wavelength: 3.57 Hz at 25 m/s
    let (hunt, a, _, f) = judge(&make(&|s| 6e-3 * (w * s).sin()), &sc);
    assert!(
        hunt && (a - 6e-3).abs() < 1e-4 && (f - 25.0 / 7.0).abs() < 0.05,
        "{a} {f}"
    );
    let decay = (0.7f64).ln() / 50.0;
    let (hunt, ..) = judge(&make(&|s| 20e-3 * (decay * s).exp() * (w * s).sin()), &sc);
    assert!(!hunt, "a decaying oscillation is not hunting");
    let (hunt, ..) = judge(&make(&|s| 2e-3 * (w * s).sin()), &sc);
    assert!(!hunt, "2 mm is below the 4 mm amplitude");
    let (hunt, a, ..) = judge(&make(&|_| 5e-3), &sc);
    assert!(!hunt && a == 0.0, "an offset is no oscillation");
}

/// The early verdict against the criterion it stands for: on constructed histories (every 0.25 m to 300 m, as
/// case 4.4's runs) of oscillations that grow, decay, die or set in at places around the two windows, with
/// amplitudes about the 4 mm threshold, `hunting_certain` on a prefix is true only where `judge` on the whole
/// history calls it hunting, for either of the two ends the rule is given; and it does decide the sustained
/// limit cycles, about a cycle into the last window. The property must hold for every signal, so the signals are
/// many and meant to sit on the criterion's edges (an amplitude just at 80 % of the window before's, a cycle that
/// dies inside the last window).
#[test]
fn an_early_hunting_verdict_is_the_whole_runs() {
    use threepiece::simulate::History;
    use threepiece::stability::nonlinear::{hunting_certain, judge};
    let sc = Scenario::load("4.4").unwrap();
    let header = vec!["t_s".to_string(), "s_m".into(), "wheelset_1_y_m".into()];
    let history = |f: &dyn Fn(f64) -> f64, n: usize| History {
        header: header.clone(),
        rows: (0..=n)
            .map(|k| {
                let s = 0.25 * k as f64;
                vec![s / 30.0, s, f(s)]
            })
            .collect(),
    };
    let mut seed = 20261224u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut decided, mut hunting_full, mut checked) = (0, 0, 0);
    for case in 0..300 {
        // amplitude a0 up to s_change, then a1 (a jump, a ramp or an exponential change), at a wavelength of 7-15 m
        let a0 = 1e-3 + 9e-3 * rnd();
        let a1 = if case % 4 == 0 { a0 } else { 1e-2 * rnd() };
        let s_change = 150.0 + 150.0 * rnd();
        let lambda = 7.0 + 8.0 * rnd();
        let phase = 6.3 * rnd();
        let kind = case % 3;
        // the same amplitude throughout (no decay after the change)
        let sustained = case % 4 == 0 && kind != 2;
        let f = move |s: f64| {
            let a = if s < s_change {
                a0
            } else {
                match kind {
                    0 => a1,
                    1 => a0 + (a1 - a0) * ((s - s_change) / 40.0).min(1.0),
                    _ => a0 * (-(s - s_change) / 30.0).exp(),
                }
            };
            a * (2.0 * std::f64::consts::PI * s / lambda + phase).sin()
        };
        let full = history(&f, 1200);
        let (hunts, ..) = judge(&full, &sc);
        hunting_full += usize::from(hunts);
        let end = 300.0;
        for ends in [[end, end], [end - 0.25, end]] {
            let mut first = None;
            // from 237.5 m (the rule needs the last window begun, at 250 m), a sample at a time
            let mut h = history(&f, 949);
            for n in 950..1200 {
                h.rows.push(full.rows[n].clone());
                if hunting_certain(&h, &sc, ends) {
                    first.get_or_insert(n);
                    checked += 1;
                    assert!(
                        hunts,
                        "case {case}: certain at {} m, but the whole run is stable (a0 {a0:e}, a1 {a1:e}, change \
                         at {s_change:.1} m, kind {kind})",
                        0.25 * n as f64
                    );
                }
            }
            if let Some(n) = first {
                decided += 1;
                assert!(0.25 * n as f64 >= 250.0, "decided before the last window");
            } else if sustained && a0 > 4.5e-3 {
                // a sustained cycle above the threshold: decided within one wavelength of the last window's start
                panic!("case {case}: a sustained {a0:e} m cycle was not decided early");
            }
        }
        if sustained && a0 > 4.5e-3 {
            let n = (950..1200)
                .find(|&n| hunting_certain(&history(&f, n), &sc, [end, end]))
                .unwrap();
            assert!(
                0.25 * n as f64 <= 250.0 + lambda + 0.25,
                "case {case}: decided at {} m, more than a wavelength ({lambda:.1} m) into the window",
                0.25 * n as f64
            );
        }
    }
    assert!(
        decided > 100 && (50..250).contains(&hunting_full) && checked > decided,
        "the signals exercise the rule on both verdicts: {decided} decided, {hunting_full} of 300 hunting"
    );
}

/// A run stopped at its verdict on the wagon itself: case 4.4 with 0.25/0.2 at 22 m/s, which hunts. Run whole
/// (no stop rule) and with the rule of `hunt_run`: the stopped run's history is the whole run's beginning bit for
/// bit (the rule changes no step), it ends within the last window, the whole run is judged hunting as the rule
/// said it would be, and the whole run's last sample is at one of the two ends the rule was given. `hunt_run`
/// reports the stop and the verdict.
#[test]
fn a_run_stopped_at_its_verdict_is_the_whole_runs_beginning() {
    use std::cell::Cell;
    use threepiece::simulate::{run_variant_at, History};
    use threepiece::stability::nonlinear::{hunt_run, hunting_certain, judge};
    let sc = Scenario::load("4.4").unwrap();
    let table = threepiece::simulate::scenario_table(&sc).unwrap();
    let opts = threepiece::study::nonlinear::options(&sc);
    let (pair, v) = ((0.25, 0.2), 22.0);
    let (full, full_summary) =
        run_variant_at(&sc, pair, v, None, &table, sc.distance, &opts, None, None).unwrap();
    let given: Cell<Option<[f64; 2]>> = Cell::new(None);
    let rule = |h: &History, ends: [f64; 2]| {
        given.set(Some(ends));
        hunting_certain(h, &sc, ends)
    };
    let (stopped, stopped_summary) = run_variant_at(
        &sc,
        pair,
        v,
        None,
        &table,
        sc.distance,
        &opts,
        None,
        Some(&rule),
    )
    .unwrap();
    let n = stopped.rows.len();
    assert!(n < full.rows.len(), "the run was not stopped");
    assert!(
        stopped.rows[..] == full.rows[..n],
        "the stopped run differs from the whole run's beginning"
    );
    let s_stop = stopped.rows[n - 1][1];
    let s_end = full.rows.last().unwrap()[1];
    let ends = given.get().unwrap();
    assert!(
        ends.contains(&s_end),
        "the whole run ends at {s_end} m, not at one of {ends:?}"
    );
    let w = sc.stability.window;
    assert!(
        s_stop >= s_end - w && s_stop < s_end,
        "stopped at {s_stop} m, outside the last window"
    );
    assert!(judge(&full, &sc).0, "the whole run is not judged hunting");
    assert!(
        stopped_summary.steps < full_summary.steps
            && (stopped_summary.distance_m - (s_stop - stopped.rows[0][1])).abs() < 1e-9,
        "steps {} against {}, distance {}",
        stopped_summary.steps,
        full_summary.steps,
        stopped_summary.distance_m
    );
    let r = hunt_run(&sc, pair, v, &table, &opts);
    assert!(r.hunting && r.error.is_none() && r.verdict_at_m == Some(s_stop));
    assert_eq!(r.steps, stopped_summary.steps);
    assert!(r.amplitude_end_mm >= 1e3 * sc.stability.hunting_amplitude);
}

/// The speed ramp: the frame's speed falls linearly to its floor, and the distance is its exact integral.
#[test]
fn speed_ramp_kinematics_are_exact() {
    use threepiece::system::{Ramp, System};
    let sc = Scenario::load("4.4").unwrap();
    let table = default_table(0.425).unwrap();
    let mut cfg = system_config(&sc, sc.adapter_pairs[0], &table);
    cfg.speed = 30.0;
    let (mut sys, _) = System::new(cfg).unwrap();
    sys.ramp = Some(Ramp {
        deceleration: 0.5,
        final_speed: 20.0,
    });
    let s0 = sys.distance(0.0);
    for t in [0.0, 5.0, 19.9, 20.0, 35.0] {
        let v = sys.speed_at(t);
        let s = sys.distance(t) - s0;
        let (v_exact, s_exact) = if t <= 20.0 {
            (30.0 - 0.5 * t, 30.0 * t - 0.25 * t * t)
        } else {
            (20.0, 30.0 * 20.0 - 0.25 * 400.0 + 20.0 * (t - 20.0))
        };
        assert!(
            (v - v_exact).abs() < 1e-12 && (s - s_exact).abs() < 1e-9,
            "t {t}: {v} {s}"
        );
    }
}

/// `critical-speed --curve-radius-m`: the linear critical speed about the steady curving state at every speed
/// tried; critical_speed.json names the curve. A regression guard on the contract (the instability it finds in
/// R 500 m is matched by a sustained small oscillation of the time simulation there, see the closing note).
#[test]
fn critical_speed_in_a_curve_keeps_the_contract() {
    use std::process::Command;
    let out = std::env::temp_dir().join(format!("threepiece-csc-{}", std::process::id()));
    let st = Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args([
            "critical-speed",
            "4.3",
            "--curve-radius-m",
            "500",
            "--cant-mm",
            "100",
        ])
        .args([
            "--v-min", "4", "--v-max", "8", "--v-step", "4", "--tol", "0.5", "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("critical_speed.json")).unwrap())
            .unwrap();
    assert_eq!(j["method"], "linear");
    assert!((j["track"]["curvature_1_m"].as_f64().unwrap() - 1.0 / 500.0).abs() < 1e-12);
    // the bracket: at the reported speed the least damped mode is unstable, and a speed tried within the tolerance
    // below it is stable (the bisection's last stable point), all inside the range asked for
    let tried: Vec<f64> = j["speeds_tried"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let re: Vec<f64> = j["max_real_part_1_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(tried.len(), re.len());
    let vc = j["critical_speed_m_s"]
        .as_f64()
        .expect("unstable within 4-8 m/s");
    assert!((4.0..=8.0).contains(&vc));
    let at = |v: f64| re[tried.iter().position(|&t| (t - v).abs() < 1e-9).unwrap()];
    assert!(at(vc) >= 0.0, "unstable at the critical speed");
    assert!(
        tried
            .iter()
            .zip(&re)
            .any(|(&t, &r)| t < vc && vc - t <= 0.5 + 1e-9 && r < 0.0),
        "a stable speed within the tolerance below {vc}: {tried:?} {re:?}"
    );
    assert!(!j["mode_label"].as_str().unwrap().is_empty());
    std::fs::remove_dir_all(&out).ok();
}
