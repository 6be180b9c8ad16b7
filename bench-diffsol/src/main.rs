//! Case 4.2's first `DIST` metres (1 km at 20 m/s in the full case) integrated by diffsol's BDF (variable order,
//! ode15s-like) and ESDIRK34 against threepiece's own ROS2 W-method, at the same tolerances (rtol 1e-3; atol 1e-6
//! on positions and friction states, 1e-4 on velocities). diffsol gets threepiece's right-hand side and its
//! Jacobian (generated df/dq, df/dqd, element derivatives, contact differences) through a Jacobian-vector product
//! on a cached dense Jacobian. Prints wall time, steps, rhs and Jacobian evaluations, and the largest difference of
//! the leading wheelset's lateral displacement from a 10x tighter ROS2 run.
//!
//!   cd bench-diffsol && cargo run --release [-- DIST_M]

use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod};
use nalgebra::DMatrix;
use std::cell::RefCell;
use std::time::Instant;
use threepiece::integrate::{integrate, Options};
use threepiece::layout::{dof_index, Dof, N_DOF};
use threepiece::scenario::Scenario;
use threepiece::simulate::{default_table, system_config};
use threepiece::system::{System, N_X};

fn ros2(sc: &Scenario, t_end: f64, dt: f64, opts: &Options) -> (Vec<f64>, f64, usize, usize, usize) {
    let table = default_table(0.425).unwrap();
    let (mut sys, mut x) = System::new(system_config(sc, sc.adapter_pairs[0], &table)).unwrap();
    let iy = dof_index("wheelset_1", Dof::Y).unwrap();
    let mut y = Vec::new();
    let st = integrate(&mut sys, &mut x, 0.0, t_end, dt, opts, |_, x, _| y.push(x[iy])).unwrap();
    (y, st.wall_time_s, st.steps, st.rhs_evals, st.jac_evals)
}

fn main() {
    let dist: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(100.0);
    let sc = Scenario::load("4.2").unwrap();
    let t_end = dist / sc.speed;
    let dt = 0.25 / sc.speed;
    let opts = Options::default();
    let (y_ref, w_ref, ..) = ros2(&sc, t_end, dt, &opts.tighter(10.0));
    let (y_ros, w_ros, s_ros, r_ros, j_ros) = ros2(&sc, t_end, dt, &opts);
    let maxdiff = |y: &[f64]| {
        y.iter().zip(&y_ref).fold(0.0f64, |m, (a, b)| m.max((a - b).abs())) * 1e3
    };
    println!("distance_m,{dist}");
    println!("reference_ros2_10x_tighter_wall_s,{w_ref:.2}");
    println!(
        "ros2,wall_s,{w_ros:.2},steps,{s_ros},rhs,{r_ros},jacobians,{j_ros},max_diff_ws1_y_mm,{:.4}",
        maxdiff(&y_ros)
    );
    let table = default_table(0.425).unwrap();
    let (sys, x0) = System::new(system_config(&sc, sc.adapter_pairs[0], &table)).unwrap();
    let sys = RefCell::new(sys);
    let cache = RefCell::new((f64::NAN, vec![0.0; N_X], DMatrix::<f64>::zeros(N_X, N_X)));
    let (n_rhs, n_jac) = (RefCell::new(0usize), RefCell::new(0usize));
    let atol: Vec<f64> = (0..N_X)
        .map(|i| if i < N_DOF { 1e-6 } else if i < 2 * N_DOF { 1e-4 } else { 1e-6 })
        .collect();
    let iy = dof_index("wheelset_1", Dof::Y).unwrap();
    let t_eval: Vec<f64> = (0..y_ref.len()).map(|k| k as f64 * dt).collect();
    for method in ["bdf", "esdirk34"] {
        *n_rhs.borrow_mut() = 0;
        *n_jac.borrow_mut() = 0;
        cache.borrow_mut().0 = f64::NAN;
        let problem = OdeBuilder::<NalgebraMat<f64>>::new()
            .rtol(1e-3)
            .atol(atol.clone())
            .h0(1e-4)
            .rhs_implicit(
                |x: &[f64], _p: &[f64], t: f64, y: &mut [f64]| {
                    *n_rhs.borrow_mut() += 1;
                    if sys.borrow_mut().rhs(t, x, y, false).is_err() {
                        y.fill(f64::NAN);
                    }
                },
                |x: &[f64], _p: &[f64], t: f64, v: &[f64], y: &mut [f64]| {
                    let mut c = cache.borrow_mut();
                    if c.0 != t || c.1 != x {
                        *n_jac.borrow_mut() += 1;
                        let (_, _, m) = &mut *c;
                        if sys.borrow_mut().jacobian(t, x, m).is_err() {
                            m.fill(f64::NAN);
                        }
                        c.0 = t;
                        c.1.copy_from_slice(x);
                    }
                    for (i, yi) in y.iter_mut().enumerate() {
                        *yi = (0..N_X).map(|j| c.2[(i, j)] * v[j]).sum();
                    }
                },
            )
            .init(|_p, _t, y: &mut [f64]| y.copy_from_slice(&x0), N_X)
            .build()
            .unwrap();
        let start = Instant::now();
        let res = match method {
            "bdf" => problem.bdf::<NalgebraLU<f64>>().unwrap().solve_dense(&t_eval).map(|(m, _)| m),
            _ => problem
                .esdirk34::<NalgebraLU<f64>>()
                .unwrap()
                .solve_dense(&t_eval)
                .map(|(m, _)| m),
        };
        let wall = start.elapsed().as_secs_f64();
        match res {
            Ok(m) => {
                let y: Vec<f64> = (0..t_eval.len()).map(|k| m[(iy, k)]).collect();
                println!(
                    "diffsol_{method},wall_s,{wall:.2},rhs,{},jacobians,{},max_diff_ws1_y_mm,{:.4}",
                    n_rhs.borrow(),
                    n_jac.borrow(),
                    maxdiff(&y)
                );
            }
            Err(e) => println!("diffsol_{method},failed after {wall:.2} s: {e}"),
        }
    }
}
