//! The whole sensitivity table (all 53 vehicle parameters) against one linear critical-speed search:
//! `cargo bench --bench sensitivity`. Case 4.4 (the empty wagon) with sliding centre bowls and side bearers, the
//! search from 30 to 50 m/s in 2 m/s steps bisected to 0.01 m/s (critical speed about 40.3 m/s). Interleaved over 5
//! rounds: A = `study::linear::critical_speed`, B = `study::sensitivity::run` (its own search, then the table) with
//! dA/dp from the generated derivatives (the default), C = the same with dA/dp by differences of the rebuilt
//! linearisation; medians and spread, and the tables' parts of B and C alone. Goal (issue 15): the table under
//! twice the search.

use std::time::Instant;
use threepiece::scenario::Scenario;
use threepiece::stability::{ElementState, LinearSettings};
use threepiece::study::linear::{self, LinearChoice, SpeedSearch};
use threepiece::study::sensitivity::{self, SensitivityOptions};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn spread(v: &[f64]) -> String {
    let (lo, hi) = v
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
    format!("{lo:.3}-{hi:.3}")
}

fn main() {
    let mut sc = Scenario::load("4.4").unwrap();
    sc.adapter_pairs.truncate(1);
    let choice = LinearChoice {
        settings: LinearSettings {
            bearings: ElementState::Sliding,
            ..Default::default()
        },
        ..Default::default()
    };
    let search = SpeedSearch {
        v_min: 30.0,
        v_max: 50.0,
        step: 2.0,
        tol: 0.01,
    };
    let opts = SensitivityOptions {
        choice: choice.clone(),
        search,
        speed: None,
        params: None,
        rel_step: 1e-3,
        derivatives: threepiece::study::sensitivity::Derivatives::Generated,
    };
    // warm-up (the contact table is built once per process)
    linear::critical_speed(&sc, &choice, &search).unwrap();
    let rebuilt = SensitivityOptions {
        derivatives: sensitivity::Derivatives::Differences,
        ..opts.clone()
    };
    let (mut a, mut b, mut table) = (Vec::new(), Vec::new(), Vec::new());
    let (mut c, mut table_c) = (Vec::new(), Vec::new());
    let mut n = 0;
    for _ in 0..5 {
        let t = Instant::now();
        let s = linear::critical_speed(&sc, &choice, &search).unwrap();
        a.push(t.elapsed().as_secs_f64());
        assert!(s.critical.critical_speed_m_s.is_some());
        let t = Instant::now();
        let r = sensitivity::run(&sc, &opts).unwrap();
        b.push(t.elapsed().as_secs_f64());
        table.push(r.sensitivity_wall_time_s);
        n = r.parameters.len();
        let t = Instant::now();
        let r = sensitivity::run(&sc, &rebuilt).unwrap();
        c.push(t.elapsed().as_secs_f64());
        table_c.push(r.sensitivity_wall_time_s);
    }
    let (ma, mb, mt) = (median(a.clone()), median(b.clone()), median(table.clone()));
    println!("critical_speed_search_s,{ma:.3},spread {}", spread(&a));
    println!(
        "sensitivity_with_its_search_s,{mb:.3},spread {},parameters {n}",
        spread(&b)
    );
    println!(
        "sensitivity_table_alone_s,{mt:.3},spread {}",
        spread(&table)
    );
    let (mc, mtc) = (median(c.clone()), median(table_c.clone()));
    println!(
        "sensitivity_rebuilt_differences_with_its_search_s,{mc:.3},spread {}",
        spread(&c)
    );
    println!(
        "sensitivity_rebuilt_differences_table_alone_s,{mtc:.3},spread {}",
        spread(&table_c)
    );
    println!("table_over_search,{:.2},goal below 2", mt / ma);
    println!("rebuilt_table_over_search,{:.2}", mtc / ma);
    println!("whole_command_over_search,{:.2}", mb / ma);
}
