//! The evaluation calls of the runtime API allocate nothing: all buffers are made once in `Wagon::new`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use threepiece::layout::{N_DOF, N_ELEMENTS};
use threepiece::params::Params;
use threepiece::wagon::{TrackInputs, Wagon};

struct Counting;

thread_local! {
    /// allocations made by this thread (the tests run in parallel threads; each counts its own)
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

/// The allocations of the calling thread so far.
fn allocs() -> usize {
    COUNT.with(|c| c.get())
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn evaluations_do_not_allocate() {
    let mut w = Wagon::new(&Params::loaded());
    let (mut a, mut b, mut g) = (w.new_df_dq(), w.new_df_dqd(), w.new_de_dq());
    let q = [0.001; N_DOF];
    let qd = [0.01; N_DOF];
    let track = TrackInputs::uniform(1.0 / 500.0, -0.06, 0.0, 0.0);
    let mut f = [0.0; N_DOF];
    let (mut e, mut ed) = ([0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
    let before = allocs();
    for _ in 0..10 {
        w.forces(&q, &qd, &track, 20.0, &mut f);
        w.forces_jac(&q, &qd, &track, 20.0, &mut a, &mut b);
        w.elements(&q, &qd, &track, &mut e, &mut ed);
        w.elements_jac(&q, &track, &mut g);
        let _ = w.energy(&q, &qd, &track, 20.0);
    }
    assert_eq!(allocs() - before, 0);
}

/// The wagon's right-hand side, Jacobian and the integrator's steps allocate nothing once their buffers exist: a
/// run continued over 0.2 s (hundreds of steps, Jacobians and factorisations, no output in between) allocates no
/// more than one over 0.02 s, and no more with an output every millisecond; a refactorisation and a solve of W
/// allocate nothing. The same for ROS2 and the explicit bs32. `auto`, the default, runs the two in segments of
/// 0.25 s, each with its method's buffers made at its start: it allocates per segment, not per step.
#[test]
fn right_hand_side_jacobian_and_steps_do_not_allocate() {
    use threepiece::integrate::{Method, Options, Problem, Ros2};
    use threepiece::simulate::{scenario_table, system_config};
    use threepiece::system::N_X;
    let sc = threepiece::scenario::Scenario::load("4.2").unwrap();
    let table = scenario_table(&sc).unwrap();
    let (mut sys, x0) =
        threepiece::system::System::new(system_config(&sc, sc.adapter_pairs[0], &table)).unwrap();
    let mut ros2 = Ros2::new(Options {
        method: Method::Ros2,
        ..Options::default()
    });
    // warm up: every buffer at its working size
    let mut x = x0.clone();
    ros2.integrate(&mut sys, &mut x, 0.0, 0.3, 10.0, |_, _, _| {})
        .unwrap();
    let mut xd = vec![0.0; N_X];
    let mut jac = nalgebra::DMatrix::zeros(N_X, N_X);
    let before = allocs();
    for k in 0..5 {
        let t = 0.3 + 1e-4 * k as f64;
        sys.rhs(t, &x, &mut xd, false).unwrap();
        Problem::jacobian(&mut sys, t, &x, &mut jac).unwrap();
    }
    assert_eq!(allocs() - before, 0, "rhs and jacobian");
    {
        use threepiece::integrate::{ReducedLu, WSolver};
        let mut lu = ReducedLu::factorise(&jac, 1e-4);
        let r = vec![0.1; N_X];
        let mut k = vec![0.0; N_X];
        let b0 = allocs();
        lu.refactorise(&jac, 2e-4, false);
        let b1 = allocs();
        lu.refactorise(&jac, 3e-4, true);
        let b2 = allocs();
        lu.solve(&r, &mut k);
        let b3 = allocs();
        assert_eq!(
            (b1 - b0, b2 - b1, b3 - b2),
            (0, 0, 0),
            "allocations: refactorise, refactorise with a new Jacobian, solve"
        );
    }
    // over `span` with an output every `dt_out`: the allocations, the steps and the outputs
    let count_with =
        |sys: &mut threepiece::system::System, span: f64, dt_out: f64, method: Method| {
            let mut x = x.clone();
            let mut r = Ros2::new(Options {
                method,
                ..Options::default()
            });
            let mut outputs = 0usize;
            let before = allocs();
            r.integrate(sys, &mut x, 0.3, 0.3 + span, dt_out, |_, _, _| outputs += 1)
                .unwrap();
            (allocs() - before, r.stats().steps, outputs)
        };
    let count = |sys: &mut threepiece::system::System, span: f64, dt_out: f64| {
        count_with(sys, span, dt_out, Method::Ros2)
    };
    let (short, n_short, _) = count(&mut sys, 0.02, 10.0);
    let (long, n_long, _) = count(&mut sys, 0.2, 10.0);
    assert!(n_long > n_short + 100, "{n_short} and {n_long} steps");
    assert_eq!(
        long, short,
        "allocations: {short} over {n_short} steps, {long} over {n_long}"
    );
    // and outputs inside the steps (the state interpolated, the outputs' right-hand side) allocate nothing either
    let (with_outputs, n_out, outputs) = count(&mut sys, 0.2, 1e-3);
    assert!(outputs > 150, "{outputs} outputs");
    assert_eq!(
        with_outputs, long,
        "allocations: {long} over {n_long} steps without outputs, {with_outputs} over {n_out} with {outputs}"
    );
    // the explicit bs32 (which auto, the default, runs in turns with ROS2) likewise
    let (short, n_short, _) = count_with(&mut sys, 0.02, 10.0, Method::Bs32);
    let (long, n_long, _) = count_with(&mut sys, 0.2, 1e-3, Method::Bs32);
    assert!(n_long > n_short + 100, "bs32: {n_short} and {n_long} steps");
    assert_eq!(
        long, short,
        "bs32 allocations: {short} over {n_short} steps, {long} over {n_long} with outputs"
    );
}
