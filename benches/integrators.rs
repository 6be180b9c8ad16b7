//! The integrators on the first 200 m of case 4.2 (10 s simulated), one core: `cargo bench --bench integrators`.
//!
//! ROS2 (the default) and ROS34PW2 (`run --integrator ros34pw2`) at several tolerances: steps, rejected steps,
//! right-hand sides and wall time, and the largest differences from a reference run (ROS34PW2 at rtol 1e-5, which
//! ROS2 cannot reach within 3.5 million steps) of the leading wheelset's lateral displacement, adapter 1R's
//! longitudinal force and wheel 1R's load: the cost of each method at the same accuracy. The runs are interleaved
//! (each configuration once per round, 3 rounds); the wall time is the median. ROS2 is also run at tolerances up to
//! 50 times looser than the default and with the friction branches locked over a step: the accuracy/cost curve,
//! what a looser accuracy bound would buy in times real time. Writes `bench-out/integrators.csv` and the plot
//! `bench-out/integrators_accuracy.{svg,png}` (the lateral difference, log10 of mm, against the real-time factor).

use threepiece::integrate::{Method, Options};
use threepiece::output;
use threepiece::scenario::Scenario;
use threepiece::simulate::{default_table, run_variant, RunOutcome};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn options(method: Method, rtol: f64) -> Options {
    Options {
        method,
        max_steps: 50_000_000,
        ..Options::default().with_rtol(rtol)
    }
}

fn main() {
    let sc = Scenario::load("4.2").unwrap();
    let table = default_table(sc.params.get("wheelset.wheel_radius").unwrap()).unwrap();
    let pair = sc.adapter_pairs[0];
    let distance = 200.0;
    let (reference, sr) = run_variant(
        &sc,
        pair,
        &table,
        distance,
        &options(Method::Ros34pw2, 1e-5),
        None,
    )
    .map_err(|e| e.2)
    .unwrap();
    println!(
        "reference,ros34pw2,rtol,1e-5,steps,{},wall_s,{:.1}",
        sr.steps, sr.wall_time_s
    );
    // the accuracy/cost curve: ROS2 from the default tolerance down to 50 times looser (what a looser accuracy
    // bound would buy), the same with the friction branches locked over a step, and ROS34PW2
    // (method, locked, rtol, fixed step): the explicit methods' fixed steps about the stability limit of the
    // wagon's stiffest eigenvalues (integrate::RK4_STEP)
    let configs: [(Method, bool, f64, Option<f64>); 21] = [
        (Method::Ros2, false, 1e-3, None),
        (Method::Ros34pw2, false, 1e-3, None),
        (Method::Ros34pw2, false, 3e-4, None),
        (Method::Ros2, false, 3e-4, None),
        (Method::Ros34pw2, false, 1e-4, None),
        (Method::Ros2, false, 2e-3, None),
        (Method::Ros2, false, 5e-3, None),
        (Method::Ros2, false, 1e-2, None),
        (Method::Ros2, false, 2e-2, None),
        (Method::Ros2, false, 5e-2, None),
        (Method::Ros2, true, 1e-3, None),
        (Method::Ros2, true, 3e-3, None),
        (Method::Ros2, true, 1e-2, None),
        (Method::Ros2, true, 3e-2, None),
        (Method::Rk4, false, 1e-3, Some(0.25e-3)),
        (Method::Rk4, false, 1e-3, Some(0.5e-3)),
        (Method::Rk4, false, 1e-3, Some(0.625e-3)),
        (Method::Rk4, false, 1e-3, Some(0.8e-3)),
        (Method::Bs32, false, 1e-3, None),
        (Method::Bs32, false, 1e-4, None),
        (Method::Auto, false, 1e-3, None),
    ];
    let simulated = distance / sc.speed;
    let mut walls = vec![Vec::new(); configs.len()];
    let mut last: Vec<Option<RunOutcome>> = configs.iter().map(|_| None).collect();
    for _ in 0..3 {
        for (k, &(m, lock, rtol, step)) in configs.iter().enumerate() {
            let opts = Options {
                lock_modes: lock,
                fixed_step: step,
                ..options(m, rtol)
            };
            let r = run_variant(&sc, pair, &table, distance, &opts, None);
            if let Ok((_, s)) = &r {
                walls[k].push(s.wall_time_s);
            }
            last[k] = Some(r);
        }
    }
    let header = "method,locked,rtol,step_ms,steps,rejected,rhs,wall_s_median,real_time_factor,wheelset_1_y_diff_mm,adapter_1R_flong_diff_kN,wheel_1R_Q_diff_kN,error";
    let mut csv = format!("{header}\n");
    let mut points: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (k, &(m, lock, rtol, step)) in configs.iter().enumerate() {
        // a fixed step has no tolerance
        let (rtol, step) = match step {
            Some(h) => (String::new(), format!("{}", 1e3 * h)),
            None => (format!("{rtol:e}"), String::new()),
        };
        let line = match last[k].take().unwrap() {
            Ok((h, s)) => {
                let diff = |c: &str| {
                    let (x, y) = (h.column(c).unwrap(), reference.column(c).unwrap());
                    x.iter()
                        .zip(&y)
                        .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()))
                };
                let wall = median(walls[k].clone());
                let dy = 1e3 * diff("wheelset_1_y_m");
                let name = format!(
                    "{}{}",
                    m.name(),
                    if lock {
                        ", locked"
                    } else if m.is_explicit() && !step.is_empty() {
                        ", fixed step"
                    } else {
                        ""
                    }
                );
                output::push_named(&mut points, name, (simulated / wall, dy.log10()));
                format!(
                    "{},{lock},{rtol},{step},{},{},{},{wall:.2},{:.1},{dy:.3},{:.2},{:.2},",
                    m.name(),
                    s.steps,
                    s.rejected_steps,
                    s.rhs_evaluations,
                    simulated / wall,
                    1e-3 * diff("adapter_1R_flong_N"),
                    1e-3 * diff("wheel_1R_Q_N"),
                )
            }
            // a run that fails (too loose to stay on the rails, for example) is a row of the table too (no point
            // in the plot); the message on one line, so that the CSV keeps one row per run
            Err((_, s, e)) => format!(
                "{},{lock},{rtol},{step},{},{},{},,,,,,\"{}\"",
                m.name(),
                s.steps,
                s.rejected_steps,
                s.rhs_evaluations,
                e.to_string().replace('"', "'").replace('\n', " ")
            ),
        };
        println!("{line}");
        csv.push_str(&line);
        csv.push('\n');
    }
    let out = std::path::Path::new("bench-out");
    std::fs::create_dir_all(out).unwrap();
    output::write_atomic(&out.join("integrators.csv"), &csv).unwrap();
    let svg = output::scatter_plot_svg(
        "Case 4.2, first 200 m: accuracy against cost",
        "times real time (one core)",
        "leading wheelset lateral, largest difference from the reference, log10 (mm)",
        &output::named_series(&points),
    )
    .unwrap();
    output::write_plot(&out.join("integrators_accuracy"), &svg).unwrap();
}
