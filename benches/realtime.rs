//! Real-time factor of case 4.2 (1 km at 20 m/s, 50 s simulated), one core: `cargo bench --bench realtime`.
//!
//! Prints the median over 3 runs of the wall time and the real-time factor (simulated / wall time), with the
//! integrator's counts, and the accuracy against ROS2 runs at 10 times (first 200 m) and 100 times (first 40 m)
//! tighter tolerances (largest differences of the leading wheelset's lateral displacement, an adapter force and a
//! wheel load), for the default integrator (`Method::Auto`, ROS2 and bs32 in turns; the lines without a suffix,
//! printed again as `..._auto`), ROS2 alone (`..._ros2`, the default before the fourteenth session), ROS2 with the
//! friction branches locked over a step (`Options::lock_modes`, `..._locked`) and the explicit Bogacki-Shampine
//! 3(2) pair (`Method::Bs32`, `..._bs32`), all at the default tolerance, their runs interleaved and their accuracy
//! against the same tight runs. Baseline in the same
//! run: the cost of one right-hand side evaluation and of one Jacobian, so that machines can be compared.

use std::time::Instant;
use threepiece::integrate::{Method, Options};
use threepiece::scenario::Scenario;
use threepiece::simulate::{default_table, run_variant, system_config};
use threepiece::system::{System, N_X};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// Microseconds per call of `f(false)` and of `f(true)`, `n` calls each, alternating over 5 rounds: the medians of
/// each and of the per-round ratios false / true.
fn interleaved(n: usize, mut f: impl FnMut(bool)) -> (f64, f64, f64) {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        for second in [false, true] {
            let t = Instant::now();
            for _ in 0..n {
                f(second);
            }
            let us = t.elapsed().as_secs_f64() * 1e6 / n as f64;
            if second {
                b.push(us)
            } else {
                a.push(us)
            }
        }
    }
    let ratios = a.iter().zip(&b).map(|(x, y)| x / y).collect();
    (median(a), median(b), median(ratios))
}

/// The adapters' stick / static-limit / slip fractions (the state column: 0, 1, 2 at each output sample) of two
/// runs: the largest difference over the 8 adapters per state, and the largest share not stuck in `b`.
fn state_fractions(
    a: &threepiece::simulate::History,
    b: &threepiece::simulate::History,
) -> ([f64; 3], f64) {
    let names = threepiece::layout::ElementLayout::new();
    let mut worst = [0.0f64; 3];
    let mut moving = 0.0f64;
    for n in names.adapter_names() {
        let c = format!("{n}_state");
        let frac = |h: &threepiece::simulate::History| {
            let s = h.column(&c).unwrap();
            let k = s.len().max(1) as f64;
            [0.0, 1.0, 2.0].map(|m| s.iter().filter(|&&v| v == m).count() as f64 / k)
        };
        let (fa, fb) = (frac(a), frac(b));
        for m in 0..3 {
            worst[m] = worst[m].max((fa[m] - fb[m]).abs());
        }
        moving = moving.max(fb[1] + fb[2]);
    }
    (worst, moving)
}

fn main() {
    let sc = Scenario::load("4.2").unwrap();
    let table = default_table(sc.params.get("wheelset.wheel_radius").unwrap()).unwrap();
    let pair = sc.adapter_pairs[0];
    // baseline: one right-hand side at the equilibrium
    let (mut sys, x) = System::new(system_config(&sc, pair, &table)).unwrap();
    let mut xd = vec![0.0; N_X];
    let t = Instant::now();
    let n = 20_000;
    for k in 0..n {
        sys.rhs(1e-6 * k as f64, &x, &mut xd, false).unwrap();
    }
    println!(
        "baseline_rhs_us,{:.3}",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
    // and one Jacobian there: the contact part by the chain rule (the default) and by central differences in all
    // 12 coordinates of each wheelset
    let mut jac = nalgebra::DMatrix::zeros(N_X, N_X);
    let mut k = 0;
    let (chain, diff, ratio) = interleaved(2_000, |by_differences| {
        sys.contact_jacobian_by_differences = by_differences;
        sys.jacobian(1e-6 * k as f64, &x, &mut jac).unwrap();
        k += 1;
    });
    sys.contact_jacobian_by_differences = false;
    println!("baseline_jacobian_us,{chain:.3}");
    println!("jacobian_contact_by_differences_us,{diff:.3},chain_rule_ratio,{ratio:.3}");
    // and the factorisation of W after a new Jacobian, reading the Jacobian's pattern or all of it
    {
        use threepiece::integrate::{ReducedLu, WSolver};
        let gh = 1.7 * 2.8e-4;
        let mut plain = ReducedLu::factorise(&jac, gh);
        let mut with = ReducedLu::factorise(&jac, gh);
        with.set_pattern(sys.jacobian_pattern());
        let (tw, tp, ratio) = interleaved(5_000, |whole| {
            let lu = if whole { &mut plain } else { &mut with };
            lu.refactorise(&jac, gh, true);
        });
        println!(
            "factorisation_after_new_jacobian_us,pattern,{tw:.3},whole_matrix,{tp:.3},ratio,{ratio:.3}"
        );
    }
    // the default integrator (auto since the fourteenth session: ROS2 and bs32 in turns, each segment with the
    // cheaper), and ROS2 alone, the default before
    let opts = Options::default();
    let ros2 = Options {
        method: Method::Ros2,
        ..opts
    };
    // the friction branches locked over a step (`Options::lock_modes`, an option of the W-methods), interleaved
    // with the others
    let locked = Options {
        lock_modes: true,
        ..ros2
    };
    // the explicit Bogacki-Shampine pair at the default tolerance
    let bs32 = Options {
        method: Method::Bs32,
        ..opts
    };
    let variants = [
        ("", opts),
        ("_ros2", ros2),
        ("_locked", locked),
        ("_bs32", bs32),
    ];
    let mut walls = vec![Vec::new(); variants.len()];
    let mut last = vec![None; variants.len()];
    for _ in 0..3 {
        for (i, (_, o)) in variants.iter().enumerate() {
            let (_, s) = run_variant(&sc, pair, &table, sc.distance, o, None)
                .map_err(|e| e.2)
                .unwrap();
            walls[i].push(s.wall_time_s);
            last[i] = Some(s);
        }
    }
    let simulated = sc.distance / sc.speed;
    for (((name, _), w), s) in variants.iter().zip(walls).zip(last) {
        let s = s.unwrap();
        let wall = median(w);
        for name in line_names(name) {
            println!("case_4_2{name}_wall_s_median,{wall:.3}");
            println!("case_4_2{name}_real_time_factor,{:.2}", simulated / wall);
            println!(
                "case_4_2{name}_counts,steps {},rejected {},rhs {},jacobians {},factorisations {}",
                s.steps,
                s.rejected_steps,
                s.rhs_evaluations,
                s.jacobian_evaluations,
                s.factorisations
            );
        }
    }
    // accuracy: the default tolerance against 10x tighter over 200 m and 100x tighter over the first 40 m (the
    // 100x run costs about 400,000 steps per simulated second)
    for (factor, d) in [(10.0, 200.0), (100.0, 40.0)] {
        // the reference: ROS2, the W-method, at the tighter tolerance
        let mut tight = ros2.tighter(factor);
        tight.max_steps = 50_000_000;
        let (b, sb) = run_variant(&sc, pair, &table, d, &tight, None)
            .map_err(|e| e.2)
            .unwrap();
        // the default and the locked branches, each against the same (unlocked) tight run
        for (name, o) in &variants {
            let (a, _) = run_variant(&sc, pair, &table, d, o, None)
                .map_err(|e| e.2)
                .unwrap();
            let diff = |c: &str| {
                let (x, y) = (a.column(c).unwrap(), b.column(c).unwrap());
                let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                (
                    x.iter()
                        .zip(&y)
                        .fold(0.0f64, |m, (p, q)| m.max((p - q).abs())),
                    scale,
                )
            };
            let (dy, sy) = diff("wheelset_1_y_m");
            let (df, sf) = diff("adapter_1R_flong_N");
            let (dq, sq) = diff("wheel_1R_Q_N");
            // the adapters' state fractions, the largest difference over the 8 adapters, in percentage points
            let (worst, slip_max) = state_fractions(&a, &b);
            for name in line_names(name) {
                println!(
            "accuracy_{d}m_vs_{factor}x_tighter{name},wheelset_1_y_max_diff_mm,{:.4},of_max_mm,{:.3}",
            1e3 * dy,
            1e3 * sy
        );
                println!("accuracy_{d}m_vs_{factor}x_tighter{name},adapter_1R_flong_max_diff_N,{df:.1},of_max_N,{sf:.1}");
                println!(
            "accuracy_{d}m_vs_{factor}x_tighter{name},wheel_1R_Q_max_diff_N,{dq:.1},of_max_N,{sq:.1}"
        );
                println!(
            "accuracy_{d}m_vs_{factor}x_tighter{name},adapter_state_fraction_max_diff_pct,stick,{:.2},static_limit,{:.2},slip,{:.2},of_largest_not_stuck_pct,{:.2}",
            100.0 * worst[0],
            100.0 * worst[1],
            100.0 * worst[2],
            100.0 * slip_max
        );
            }
        }
        println!(
            "tight_run_{d}m_{factor}x,wall_s,{:.2},steps,{}",
            sb.wall_time_s, sb.steps
        );
    }
    // the fractions where the adapters do slide: case 4.1 with the 0.25/0.2 pair over the first 120 m (its
    // cross-level wave from 20 m to 108 m), default against 10 times tighter
    let sc1 = Scenario::load("4.1").unwrap();
    let pair1 = sc1.adapter_pairs[1];
    let (b, _) = run_variant(&sc1, pair1, &table, 120.0, &ros2.tighter(10.0), None)
        .map_err(|e| e.2)
        .unwrap();
    for (name, o) in &variants {
        let (a, _) = run_variant(&sc1, pair1, &table, 120.0, o, None)
            .map_err(|e| e.2)
            .unwrap();
        // the largest differences where the wheel loads swing (7-206 kN in this stretch)
        let diff = |c: &str| {
            let (x, y) = (a.column(c).unwrap(), b.column(c).unwrap());
            x.iter()
                .zip(&y)
                .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
        };
        let (dy, df, dq) = (
            diff("wheelset_1_y_m"),
            diff("adapter_1R_flong_N"),
            diff("wheel_1R_Q_N"),
        );
        let (worst, moving) = state_fractions(&a, &b);
        for name in line_names(name) {
            println!(
            "accuracy_case_4_1_0.25_0.2_120m_vs_10x_tighter{name},wheelset_1_y_max_diff_mm,{:.4},adapter_1R_flong_max_diff_N,{:.1},wheel_1R_Q_max_diff_N,{:.1}",
            1e3 * dy,
            df,
            dq
        );
            println!(
            "accuracy_case_4_1_0.25_0.2_120m_vs_10x_tighter{name},adapter_state_fraction_max_diff_pct,stick,{:.2},static_limit,{:.2},slip,{:.2},of_largest_not_stuck_pct,{:.2}",
            100.0 * worst[0],
            100.0 * worst[1],
            100.0 * worst[2],
            100.0 * moving
        );
        }
    }
}

/// The names a variant's lines are printed under: the default's also as `_auto`, the name they had while ROS2 was
/// the default (its runs are the default's, not run again).
fn line_names(name: &str) -> Vec<&str> {
    if name.is_empty() {
        vec!["", "_auto"]
    } else {
        vec![name]
    }
}
