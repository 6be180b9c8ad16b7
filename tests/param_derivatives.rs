//! The generated parameter derivatives of the wagon (`forces_dp`, `elements_dp`: Jacobians in p;
//! `forces_jac_dp`, `elements_jac_dp`: directional derivatives of the force and element Jacobians along a direction
//! dp in parameter space) against central differences of their parent functions, at random states of the loaded
//! wagon. (Their golden vectors against CasADi are in `golden.rs`.)

use threepiece::params::Params;
use threepiece_generated::wagon as g;

/// A reproducible uniform number in [-1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

struct Point {
    q: [f64; 66],
    qd: [f64; 66],
    track: [f64; 44],
    speed: [f64; 1],
    p: [f64; 53],
}

fn points() -> Vec<Point> {
    let base = Params::loaded();
    let mut r = Rng(7);
    (0..4)
        .map(|_| {
            let mut track = [0.0; 44];
            for b in 0..11 {
                track[4 * b] = r.next() / 500.0;
                track[4 * b + 1] = 0.05 * r.next();
                track[4 * b + 2] = 1e-3 * r.next();
                track[4 * b + 3] = 1e-4 * r.next();
            }
            Point {
                q: std::array::from_fn(|_| 0.01 * r.next()),
                qd: std::array::from_fn(|_| 0.2 * r.next()),
                track,
                speed: [20.0 + 5.0 * r.next()],
                p: std::array::from_fn(|i| base.values[i] * (1.0 + 0.05 * r.next())),
            }
        })
        .collect()
}

/// The step of parameter k's central difference.
fn step(p: &[f64; 53], k: usize) -> f64 {
    1e-6 * p[k].abs().max(1e-3)
}

/// `exact` against the central differences `fd` taken with step `h` of values up to `magnitude`: within 2e-5 of the
/// derivative's scale plus the differences' own round-off, 10 eps magnitude / h (the golden vectors check the values
/// exactly against CasADi).
fn check(what: &str, exact: &[f64], fd: &[f64], magnitude: f64, h: f64) {
    let scale = exact
        .iter()
        .chain(fd)
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-12);
    let err = exact
        .iter()
        .zip(fd)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let noise = 10.0 * f64::EPSILON * magnitude / h;
    assert!(
        err <= 2e-5 * scale + noise,
        "{what}: largest difference {err:.3e} of {scale:.3e} (round-off {noise:.1e})"
    );
}

fn largest(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn forces_dp_matches_differences_of_forces() {
    for (n, x) in points().iter().enumerate() {
        let mut jac = [0.0; g::forces_dp::DF_DP_NNZ];
        g::forces_dp::eval(
            &x.q,
            &x.qd,
            &x.track,
            &x.speed,
            &x.p,
            &mut jac,
            &mut [0.0; g::forces_dp::N_WORK],
        );
        for k in 0..53 {
            let h = step(&x.p, k);
            let f_at = |d: f64| {
                let mut p = x.p;
                p[k] += d;
                let mut f = [0.0; 66];
                let mut w = [0.0; g::forces::N_WORK];
                g::forces::eval(&x.q, &x.qd, &x.track, &x.speed, &p, &mut f, &mut w);
                f
            };
            let (up, down) = (f_at(h), f_at(-h));
            let fd: Vec<f64> = (0..66).map(|i| (up[i] - down[i]) / (2.0 * h)).collect();
            let mut col = vec![0.0; 66];
            for j in g::forces_dp::DF_DP_COLIND[k]..g::forces_dp::DF_DP_COLIND[k + 1] {
                col[g::forces_dp::DF_DP_ROW[j]] = jac[j];
            }
            check(
                &format!("point {n}, df/d{}", g::PARAMS[k].name),
                &col,
                &fd,
                largest(&up),
                h,
            );
        }
    }
}

#[test]
fn elements_dp_matches_differences_of_the_element_kinematics() {
    for (n, x) in points().iter().enumerate() {
        let mut jac = [0.0; g::elements_dp::DE_DP_NNZ];
        let mut w = [0.0; g::elements_dp::N_WORK];
        g::elements_dp::eval(&x.q, &x.track, &x.p, &mut jac, &mut w);
        for k in 0..53 {
            let h = step(&x.p, k);
            let e_at = |d: f64| {
                let mut p = x.p;
                p[k] += d;
                let (mut e, mut ed) = ([0.0; 148], [0.0; 148]);
                let mut w = [0.0; g::elements::N_WORK];
                g::elements::eval(&x.q, &x.qd, &x.track, &p, &mut e, &mut ed, &mut w);
                e
            };
            let (up, down) = (e_at(h), e_at(-h));
            let fd: Vec<f64> = (0..148).map(|i| (up[i] - down[i]) / (2.0 * h)).collect();
            let mut col = vec![0.0; 148];
            for j in g::elements_dp::DE_DP_COLIND[k]..g::elements_dp::DE_DP_COLIND[k + 1] {
                col[g::elements_dp::DE_DP_ROW[j]] = jac[j];
            }
            check(
                &format!("point {n}, de/d{}", g::PARAMS[k].name),
                &col,
                &fd,
                largest(&up),
                h,
            );
        }
    }
}

/// Along random directions dp (each parameter scaled by its value) and along each unit direction.
fn directions(p: &[f64; 53], r: &mut Rng) -> Vec<[f64; 53]> {
    let mut d: Vec<[f64; 53]> = (0..2)
        .map(|_| std::array::from_fn(|i| r.next() * p[i].abs().max(1e-3)))
        .collect();
    d.extend(
        (0..53).map(|k| std::array::from_fn(|i| if i == k { p[k].abs().max(1e-3) } else { 0.0 })),
    );
    d
}

#[test]
fn forces_jac_dp_matches_differences_of_forces_jac() {
    use g::forces_jac as fj;
    use g::forces_jac_dp as fd;
    assert_eq!(
        (fj::DF_DQ_COLIND, fj::DF_DQ_ROW),
        (fd::DDF_DQ_COLIND, fd::DDF_DQ_ROW),
        "same sparsity"
    );
    assert_eq!(
        (fj::DF_DQD_COLIND, fj::DF_DQD_ROW),
        (fd::DDF_DQD_COLIND, fd::DDF_DQD_ROW),
        "same sparsity"
    );
    let mut r = Rng(11);
    for (n, x) in points().iter().enumerate().take(2) {
        for (m, dp) in directions(&x.p, &mut r).iter().enumerate() {
            let (mut a, mut b) = ([0.0; fd::DDF_DQ_NNZ], [0.0; fd::DDF_DQD_NNZ]);
            let mut w = [0.0; fd::N_WORK];
            fd::eval(
                &x.q, &x.qd, &x.track, &x.speed, &x.p, dp, &mut a, &mut b, &mut w,
            );
            let h = 1e-6;
            let at = |s: f64| {
                let p: [f64; 53] = std::array::from_fn(|i| x.p[i] + s * dp[i]);
                let (mut a, mut b) = ([0.0; fj::DF_DQ_NNZ], [0.0; fj::DF_DQD_NNZ]);
                let mut w = [0.0; fj::N_WORK];
                fj::eval(&x.q, &x.qd, &x.track, &x.speed, &p, &mut a, &mut b, &mut w);
                (a, b)
            };
            let ((ua, ub), (da, db)) = (at(h), at(-h));
            let fa: Vec<f64> = ua
                .iter()
                .zip(&da)
                .map(|(u, d)| (u - d) / (2.0 * h))
                .collect();
            let fb: Vec<f64> = ub
                .iter()
                .zip(&db)
                .map(|(u, d)| (u - d) / (2.0 * h))
                .collect();
            check(
                &format!("point {n}, direction {m}: d(df/dq)"),
                &a,
                &fa,
                largest(&ua),
                h,
            );
            check(
                &format!("point {n}, direction {m}: d(df/dqd)"),
                &b,
                &fb,
                largest(&ub),
                h,
            );
        }
    }
}

#[test]
fn elements_jac_dp_matches_differences_of_elements_jac() {
    use g::elements_jac as ej;
    use g::elements_jac_dp as ed;
    assert_eq!(
        (ej::DE_DQ_COLIND, ej::DE_DQ_ROW),
        (ed::DDE_DQ_COLIND, ed::DDE_DQ_ROW),
        "same sparsity"
    );
    let mut r = Rng(13);
    for (n, x) in points().iter().enumerate() {
        for (m, dp) in directions(&x.p, &mut r).iter().enumerate() {
            let mut a = [0.0; ed::DDE_DQ_NNZ];
            let mut w = [0.0; ed::N_WORK];
            ed::eval(&x.q, &x.track, &x.p, dp, &mut a, &mut w);
            let h = 1e-6;
            let at = |s: f64| {
                let p: [f64; 53] = std::array::from_fn(|i| x.p[i] + s * dp[i]);
                let mut a = [0.0; ej::DE_DQ_NNZ];
                let mut w = [0.0; ej::N_WORK];
                ej::eval(&x.q, &x.track, &p, &mut a, &mut w);
                a
            };
            let (u, d) = (at(h), at(-h));
            let f: Vec<f64> = u.iter().zip(&d).map(|(u, d)| (u - d) / (2.0 * h)).collect();
            check(
                &format!("point {n}, direction {m}: d(de/dq)"),
                &a,
                &f,
                largest(&u),
                h,
            );
        }
    }
}

/// `elements_jac_t_dq` (d(G' lam)/dq with lam held, the equilibrium Jacobian's geometric term) against central
/// differences of `G(q)' lam` from `elements_jac`, in every coordinate.
#[test]
fn elements_jac_t_dq_matches_differences_of_g_transpose_lam() {
    use g::elements_jac as ej;
    use g::elements_jac_t_dq as eh;
    let mut r = Rng(17);
    for (n, x) in points().iter().enumerate() {
        // element forces of the order of the wheel loads and spring forces (N)
        let lam: [f64; 148] = std::array::from_fn(|_| 5e4 * r.next());
        let mut hv = [0.0; eh::DGTL_DQ_NNZ];
        eh::eval(&x.q, &x.track, &x.p, &lam, &mut hv, &mut [0.0; eh::N_WORK]);
        let mut exact = vec![0.0; 66 * 66];
        for c in 0..66 {
            for k in eh::DGTL_DQ_COLIND[c]..eh::DGTL_DQ_COLIND[c + 1] {
                exact[eh::DGTL_DQ_ROW[k] * 66 + c] = hv[k];
            }
        }
        // G' lam at q
        let gtl = |q: &[f64; 66]| {
            let mut a = [0.0; ej::DE_DQ_NNZ];
            ej::eval(q, &x.track, &x.p, &mut a, &mut [0.0; ej::N_WORK]);
            let mut out = [0.0; 66];
            for (c, o) in out.iter_mut().enumerate() {
                for k in ej::DE_DQ_COLIND[c]..ej::DE_DQ_COLIND[c + 1] {
                    *o += a[k] * lam[ej::DE_DQ_ROW[k]];
                }
            }
            out
        };
        let h = 1e-6;
        let mut fd = vec![0.0; 66 * 66];
        let mut magnitude = 0.0f64;
        for j in 0..66 {
            let (mut up, mut down) = (x.q, x.q);
            up[j] += h;
            down[j] -= h;
            let (u, d) = (gtl(&up), gtl(&down));
            magnitude = magnitude.max(largest(&u));
            for i in 0..66 {
                fd[i * 66 + j] = (u[i] - d[i]) / (2.0 * h);
            }
        }
        check(
            &format!("point {n}: d(G' lam)/dq"),
            &exact,
            &fd,
            magnitude,
            h,
        );
        assert!(largest(&exact) > 0.0, "the term is not identically zero");
    }
}
