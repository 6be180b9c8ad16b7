//! Generated code against CasADi's own evaluation: the golden vectors written by the exporter
//! (`model/threepiece_model/export.py`, 20 random points per function). Independent reference: CasADi's virtual
//! machine evaluates the same expression graph that the Rust code was emitted from.

use serde_json::Value;
use std::path::PathBuf;

fn ir_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("generated")
        .join("ir")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn generated_functions_equal_casadi_golden_vectors() {
    let mut checked = 0;
    for info in threepiece_generated::FUNCTIONS.iter() {
        let path = ir_dir().join(format!("{}__{}.json", info.model, info.name));
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let ir: Value = serde_json::from_str(&text).expect("IR is JSON");
        let golden = ir["golden"].as_array().expect("golden points");
        assert!(
            golden.len() >= 20,
            "{}: at least 20 golden points",
            path.display()
        );
        let mut work = vec![0.0; info.n_work];
        let mut worst = 0.0f64;
        for (k, pt) in golden.iter().enumerate() {
            let inputs: Vec<Vec<f64>> = pt["inputs"]
                .as_array()
                .unwrap()
                .iter()
                .map(floats)
                .collect();
            let expected: Vec<Vec<f64>> = pt["outputs"]
                .as_array()
                .unwrap()
                .iter()
                .map(floats)
                .collect();
            let mut outputs: Vec<Vec<f64>> = info
                .outputs
                .iter()
                .map(|(_, n)| vec![f64::NAN; *n])
                .collect();
            let ins: Vec<&[f64]> = inputs.iter().map(|v| v.as_slice()).collect();
            let mut outs: Vec<&mut [f64]> = outputs.iter_mut().map(|v| v.as_mut_slice()).collect();
            info.call(&ins, &mut outs, &mut work)
                .expect("sizes match the IR");
            for (o, (got, want)) in outputs.iter().zip(&expected).enumerate() {
                assert_eq!(got.len(), want.len());
                for (i, (a, b)) in got.iter().zip(want).enumerate() {
                    if a.is_nan() && b.is_nan() {
                        continue;
                    }
                    let rel = (a - b).abs() / b.abs().max(f64::MIN_POSITIVE);
                    let rel = if a == b { 0.0 } else { rel };
                    worst = worst.max(rel);
                    assert!(
                        rel <= 1e-12,
                        "{}.{} point {k} output {o}[{i}]: generated {a:e}, CasADi {b:e} (relative error {rel:e})",
                        info.model,
                        info.name
                    );
                }
            }
        }
        eprintln!(
            "{}.{}: {} points, worst relative error {worst:e}",
            info.model,
            info.name,
            golden.len()
        );
        checked += 1;
    }
    assert!(checked >= 6, "every wagon function is checked");
}

#[test]
fn call_rejects_wrong_sizes() {
    let f = threepiece_generated::find("wagon", "mass_matrix").unwrap();
    let mut out = vec![0.0; 3];
    let err = f.call(&[&[1.0; 2]], &mut [&mut out], &mut []).unwrap_err();
    assert_eq!(err.argument, "p");
}

/// `forces_elements`, the right-hand side's combined function, gives what `forces`, `elements` and `elements_jac`
/// give, bit for bit (the same expressions evaluated once for all three), in the parametric and the fixed-model
/// build, at random states of the loaded wagon; the simulations take the one and the Jacobian the others.
#[test]
fn forces_elements_is_forces_elements_and_elements_jac_bit_for_bit() {
    use threepiece_generated::wagon::{self as w, fixed_loaded as fx};
    let mut seed = 11u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let bits = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    let p = fx::P;
    for point in 0..10 {
        let q: [f64; 66] = std::array::from_fn(|_| 0.01 * rnd());
        let qd: [f64; 66] = std::array::from_fn(|_| 0.5 * rnd());
        let track: [f64; 44] = std::array::from_fn(|i| [2e-3, 0.05, 1e-3, 1e-4][i % 4] * rnd());
        let speed = [20.0 + 10.0 * rnd()];
        let (mut f, mut e, mut ed, mut g) = ([0.0; 66], [0.0; 148], [0.0; 148], [0.0; 854]);
        w::forces_elements::eval(
            &q,
            &qd,
            &track,
            &speed,
            &p,
            &mut f,
            &mut e,
            &mut ed,
            &mut g,
            &mut [],
        );
        let (mut f1, mut e1, mut ed1, mut g1) = ([0.0; 66], [0.0; 148], [0.0; 148], [0.0; 854]);
        w::forces::eval(&q, &qd, &track, &speed, &p, &mut f1, &mut []);
        w::elements::eval(&q, &qd, &track, &p, &mut e1, &mut ed1, &mut []);
        w::elements_jac::eval(&q, &track, &p, &mut g1, &mut []);
        assert!(
            bits(&f, &f1) && bits(&e, &e1) && bits(&ed, &ed1) && bits(&g, &g1),
            "point {point}: the parametric functions differ"
        );
        assert!(
            f.iter().chain(&g).any(|&v| v != 0.0),
            "point {point}: all zero"
        );
        fx::forces_elements::eval(
            &q,
            &qd,
            &track,
            &speed,
            &mut f,
            &mut e,
            &mut ed,
            &mut g,
            &mut [],
        );
        fx::forces::eval(&q, &qd, &track, &speed, &mut f1, &mut []);
        fx::elements::eval(&q, &qd, &track, &mut e1, &mut ed1, &mut []);
        fx::elements_jac::eval(&q, &track, &mut g1, &mut []);
        assert!(
            bits(&f, &f1) && bits(&e, &e1) && bits(&ed, &ed1) && bits(&g, &g1),
            "point {point}: the fixed-model functions differ"
        );
    }
}
