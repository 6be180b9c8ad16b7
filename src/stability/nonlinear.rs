//! The nonlinear critical speed by simulation, as the paper does it (section 4.4): the wagon runs over the
//! scenario's track (the sinusoidal alignment irregularity of the paper's Fig. 21, then perfect track) at a speed;
//! if the leading wheelset's lateral oscillation at the end of the run has not decayed (a limit cycle: hunting),
//! the speed is unstable. Speeds of a grid run in parallel (rayon); the lowest hunting speed of the grid and the
//! stable one below it are then refined by parallel section search (2 interior points per round, the bracket
//! shrinks 3 times) to the scenario's tolerance, each round running the next one ahead of its outcome
//! ([`round_with_lookahead`]).
//!
//! The ramp-down procedure, for comparison: one run that starts hunting above the critical speed (after the same
//! irregularity) and decelerates slowly; the speed at which the limit cycle dies is the critical speed of the
//! lower branch of the bifurcation.

use crate::contact::table::ContactTable;
use crate::integrate::Options;
use crate::scenario::Scenario;
use crate::simulate::{outcome, run_variant_at, History};
use crate::system::Ramp;

/// One simulation of the search.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HuntRun {
    pub speed_m_s: f64,
    pub hunting: bool,
    /// half peak-to-peak lateral displacement of the leading wheelset in the last window and the one before (mm)
    pub amplitude_end_mm: f64,
    pub amplitude_before_mm: f64,
    /// dominant frequency of the leading wheelset's lateral motion in the last window (Hz), from zero crossings
    pub freq_hz: f64,
    pub wall_time_s: f64,
    pub steps: usize,
    /// a run that failed (flange climb out of the contact table, a numerical failure) counts as hunting
    pub error: Option<String>,
}

/// Half peak-to-peak amplitude and zero-crossing frequency of `y` over the samples with `s` in [a, b).
fn window_stats(s: &[f64], t: &[f64], y: &[f64], a: f64, b: f64) -> (f64, f64) {
    let idx: Vec<usize> = (0..s.len()).filter(|&i| s[i] >= a && s[i] < b).collect();
    if idx.len() < 2 {
        return (0.0, 0.0);
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &i in &idx {
        lo = lo.min(y[i]);
        hi = hi.max(y[i]);
    }
    let mean = idx.iter().map(|&i| y[i]).sum::<f64>() / idx.len() as f64;
    let mut crossings = Vec::new();
    for w in idx.windows(2) {
        let (y0, y1) = (y[w[0]] - mean, y[w[1]] - mean);
        if y0 < 0.0 && y1 >= 0.0 {
            crossings.push(t[w[0]] + (t[w[1]] - t[w[0]]) * (-y0 / (y1 - y0)));
        }
    }
    let freq = if crossings.len() >= 2 {
        (crossings.len() - 1) as f64 / (crossings[crossings.len() - 1] - crossings[0])
    } else {
        0.0
    };
    (0.5 * (hi - lo), freq)
}

/// Hunting criterion on a run's history: the leading wheelset's amplitude in the last window is above the
/// threshold and has not decayed below 80 % of the window before.
pub fn judge(hist: &History, sc: &Scenario) -> (bool, f64, f64, f64) {
    let (Some(s), Some(t), Some(y)) = (
        hist.column("s_m"),
        hist.column("t_s"),
        hist.column("wheelset_1_y_m"),
    ) else {
        return (false, 0.0, 0.0, 0.0);
    };
    let Some(&end) = s.last() else {
        return (false, 0.0, 0.0, 0.0);
    };
    let w = sc.stability.window;
    let (a_end, f) = window_stats(&s, &t, &y, end - w, end + 1.0);
    let (a_before, _) = window_stats(&s, &t, &y, end - 2.0 * w, end - w);
    let hunting = a_end >= sc.stability.hunting_amplitude && a_end >= 0.8 * a_before;
    (hunting, a_end, a_before, f)
}

/// Simulates `sc` with adapter pair `pair` at `speed` over its distance and judges it.
pub fn hunt_run(
    sc: &Scenario,
    pair: (f64, f64),
    speed: f64,
    table: &ContactTable,
    opts: &Options,
) -> HuntRun {
    let res = run_variant_at(sc, pair, speed, None, table, sc.distance, opts, None);
    let (hist, summary, error) = outcome(res);
    let error = error.map(|e| e.to_string());
    let (hunting, a_end, a_before, f) = judge(&hist, sc);
    if crate::interrupt::cancelled() {
        log::debug!(
            "{} {}/{} at {speed:.3} m/s: stopped, a lower speed of the grid hunts",
            sc.case,
            pair.0,
            pair.1
        );
    } else {
        log::info!(
            "{} {}/{} at {speed:.3} m/s: {} (amplitude {:.2} mm, before {:.2} mm, {f:.2} Hz){}",
            sc.case,
            pair.0,
            pair.1,
            if hunting || error.is_some() {
                "hunting"
            } else {
                "stable"
            },
            1e3 * a_end,
            1e3 * a_before,
            error
                .as_ref()
                .map(|e| format!("; run failed: {e}"))
                .unwrap_or_default()
        );
    }
    HuntRun {
        speed_m_s: speed,
        hunting: hunting || error.is_some(),
        amplitude_end_mm: 1e3 * a_end,
        amplitude_before_mm: 1e3 * a_before,
        freq_hz: f,
        wall_time_s: summary.wall_time_s,
        steps: summary.steps,
        error,
    }
}

/// The runs of the grid `speeds` (ascending) that decide its lowest hunting speed: the speeds are taken in
/// ascending order by as many workers as the thread pool has, and none is started above a speed already found
/// hunting. Returned in speed order: every speed up to and including the lowest hunting one (all of them if none
/// hunts), so that speed and the stable one below it are those of the whole grid. Runs above it that other workers
/// took while it was going are stopped at their next step when it is found ([`crate::interrupt::run_cancellable`])
/// and left out, so that the result does not depend on the number of threads or their timing. Also returns how
/// many runs were started (for a progress bar: every started run ends). Before, the whole grid ran: case 4.4's softer pair hunts from the fourth of
/// ten speeds on, and the six runs above it, in flange contact, were the longest.
pub fn grid_up_to_first_hunting(
    speeds: &[f64],
    run: &(impl Fn(f64) -> HuntRun + Sync),
) -> (Vec<HuntRun>, usize) {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::{Arc, Mutex};
    let next = AtomicUsize::new(0);
    // the lowest index found hunting
    let first_hunting = AtomicUsize::new(usize::MAX);
    let done: Mutex<Vec<(usize, HuntRun)>> = Mutex::new(Vec::new());
    // the runs going, with their cancellation flags
    let going: Mutex<Vec<(usize, Arc<AtomicBool>)>> = Mutex::new(Vec::new());
    // a worker's panic does not stop the others from reading what was recorded
    fn locked<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
        m.lock().unwrap_or_else(|e| e.into_inner())
    }
    let started = AtomicUsize::new(0);
    let workers = rayon::current_num_threads().clamp(1, speeds.len().max(1));
    rayon::scope(|s| {
        for _ in 0..workers {
            s.spawn(|_| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= speeds.len() {
                    break;
                }
                // registered before the check: a run found hunting meanwhile either sees this one among those
                // going (and stops it) or this check sees its index
                let flag = Arc::new(AtomicBool::new(false));
                locked(&going).push((i, Arc::clone(&flag)));
                if i > first_hunting.load(Ordering::SeqCst) {
                    break;
                }
                started.fetch_add(1, Ordering::SeqCst);
                let r = crate::interrupt::run_cancellable(&flag, || run(speeds[i]));
                if r.hunting {
                    let k = first_hunting.fetch_min(i, Ordering::SeqCst).min(i);
                    // the runs above it are not needed: stop them at their next step
                    for (j, f) in locked(&going).iter() {
                        if *j > k {
                            f.store(true, Ordering::SeqCst);
                        }
                    }
                }
                locked(&done).push((i, r));
            });
        }
    });
    let last = first_hunting.into_inner();
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.retain(|(i, _)| *i <= last);
    done.sort_by_key(|(i, _)| *i);
    (
        done.into_iter().map(|(_, r)| r).collect(),
        started.into_inner(),
    )
}

/// Interior points per round of the section search. Before, the thread count (up to 4), which made the refined
/// critical speed depend on the machine; on 2 cores, as here and in CI, the same.
const SECTION_POINTS: usize = 2;

/// The interior points of a section-search round in the bracket (`lo`, `hi`); None when the floats' spacing leaves
/// no point strictly inside it (a tolerance below that spacing).
fn section_points(lo: f64, hi: f64) -> Option<Vec<f64>> {
    let n = SECTION_POINTS;
    let pts: Vec<f64> = (1..=n)
        .map(|i| lo + (hi - lo) * i as f64 / (n + 1) as f64)
        .collect();
    if pts.iter().any(|&v| v <= lo || v >= hi) {
        None
    } else {
        Some(pts)
    }
}

/// One round of the section search at the points `p` (ascending) and, ahead of its outcome, the next round's points
/// `q` for the case that `p[0]` hunts (empty: none). That case is the one a round waits longest for, since a hunting
/// run goes flange to flange to its end, while the runs above it are stopped; a core that would wait for it runs
/// the next round instead. The tasks are taken in the order `p`, then `q`, by as many workers as the thread pool
/// has, and only while they can still decide the search; a run that no longer can is stopped at its next step
/// ([`crate::interrupt::run_cancellable`]):
/// - `p[i]`, i > 0: not once a lower point of `p` hunts;
/// - `q[j]`: not once `p[0]` is found stable, nor once a lower point of `q` hunts.
///
/// Returns the runs of `p` up to its first hunting one (all of them if none hunts), as
/// [`grid_up_to_first_hunting`] gives them, and, when `p[0]` hunts, those of `q` in the same way: the runs, and so
/// the search's result, are those of the two rounds one after the other, on any number of threads. `started` is
/// called as each run starts (for a progress bar; every started run ends).
fn round_with_lookahead(
    p: &[f64],
    q: &[f64],
    run: &(impl Fn(f64) -> HuntRun + Sync),
    started: &(impl Fn() + Sync),
) -> (Vec<HuntRun>, Option<Vec<HuntRun>>) {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, Mutex};
    let speeds: Vec<f64> = p.iter().chain(q).copied().collect();
    let np = p.len();
    let n = speeds.len();
    struct State {
        taken: Vec<bool>,
        done: Vec<Option<HuntRun>>,
    }
    // whether task i can still decide the search, given the runs done
    let needed = |st: &State, i: usize| -> bool {
        let hunts = |k: usize| st.done[k].as_ref().is_some_and(|r| r.hunting);
        if i < np {
            !(0..i).any(hunts)
        } else {
            let p0_stable = st.done[0].as_ref().is_some_and(|r| !r.hunting);
            !p0_stable && !(np..i).any(hunts)
        }
    };
    let state = Mutex::new(State {
        taken: vec![false; n],
        done: (0..n).map(|_| None).collect(),
    });
    let flags: Vec<Arc<AtomicBool>> = (0..n).map(|_| Arc::new(AtomicBool::new(false))).collect();
    fn locked<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
        m.lock().unwrap_or_else(|e| e.into_inner())
    }
    let workers = rayon::current_num_threads().clamp(1, n.max(1));
    rayon::scope(|s| {
        for _ in 0..workers {
            s.spawn(|_| loop {
                // the first task not taken that can still decide the search; none: this worker is done (the set
                // of such tasks only shrinks as runs end)
                let i = {
                    let mut st = locked(&state);
                    let Some(i) = (0..n).find(|&i| !st.taken[i] && needed(&st, i)) else {
                        break;
                    };
                    st.taken[i] = true;
                    i
                };
                started();
                let r = crate::interrupt::run_cancellable(&flags[i], || run(speeds[i]));
                let mut st = locked(&state);
                st.done[i] = Some(r);
                // the runs going that can no longer decide it: stop them
                for k in 0..n {
                    if st.taken[k] && st.done[k].is_none() && !needed(&st, k) {
                        flags[k].store(true, Ordering::SeqCst);
                    }
                }
            });
        }
    });
    let done = state.into_inner().unwrap_or_else(|e| e.into_inner()).done;
    // the runs of a round up to its first hunting one; each of them could decide the search to its end, so it ran
    // whole
    let deciding = |runs: &[Option<HuntRun>]| -> Vec<HuntRun> {
        let mut out = Vec::new();
        for r in runs {
            let r = r.clone().expect("a run that decides the round has run");
            let hunting = r.hunting;
            out.push(r);
            if hunting {
                break;
            }
        }
        out
    };
    let p_runs = deciding(&done[..np]);
    let q_runs = (!q.is_empty() && p_runs[0].hunting).then(|| deciding(&done[np..]));
    (p_runs, q_runs)
}

/// Result of a nonlinear critical-speed search for one friction pair.
#[derive(Debug, Clone, serde::Serialize)]
pub struct NonlinearCritical {
    pub adapter_mu_static: f64,
    pub adapter_mu_kinetic: f64,
    /// lowest hunting speed found (upper end of the final bracket, m/s); None if no speed of the grid hunts
    pub critical_speed_m_s: Option<f64>,
    /// highest stable speed below it (m/s)
    pub highest_stable_m_s: Option<f64>,
    pub mode_label: String,
    pub speeds_tried: Vec<f64>,
    pub runs: Vec<HuntRun>,
    pub simulations: usize,
    pub wall_time_s: f64,
}

/// What a search found: its runs in the order they decide it, the speeds tried, and the final bracket (the lowest
/// hunting speed and the highest stable one below it; None where the grid has none).
struct Searched {
    runs: Vec<HuntRun>,
    speeds_tried: Vec<f64>,
    hunting: Option<f64>,
    stable: Option<f64>,
}

/// The search of [`nonlinear_critical_speed`] with the runs of `run` (the progress bar counts them as they start
/// and `run` as they end): the grid up to its first hunting speed, then section-search rounds on the bracket to
/// `tolerance`. With `lookahead`, each round runs the next one ahead of its outcome ([`round_with_lookahead`]);
/// the runs and the result are the same either way.
fn search(
    grid: &[f64],
    tolerance: f64,
    run: &(impl Fn(f64) -> HuntRun + Sync),
    progress: Option<&indicatif::ProgressBar>,
    lookahead: bool,
) -> Searched {
    let (mut runs, started) = grid_up_to_first_hunting(grid, run);
    // the grid's speeds above its first hunting one that were not started leave the progress bar
    if let Some(p) = progress {
        p.set_length(
            p.length()
                .unwrap_or(0)
                .saturating_sub((grid.len() - started) as u64),
        );
    }
    let mut out = Searched {
        speeds_tried: runs.iter().map(|r| r.speed_m_s).collect(),
        runs: Vec::new(),
        hunting: None,
        stable: None,
    };
    if let Some(k) = runs.iter().position(|r| r.hunting) {
        let mut hi = runs[k].speed_m_s;
        let mut lo = if k > 0 {
            Some(runs[k - 1].speed_m_s)
        } else {
            None
        };
        if let Some(mut l) = lo {
            // a fixed number of points per round (the bracket shrinks 3 times), so that the result is the same on
            // any number of cores (the grid's is)
            let started = || {
                if let Some(p) = progress {
                    p.inc_length(1);
                }
            };
            // the runs of the round ahead, done while this one's lowest point ran
            let mut ahead: Option<Vec<HuntRun>> = None;
            while hi - l > tolerance {
                // a tolerance below the floats' spacing: the bracket cannot shrink further
                let Some(pts) = section_points(l, hi) else {
                    break;
                };
                // as the grid: the points above the first hunting one do not move the bracket
                let rs = match ahead.take() {
                    Some(rs) => {
                        debug_assert!(rs.iter().zip(&pts).all(|(r, &v)| r.speed_m_s == v));
                        rs
                    }
                    None => {
                        // the next round if the lowest point hunts: the bracket (l, pts[0])
                        let next = if lookahead && pts[0] - l > tolerance {
                            section_points(l, pts[0]).unwrap_or_default()
                        } else {
                            Vec::new()
                        };
                        let (rs, next_rs) = round_with_lookahead(&pts, &next, run, &started);
                        ahead = next_rs;
                        rs
                    }
                };
                // the new bracket: the first hunting point and the stable point below it
                let first = rs.iter().position(|r| r.hunting);
                match first {
                    Some(0) => hi = rs[0].speed_m_s,
                    Some(j) => {
                        l = rs[j - 1].speed_m_s;
                        hi = rs[j].speed_m_s;
                    }
                    None => l = rs[rs.len() - 1].speed_m_s,
                }
                out.speeds_tried.extend(rs.iter().map(|r| r.speed_m_s));
                runs.extend(rs);
            }
            lo = Some(l);
        }
        out.hunting = Some(hi);
        out.stable = lo;
    }
    out.runs = runs;
    out
}

/// The nonlinear critical speed of `sc` for `pair` over the scenario's `[stability]` grid.
pub fn nonlinear_critical_speed(
    sc: &Scenario,
    pair: (f64, f64),
    table: &ContactTable,
    opts: &Options,
    progress: Option<&indicatif::ProgressBar>,
) -> NonlinearCritical {
    let start = std::time::Instant::now();
    let st = sc.stability;
    let grid = super::speed_grid(st.v_min, st.v_max, st.v_step);
    let run_one = |v: f64| {
        let r = hunt_run(sc, pair, v, table, opts);
        if let Some(p) = progress {
            p.inc(1);
        }
        r
    };
    let found = search(&grid, st.tolerance, &run_one, progress, true);
    let mode_label = match found.hunting {
        Some(hi) => {
            let f = found
                .runs
                .iter()
                .find(|r| r.speed_m_s == hi)
                .map(|r| r.freq_hz)
                .unwrap_or(0.0);
            format!("leading wheelset hunting (limit cycle, {f:.2} Hz)")
        }
        None => String::new(),
    };
    NonlinearCritical {
        adapter_mu_static: pair.0,
        adapter_mu_kinetic: pair.1,
        critical_speed_m_s: found.hunting,
        highest_stable_m_s: found.stable,
        mode_label,
        speeds_tried: found.speeds_tried,
        simulations: found.runs.len(),
        runs: found.runs,
        wall_time_s: start.elapsed().as_secs_f64(),
    }
}

/// Result of the ramp-down procedure.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RampDown {
    pub adapter_mu_static: f64,
    pub adapter_mu_kinetic: f64,
    pub start_speed_m_s: f64,
    pub final_speed_m_s: f64,
    pub deceleration_m_s2: f64,
    /// speed at which the leading wheelset's oscillation last exceeded the hunting amplitude (m/s); None if it
    /// never hunted, or hunted to the end
    pub critical_speed_m_s: Option<f64>,
    pub hunted_to_the_end: bool,
    pub wall_time_s: f64,
    pub steps: usize,
    pub error: Option<String>,
}

/// Ramp-down from `v_start` to `v_end` at the scenario's deceleration (the irregularity at the start excites
/// hunting). The oscillation amplitude is followed over windows of 20 m.
pub fn ramp_down(
    sc: &Scenario,
    pair: (f64, f64),
    v_start: f64,
    v_end: f64,
    table: &ContactTable,
    opts: &Options,
) -> (RampDown, History) {
    let dec = sc.stability.ramp_deceleration;
    let ramp = Ramp {
        deceleration: dec,
        final_speed: v_end,
    };
    let res = run_variant_at(
        sc,
        pair,
        v_start,
        Some(ramp),
        table,
        f64::INFINITY,
        opts,
        None,
    );
    let (hist, summary, error) = outcome(res);
    let error = error.map(|e| e.to_string());
    let (s, t, y, v) = (
        hist.column("s_m").unwrap_or_default(),
        hist.column("t_s").unwrap_or_default(),
        hist.column("wheelset_1_y_m").unwrap_or_default(),
        hist.column("speed_m_s").unwrap_or_default(),
    );
    // after the irregularity: windows of 20 m; the last one above the amplitude
    let w = 20.0;
    let s0 = sc
        .irregularities
        .sinusoids
        .iter()
        .map(|x| x.start + x.wavelength * x.cycles)
        .fold(0.0f64, f64::max);
    let (mut last_hunting, mut any) = (None, false);
    let mut a = s0;
    let end = s.last().copied().unwrap_or(0.0);
    let mut hunted_to_end = false;
    while a + w <= end {
        let (amp, _) = window_stats(&s, &t, &y, a, a + w);
        let hunting = amp >= sc.stability.hunting_amplitude;
        if hunting {
            any = true;
            let i = s.iter().position(|&x| x >= a + w).unwrap_or(s.len() - 1);
            last_hunting = Some(v[i.min(v.len() - 1)]);
        }
        hunted_to_end = hunting;
        a += w;
    }
    let crit = if any && !hunted_to_end {
        last_hunting
    } else {
        None
    };
    (
        RampDown {
            adapter_mu_static: pair.0,
            adapter_mu_kinetic: pair.1,
            start_speed_m_s: v_start,
            final_speed_m_s: v_end,
            deceleration_m_s2: dec,
            critical_speed_m_s: crit,
            hunted_to_the_end: hunted_to_end,
            wall_time_s: summary.wall_time_s,
            steps: summary.steps,
            error,
        },
        hist,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn fake(v: f64, hunting: bool) -> HuntRun {
        HuntRun {
            speed_m_s: v,
            hunting,
            amplitude_end_mm: 0.0,
            amplitude_before_mm: 0.0,
            freq_hz: 0.0,
            wall_time_s: 0.0,
            steps: 0,
            error: None,
        }
    }

    /// The search with each round's next one run ahead of its outcome gives the runs and the bracket of the rounds
    /// one after the other: with 1, 2 and 4 threads, for hunting that sets in at a speed (between grid points, at
    /// one, at a section point, below the grid, above it) and for hunting that is not monotonic in the speed (a
    /// stable band inside the bracket, a hunting grid point below a stable one). The runs take a time that depends
    /// on the speed, so that they end in another order than they start.
    #[test]
    fn lookahead_search_equals_the_rounds_one_after_the_other() {
        let grid: Vec<f64> = (0..10).map(|i| 16.0 + 2.0 * i as f64).collect();
        type Hunts = Box<dyn Fn(f64) -> bool + Sync>;
        let patterns: Vec<(&str, Hunts)> = vec![
            ("from 30.4", Box::new(|v| v >= 30.4)),
            ("from 21.05", Box::new(|v| v >= 21.05)),
            ("from 30", Box::new(|v| v >= 30.0)),
            ("from a section point", Box::new(|v| v >= 28.0 + 2.0 / 3.0)),
            ("everywhere", Box::new(|_| true)),
            ("nowhere", Box::new(|_| false)),
            (
                "a stable band",
                Box::new(|v| v >= 28.3 && !(29.0..29.5).contains(&v)),
            ),
            ("a hunting grid point", Box::new(|v| v == 22.0 || v >= 31.0)),
            (
                "stable above the first round's low point",
                Box::new(|v| (30.5..31.0).contains(&v) || v >= 31.6),
            ),
        ];
        for (name, hunts) in &patterns {
            let run = |v: f64| {
                // hunting runs are the long ones, as in the wagon's searches
                let us = if hunts(v) { 400 } else { 50 } + (v * 37.0) as u64 % 200;
                std::thread::sleep(std::time::Duration::from_micros(us));
                fake(v, hunts(v))
            };
            let summary = |s: &Searched| {
                (
                    s.runs
                        .iter()
                        .map(|r| (r.speed_m_s, r.hunting))
                        .collect::<Vec<_>>(),
                    s.speeds_tried.clone(),
                    s.hunting,
                    s.stable,
                )
            };
            let one_after_the_other = summary(&search(&grid, 0.25, &run, None, false));
            for threads in [1, 2, 4] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let ahead = pool.install(|| summary(&search(&grid, 0.25, &run, None, true)));
                assert_eq!(ahead, one_after_the_other, "{name}, {threads} threads");
            }
            // the bracket itself: a hunting speed over a stable one, within the tolerance
            let (_, _, hi, lo) = one_after_the_other;
            if let (Some(hi), Some(lo)) = (hi, lo) {
                assert!(
                    hunts(hi) && !hunts(lo) && hi - lo <= 0.25,
                    "{name}: ({lo}, {hi})"
                );
            }
        }
    }

    /// The lowest hunting speed of the grid and every speed below it are returned, in order, and nothing else,
    /// whatever the thread count and timing. A grid that hunts at 3 and from 10 on (not monotonic) gives 3, as the
    /// whole grid would.
    #[test]
    fn grid_stops_above_its_first_hunting_speed() {
        let speeds: Vec<f64> = (0..20).map(|i| i as f64).collect();
        for hunts in [
            (|v: f64| v >= 7.5) as fn(f64) -> bool,
            |v: f64| v == 3.0 || v >= 10.0,
            |_| false,
            |_| true,
        ] {
            let calls = AtomicUsize::new(0);
            let (runs, started) = grid_up_to_first_hunting(&speeds, &|v| {
                calls.fetch_add(1, Ordering::SeqCst);
                fake(v, hunts(v))
            });
            let whole: Vec<HuntRun> = speeds.iter().map(|&v| fake(v, hunts(v))).collect();
            let first = |r: &[HuntRun]| r.iter().position(|r| r.hunting).map(|k| r[k].speed_m_s);
            assert_eq!(first(&runs), first(&whole));
            let k = whole
                .iter()
                .position(|r| r.hunting)
                .unwrap_or(speeds.len() - 1);
            // every speed up to the first hunting one, in order
            for (i, r) in runs.iter().take(k + 1).enumerate() {
                assert_eq!(r.speed_m_s, speeds[i]);
            }
            assert!(runs.windows(2).all(|w| w[0].speed_m_s < w[1].speed_m_s));
            assert_eq!(runs.len(), k + 1);
            // every run started is counted (how many above k depends on timing)
            let n = calls.load(Ordering::SeqCst);
            assert_eq!(n, started);
            assert!(n > k);
        }
    }
}
