//! The generated wagon model against independent references: finite differences of its own functions, the
//! static balance of forces (wheel loads add up to the weight), left/right symmetry, and conservation of energy.
// Tests index several arrays at once and spell out their sample tuples.
#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use approx::assert_relative_eq;
use threepiece::equilibrium::{self, StandIns};
use threepiece::layout::{self, comp, Dof, ElementLayout, N_DOF, N_ELEMENTS};
use threepiece::params::Params;
use threepiece::wagon::{TrackInputs, Wagon};

/// Deterministic pseudo-random numbers in [-1, 1) (xorshift), so the tests need no extra crate.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    fn vec<const N: usize>(&mut self, scale: f64) -> [f64; N] {
        std::array::from_fn(|_| scale * self.next())
    }
}

fn curve_track(rng: &mut Rng) -> TrackInputs {
    let mut t = TrackInputs::straight();
    for b in 0..11 {
        t.0[4 * b] = rng.next() / 400.0;
        t.0[4 * b + 1] = 0.07 * rng.next();
        t.0[4 * b + 2] = 1e-3 * rng.next();
        t.0[4 * b + 3] = 1e-5 * rng.next();
    }
    t
}

#[test]
fn forces_jacobian_equals_central_differences() {
    let mut w = Wagon::new(&Params::loaded());
    let mut rng = Rng(7);
    let mut df_dq = w.new_df_dq();
    let mut df_dqd = w.new_df_dqd();
    for _ in 0..3 {
        let q: [f64; N_DOF] = rng.vec(0.01);
        let qd: [f64; N_DOF] = rng.vec(0.3);
        let track = curve_track(&mut rng);
        let speed = 25.0;
        w.forces_jac(&q, &qd, &track, speed, &mut df_dq, &mut df_dqd);
        let (a, b) = (df_dq.to_dense(), df_dqd.to_dense());
        for j in 0..N_DOF {
            for (which, jac) in [(0, &a), (1, &b)] {
                let h = 1e-6;
                let (mut fp, mut fm) = ([0.0; N_DOF], [0.0; N_DOF]);
                let (mut xp, mut xm) = if which == 0 { (q, q) } else { (qd, qd) };
                xp[j] += h;
                xm[j] -= h;
                if which == 0 {
                    w.forces(&xp, &qd, &track, speed, &mut fp);
                    w.forces(&xm, &qd, &track, speed, &mut fm);
                } else {
                    w.forces(&q, &xp, &track, speed, &mut fp);
                    w.forces(&q, &xm, &track, speed, &mut fm);
                }
                let col_scale = (0..N_DOF).map(|i| jac[(i, j)].abs()).fold(1.0, f64::max);
                for i in 0..N_DOF {
                    // differences are taken of forces that are sums of stiff spring forces: scale the tolerance
                    // by the largest entries of the row and column
                    let row_scale = (0..N_DOF)
                        .map(|c| jac[(i, c)].abs())
                        .fold(col_scale, f64::max);
                    let fd = (fp[i] - fm[i]) / (2.0 * h);
                    assert!(
                        (fd - jac[(i, j)]).abs() <= 1e-7 * row_scale,
                        "d f[{}]/d {}[{}]: generated {:e}, central difference {:e}",
                        layout::state_name(i),
                        ["q", "qd"][which],
                        layout::state_name(j),
                        jac[(i, j)],
                        fd
                    );
                }
            }
        }
    }
}

#[test]
fn elements_jacobian_equals_central_differences_and_velocities() {
    let mut w = Wagon::new(&Params::empty());
    let mut rng = Rng(11);
    let mut g = w.new_de_dq();
    for _ in 0..3 {
        let q: [f64; N_DOF] = rng.vec(0.01);
        let qd: [f64; N_DOF] = rng.vec(0.3);
        let track = curve_track(&mut rng);
        w.elements_jac(&q, &track, &mut g);
        let gd = g.to_dense();
        let (mut e, mut edot) = ([0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
        w.elements(&q, &qd, &track, &mut e, &mut edot);
        // e_dot = G qd
        let mut gq = vec![0.0; N_ELEMENTS];
        g.mul_add(1.0, &qd, &mut gq);
        for i in 0..N_ELEMENTS {
            assert_relative_eq!(edot[i], gq[i], epsilon = 1e-9, max_relative = 1e-12);
        }
        for j in 0..N_DOF {
            let h = 1e-6;
            let (mut qp, mut qm) = (q, q);
            qp[j] += h;
            qm[j] -= h;
            let (mut ep, mut em, mut dummy) =
                ([0.0; N_ELEMENTS], [0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
            w.elements(&qp, &qd, &track, &mut ep, &mut dummy);
            w.elements(&qm, &qd, &track, &mut em, &mut dummy);
            for i in 0..N_ELEMENTS {
                let fd = (ep[i] - em[i]) / (2.0 * h);
                // the normal-force rows are scaled by their contact stiffness (adapters 1.75e8 N/m, bowls 8.8e8,
                // side bearers 1e6)
                let name = threepiece_generated::wagon::ELEMENTS_NAMES[i];
                let scale = if name.ends_with("normal_force") {
                    1e9
                } else {
                    1.0
                };
                assert!(
                    (fd - gd[(i, j)]).abs() <= 1e-7 * scale,
                    "d {}/d {}: generated {:e}, central difference {:e}",
                    threepiece_generated::wagon::ELEMENTS_NAMES[i],
                    layout::state_name(j),
                    gd[(i, j)],
                    fd
                );
            }
        }
    }
}

fn check_static_balance(params: Params) {
    let weight = params.total_mass() * threepiece::GRAVITY;
    let m_ws = params.get("wheelset.mass").unwrap();
    let mut w = Wagon::new(&params);
    let eq = equilibrium::solve(&mut w, &TrackInputs::straight(), 0.0, &StandIns::default())
        .expect("converges");
    // vertical wheel loads add up to the weight and split equally (left/right and fore/aft symmetry)
    let sum: f64 = eq.wheel_loads.iter().sum();
    assert_relative_eq!(sum, weight, max_relative = 1e-9);
    for q in eq.wheel_loads {
        assert_relative_eq!(q, weight / 8.0, max_relative = 1e-9);
    }
    // each adapter carries its share: everything above the wheelsets, over 8 adapters
    let above = weight - 4.0 * m_ws * threepiece::GRAVITY;
    for n in eq.adapter_loads {
        assert_relative_eq!(n, above / 8.0, max_relative = 1e-9);
    }
    // straight, level track: no lateral, roll or yaw displacement anywhere, no friction-element deflection
    for b in layout::bodies() {
        for d in [Dof::Y, Dof::Roll, Dof::Yaw] {
            assert!(
                eq.q[layout::dof_index(b, d).unwrap()].abs() < 1e-12,
                "{b} {d:?}"
            );
        }
    }
    let l = ElementLayout::new();
    for &a in &l.adapters {
        assert!(eq.e[a + comp::ADAPTER_DY].abs() < 1e-12);
    }
}

#[test]
fn static_equilibrium_loaded_wagon() {
    check_static_balance(Params::loaded());
}

#[test]
fn static_equilibrium_empty_wagon() {
    check_static_balance(Params::empty());
}

#[test]
fn left_hand_curve_mirrors_right_hand_curve() {
    // R = 500 m, 100 mm cant on 1500 mm between contact points, 20 m/s: steady curving equilibrium
    let params = Params::loaded();
    let cant = -(0.1f64 / 1.5).asin();
    let left = TrackInputs::uniform(1.0 / 500.0, cant, 0.0, 0.0);
    let right = TrackInputs(layout::track_mirror(&left.0));
    assert_eq!(right.0[0], -1.0 / 500.0);
    let mut w = Wagon::new(&params);
    let eq_l = equilibrium::solve(&mut w, &left, 20.0, &StandIns::default()).expect("left curve");
    let eq_r = equilibrium::solve(&mut w, &right, 20.0, &StandIns::default()).expect("right curve");
    let sm = layout::state_mirror();
    let mirrored = sm.apply(&eq_l.q);
    let scale = eq_l.q.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(scale > 1e-3, "the curve moves the wagon");
    for i in 0..N_DOF {
        assert!(
            (mirrored[i] - eq_r.q[i]).abs() <= 1e-9 * scale,
            "{}: mirror of left {:e}, right {:e}",
            layout::state_name(i),
            mirrored[i],
            eq_r.q[i]
        );
    }
    let em = layout::element_mirror();
    let e_m = em.apply(&eq_l.e);
    for i in 0..N_ELEMENTS {
        assert_relative_eq!(e_m[i], eq_r.e[i], epsilon = 1e-9, max_relative = 1e-8);
    }
    // and it is not symmetric in itself: the outer (right) wheels of the left-hand curve carry more
    let l = ElementLayout::new();
    let i_1l = l
        .wheel_names()
        .iter()
        .position(|n| *n == "wheel_1L")
        .unwrap();
    let i_1r = l
        .wheel_names()
        .iter()
        .position(|n| *n == "wheel_1R")
        .unwrap();
    assert!(eq_l.wheel_loads[i_1r] > eq_l.wheel_loads[i_1l]);
}

/// Right-hand side of the conservative wagon with linear stand-ins: M qdd = f(q, qd) - G' K e.
fn accel(
    w: &mut Wagon,
    k: &[f64; N_ELEMENTS],
    q: &[f64; N_DOF],
    qd: &[f64; N_DOF],
    speed: f64,
    g: &mut threepiece::wagon::Sparse,
) -> [f64; N_DOF] {
    let track = TrackInputs::straight();
    let mut f = [0.0; N_DOF];
    w.forces(q, qd, &track, speed, &mut f);
    let (mut e, mut edot) = ([0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
    w.elements(q, qd, &track, &mut e, &mut edot);
    w.elements_jac(q, &track, g);
    let fe: Vec<f64> = e.iter().zip(k).map(|(x, k)| k * x).collect();
    g.mul_t_add(-1.0, &fe, &mut f);
    let m = w.mass_diag();
    std::array::from_fn(|i| f[i] / m[i])
}

#[test]
fn free_vibration_conserves_energy_without_damping() {
    // Damping and friction left out: zero every damper; the stand-ins are linear springs (conservative).
    let mut params = Params::loaded();
    for name in [
        "bowl.c_yaw",
        "nest.cx",
        "nest.cy",
        "nest.cz",
        "side_bearer.cz",
        "adapter.cz",
        "towing.cx",
    ] {
        params.set(name, 0.0).unwrap();
    }
    let speed = 20.0; // gyroscopic moments of the spinning wheelsets do no work
    let stand = StandIns::default();
    let mut w = Wagon::new(&params);
    let eq = equilibrium::solve(&mut w, &TrackInputs::straight(), 0.0, &stand).unwrap();
    let k = stand.stiffness(&ElementLayout::new());
    let mut g = w.new_de_dq();
    let energy =
        |w: &mut Wagon, q: &[f64; N_DOF], qd: &[f64; N_DOF], g: &mut threepiece::wagon::Sparse| {
            let (t, v) = w.energy(q, qd, &TrackInputs::straight(), speed);
            let (mut e, mut edot) = ([0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
            w.elements(q, qd, &TrackInputs::straight(), &mut e, &mut edot);
            let _ = g;
            t + v + 0.5 * e.iter().zip(k.iter()).map(|(x, k)| k * x * x).sum::<f64>()
        };
    // initial velocities in every body and direction
    let mut rng = Rng(3);
    let mut q = eq.q;
    let mut qd: [f64; N_DOF] = rng.vec(0.05);
    for (i, v) in qd.iter_mut().enumerate() {
        if i % 6 >= 3 {
            *v *= 0.5; // rad/s
        }
    }
    let e0 = energy(&mut w, &q, &qd, &mut g);
    let (t0, _) = w.energy(&q, &qd, &TrackInputs::straight(), speed);
    // classical RK4, h = 2e-5 s (the stiffest mode is near 2000 rad/s)
    let h = 2e-5;
    let mut worst: f64 = 0.0;
    for step in 0..5000 {
        let a1 = accel(&mut w, &k, &q, &qd, speed, &mut g);
        let q2: [f64; N_DOF] = std::array::from_fn(|i| q[i] + 0.5 * h * qd[i]);
        let v2: [f64; N_DOF] = std::array::from_fn(|i| qd[i] + 0.5 * h * a1[i]);
        let a2 = accel(&mut w, &k, &q2, &v2, speed, &mut g);
        let q3: [f64; N_DOF] = std::array::from_fn(|i| q[i] + 0.5 * h * v2[i]);
        let v3: [f64; N_DOF] = std::array::from_fn(|i| qd[i] + 0.5 * h * a2[i]);
        let a3 = accel(&mut w, &k, &q3, &v3, speed, &mut g);
        let q4: [f64; N_DOF] = std::array::from_fn(|i| q[i] + h * v3[i]);
        let v4: [f64; N_DOF] = std::array::from_fn(|i| qd[i] + h * a3[i]);
        let a4 = accel(&mut w, &k, &q4, &v4, speed, &mut g);
        for i in 0..N_DOF {
            q[i] += h / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            qd[i] += h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
        }
        if step % 250 == 0 {
            let e = energy(&mut w, &q, &qd, &mut g);
            worst = worst.max((e - e0).abs());
        }
    }
    // relative to the energy of the vibration (its initial kinetic energy)
    assert!(
        worst <= 1e-6 * t0,
        "energy drift {worst:e} J against vibration energy {t0:e} J"
    );
    let (t_end, _) = w.energy(&q, &qd, &TrackInputs::straight(), speed);
    assert!(
        (t_end - t0).abs() > 1e-3 * t0,
        "the test exchanges kinetic and potential energy"
    );
}

/// The fixed-model build (params/loaded.toml folded into the generated forces, element kinematics and G) gives
/// what the parametric code gives: at random states, and over a run of case 4.2 (within 1e-12, relative to each
/// quantity's largest value; rustc folds IEEE operations exactly, so in practice bit for bit).
#[test]
fn the_fixed_model_build_equals_the_parametric_code() {
    use threepiece::layout::{N_DOF, N_ELEMENTS};
    use threepiece::wagon::{TrackInputs, Wagon};
    let params = threepiece::params::Params::loaded();
    let mut w = Wagon::new(&params);
    assert!(
        w.set_fixed(true),
        "params/loaded.toml is the fixed build's vehicle"
    );
    let mut g_fixed = w.new_de_dq();
    let mut g_param = w.new_de_dq();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let close = |x: &[f64], y: &[f64]| {
        let scale = y.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
        x.iter().zip(y).all(|(u, v)| (u - v).abs() <= 1e-12 * scale)
    };
    for _ in 0..20 {
        let q: [f64; N_DOF] = std::array::from_fn(|_| 0.02 * next());
        let qd: [f64; N_DOF] = std::array::from_fn(|_| 0.5 * next());
        let track =
            TrackInputs::uniform(next() / 300.0, 0.1 * next(), 1e-3 * next(), 1e-4 * next());
        let speed = 20.0 + 10.0 * next();
        let mut a = ([0.0; N_DOF], [0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
        let mut b = a;
        for (fixed, out, g) in [(true, &mut a, &mut g_fixed), (false, &mut b, &mut g_param)] {
            w.set_fixed(fixed);
            w.forces(&q, &qd, &track, speed, &mut out.0);
            w.elements(&q, &qd, &track, &mut out.1, &mut out.2);
            w.elements_jac(&q, &track, g);
        }
        assert!(close(&a.0, &b.0) && close(&a.1, &b.1) && close(&a.2, &b.2));
        assert!(close(&g_fixed.values, &g_param.values));
    }
    // the generated functions themselves: the fixed build with its folded values against the parametric one fed
    // the same values, bit for bit
    {
        use threepiece_generated::wagon::{fixed_loaded, forces};
        assert_eq!(&fixed_loaded::P[..], &params.values[..]);
        let q: [f64; N_DOF] = std::array::from_fn(|_| 0.02 * next());
        let qd: [f64; N_DOF] = std::array::from_fn(|_| 0.5 * next());
        let tr: [f64; 44] = std::array::from_fn(|_| 1e-3 * next());
        let (mut a, mut b) = ([0.0; N_DOF], [0.0; N_DOF]);
        fixed_loaded::forces::eval(&q, &qd, &tr, &[20.0], &mut a, &mut []);
        forces::eval(&q, &qd, &tr, &[20.0], &fixed_loaded::P, &mut b, &mut []);
        assert!(a.iter().any(|v| *v != 0.0));
        assert_eq!(a, b, "bit for bit");
    }
    // another vehicle does not match the build
    let mut e = Wagon::new(&threepiece::params::Params::empty());
    assert!(!e.set_fixed(true));
    // a run of case 4.2 (the loaded wagon) both ways
    use threepiece::integrate::{Options, Ros2};
    use threepiece::simulate::{scenario_table, system_config};
    let sc = threepiece::scenario::Scenario::load("4.2").unwrap();
    let table = scenario_table(&sc).unwrap();
    let run = |fixed: bool| {
        let (mut sys, mut x) =
            threepiece::system::System::new(system_config(&sc, sc.adapter_pairs[0], &table))
                .unwrap();
        assert_eq!(sys.set_fixed_model(fixed), fixed);
        Ros2::new(Options::default())
            .integrate(&mut sys, &mut x, 0.0, 0.5, 1.0, |_, _, _| {})
            .unwrap();
        x
    };
    let (xf, xp) = (run(true), run(false));
    let scale = xp.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
    let diff = xf
        .iter()
        .zip(&xp)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        diff <= 1e-12 * scale,
        "after 0.5 s of case 4.2: {diff:e} of {scale:e}"
    );
}
