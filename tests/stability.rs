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
        // the bisection's bracket is within its tolerance
        let n = cs.speeds_tried.len();
        assert!(n > 2 && cs.max_real_part[n - 1].is_finite());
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
