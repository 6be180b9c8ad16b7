//! The integrators on the first 200 m of case 4.2 (10 s simulated), one core: `cargo bench --bench integrators`.
//!
//! ROS2 (the default) and ROS34PW2 (`run --integrator ros34pw2`) at several tolerances: steps, rejected steps,
//! right-hand sides and wall time, and the largest differences from a reference run (ROS34PW2 at rtol 1e-5, which
//! ROS2 cannot reach within 3.5 million steps) of the leading wheelset's lateral displacement, adapter 1R's
//! longitudinal force and wheel 1R's load: the cost of each method at the same accuracy. The runs are interleaved
//! (each configuration once per round, 3 rounds); the wall time is the median.

use threepiece::integrate::{Method, Options};
use threepiece::scenario::Scenario;
use threepiece::simulate::{default_table, run_variant, History};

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
    let configs = [
        (Method::Ros2, 1e-3),
        (Method::Ros34pw2, 1e-3),
        (Method::Ros34pw2, 3e-4),
        (Method::Ros2, 3e-4),
        (Method::Ros34pw2, 1e-4),
    ];
    let mut walls = vec![Vec::new(); configs.len()];
    let mut last: Vec<Option<(History, threepiece::simulate::RunSummary)>> =
        vec![None; configs.len()];
    for _ in 0..3 {
        for (k, &(m, rtol)) in configs.iter().enumerate() {
            let (h, s) = run_variant(&sc, pair, &table, distance, &options(m, rtol), None)
                .map_err(|e| e.2)
                .unwrap();
            walls[k].push(s.wall_time_s);
            last[k] = Some((h, s));
        }
    }
    println!("method,rtol,steps,rejected,rhs,wall_s_median,wheelset_1_y_diff_mm,adapter_1R_flong_diff_kN,wheel_1R_Q_diff_kN");
    for (k, &(m, rtol)) in configs.iter().enumerate() {
        let (h, s) = last[k].take().unwrap();
        let diff = |c: &str| {
            let (x, y) = (h.column(c).unwrap(), reference.column(c).unwrap());
            x.iter()
                .zip(&y)
                .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()))
        };
        println!(
            "{},{rtol:e},{},{},{},{:.2},{:.3},{:.2},{:.2}",
            m.name(),
            s.steps,
            s.rejected_steps,
            s.rhs_evaluations,
            median(walls[k].clone()),
            1e3 * diff("wheelset_1_y_m"),
            1e-3 * diff("adapter_1R_flong_N"),
            1e-3 * diff("wheel_1R_Q_N"),
        );
    }
}
