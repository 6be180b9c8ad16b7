//! Critical-speed sensitivity (`stability::sensitivity`, `study::sensitivity`, `threepiece sensitivity`): the
//! generated parameter derivatives against central differences of their parent functions, the single wheelset's
//! sensitivities against its closed-form critical speed differentiated by hand, and the wagon's against
//! differences of the critical speed (and of the damping ratio) computed again with the parameter changed.

use nalgebra::DMatrix;
use std::process::Command;
use threepiece::scenario::Scenario;
use threepiece::stability::sensitivity::EigenPair;
use threepiece::stability::wheelset::SingleWheelset;
use threepiece::stability::{
    self, critical_speed, eigenvalues, max_growth, speed_grid, ElementState, LinearSettings,
    NEUTRAL,
};
use threepiece::study::linear::{self, LinearChoice, SpeedSearch};
use threepiece::study::sensitivity::{self as sens, SensitivityOptions};
use threepiece_generated::wheelset as gen;

fn unit(k: usize) -> [f64; gen::N_PARAMS] {
    let mut e = [0.0; gen::N_PARAMS];
    e[k] = 1.0;
    e
}

/// `matrix_dp` (from the generated `mass_matrix_dp` and `forces_jac_dp`) equals central differences of `matrix`
/// (from `mass_matrix` and `forces_jac`) in every parameter.
#[test]
fn generated_parameter_derivatives_match_central_differences() {
    let w = SingleWheelset::builtin();
    for speed in [5.0, 30.0] {
        for k in 0..gen::N_PARAMS {
            let exact = w.matrix_dp(speed, &unit(k)).unwrap();
            let h = 1e-6 * w.p[k].abs().max(1e-3);
            let (mut up, mut down) = (w.clone(), w.clone());
            up.p[k] += h;
            down.p[k] -= h;
            let fd = (up.matrix(speed).unwrap() - down.matrix(speed).unwrap()) / (2.0 * h);
            let scale = exact.amax().max(fd.amax()).max(1e-30);
            let err = (&exact - &fd).amax() / scale;
            assert!(
                err < 1e-6,
                "{} at {speed} m/s: relative error {err:.2e}",
                gen::PARAMS[k].name
            );
        }
    }
}

/// Wickens' closed form `V_c^2 = (r0 b0 / gamma) (k_psi + k_y b0^2) / (I + m b0^2)` (creep coefficients to
/// infinity) differentiated by hand, against `dV_c/dp = -Re(d lambda/dp) / Re(d lambda/dV)` from the eigenvectors
/// and the generated dA/dp, with 1000 times the realistic creep coefficients (where V_c agrees within 0.1 %).
#[test]
fn wheelset_sensitivity_matches_the_closed_form_differentiated_by_hand() {
    let mut w = SingleWheelset::builtin();
    let f = w.get("creep.f22").unwrap() * 1000.0;
    assert!(w.set("creep.f11", f) && w.set("creep.f22", f));
    let grid = speed_grid(1.0, 200.0, 1.0);
    let cs = critical_speed(&grid, 1e-6, |v| -> Result<f64, stability::StabilityError> {
        Ok(max_growth(&eigenvalues(&w.matrix(v)?, v)?).0)
    })
    .unwrap();
    let vc = cs.critical_speed_m_s.unwrap();
    let a = w.matrix(vc).unwrap();
    let l = max_growth(&eigenvalues(&a, vc).unwrap()).1;
    let pair = EigenPair::new(&a, l).unwrap();
    let h = 1e-4 * vc;
    let dre_dv = pair
        .derivative(&((w.matrix(vc + h).unwrap() - w.matrix(vc - h).unwrap()) / (2.0 * h)))
        .re;
    assert!(dre_dv > 0.0, "the mode loses damping with speed");
    let g = |n: &str| w.get(n).unwrap();
    let (m, i, b0) = (
        g("wheelset.mass"),
        g("wheelset.yaw_inertia"),
        g("wheelset.contact_semi_spacing"),
    );
    let (ky, kpsi) = (
        g("suspension.lateral_stiffness"),
        g("suspension.yaw_stiffness"),
    );
    let (sk, si) = (kpsi + ky * b0 * b0, i + m * b0 * b0);
    // d ln V_c / d ln p of the closed form
    let closed = |name: &str| -> f64 {
        match name {
            "wheelset.wheel_radius" => 0.5,
            "wheelset.conicity" => -0.5,
            "suspension.yaw_stiffness" => 0.5 * kpsi / sk,
            "suspension.lateral_stiffness" => 0.5 * ky * b0 * b0 / sk,
            "wheelset.yaw_inertia" => -0.5 * i / si,
            "wheelset.mass" => -0.5 * m * b0 * b0 / si,
            "wheelset.contact_semi_spacing" => 0.5 + ky * b0 * b0 / sk - m * b0 * b0 / si,
            other => panic!("no closed form for {other}"),
        }
    };
    let mut creep = Vec::new();
    for k in 0..gen::N_PARAMS {
        let name = gen::PARAMS[k].name;
        let dl = pair.derivative(&w.matrix_dp(vc, &unit(k)).unwrap());
        let elasticity = w.p[k] / vc * (-dl.re / dre_dv);
        if name.starts_with("creep.") {
            creep.push(elasticity);
            continue;
        }
        let want = closed(name);
        eprintln!("{name}: elasticity {elasticity:+.5}, closed form {want:+.5}");
        assert!(
            (elasticity - want).abs() < 2e-3,
            "{name}: {elasticity} vs {want}"
        );
    }
    // the closed form is the limit of equal creep coefficients growing together: the limit is homogeneous of degree
    // zero in them (scaling both leaves V_c), so their elasticities cancel, though each alone (their ratio) moves V_c
    eprintln!("creep.f11 {:+.5}, creep.f22 {:+.5}", creep[0], creep[1]);
    assert!(
        (creep[0] + creep[1]).abs() < 2e-3 && creep[0].abs() > 0.05,
        "{creep:?}"
    );
}

/// The straight-track linearisation of `sc` with the options' element choices.
fn linearisation(sc: &Scenario, opts: &SensitivityOptions) -> threepiece::stability::WagonLinear {
    linear::build(
        linear::inputs(sc, &opts.choice).unwrap(),
        &opts.choice,
        None,
    )
    .unwrap()
}

/// The empty wagon of case 4.4 with sliding bowls and side bearers (linear critical speed about 40 m/s).
fn wagon_options(params: &[&str], speed: Option<f64>) -> (Scenario, SensitivityOptions) {
    let mut sc = Scenario::load("4.4").unwrap();
    sc.adapter_pairs.truncate(1);
    let choice = LinearChoice {
        settings: LinearSettings {
            bearings: ElementState::Sliding,
            ..Default::default()
        },
        ..Default::default()
    };
    let opts = SensitivityOptions {
        choice,
        search: SpeedSearch {
            v_min: 30.0,
            v_max: 50.0,
            step: 2.0,
            tol: 1e-6,
        },
        speed,
        params: Some(params.iter().map(|s| s.to_string()).collect()),
        rel_step: 1e-3,
        derivatives: threepiece::study::sensitivity::Derivatives::Generated,
    };
    (sc, opts)
}

/// dV_c/dp against central differences of the critical speed itself (the search run again with the parameter
/// 1 % up and down, bisection to 1e-6 m/s), for parameters of four kinds: a length of the truck's geometry, the
/// wheel radius (whose change builds a new contact table), a mass (which moves the static equilibrium and the
/// wheel loads) and a stiffness.
#[test]
fn wagon_critical_speed_sensitivity_matches_differences_of_the_critical_speed() {
    let names = [
        "geometry.axle_half_spacing",
        "wheelset.wheel_radius",
        "carbody.mass",
        "nest.ky",
    ];
    let (sc, opts) = wagon_options(&names, None);
    let r = sens::run(&sc, &opts).unwrap();
    let vc0 = r.critical_speed_m_s.unwrap();
    assert_eq!(r.quantity, "critical_speed");
    assert!(
        r.eigenvalue_re_1_s.abs() < 1e-3,
        "at V_c the mode is neutral: {}",
        r.eigenvalue_re_1_s
    );
    let vc_at = |name: &str, x: f64| {
        let mut s2 = sc.clone();
        s2.params.set(name, x).unwrap();
        linear::critical_speed(&s2, &opts.choice, &opts.search)
            .unwrap()
            .critical
            .critical_speed_m_s
            .unwrap()
    };
    for row in &r.parameters {
        let p = row.value;
        let d = 0.01 * p;
        let fd = (vc_at(&row.parameter, p + d) - vc_at(&row.parameter, p - d)) / (2.0 * d);
        let rel = (row.derivative - fd) / fd;
        eprintln!(
            "{}: dV_c/dp {:.6e}, differences of V_c {fd:.6e} ({:+.3} %), elasticity {:+.4}",
            row.parameter,
            row.derivative,
            100.0 * rel,
            row.elasticity
        );
        assert!(
            rel.abs() < 0.01,
            "{}: {} vs {fd}",
            row.parameter,
            row.derivative
        );
        assert!((row.elasticity - p / vc0 * row.derivative).abs() < 1e-12);
    }
    // ranked by |elasticity|
    assert!(r
        .parameters
        .windows(2)
        .all(|w| w[0].elasticity.abs() >= w[1].elasticity.abs()));
}

/// Below the critical speed: d zeta/dp of the least damped mode against central differences of that damping
/// ratio, the linearisation built again with the parameter changed.
#[test]
fn damping_ratio_sensitivity_matches_differences_of_the_damping_ratio() {
    let names = [
        "geometry.axle_half_spacing",
        "carbody.mass",
        "nest.semi_spacing",
    ];
    let (sc, opts) = wagon_options(&names, Some(30.0));
    let r = sens::run(&sc, &opts).unwrap();
    assert_eq!(r.quantity, "damping_ratio");
    assert!(r.critical_speed_m_s.is_none() && r.damping_ratio > 0.0);
    let zeta_at = |name: &str, x: f64| {
        let mut s2 = sc.clone();
        s2.params.set(name, x).unwrap();
        let a: DMatrix<f64> = linearisation(&s2, &opts).matrix(30.0).unwrap();
        let l = eigenvalues(&a, 30.0)
            .unwrap()
            .into_iter()
            .find(|l| l.norm() >= NEUTRAL)
            .unwrap();
        stability::damping_ratio(l)
    };
    for row in &r.parameters {
        let p = row.value;
        let d = 1e-3 * p;
        let fd = (zeta_at(&row.parameter, p + d) - zeta_at(&row.parameter, p - d)) / (2.0 * d);
        let rel = (row.derivative - fd) / fd;
        eprintln!(
            "{}: d zeta/dp {:.6e}, differences {fd:.6e} ({:+.3} %)",
            row.parameter,
            row.derivative,
            100.0 * rel
        );
        assert!(
            rel.abs() < 0.01,
            "{}: {} vs {fd}",
            row.parameter,
            row.derivative
        );
    }
}

/// The command-line contract: sensitivity.csv's columns and ranking, sensitivity.json's fields, the tornado plot,
/// the damping ratio variant's column, and a bad parameter name refused naming it.
#[test]
fn sensitivity_cli_keeps_its_contract() {
    let d = std::env::temp_dir().join(format!("threepiece-sensitivity-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let bin = || Command::new(env!("CARGO_BIN_EXE_threepiece"));
    let common = [
        "sensitivity",
        "4.4",
        "--bearings",
        "sliding",
        "--v-min",
        "30",
        "--v-max",
        "50",
        "--v-step",
        "2",
    ];
    let o = bin()
        .args(common)
        .args([
            "--params",
            "nest.ky,carbody.mass,geometry.axle_half_spacing",
            "--out",
        ])
        .arg(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(d.join("sensitivity.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "parameter,unit,value,dvc_dp,elasticity");
    assert_eq!(lines.len(), 4);
    let el: Vec<f64> = lines[1..]
        .iter()
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(el.windows(2).all(|w| w[0].abs() >= w[1].abs()), "{csv}");
    assert!(
        lines[1].starts_with("geometry.axle_half_spacing,m,0.838,"),
        "{csv}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("sensitivity.json")).unwrap())
            .unwrap();
    assert!(json["critical_speed_m_s"].as_f64().unwrap() > 30.0);
    assert!(!json["mode_label"].as_str().unwrap().is_empty());
    assert_eq!(json["parameters"].as_array().unwrap().len(), 3);
    for ext in ["svg", "png"] {
        assert!(d.join(format!("sensitivity.{ext}")).exists());
    }
    let o = bin()
        .args(common)
        .args(["--speed", "30", "--params", "nest.ky", "--out"])
        .arg(d.join("z"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(d.join("z/sensitivity.csv")).unwrap();
    assert!(
        csv.starts_with("parameter,unit,value,dzeta_dp,elasticity\nnest.ky,N/m,1100000,"),
        "{csv}"
    );
    let o = bin()
        .args(common)
        .args(["--params", "nest.kq", "--out"])
        .arg(d.join("bad"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("`nest.kq`"));
    // dA/dp by the rebuilt differences on request, each row saying how it was taken; an unknown way is refused
    let o = bin()
        .args(common)
        .args([
            "--derivatives",
            "differences",
            "--params",
            "nest.ky,wheelset.wheel_radius",
            "--out",
        ])
        .arg(d.join("diff"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("diff/sensitivity.json")).unwrap())
            .unwrap();
    let kinds: Vec<&str> = json["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["difference"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["central", "central"]);
    assert!(json["method"].as_str().unwrap().contains("found again"));
    let o = bin()
        .args(common)
        .args(["--derivatives", "exact", "--out"])
        .arg(d.join("bad2"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("generated` or `differences"));
    // no critical speed in the range: refused with the hint
    let o = bin()
        .args([
            "sensitivity",
            "4.4",
            "--v-min",
            "30",
            "--v-max",
            "35",
            "--out",
        ])
        .arg(d.join("none"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--speed V"));
    std::fs::remove_dir_all(&d).ok();
}

/// The equilibrium's implicit-function derivative `dq0/dp` (`WagonLinear::equilibrium_tangent`, from the generated
/// `forces_dp`, `elements_dp`, `elements_jac_dp` and `elements_jac_t_dq`) against central differences of the
/// equilibrium itself, found again by Newton with the parameter 1e-4 up and down, for every vehicle parameter, in
/// every coordinate (the whole wagon's rolling forward, which nothing holds in statics, has no part in either).
#[test]
fn equilibrium_derivative_matches_differences_of_the_equilibrium() {
    let (sc, opts) = wagon_options(&[], None);
    let build = |s: &Scenario| linearisation(s, &opts);
    let w = build(&sc);
    let dq0 = w.equilibrium_tangent().unwrap();
    let mut worst: (f64, &str) = (0.0, "");
    for (k, info) in threepiece_generated::wagon::PARAMS.iter().enumerate() {
        let p = sc.params.get(info.name).unwrap();
        let h = 1e-4 * if p != 0.0 { p.abs() } else { 1.0 };
        let at = |x: f64| {
            let mut s2 = sc.clone();
            s2.params.set(info.name, x).ok()?;
            Some(build(&s2).x0)
        };
        // central differences, forward where the parameter's constraint refuses the step below (a damping of 0)
        let Some(up) = at(p + h) else {
            panic!(
                "{}: the equilibrium at {p} + {h} could not be found",
                info.name
            );
        };
        let (down, h) = match at(p - h) {
            Some(d) => (d, h),
            None => {
                assert!(
                    sc.params.clone().set(info.name, p - h).is_err(),
                    "{}: no equilibrium at {p} - {h}",
                    info.name
                );
                (w.x0.clone(), 0.5 * h)
            }
        };
        let scale = (0..66)
            .map(|i| dq0[(i, k)].abs())
            .fold(0.0f64, f64::max)
            .max(1e-12);
        let mut err = 0.0f64;
        for i in 0..66 {
            let fd = (up[i] - down[i]) / (2.0 * h);
            err = err.max((fd - dq0[(i, k)]).abs());
        }
        // the differences' own noise: Newton's tolerance leaves about 1e-16 m in q0
        let noise = 1e-14 / h;
        let rel = err / scale;
        if scale > noise && rel > worst.0 {
            worst = (rel, info.name);
        }
        assert!(
            err <= 1e-5 * scale + noise,
            "{}: dq0/dp differs from differences of the equilibrium by {err:.3e} (largest entry {scale:.3e})",
            info.name
        );
    }
    eprintln!("largest relative difference {:.2e} ({})", worst.0, worst.1);
}

/// dA/dp from the generated derivatives (the tangent: `forces_dp`, `forces_jac_dp`, `elements_dp`,
/// `elements_jac_dp`, with the equilibrium's implicit-function derivative) against the independent way, central
/// differences of the whole linearisation rebuilt at each stepped value (equilibrium by Newton, contact
/// linearisation at the new loads), for every one of the 53 vehicle parameters: `d lambda/dp` normalised by the
/// parameter and the eigenvalue, `|p / lambda| d lambda/dp`, agrees within 1e-5 plus 0.1 % of its size. One adapter (whose equivalent damper follows its normal force) and one wedge face slide besides
/// the bearings, so that the tangent keeps the chosen element states and moves the dampers with the loads.
#[test]
fn generated_tangent_matches_rebuilt_differences_for_every_parameter() {
    // at 30 m/s (the least damped mode: with an adapter sliding the wagon is unstable at the search's 30 m/s)
    let (sc, mut opts) = wagon_options(&[], Some(30.0));
    opts.params = None;
    opts.choice.sliding_elements = vec!["adapter_1L".to_string(), "wedge_1L_front".to_string()];
    let g = sens::run(&sc, &opts).unwrap();
    opts.derivatives = sens::Derivatives::Differences;
    let d = sens::run(&sc, &opts).unwrap();
    assert_eq!(g.parameters.len(), 53);
    let lam = nalgebra::Complex::new(g.eigenvalue_re_1_s, g.eigenvalue_im_1_s).norm();
    let mut n_generated = 0;
    for r in &g.parameters {
        let o = d
            .parameters
            .iter()
            .find(|o| o.parameter == r.parameter)
            .unwrap();
        if r.difference.starts_with("generated") {
            n_generated += 1;
        } else {
            assert_eq!(r.difference, "central", "{}", r.parameter);
        }
        let p = if r.value != 0.0 { r.value.abs() } else { 1.0 };
        let norm = |re: f64, im: f64| nalgebra::Complex::new(re, im) * (p / lam);
        let (a, b) = (
            norm(r.dlambda_dp_re, r.dlambda_dp_im),
            norm(o.dlambda_dp_re, o.dlambda_dp_im),
        );
        let diff = (a - b).norm();
        eprintln!(
            "{}: |p/lambda| d lambda/dp {a:.6e} ({}) against {b:.6e} rebuilt; elasticity {:+.6} / {:+.6}",
            r.parameter, r.difference, r.elasticity, o.elasticity
        );
        assert!(diff < 1e-5 + 1e-3 * b.norm(), "{}: {a} vs {b}", r.parameter);
    }
    // all but the two parameters that the runtime's contact reads itself come from the generated derivatives
    assert_eq!(n_generated, 51);
}

/// The tangent leaves the linearisation as it was: the state matrix after `matrix_tangent` equals the one before,
/// bit for bit, and `place_at` at the equilibrium gives back the linearisation's state.
#[test]
fn the_tangent_leaves_the_linearisation_as_it_was() {
    let (sc, opts) = wagon_options(&[], None);
    let mut w = linearisation(&sc, &opts);
    let before = w.matrix(40.0).unwrap();
    let dq0 = w.equilibrium_tangent().unwrap();
    let k = 0;
    let mut dp = [0.0; 53];
    dp[k] = 1e-3 * sc.params.values[k].abs().max(1.0);
    let dq: [f64; 66] = std::array::from_fn(|i| dp[k] * dq0[(i, k)]);
    let t = w.matrix_tangent(40.0, &dp, &dq).unwrap();
    assert!(t != before, "the tangent point moves the matrix");
    assert!(w.matrix(40.0).unwrap() == before);
    let q0: [f64; 66] = std::array::from_fn(|i| w.x0[i]);
    let x0 = w.x0.clone();
    assert!(w.sys.place_at(&q0).unwrap() == x0);
    // a curving linearisation has no tangent, and a speed below the linearisation's floor is refused
    assert!(w.matrix_tangent(0.0, &dp, &dq).is_err());
}
