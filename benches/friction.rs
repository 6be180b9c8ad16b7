//! Cost of one evaluation of a two-dimensional friction element with all its derivatives.
//!
//! `cargo bench --bench friction` prints `law,mode,median_ns,min_ns` over 101 batches of 20,000 evaluations,
//! with a baseline (an empty loop over the same inputs) measured in the same run.

use nalgebra::Vector2;
use std::hint::black_box;
use std::time::Instant;
use threepiece::friction::{FrictionLaw, Kolsch, Vampire, Xia};

fn median(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (v[v.len() / 2], v[0])
}

fn bench(f: impl Fn(usize) -> f64) -> (f64, f64) {
    let batch = 20_000;
    let times: Vec<f64> = (0..101)
        .map(|_| {
            let t = Instant::now();
            let mut acc = 0.0;
            for i in 0..batch {
                acc += f(i);
            }
            black_box(acc);
            t.elapsed().as_secs_f64() * 1e9 / batch as f64
        })
        .collect();
    median(times)
}

fn main() {
    let xia = FrictionLaw::Xia(Xia {
        mu_static: 0.4,
        mu_kinetic: 0.3,
        stick_stiffness: 5e7,
        stick_damping: 0.0,
        dv_r: 1e-2,
        slip_needs_load: false,
    });
    let vampire = FrictionLaw::Vampire(Vampire {
        mu: 0.3,
        stick_stiffness: 5e7,
        stick_damping: 0.0,
    });
    let kolsch = FrictionLaw::Kolsch(Kolsch {
        mu_static: 0.4,
        k0: 1e5,
        k1: 5e7,
        exponent: 2.5,
    });
    let cases: [(&str, &str, FrictionLaw, [f64; 6]); 6] = [
        ("xia", "stick", xia, [1e-5, 2e-5, 1e-3, -2e-3, 0.0, 0.0]),
        (
            "xia",
            "static_limit",
            xia,
            [1e-3, 2e-3, 1e-3, 2e-3, 0.0, 0.0],
        ),
        ("xia", "slip", xia, [1e-3, 2e-3, 0.05, -0.02, 1e-4, 0.0]),
        (
            "vampire",
            "stick",
            vampire,
            [1e-5, 2e-5, 1e-3, -2e-3, 0.0, 0.0],
        ),
        (
            "vampire",
            "limit",
            vampire,
            [1e-3, 2e-3, 1e-3, 2e-3, 0.0, 0.0],
        ),
        (
            "kolsch",
            "smooth",
            kolsch,
            [1e-3, 2e-3, 0.05, 0.02, 5e3, 1e3],
        ),
    ];
    let (base, _) = bench(|i| black_box(i as f64));
    println!("baseline,empty_loop,{base:.2},");
    for (law_name, mode, law, x) in cases {
        let d = Vector2::new(x[0], x[1]);
        let v = Vector2::new(x[2], x[3]);
        let z = Vector2::new(x[4], x[5]);
        let (med, min) = bench(|i| {
            let e = law.eval(
                black_box(d),
                black_box(v),
                black_box(z),
                black_box(80e3 + i as f64),
            );
            e.force[0] + e.df_dv[(0, 0)] + e.dzdot_dz[(1, 1)] + e.dzdot_dn[0]
        });
        println!("{law_name},{mode},{med:.2},{min:.2}");
    }
}
