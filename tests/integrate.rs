//! ROS2 and ROS34PW2 (src/integrate.rs) on problems with a known solution: the observed order of convergence with fixed steps,
//! also with a wrong or stale Jacobian (ROS2 is a W-method), on a stiff non-autonomous problem (the F_t terms), and
//! the global error of the adaptive mode against its tolerance.

use nalgebra::{DMatrix, DVector};
use threepiece::integrate::{DenseLu, IntegrationError, Method, Options, Problem, Ros2};

/// Which matrix a problem hands out as its Jacobian.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Jac {
    Exact,
    /// the exact one with its off-diagonal entries zeroed
    Diagonal,
    /// the exact one times this factor
    Scaled(f64),
}

/// x'' + 2 zeta omega x' + omega^2 x = 0 as (x, v), from x(0) = 1, v(0) = 0.
struct Oscillator {
    zeta: f64,
    omega: f64,
    jac: Jac,
}

impl Oscillator {
    fn exact(&self, t: f64) -> [f64; 2] {
        let (z, w) = (self.zeta, self.omega);
        let wd = w * (1.0 - z * z).sqrt();
        let (a, b) = (1.0, z * w / wd);
        let e = (-z * w * t).exp();
        let (c, s) = ((wd * t).cos(), (wd * t).sin());
        [
            e * (a * c + b * s),
            e * ((-z * w * a + wd * b) * c + (-z * w * b - wd * a) * s),
        ]
    }
}

impl Problem for Oscillator {
    type Lu = DenseLu;

    fn dim(&self) -> usize {
        2
    }

    fn rhs(&mut self, _t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError> {
        f[0] = x[1];
        f[1] = -2.0 * self.zeta * self.omega * x[1] - self.omega * self.omega * x[0];
        Ok(())
    }

    fn jacobian(
        &mut self,
        _t: f64,
        _x: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), IntegrationError> {
        let w = self.omega;
        let exact = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * self.zeta * w]);
        jac.copy_from(&wrong(exact, self.jac));
        Ok(())
    }
}

fn wrong(exact: DMatrix<f64>, kind: Jac) -> DMatrix<f64> {
    match kind {
        Jac::Exact => exact,
        Jac::Diagonal => DMatrix::from_diagonal(&exact.diagonal()),
        Jac::Scaled(s) => exact * s,
    }
}

/// y' = r y (1 - y) from y(0) = y0: y = 1 / (1 + (1/y0 - 1) e^(-r t)).
struct Logistic {
    r: f64,
    y0: f64,
    jac: Jac,
}

impl Logistic {
    fn exact(&self, t: f64) -> f64 {
        1.0 / (1.0 + (1.0 / self.y0 - 1.0) * (-self.r * t).exp())
    }
}

impl Problem for Logistic {
    type Lu = DenseLu;

    fn dim(&self) -> usize {
        1
    }

    fn rhs(&mut self, _t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError> {
        f[0] = self.r * x[0] * (1.0 - x[0]);
        Ok(())
    }

    fn jacobian(
        &mut self,
        _t: f64,
        x: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), IntegrationError> {
        let exact = DMatrix::from_element(1, 1, self.r * (1.0 - 2.0 * x[0]));
        jac.copy_from(&wrong(exact, self.jac));
        Ok(())
    }
}

/// How a problem hands out F_t.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Ft {
    /// the trait's default forward difference
    Difference,
    Exact,
    /// zero (wrong for this non-autonomous problem)
    Zero,
}

/// Prothero-Robinson: y' = -lambda (y - g(t)) + g'(t), g = sin t + 2 (y = g from y(0) = g(0)); stiff for
/// lambda h >> 1, and non-autonomous.
struct ProtheroRobinson {
    lambda: f64,
    ft: Ft,
}

fn g(t: f64) -> [f64; 3] {
    [t.sin() + 2.0, t.cos(), -t.sin()]
}

impl Problem for ProtheroRobinson {
    type Lu = DenseLu;

    fn dim(&self) -> usize {
        1
    }

    fn rhs(&mut self, t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError> {
        let [g0, g1, _] = g(t);
        f[0] = -self.lambda * (x[0] - g0) + g1;
        Ok(())
    }

    fn jacobian(
        &mut self,
        _t: f64,
        _x: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), IntegrationError> {
        jac[(0, 0)] = -self.lambda;
        Ok(())
    }

    fn time_derivative(
        &mut self,
        t: f64,
        x: &[f64],
        f0: &[f64],
        h: f64,
        ft: &mut [f64],
    ) -> Result<usize, IntegrationError> {
        let [_, g1, g2] = g(t);
        match self.ft {
            Ft::Exact => ft[0] = self.lambda * g1 + g2,
            Ft::Zero => ft[0] = 0.0,
            Ft::Difference => {
                // the trait's default
                let dt = 1e-6_f64.max(1e-3 * h);
                self.rhs(t + dt, x, ft)?;
                ft[0] = (ft[0] - f0[0]) / dt;
                return Ok(1);
            }
        }
        Ok(0)
    }
}

/// Fixed steps of `h` from t = 0 to `t1`; the final state.
fn fixed<P: Problem>(
    p: &mut P,
    x0: &[f64],
    t1: f64,
    h: f64,
    jac_age_max: usize,
    method: Method,
) -> Vec<f64> {
    let opts = Options {
        fixed_step: Some(h),
        jac_age_max,
        method,
        ..Options::default()
    };
    let mut ros2 = Ros2::new(opts);
    let mut x = x0.to_vec();
    let st = ros2
        .integrate(p, &mut x, 0.0, t1, t1, |_, _, _| {})
        .unwrap();
    let n = (t1 / h).round() as usize;
    assert_eq!(st.steps, n, "fixed steps");
    if method.is_explicit() {
        // no linear algebra; RK4 evaluates one Jacobian, at the start, to check the step against its stability limit
        assert_eq!(st.factorisations, 0);
        assert_eq!(st.jac_evals, usize::from(method == Method::Rk4));
    }
    assert_eq!(st.rejected, 0);
    assert_eq!(ros2.time(), t1);
    x
}

/// The max-norm errors at t1 for the steps t1 / n, n = n0, 2 n0, 4 n0, ..., and the observed orders
/// log2(err(h) / err(h/2)).
fn orders(
    n0: usize,
    halvings: usize,
    mut err: impl FnMut(f64) -> f64,
    t1: f64,
) -> (Vec<f64>, Vec<f64>) {
    let errs: Vec<f64> = (0..=halvings).map(|k| err(t1 / (n0 << k) as f64)).collect();
    let ord = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    (errs, ord)
}

fn fmt(v: &[f64], how: &str) -> String {
    let s: Vec<String> = v
        .iter()
        .map(|x| {
            if how == "e" {
                format!("{x:.3e}")
            } else {
                format!("{x:.3}")
            }
        })
        .collect();
    s.join(" ")
}

fn assert_order(what: &str, errs: &[f64], ord: &[f64], expected: f64, tol: f64) {
    eprintln!(
        "{what}: errors {}, orders {}",
        fmt(errs, "e"),
        fmt(ord, "f")
    );
    for (k, o) in ord.iter().enumerate() {
        assert!(
            (o - expected).abs() <= tol,
            "{what}: observed order {o:.3} between steps {k} and {} is not {expected} +- {tol} (errors {})",
            k + 1,
            fmt(errs, "e")
        );
    }
}

fn oscillator_errors(jac: Jac, jac_age_max: usize, method: Method) -> (Vec<f64>, Vec<f64>) {
    let t1 = 2.0;
    orders(
        320,
        4,
        |h| {
            let mut p = Oscillator {
                zeta: 0.2,
                omega: 2.0 * std::f64::consts::PI,
                jac,
            };
            let x = fixed(&mut p, &[1.0, 0.0], t1, h, jac_age_max, method);
            let e = p.exact(t1);
            (x[0] - e[0]).abs().max((x[1] - e[1]).abs())
        },
        t1,
    )
}

fn logistic_errors(
    n0: usize,
    jac: Jac,
    jac_age_max: usize,
    method: Method,
) -> (Vec<f64>, Vec<f64>) {
    let t1 = 3.0;
    orders(
        n0,
        4,
        |h| {
            let mut p = Logistic {
                r: 3.0,
                y0: 0.1,
                jac,
            };
            let x = fixed(&mut p, &[0.1], t1, h, jac_age_max, method);
            (x[0] - p.exact(t1)).abs()
        },
        t1,
    )
}

fn prothero_robinson_errors(lambda: f64, ft: Ft, method: Method) -> (Vec<f64>, Vec<f64>) {
    let t1 = 2.0;
    orders(
        20,
        5,
        |h| {
            let mut p = ProtheroRobinson { lambda, ft };
            let x = fixed(&mut p, &[g(0.0)[0]], t1, h, 1, method);
            (x[0] - g(t1)[0]).abs()
        },
        t1,
    )
}

#[test]
fn second_order_on_a_damped_oscillator() {
    let (errs, ord) = oscillator_errors(Jac::Exact, 1, Method::Ros2);
    assert_order("oscillator, exact J", &errs, &ord, 2.0, 0.2);
    // and converging to the closed form, not to something else
    assert!(errs[errs.len() - 1] < 1e-4, "{}", fmt(&errs, "e"));
}

#[test]
fn second_order_on_the_logistic_equation() {
    let (errs, ord) = logistic_errors(60, Jac::Exact, 1, Method::Ros2);
    assert_order("logistic, exact J every step", &errs, &ord, 2.0, 0.2);
    assert!(errs[errs.len() - 1] < 1e-5, "{}", fmt(&errs, "e"));
}

/// ROS2 is a W-method: its order does not depend on the matrix in W, so a wrong or stale Jacobian only changes
/// the error constant.
#[test]
fn second_order_with_a_wrong_or_stale_jacobian() {
    let (errs, ord) = oscillator_errors(Jac::Diagonal, 1, Method::Ros2);
    assert_order("oscillator, diagonal of J", &errs, &ord, 2.0, 0.2);
    let (errs, ord) = oscillator_errors(Jac::Scaled(0.3), 1, Method::Ros2);
    assert_order("oscillator, 0.3 J", &errs, &ord, 2.0, 0.2);
    // the Jacobian of t = 0 for the whole run (never renewed)
    let (errs, ord) = logistic_errors(240, Jac::Exact, usize::MAX, Method::Ros2);
    assert_order("logistic, J(0) throughout", &errs, &ord, 2.0, 0.2);
    let (errs, ord) = logistic_errors(240, Jac::Scaled(-1.0), 1, Method::Ros2);
    assert_order("logistic, -J", &errs, &ord, 2.0, 0.2);
}

/// Non-stiff and stiff (lambda h from 2e-3 to 2e4) Prothero-Robinson: second order with the exact F_t and with
/// the default forward difference; without F_t the method is only first order (what the F_t terms are for, and a
/// check that the measurement can tell the orders apart).
#[test]
fn prothero_robinson_needs_the_time_derivative() {
    for lambda in [0.01, 1e5] {
        for ft in [Ft::Exact, Ft::Difference] {
            let (errs, ord) = prothero_robinson_errors(lambda, ft, Method::Ros2);
            assert_order(
                &format!("Prothero-Robinson lambda {lambda:e}, F_t {ft:?}"),
                &errs,
                &ord,
                2.0,
                0.2,
            );
        }
    }
    // non-stiff, F_t does not matter for the order (a W-method: t as a state whose column of J is left out)
    let (errs, ord) = prothero_robinson_errors(0.01, Ft::Zero, Method::Ros2);
    assert_order(
        "Prothero-Robinson lambda 1e-2, no F_t",
        &errs,
        &ord,
        2.0,
        0.2,
    );
    // stiff, first order without it
    let (errs, ord) = prothero_robinson_errors(1e5, Ft::Zero, Method::Ros2);
    assert_order(
        "Prothero-Robinson lambda 1e5, no F_t",
        &errs,
        &ord,
        1.0,
        0.2,
    );
}

/// ROS34PW2 (Rang & Angermann 2005): third order with the exact Jacobian, and with a wrong or stale one (a
/// W-method); on stiff Prothero-Robinson it converges without losing more than one order.
#[test]
fn ros34pw2_is_third_order_with_any_jacobian() {
    let m = Method::Ros34pw2;
    let (errs, ord) = oscillator_errors(Jac::Exact, 1, m);
    assert_order("ROS34PW2 oscillator, exact J", &errs, &ord, 3.0, 0.2);
    assert!(errs[errs.len() - 1] < 1e-7, "{}", fmt(&errs, "e"));
    let (errs, ord) = oscillator_errors(Jac::Diagonal, 1, m);
    assert_order("ROS34PW2 oscillator, diagonal of J", &errs, &ord, 3.0, 0.2);
    let (errs, ord) = oscillator_errors(Jac::Scaled(0.3), 1, m);
    assert_order("ROS34PW2 oscillator, 0.3 J", &errs, &ord, 3.0, 0.2);
    let (errs, ord) = logistic_errors(60, Jac::Exact, 1, m);
    assert_order("ROS34PW2 logistic, exact J", &errs, &ord, 3.0, 0.2);
    let (errs, ord) = logistic_errors(240, Jac::Exact, usize::MAX, m);
    assert_order("ROS34PW2 logistic, J(0) throughout", &errs, &ord, 3.0, 0.2);
    let (errs, ord) = prothero_robinson_errors(0.01, Ft::Exact, m);
    assert_order(
        "ROS34PW2 Prothero-Robinson lambda 1e-2",
        &errs,
        &ord,
        3.0,
        0.2,
    );
    // stiff (lambda h from 2e3 to 1e4): observed second order, with errors 2e-9 .. 2e-12, three orders of magnitude
    // below the non-stiff ones at the same steps (measured once; the stiff error term carries 1/lambda)
    let (errs, ord) = prothero_robinson_errors(1e5, Ft::Exact, m);
    assert_order(
        "ROS34PW2 Prothero-Robinson lambda 1e5",
        &errs,
        &ord,
        2.0,
        0.2,
    );
    assert!(errs[0] < 1e-8, "{}", fmt(&errs, "e"));
}

/// The explicit methods with fixed steps: RK4 of order 4 and Bogacki-Shampine's 3(2) pair of order 3, on the
/// damped oscillator and the logistic equation (closed forms); neither factorises anything (`fixed` checks it).
#[test]
fn the_explicit_methods_have_their_order() {
    for (method, order) in [(Method::Rk4, 4.0), (Method::Bs32, 3.0)] {
        let (errs, ord) = oscillator_errors(Jac::Exact, 1, method);
        assert_order(&format!("{method:?}, oscillator"), &errs, &ord, order, 0.2);
        let (errs, ord) = logistic_errors(60, Jac::Exact, 1, method);
        assert_order(&format!("{method:?}, logistic"), &errs, &ord, order, 0.25);
    }
}

/// y' = -lambda y.
struct Decay(f64);

impl Problem for Decay {
    type Lu = DenseLu;

    fn dim(&self) -> usize {
        1
    }

    fn rhs(&mut self, _t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError> {
        f[0] = -self.0 * x[0];
        Ok(())
    }

    fn jacobian(
        &mut self,
        _t: f64,
        _x: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), IntegrationError> {
        jac[(0, 0)] = -self.0;
        Ok(())
    }
}

/// RK4's amplification over a step of y' = -lambda y is its stability polynomial R(z) = 1 + z + z^2/2 + z^3/6 +
/// z^4/24 at z = -h lambda, exactly (to rounding): inside the stability boundary at z = -2.7 (|R| = 0.879) the
/// solution decays, beyond it at z = -2.9 (|R| = 1.187) it grows, as RK4's real-axis limit -2.785 says; and
/// `rk4_stability_limit` finds that limit (the root of R(z) = -1... +1 on the negative real axis, -2.7853).
#[test]
fn rk4_amplifies_by_its_stability_polynomial() {
    use threepiece::integrate::{rk4_amplification, rk4_stability_limit};
    for (z, grows) in [(-2.7f64, false), (-2.9, true), (-1.0, false)] {
        let lambda = 1000.0;
        let h = -z / lambda;
        let n = 50;
        let x = fixed(&mut Decay(lambda), &[1.0], n as f64 * h, h, 1, Method::Rk4);
        let r = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
        assert!((rk4_amplification(nalgebra::Complex::new(z, 0.0)).re - r).abs() < 1e-14);
        let expected = r.powi(n);
        eprintln!("z {z}: R {r:.4}, x_n {:.6e}, R^n {expected:.6e}", x[0]);
        assert!(
            (x[0] - expected).abs() <= 1e-12 * expected.abs(),
            "z {z}: x_n {} against R^n = {expected:e}",
            x[0]
        );
        assert_eq!(x[0].abs() > 1.0, grows, "z {z}");
    }
    // the real-axis limit: |R(-2.78529...)| = 1 (the root of R(z) = 1 besides 0 on the negative axis)
    let limit = rk4_stability_limit(nalgebra::Complex::new(-1.0, 0.0));
    assert!(
        (limit - 2.785_293_563).abs() < 1e-6,
        "real-axis limit {limit}"
    );
    // on the imaginary axis 2 sqrt 2
    let limit = rk4_stability_limit(nalgebra::Complex::new(-1e-12, 1.0));
    assert!(
        (limit - 8f64.sqrt()).abs() < 1e-4,
        "imaginary-axis limit {limit}"
    );
    // a growing mode is not the method's to damp
    assert!(rk4_stability_limit(nalgebra::Complex::new(1.0, 0.0)).is_infinite());
}

/// The explicit Bogacki-Shampine pair with error control: on the lightly damped oscillator over 5 periods (some
/// hundreds of steps) the global error is proportional to rtol (tolerance proportionality: err / rtol the same
/// within 1.5 times over three decades), which is what a per-step control of the local error promises; the
/// absolute bound, 20 rtol, only guards against a control that is off by an order of magnitude (the local errors
/// of a few hundred steps add up to some rtol per period).
#[test]
fn bs32_adaptive_error_follows_its_tolerance() {
    let mut errs = Vec::new();
    for rtol in [1e-3, 1e-4, 1e-5, 1e-6] {
        let osc = Oscillator {
            zeta: 0.05,
            omega: 2.0 * std::f64::consts::PI,
            jac: Jac::Exact,
        };
        let mut p = osc;
        let opts = Options {
            rtol,
            atol_pos: rtol,
            atol_vel: rtol,
            h_init: 1e-3,
            h_max: 1.0,
            method: Method::Bs32,
            ..Options::default()
        };
        let mut ros = Ros2::new(opts);
        let mut x = vec![1.0, 0.0];
        let st = ros
            .integrate(&mut p, &mut x, 0.0, 5.0, 5.0, |_, _, _| {})
            .unwrap();
        assert_eq!(ros.time(), 5.0);
        assert_eq!(st.factorisations, 0);
        let e = Oscillator {
            zeta: 0.05,
            omega: 2.0 * std::f64::consts::PI,
            jac: Jac::Exact,
        }
        .exact(5.0);
        let err = (x[0] - e[0])
            .abs()
            .max((x[1] - e[1]).abs() / (2.0 * std::f64::consts::PI));
        eprintln!(
            "bs32 rtol {rtol:e}: global error {err:.3e} ({:.2} rtol) in {} steps, {} rejected",
            err / rtol,
            st.steps,
            st.rejected
        );
        assert!(
            err <= 5.0 * 4.0 * rtol,
            "rtol {rtol:e}: global error {err:e}"
        );
        errs.push(err / rtol);
    }
    let (lo, hi) = errs
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
    assert!(hi < 1.5 * lo, "err / rtol {errs:?}");
}

/// The explicit methods' outputs inside a step come from the cubic Hermite interpolant of the step's ends: on the
/// oscillator with outputs every 0.01 s off the step grid, the largest error over all outputs falls with the
/// step at least as h^3 (the interpolant's local error is O(h^4), RK4's global error O(h^4)); a linear
/// interpolation would fall as h^2. At h = 1/37 s the bound 1e-4 is that of the Hermite remainder,
/// h^4 max|x''''| / 384 = 5.3e-7 (|x''''| <= omega^4 = 1559), with a wide margin for RK4's own error.
#[test]
fn the_explicit_outputs_are_interpolated_to_third_order() {
    let osc = || Oscillator {
        zeta: 0.2,
        omega: 2.0 * std::f64::consts::PI,
        jac: Jac::Exact,
    };
    let err_at = |h: f64| {
        let mut p = osc();
        let mut x = vec![1.0, 0.0];
        let mut worst = 0.0f64;
        let opts = Options {
            method: Method::Rk4,
            fixed_step: Some(h),
            ..Options::default()
        };
        Ros2::new(opts)
            .integrate(&mut p, &mut x, 0.0, 1.0, 0.01, |t, x, _| {
                let e = osc().exact(t);
                worst = worst.max((x[0] - e[0]).abs());
            })
            .unwrap();
        worst
    };
    let (e1, e2) = (err_at(1.0 / 37.0), err_at(1.0 / 74.0));
    eprintln!("outputs: largest error {e1:.3e} at h = 1/37, {e2:.3e} at h = 1/74");
    assert!(e1 / e2 >= 2f64.powf(3.0) * 0.9, "{e1:e} -> {e2:e}");
    assert!(e1 < 1e-4, "{e1:e}");
}

/// The adaptive mode: the global error at the end of the logistic growth is within a small factor of rtol, and
/// falls with it; for both methods.
#[test]
fn adaptive_mode_meets_its_tolerance() {
    for method in [Method::Ros2, Method::Ros34pw2] {
        adaptive_meets_tolerance(method);
    }
}

fn adaptive_meets_tolerance(method: Method) {
    let mut prev = f64::INFINITY;
    for rtol in [1e-3, 1e-4, 1e-5, 1e-6] {
        let mut p = Logistic {
            r: 3.0,
            y0: 0.1,
            jac: Jac::Exact,
        };
        let opts = Options {
            rtol,
            atol_pos: 1e-3 * rtol,
            h_init: 1e-3,
            h_max: 1.0,
            method,
            ..Options::default()
        };
        let mut ros2 = Ros2::new(opts);
        let mut x = vec![0.1];
        let st = ros2
            .integrate(&mut p, &mut x, 0.0, 4.0, 4.0, |_, _, _| {})
            .unwrap();
        let t = ros2.time();
        assert!((4.0..4.0 * 1.25).contains(&t), "ends at {t}");
        let err = (x[0] - p.exact(t)).abs() / p.exact(t);
        eprintln!(
            "{method:?} rtol {rtol:e}: relative global error {err:.3e} ({:.2} rtol) in {} steps, {} rejected",
            err / rtol,
            st.steps,
            st.rejected
        );
        assert!(
            err <= rtol,
            "{method:?} rtol {rtol:e}: global error {err:e}"
        );
        assert!(
            err < 0.5 * prev,
            "{method:?} rtol {rtol:e}: error {err:e} after {prev:e}"
        );
        prev = err;
    }
}

/// A failing right-hand side: the error comes back and the statistics until then stay on the solver.
struct FailsAfter(f64);

impl Problem for FailsAfter {
    type Lu = DenseLu;

    fn dim(&self) -> usize {
        1
    }

    fn rhs(&mut self, t: f64, x: &[f64], f: &mut [f64]) -> Result<(), IntegrationError> {
        if t > self.0 {
            return Err(IntegrationError::NotFinite {
                t,
                component: "x",
                value: f64::NAN,
            });
        }
        f[0] = -x[0];
        Ok(())
    }

    fn jacobian(
        &mut self,
        _t: f64,
        _x: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), IntegrationError> {
        jac[(0, 0)] = -1.0;
        Ok(())
    }
}

#[test]
fn statistics_survive_a_failure() {
    let opts = Options {
        fixed_step: Some(0.01),
        method: Method::Ros2,
        ..Options::default()
    };
    let mut ros2 = Ros2::new(opts);
    let mut x = vec![1.0];
    let mut seen = 0;
    let e = ros2
        .integrate(&mut FailsAfter(0.5), &mut x, 0.0, 1.0, 0.1, |_, _, _| {
            seen += 1
        })
        .unwrap_err();
    assert!(
        matches!(e, IntegrationError::NotFinite { t, component: "x", .. } if t > 0.5),
        "{e}"
    );
    let st = ros2.stats();
    // the steps up to t = 0.5 (the first whose F_t difference reaches past 0.5 fails), outputs at 0, 0.1, ... 0.4
    assert!((49..=50).contains(&st.steps), "{st:?}");
    assert!(st.rhs_evals >= 3 * st.steps, "{st:?}");
    assert!((5..=6).contains(&seen), "{seen} outputs");
    assert_eq!(ros2.time(), 0.01 * st.steps as f64);
}

/// The wagon's reduced solver (Schur complement over the friction blocks, assembled from their sparse couplings)
/// solves the same W k = r as a dense LU of the whole W, for fresh and for reused Jacobian structure.
#[test]
fn the_reduced_solver_equals_a_dense_lu_on_the_wagon() {
    use threepiece::integrate::{ReducedLu, WSolver};
    use threepiece::simulate::{scenario_table, system_config};
    use threepiece::system::{System, N_X};
    let sc = threepiece::scenario::Scenario::load("4.2").unwrap();
    let table = scenario_table(&sc).unwrap();
    let (mut sys, mut x) = System::new(system_config(&sc, sc.adapter_pairs[0], &table)).unwrap();
    // a state with the friction elements loaded and moving: 0.3 s into the irregular track
    let mut ros2 = Ros2::new(Options {
        method: Method::Ros2,
        ..Options::default()
    });
    ros2.integrate(&mut sys, &mut x, 0.0, 0.3, 0.1, |_, _, _| {})
        .unwrap();
    let mut jac = DMatrix::zeros(N_X, N_X);
    threepiece::integrate::Problem::jacobian(&mut sys, 0.3, &x, &mut jac).unwrap();
    let r: Vec<f64> = (0..N_X)
        .map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0)
        .collect();
    let mut reduced = ReducedLu::factorise(&jac, 1e-5);
    for (k, gh) in [1e-5, 3e-4, 2e-3].into_iter().enumerate() {
        if k > 0 {
            reduced.refactorise(&jac, gh, false);
        }
        let mut dense = DenseLu::factorise(&jac, gh);
        let (mut kr, mut kd) = (vec![0.0; N_X], vec![0.0; N_X]);
        reduced.solve(&r, &mut kr);
        dense.solve(&r, &mut kd);
        let scale = kd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = kr
            .iter()
            .zip(&kd)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            diff <= 1e-9 * scale,
            "gh {gh}: largest difference {diff:e} of {scale:e}"
        );
    }
}

/// The small LU solves like nalgebra's on a matrix that needs pivoting, and reports a singular one.
#[test]
fn the_small_lu_solves_and_pivots() {
    use threepiece::integrate::SmallLu;
    let n = 9;
    // a matrix with a zero leading entry (pivoting needed) and sparse rows
    let m = DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            if i == 0 {
                0.0
            } else {
                4.0 + i as f64
            }
        } else if (i + 2 * j) % 5 == 0 {
            1.0 + 0.1 * (i * j) as f64
        } else {
            0.0
        }
    });
    let b: Vec<f64> = (0..n).map(|i| 1.0 - 0.3 * i as f64).collect();
    let mut lu = SmallLu::new(n);
    for i in 0..n {
        for j in 0..n {
            lu.matrix_mut()[i * n + j] = m[(i, j)];
        }
    }
    lu.factorise();
    let mut x = b.clone();
    assert!(lu.solve_mut(&mut x));
    let want = m.clone().lu().solve(&DVector::from_vec(b.clone())).unwrap();
    for i in 0..n {
        assert!(
            (x[i] - want[i]).abs() < 1e-13 * want.amax(),
            "{i}: {} {}",
            x[i],
            want[i]
        );
    }
    // the residual itself
    let r = &m * DVector::from_vec(x.clone()) - DVector::from_vec(b);
    assert!(r.amax() < 1e-13, "{}", r.amax());
    // singular: two equal rows
    let mut lu = SmallLu::new(2);
    lu.matrix_mut().copy_from_slice(&[1.0, 2.0, 1.0, 2.0]);
    lu.factorise();
    assert!(!lu.solve_mut(&mut [1.0, 1.0]));
}

/// The block-structured factorisation gives the dense one's factors bit for bit (the solves of both are compared
/// bit for bit, and against nalgebra's), on random matrices of the wagon's block pattern (11 bodies of 6
/// coordinates: wheelsets, side frames, bolsters, car body, in the elimination order); some have small diagonal
/// entries, so that pivoting exchanges rows within a block, and some need a row of another block: there it declines
/// (false), and the dense factorisation is the one used. The same over a block pattern given from the structure (a
/// superset of the non-zero blocks, as `ReducedLu` keeps it for one Jacobian), solving in the factors' row order.
#[test]
fn the_block_lu_is_the_dense_lu_bit_for_bit() {
    use threepiece::integrate::SmallLu;
    let pattern = [
        "X...XX.....",
        ".X..XX.....",
        "..X...XX...",
        "...X..XX...",
        "XX..XX..X..",
        "XX..XX..X..",
        "..XX..XX.X.",
        "..XX..XX.X.",
        "....XX..X.X",
        "......XX.XX",
        "........XXX",
    ];
    let n = 66;
    let mut seed = 7u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut declined, mut exchanged_within) = (0, 0);
    for case in 0..300 {
        // the diagonal dominant (no exchange), dominant but for an entry whose block has a larger one below it in
        // its column (an exchange within the block), or small (exchanges across blocks)
        let diag = [3.0, 3.0, 0.05][case % 3];
        let mut m = vec![0.0; n * n];
        for (ib, row) in pattern.iter().enumerate() {
            for (jb, c) in row.chars().enumerate() {
                if c == 'X' {
                    for i in 0..6 {
                        for j in 0..6 {
                            if rnd() < 0.7 {
                                m[(6 * ib + i) * n + 6 * jb + j] = rnd() - 0.5;
                            }
                        }
                    }
                }
            }
        }
        for i in 0..n {
            m[i * n + i] += diag * (1.0 + rnd());
        }
        if case % 3 == 1 {
            for b in 0..11 {
                let k = 6 * b + (case / 3 + b) % 5;
                // row k, exchanged with row k + 1, keeps a dominant entry for the next pivot
                m[k * n + k] = 0.01;
                m[k * n + k + 1] = 4.0;
                m[(k + 1) * n + k] = 5.0;
            }
        }
        let mut dense = SmallLu::new(n);
        dense.matrix_mut().copy_from_slice(&m);
        dense.factorise();
        let mut blocks = SmallLu::new(n);
        blocks.matrix_mut().copy_from_slice(&m);
        // the same over a pattern given from the structure (every entry of the pattern's blocks and the
        // diagonal, a superset of the non-zero ones), as the integrator keeps it for one Jacobian
        let mut given = SmallLu::new(n);
        given.matrix_mut().copy_from_slice(&m);
        let structure = pattern.iter().enumerate().flat_map(|(ib, row)| {
            row.chars()
                .enumerate()
                .filter(|&(_, c)| c == 'X')
                .flat_map(move |(jb, _)| (0..36).map(move |k| (6 * ib + k / 6, 6 * jb + k % 6)))
        });
        given.set_block_pattern(6, structure.chain((0..n).map(|i| (i, i))));
        let (by_values, by_structure) = (
            blocks.factorise_blocks::<6>(),
            given.factorise_in_block_pattern::<6>(),
        );
        assert_eq!(by_values, by_structure, "case {case}: one declines");
        if !by_values {
            declined += 1;
            continue;
        }
        assert_eq!(blocks.density(), dense.density(), "case {case}");
        assert_eq!(given.density(), dense.density(), "case {case}");
        if blocks.pivots_exchanged() {
            exchanged_within += 1;
        }
        let b: Vec<f64> = (0..n).map(|_| rnd() - 0.5).collect();
        let (mut x1, mut x2) = (b.clone(), b.clone());
        assert!(dense.solve_mut(&mut x1) && blocks.solve_mut(&mut x2));
        assert!(
            x1.iter().zip(&x2).all(|(a, b)| a.to_bits() == b.to_bits()),
            "case {case}: the solutions differ"
        );
        // and with the right-hand side taken in the factors' row order, without the exchanges
        let mut x3: Vec<f64> = given.row_order().iter().map(|&r| b[r]).collect();
        assert!(given.solve_in_row_order(&mut x3));
        assert!(
            x1.iter().zip(&x3).all(|(a, b)| a.to_bits() == b.to_bits()),
            "case {case}: the solution over the given pattern differs"
        );
        let mm = DMatrix::from_row_slice(n, n, &m);
        let want = mm.lu().solve(&DVector::from_vec(b)).unwrap();
        let err = x2
            .iter()
            .zip(want.iter())
            .fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
        assert!(
            err < 1e-9 * want.amax(),
            "case {case}: {err:e} from nalgebra's"
        );
    }
    assert!(
        (50..=100).contains(&declined) && exchanged_within >= 50,
        "declined {declined}, exchanged within blocks {exchanged_within} of 300"
    );
    // where the dense loop spreads NaN over a whole row and calls the matrix singular, the blocks decline (a
    // second reading found both): a NaN below a pivot whose block has no entry above it, and a subnormal pivot,
    // whose reciprocal is infinite
    let n = 12;
    let identity = |n: usize| {
        let mut m = vec![0.0; n * n];
        (0..n).for_each(|i| m[i * n + i] = 1.0);
        m
    };
    let mut nan_below = identity(n);
    nan_below[6 * n] = f64::NAN;
    let mut subnormal = identity(n);
    subnormal[5 * n + 5] = 1e-310;
    for (name, m) in [("NaN below", nan_below), ("subnormal pivot", subnormal)] {
        let mut dense = SmallLu::new(n);
        dense.matrix_mut().copy_from_slice(&m);
        dense.factorise();
        assert!(
            !dense.solve_mut(&mut [1.0; 12]),
            "{name}: the dense LU calls it singular"
        );
        let mut blocks = SmallLu::new(n);
        blocks.matrix_mut().copy_from_slice(&m);
        assert!(
            !blocks.factorise_blocks::<6>(),
            "{name}: the blocks decline"
        );
    }
}

/// A cancellation flag (`interrupt::run_cancellable`) stops an integration on its thread at the next step, as a
/// signal would, keeping the state reached; the same integration on another thread, or without the flag set,
/// runs to the end.
#[test]
fn a_cancelled_integration_stops_at_its_next_step() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let run = |flag: &Arc<AtomicBool>, set_after: Option<f64>| {
        let mut p = Oscillator {
            zeta: 0.05,
            omega: 10.0,
            jac: Jac::Exact,
        };
        let mut x = vec![1.0, 0.0];
        let mut ros = Ros2::new(Options::default());
        let f = Arc::clone(flag);
        threepiece::interrupt::run_cancellable(flag, || {
            ros.integrate(&mut p, &mut x, 0.0, 5.0, 0.01, |t, _, _| {
                if set_after.is_some_and(|ts| t >= ts) {
                    f.store(true, Ordering::SeqCst);
                }
            })
        })
        .map(|_| ros.time())
        .map_err(|e| (e.to_string(), ros.time()))
    };
    let flag = Arc::new(AtomicBool::new(false));
    assert!((run(&flag, None).unwrap() - 5.0).abs() < 1e-9);
    let stopped = run(&Arc::new(AtomicBool::new(false)), Some(1.0)).unwrap_err();
    assert!(stopped.0.contains("interrupted"), "{}", stopped.0);
    assert!(
        stopped.1 >= 1.0 && stopped.1 < 1.1,
        "stopped at t = {}",
        stopped.1
    );
    // the flag belongs to the thread that runs the computation: outside it, nothing is asked for
    assert!(!threepiece::interrupt::requested());
}

/// The output times and an early end: a damped oscillator integrated adaptively over spans that are and are not
/// whole multiples of the output interval. Every output is at the running sum t0 + dt + dt + ..., the last one at
/// one of `last_output_times`; `integrate_until` stopped at its k-th output observes k outputs, returns Ok and
/// leaves the state at the end of the step that held that output (`Ros2::time`), where it agrees with the exact
/// solution to the tolerance.
#[test]
fn output_times_and_an_early_end() {
    use std::ops::ControlFlow;
    use threepiece::integrate::last_output_times;
    let osc = || Oscillator {
        zeta: 0.05,
        omega: 20.0,
        jac: Jac::Exact,
    };
    for (t1, dt) in [
        (1.0, 0.1),
        (0.3, 0.1),
        (0.95, 0.1),
        (9.375, 0.25 / 32.0),
        (0.05, 0.1),
    ] {
        let mut times = Vec::new();
        let mut x = vec![1.0, 0.0];
        Ros2::new(Options {
            method: Method::Ros2,
            ..Options::default()
        })
        .integrate(&mut osc(), &mut x, 0.0, t1, dt, |t, _, _| times.push(t))
        .unwrap();
        let mut sum = 0.0;
        for &t in &times {
            assert_eq!(t, sum, "an output off the running sum (t1 {t1}, dt {dt})");
            sum += dt;
        }
        let last = *times.last().unwrap();
        assert!(
            last_output_times(0.0, t1, dt).contains(&last),
            "t1 {t1}, dt {dt}: last output at {last}, not one of {:?}",
            last_output_times(0.0, t1, dt)
        );
    }
    let mut seen = Vec::new();
    let mut x = vec![1.0, 0.0];
    let mut ros2 = Ros2::new(Options {
        method: Method::Ros2,
        ..Options::default()
    });
    ros2.integrate_until(&mut osc(), &mut x, 0.0, 1.0, 0.1, |t, _, _| {
        seen.push(t);
        if seen.len() == 4 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert_eq!(seen.len(), 4, "{seen:?}");
    let t_end = ros2.time();
    assert!(t_end >= seen[3] && t_end < 1.0, "stopped at {t_end}");
    let exact = osc().exact(t_end);
    assert!(
        (x[0] - exact[0]).abs() < 1e-2 && (x[1] - exact[1]).abs() < 0.2,
        "x {x:?}, exact {exact:?} at {t_end}"
    );
}

/// `auto` runs ROS2 and bs32 in segments of `AUTO_SEGMENT`: its output times are those of one integration (the
/// running sum from t0, the last at one of `last_output_times`), its result converges to the closed form as the
/// others' do, it stops at an early end as they do, and it is deterministic (the same run twice gives the same
/// statistics and state bit for bit).
#[test]
fn auto_keeps_the_output_times_and_the_accuracy() {
    use std::ops::ControlFlow;
    use threepiece::integrate::{last_output_times, AUTO_SEGMENT};
    let osc = || Oscillator {
        zeta: 0.05,
        omega: 20.0,
        jac: Jac::Exact,
    };
    let opts = Options {
        method: Method::Auto,
        rtol: 1e-6,
        atol_pos: 1e-6,
        atol_vel: 1e-6,
        ..Options::default()
    };
    // over several segments, with output times off the segments' ends
    let (t1, dt) = (12.3 * AUTO_SEGMENT, 0.0137);
    let run = || {
        let mut times = Vec::new();
        let mut worst = 0.0f64;
        let mut x = vec![1.0, 0.0];
        let mut r = Ros2::new(opts);
        let st = r
            .integrate(&mut osc(), &mut x, 0.0, t1, dt, |t, x, _| {
                times.push(t);
                let e = osc().exact(t);
                worst = worst.max((x[0] - e[0]).abs());
            })
            .unwrap();
        (times, worst, x, st, r.time())
    };
    let (times, worst, x, st, t_end) = run();
    let mut sum = 0.0;
    for &t in &times {
        assert_eq!(t, sum, "an output off the running sum");
        sum += dt;
    }
    assert!(last_output_times(0.0, t1, dt).contains(times.last().unwrap()));
    assert!(t_end >= t1 && t_end < t1 + 0.01, "ends at {t_end}");
    // the local error per step at rtol 1e-6 over a few hundred steps, on an amplitude of 1
    assert!(worst < 1e-4, "largest output error {worst:e}");
    let (_, _, x2, st2, _) = run();
    assert_eq!(x, x2, "the same state twice");
    assert_eq!(st.steps, st2.steps);
    // an early end in a later segment
    let mut seen = 0;
    let mut y = vec![1.0, 0.0];
    let mut r = Ros2::new(opts);
    r.integrate_until(&mut osc(), &mut y, 0.0, t1, dt, |_, _, _| {
        seen += 1;
        if seen == 150 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert_eq!(seen, 150);
    assert!(
        r.time() >= 149.0 * dt && r.time() < t1,
        "stopped at {}",
        r.time()
    );
    // a run with nothing to step observes its start, once, as every method does
    let mut starts = Vec::new();
    let mut z = vec![1.0, 0.0];
    Ros2::new(opts)
        .integrate(&mut osc(), &mut z, 0.5, 0.5, dt, |t, _, _| starts.push(t))
        .unwrap();
    assert_eq!(starts, vec![0.5]);
    assert_eq!(z, vec![1.0, 0.0]);
}
