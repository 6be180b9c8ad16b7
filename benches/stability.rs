//! Stability benchmarks: `cargo bench --bench stability` prints medians (ms).
//!
//! - assembling the 132 x 132 state matrix of the loaded wagon at 20 m/s (generated Jacobians, linearised elements,
//!   contact differences);
//! - its eigenvalues (real Schur), and all eigenvalues with eigenvectors and labels (one full eigen-analysis);
//! - a sweep of 100 speeds (0.5 to 50 m/s) with the linear critical speed (bisection to 0.01 m/s), on all cores;
//! - baseline in the same run: a dense 132 x 132 LU factorisation (nalgebra), to compare machines.

use std::hint::black_box;
use std::time::Instant;
use threepiece::scenario::Scenario;
use threepiece::simulate::{default_table, system_config};
use threepiece::stability::{self, LinearSettings, WagonLinear};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn time_ms(n: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..n)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

fn main() {
    let sc = Scenario::load("4.1").unwrap();
    let table = default_table(0.425).unwrap();
    let cfg = system_config(&sc, sc.adapter_pairs[0], &table);
    println!(
        "build_linearisation_ms,{:.3}",
        time_ms(5, || {
            black_box(WagonLinear::straight(cfg.clone(), LinearSettings::default()).unwrap());
        })
    );
    let mut w = WagonLinear::straight(cfg, LinearSettings::default()).unwrap();
    let a = w.matrix(20.0).unwrap();
    println!(
        "baseline_lu_132_ms,{:.3}",
        time_ms(51, || {
            black_box(black_box(&a).clone().lu());
        })
    );
    println!(
        "assemble_ms,{:.3}",
        time_ms(51, || {
            black_box(w.matrix(20.0).unwrap());
        })
    );
    println!(
        "eigenvalues_ms,{:.3}",
        time_ms(21, || {
            black_box(stability::eigenvalues(&a, 20.0).unwrap());
        })
    );
    println!(
        "eigen_analysis_with_vectors_ms,{:.3}",
        time_ms(11, || {
            black_box(w.modes(20.0).unwrap());
        })
    );
    for v in [0.5, 2.0, 5.0, 10.0, 30.0, 50.0] {
        let a = w.matrix(v).unwrap();
        println!(
            "eigenvalues_at_{v}_m_s_ms,{:.3}",
            time_ms(5, || {
                black_box(stability::eigenvalues(&a, v).unwrap());
            })
        );
    }
    println!(
        "sweep_100_speeds_critical_ms,{:.3}",
        time_ms(5, || {
            black_box(stability::linear_study(&mut w, 0.5, 50.0, 0.5, 0.01).unwrap());
        })
    );
}
