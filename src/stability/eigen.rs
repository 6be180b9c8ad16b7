//! Eigen numerics of a real state matrix: balancing, the eigenvalues (real Schur form), eigenvectors by inverse
//! iteration, damping ratios, and the modes with their labels.

use super::label::{label_mode, Labeller, ModeClass};
use super::StabilityError;
use nalgebra::{Complex, DMatrix, DVector};

/// One eigenvalue (one of a conjugate pair) with its derived quantities.
#[derive(Debug, Clone)]
pub struct ModeInfo {
    pub eigenvalue: Complex<f64>,
    /// damped natural frequency Im(lambda) / 2 pi (Hz)
    pub freq_hz: f64,
    /// -Re(lambda) / |lambda| (negative: unstable); 1 for a zero eigenvalue (a neutral rigid-body motion)
    pub damping_ratio: f64,
    /// "leading truck wheelsets lateral/yaw", "car body lower sway", ...; empty without eigenvectors
    pub label: String,
    pub class: Option<ModeClass>,
    /// the share of the mode's (mass-weighted) amplitude in the lateral coordinates, 0..1
    pub lateral_share: f64,
    /// the mode shape (q part then qd part), largest q component 1; None without eigenvectors
    pub shape: Option<DVector<Complex<f64>>>,
}

/// An eigenvalue below this modulus (rad/s, a time constant over 1000 s) is a neutral rigid-body motion (the
/// longitudinal position of the
/// whole wagon, on which nothing acts), never counted as unstable.
pub const NEUTRAL: f64 = 1e-3;

/// Damping ratio of an eigenvalue.
pub fn damping_ratio(l: Complex<f64>) -> f64 {
    let m = l.norm();
    if m < NEUTRAL {
        1.0
    } else {
        -l.re / m
    }
}

/// Balances `a` by a diagonal similarity D^-1 A D with powers of two (Parlett & Reinsch 1969, the scaling step
/// of LAPACK's dgebal): rows and columns of similar norm. The wagon's state matrix spans twelve orders of
/// magnitude (contact stiffness over wheelset mass against unit entries); unbalanced, the QR iteration at low speed
/// (creep damping ~ 1/V) needs hundreds of times more sweeps and loses accuracy. Eigenvalues are unchanged.
pub fn balance(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    let radix = 2.0f64;
    loop {
        let mut converged = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let (mut f, mut g) = (1.0, r / radix);
            while c < g {
                f *= radix;
                c *= radix * radix;
            }
            g = r * radix;
            while c >= g {
                f /= radix;
                c /= radix * radix;
            }
            if (c + r) / f < 0.95 * s {
                converged = false;
                // column i times f, row i divided by f
                for j in 0..n {
                    a[(i, j)] /= f;
                    a[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
}

/// All eigenvalues of `a` (one of each conjugate pair, Im >= 0), least damped first.
pub fn eigenvalues(a: &DMatrix<f64>, speed: f64) -> Result<Vec<Complex<f64>>, StabilityError> {
    let n = a.nrows();
    let mut b = a.clone();
    balance(&mut b);
    let schur = nalgebra::linalg::Schur::try_new(b, f64::EPSILON, 0)
        .ok_or(StabilityError::NoConvergence { n, speed })?;
    let mut l: Vec<Complex<f64>> = schur
        .complex_eigenvalues()
        .iter()
        .cloned()
        .filter(|l| l.im >= 0.0)
        .collect();
    if l.iter().any(|l| !l.re.is_finite() || !l.im.is_finite()) {
        return Err(StabilityError::NoConvergence { n, speed });
    }
    l.sort_by(|a, b| damping_ratio(*a).total_cmp(&damping_ratio(*b)));
    Ok(l)
}

/// The eigenvector of `a` for eigenvalue `l` by inverse iteration (two steps), scaled so that its largest
/// component among the first `n_q` (the coordinates) is 1.
pub fn eigenvector(a: &DMatrix<f64>, l: Complex<f64>, n_q: usize) -> DVector<Complex<f64>> {
    let n = a.nrows();
    let scale = 1.0 + l.norm();
    let mut v = DVector::from_fn(n, |i, _| {
        // a fixed start vector with no special structure
        let t = (i as f64 + 1.0) * 0.618_033_988_749_895;
        Complex::new(
            (t - t.floor()) - 0.5,
            0.3 - ((2.0 * t) - (2.0 * t).floor()) * 0.2,
        )
    });
    for k in 0..6 {
        let sigma = l + Complex::new(scale * 1e-10 * (k as f64 * 10.0 + 1.0), 0.0);
        let mut m = a.map(|x| Complex::new(x, 0.0));
        for i in 0..n {
            m[(i, i)] -= sigma;
        }
        let lu = m.lu();
        let mut ok = true;
        for _ in 0..2 {
            match lu.solve(&v) {
                Some(w) if w.iter().all(|c| c.re.is_finite() && c.im.is_finite()) => {
                    let nrm = w.norm();
                    if nrm == 0.0 {
                        ok = false;
                        break;
                    }
                    v = w / Complex::new(nrm, 0.0);
                }
                _ => {
                    ok = false;
                    break;
                }
            }
        }
        if ok {
            break;
        }
    }
    let imax = (0..n_q.min(n))
        .max_by(|&i, &j| v[i].norm().total_cmp(&v[j].norm()))
        .unwrap_or(0);
    let p = v[imax];
    if p.norm() > 0.0 {
        v /= p;
    }
    v
}

/// Eigenvalues of `a` as [`ModeInfo`], with shapes and labels when `lab` is given.
pub fn modes(
    a: &DMatrix<f64>,
    speed: f64,
    lab: Option<&dyn Labeller>,
) -> Result<Vec<ModeInfo>, StabilityError> {
    let ls = eigenvalues(a, speed)?;
    Ok(ls
        .into_iter()
        .map(|l| {
            let mut m = ModeInfo {
                eigenvalue: l,
                freq_hz: l.im / (2.0 * std::f64::consts::PI),
                damping_ratio: damping_ratio(l),
                label: String::new(),
                class: None,
                lateral_share: f64::NAN,
                shape: None,
            };
            if let Some(lab) = lab {
                let v = eigenvector(a, l, lab.n_q());
                let (label, class, lat) = label_mode(&v, lab);
                m.label = if l.norm() < NEUTRAL {
                    format!("rigid body: {label}")
                } else {
                    label
                };
                m.class = Some(class);
                m.lateral_share = lat;
                m.shape = Some(v);
            }
            m
        })
        .collect())
}

/// The largest real part of the non-neutral eigenvalues (1/s) and that eigenvalue.
pub fn max_growth(ls: &[Complex<f64>]) -> (f64, Complex<f64>) {
    ls.iter()
        .filter(|l| l.norm() >= NEUTRAL)
        .map(|l| (l.re, *l))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((f64::NEG_INFINITY, Complex::new(0.0, 0.0)))
}
