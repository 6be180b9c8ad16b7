//! First-order eigenvalue sensitivity: for a simple eigenvalue `lambda` of a real matrix `A` with right
//! eigenvector `v` (`A v = lambda v`) and left eigenvector `w` (`w^H A = lambda w^H`),
//! `d lambda = w^H (dA) v / (w^H v)`. With `u = conj(w)` (`A^T u = lambda u`) that is `u^T dA v / (u^T v)`.
//! The damping ratio `zeta = -Re(lambda) / |lambda|` follows by the chain rule.

use super::eigen::eigenvector;
use nalgebra::{Complex, DMatrix, DVector};

/// An eigenvalue with its right and left eigenvectors.
#[derive(Debug, Clone)]
pub struct EigenPair {
    pub lambda: Complex<f64>,
    /// `A v = lambda v`
    pub right: DVector<Complex<f64>>,
    /// `A^T u = lambda u` (the conjugate of the left eigenvector `w`)
    pub left: DVector<Complex<f64>>,
    /// `u^T v`
    norm: Complex<f64>,
}

impl EigenPair {
    /// The eigenvectors of `a` for the eigenvalue `l` (from [`super::eigenvalues`]) by inverse iteration, and
    /// `lambda` refined as the two-sided Rayleigh quotient `u^T A v / u^T v`. None when `u^T v` vanishes (a
    /// defective eigenvalue: no first-order sensitivity).
    pub fn new(a: &DMatrix<f64>, l: Complex<f64>) -> Option<EigenPair> {
        let n = a.nrows();
        let right = eigenvector(a, l, n);
        let left = eigenvector(&a.transpose(), l, n);
        let norm = left.dot(&right);
        // a NaN norm is refused too
        if norm.norm().is_nan() || norm.norm() <= 1e-12 * left.norm() * right.norm() {
            return None;
        }
        let ac = a.map(|x| Complex::new(x, 0.0));
        let lambda = left.dot(&(&ac * &right)) / norm;
        Some(EigenPair {
            lambda,
            right,
            left,
            norm,
        })
    }

    /// `d lambda` for the change `da` of the matrix.
    pub fn derivative(&self, da: &DMatrix<f64>) -> Complex<f64> {
        let dac = da.map(|x| Complex::new(x, 0.0));
        self.left.dot(&(&dac * &self.right)) / self.norm
    }
}

/// The change of the damping ratio `zeta = -Re(l) / |l|` for the change `dl` of the eigenvalue `l`.
pub fn damping_ratio_derivative(l: Complex<f64>, dl: Complex<f64>) -> f64 {
    let r = l.norm();
    let dr = (l.re * dl.re + l.im * dl.im) / r;
    -(dl.re * r - l.re * dr) / (r * r)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the exact eigenvalues of a 2 x 2 matrix `[[a, b], [c, d]]` perturbed in each entry: the roots of
    /// `l^2 - (a + d) l + (a d - b c)` differentiated by hand, for a complex pair.
    #[test]
    fn eigenvalue_derivative_matches_the_closed_form_of_a_two_by_two() {
        let (a, b, c, d): (f64, f64, f64, f64) = (-0.3, 2.0, -1.5, 0.1);
        let m = DMatrix::from_row_slice(2, 2, &[a, b, c, d]);
        // l = (a + d)/2 + i sqrt(disc), disc = b c - ... (complex pair)
        let tr = a + d;
        let det = a * d - b * c;
        let s = (det - tr * tr / 4.0).sqrt();
        let l = Complex::new(tr / 2.0, s);
        let pair = EigenPair::new(&m, l).unwrap();
        assert!((pair.lambda - l).norm() < 1e-12);
        // d l = d tr / 2 + i d s, d s = (d det - tr d tr / 2) / (2 s)
        for (i, j, dtr, ddet) in [
            (0, 0, 1.0, d),
            (0, 1, 0.0, -c),
            (1, 0, 0.0, -b),
            (1, 1, 1.0, a),
        ] {
            let mut dm = DMatrix::zeros(2, 2);
            dm[(i, j)] = 1.0;
            let exact = Complex::new(dtr / 2.0, (ddet - tr * dtr / 2.0) / (2.0 * s));
            let got = pair.derivative(&dm);
            assert!((got - exact).norm() < 1e-10, "({i},{j}): {got} vs {exact}");
        }
        // zeta = -Re / |l|: against a central difference along one entry
        let mut dm = DMatrix::zeros(2, 2);
        dm[(0, 1)] = 1.0;
        let dl = pair.derivative(&dm);
        let h = 1e-6;
        let zeta = |m: &DMatrix<f64>| {
            let l = EigenPair::new(m, l).unwrap().lambda;
            -l.re / l.norm()
        };
        let fd = (zeta(&(&m + &dm * h)) - zeta(&(&m - &dm * h))) / (2.0 * h);
        assert!((damping_ratio_derivative(l, dl) - fd).abs() < 1e-8);
    }
}
