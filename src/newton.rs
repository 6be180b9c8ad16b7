//! Newton's method on a square nonlinear system `r(x) = 0`, shared by the static equilibrium
//! ([`crate::equilibrium`]) and the steady curving state of the linearisation ([`crate::stability::WagonLinear`]).
//!
//! Each iteration solves `J dx = -r` by LU. Two options cover both callers:
//! - a diagonal shift `J - s max|J_ii| I` that regularises the modes nothing holds in statics (the equilibrium);
//! - a backtracking line search: the step is halved until the residual's norm decreases, a trial at which the
//!   residual cannot be evaluated (a state outside the contact table, say) counting as no decrease (the curving
//!   state). Without it every full step is taken.

use nalgebra::{DMatrix, DVector};

/// The residual's norm that the tolerance applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Norm {
    /// the largest absolute entry
    Max,
    /// the root mean square of the entries
    Rms,
}

impl Norm {
    /// The norm of `r`; NaN when an entry is NaN (never a converged-looking zero).
    fn of(self, r: &[f64]) -> f64 {
        if r.iter().any(|x| x.is_nan()) {
            return f64::NAN;
        }
        match self {
            Norm::Max => r.iter().fold(0.0f64, |m, x| m.max(x.abs())),
            Norm::Rms => (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonOptions {
    /// converged when the residual's norm is at most this
    pub tol: f64,
    pub norm: Norm,
    pub max_iter: usize,
    /// the diagonal shift, relative to the Jacobian's largest diagonal entry (0: none)
    pub diagonal_shift: f64,
    /// halvings of the step tried by the line search (0: full steps, no line search)
    pub max_halvings: usize,
}

/// Why the iteration stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    Converged,
    /// `max_iter` iterations without convergence
    MaxIterations,
    /// the (shifted) Jacobian has no LU solution
    Singular,
    /// the line search found no step that lowers the residual
    NoDescent,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonReport {
    /// linear solves done
    pub iterations: usize,
    /// the residual's norm at the final x
    pub residual: f64,
    /// index of the residual's largest entry at the final x
    pub worst: usize,
    pub stop: Stop,
}

/// The system: its residual and Jacobian at x.
pub trait NewtonProblem {
    type Error;
    fn residual(&mut self, x: &[f64], r: &mut [f64]) -> Result<(), Self::Error>;
    fn jacobian(&mut self, x: &[f64], jac: &mut DMatrix<f64>) -> Result<(), Self::Error>;
}

/// Newton's method from `x` (updated in place). An error of the problem at `x` itself is returned; a failure to
/// converge is not an error but the report's `stop`.
pub fn solve<P: NewtonProblem>(
    p: &mut P,
    x: &mut [f64],
    opts: &NewtonOptions,
) -> Result<NewtonReport, P::Error> {
    let n = x.len();
    let mut r = vec![0.0; n];
    let mut rt = vec![0.0; n];
    let mut xt = vec![0.0; n];
    let mut jac = DMatrix::<f64>::zeros(n, n);
    p.residual(x, &mut r)?;
    let worst = |r: &[f64]| {
        (0..r.len())
            .max_by(|&i, &j| r[i].abs().total_cmp(&r[j].abs()))
            .unwrap_or(0)
    };
    let report = |it: usize, r: &[f64], stop: Stop| NewtonReport {
        iterations: it,
        residual: opts.norm.of(r),
        worst: worst(r),
        stop,
    };
    for it in 0..opts.max_iter {
        let res = opts.norm.of(&r);
        log::debug!(
            "Newton iteration {it}: residual {res:.3e} at entry {}",
            worst(&r)
        );
        if res <= opts.tol {
            return Ok(report(it, &r, Stop::Converged));
        }
        p.jacobian(x, &mut jac)?;
        if opts.diagonal_shift != 0.0 {
            let shift = opts.diagonal_shift * jac.diagonal().amax();
            for i in 0..n {
                jac[(i, i)] -= shift;
            }
        }
        let rhs = DVector::from_iterator(n, r.iter().map(|v| -v));
        let Some(dx) = jac.clone().lu().solve(&rhs) else {
            return Ok(report(it, &r, Stop::Singular));
        };
        if opts.max_halvings == 0 {
            for (xi, d) in x.iter_mut().zip(dx.iter()) {
                *xi += d;
            }
            p.residual(x, &mut r)?;
            continue;
        }
        let mut step = 1.0;
        let mut improved = false;
        for _ in 0..opts.max_halvings {
            for ((t, xi), d) in xt.iter_mut().zip(x.iter()).zip(dx.iter()) {
                *t = xi + step * d;
            }
            let trial = match p.residual(&xt, &mut rt) {
                Ok(()) => opts.norm.of(&rt),
                Err(_) => f64::INFINITY,
            };
            if trial < res {
                x.copy_from_slice(&xt);
                std::mem::swap(&mut r, &mut rt);
                improved = true;
                break;
            }
            step *= 0.5;
        }
        if !improved {
            return Ok(report(it + 1, &r, Stop::NoDescent));
        }
    }
    let res = opts.norm.of(&r);
    if res <= opts.tol {
        return Ok(report(opts.max_iter, &r, Stop::Converged));
    }
    Ok(report(opts.max_iter, &r, Stop::MaxIterations))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// r(x) = (x0^2 - 2, x0 x1 - 1): the root (sqrt 2, 1/sqrt 2), reached quadratically.
    struct Quadratic;
    impl NewtonProblem for Quadratic {
        type Error = ();
        fn residual(&mut self, x: &[f64], r: &mut [f64]) -> Result<(), ()> {
            r[0] = x[0] * x[0] - 2.0;
            r[1] = x[0] * x[1] - 1.0;
            Ok(())
        }
        fn jacobian(&mut self, x: &[f64], j: &mut DMatrix<f64>) -> Result<(), ()> {
            j[(0, 0)] = 2.0 * x[0];
            j[(0, 1)] = 0.0;
            j[(1, 0)] = x[1];
            j[(1, 1)] = x[0];
            Ok(())
        }
    }

    fn opts(max_halvings: usize) -> NewtonOptions {
        NewtonOptions {
            tol: 1e-14,
            norm: Norm::Max,
            max_iter: 30,
            diagonal_shift: 0.0,
            max_halvings,
        }
    }

    #[test]
    fn finds_the_root_with_and_without_line_search() {
        for h in [0, 20] {
            let mut x = [1.0, 1.0];
            let rep = solve(&mut Quadratic, &mut x, &opts(h)).unwrap();
            assert_eq!(rep.stop, Stop::Converged);
            assert!((x[0] - 2f64.sqrt()).abs() < 1e-14 && (x[1] - 0.5f64.sqrt()).abs() < 1e-14);
            // quadratic convergence from 1: a handful of iterations
            assert!(rep.iterations <= 7, "{rep:?}");
        }
    }

    /// r(x) = atan(x): full Newton steps from x = 2 diverge; the line search converges.
    struct Atan;
    impl NewtonProblem for Atan {
        type Error = ();
        fn residual(&mut self, x: &[f64], r: &mut [f64]) -> Result<(), ()> {
            r[0] = x[0].atan();
            Ok(())
        }
        fn jacobian(&mut self, x: &[f64], j: &mut DMatrix<f64>) -> Result<(), ()> {
            j[(0, 0)] = 1.0 / (1.0 + x[0] * x[0]);
            Ok(())
        }
    }

    #[test]
    fn the_line_search_rescues_a_diverging_newton() {
        let mut x = [2.0];
        let rep = solve(&mut Atan, &mut x, &opts(0)).unwrap();
        assert_ne!(rep.stop, Stop::Converged);
        let mut x = [2.0];
        let rep = solve(&mut Atan, &mut x, &opts(30)).unwrap();
        assert_eq!(rep.stop, Stop::Converged);
        assert!(x[0].abs() < 1e-14);
    }
}
