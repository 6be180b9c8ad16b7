//! The nonlinear critical speed by simulation, as the paper does it (section 4.4): the wagon runs over the
//! scenario's track (the sinusoidal alignment irregularity of the paper's Fig. 21, then perfect track) at a speed;
//! if the leading wheelset's lateral oscillation at the end of the run has not decayed (a limit cycle: hunting),
//! the speed is unstable. Speeds of a grid run in parallel (rayon); the lowest hunting speed of the grid and the
//! stable one below it are then refined by parallel section search (2 interior points per round, the bracket
//! shrinks 3 times) to the scenario's tolerance. The runs are taken ahead of their outcomes, each run not yet
//! known guessed to hunt (`plan`, `search_ahead`); the result is that of the rounds one after the other.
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
    /// Where the run was stopped (track position of its last sample, m) because its verdict was certain: hunting
    /// ([`hunting_certain`]; the verdict of the whole run, which the rest could not change). `amplitude_end_mm` is
    /// then the amplitude of the part of the last window run, a lower bound of the whole window's,
    /// `amplitude_before_mm` the window before's (the larger of the two ends the run can have), and `freq_hz` is
    /// that of the last two cycles run (the last window was not run whole, and the window before may hold the
    /// onset of the limit cycle, at another frequency). None: run to its end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verdict_at_m: Option<f64>,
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
    (
        0.5 * (hi - lo),
        crossing_frequency(&upward_crossings(&idx, t, y), usize::MAX),
    )
}

/// The times at which `y` crosses its mean over the samples `idx` upwards, interpolated linearly.
fn upward_crossings(idx: &[usize], t: &[f64], y: &[f64]) -> Vec<f64> {
    let mean = idx.iter().map(|&i| y[i]).sum::<f64>() / idx.len() as f64;
    let mut crossings = Vec::new();
    for w in idx.windows(2) {
        let (y0, y1) = (y[w[0]] - mean, y[w[1]] - mean);
        if y0 < 0.0 && y1 >= 0.0 {
            crossings.push(t[w[0]] + (t[w[1]] - t[w[0]]) * (-y0 / (y1 - y0)));
        }
    }
    crossings
}

/// The frequency (Hz) of the last `cycles` cycles between upward `crossings` (over all of them where there are
/// fewer), 0 with fewer than two crossings.
fn crossing_frequency(crossings: &[f64], cycles: usize) -> f64 {
    let last = &crossings[crossings.len().saturating_sub(cycles.saturating_add(1))..];
    if last.len() >= 2 {
        (last.len() - 1) as f64 / (last[last.len() - 1] - last[0])
    } else {
        0.0
    }
}

/// The frequency of the last `cycles` cycles of `y` (Hz) among the samples from `s >= a` on: from its upward
/// crossings of its mean over those samples; over all of them where there are fewer, 0 where there are fewer than
/// two.
fn last_cycles_frequency(s: &[f64], t: &[f64], y: &[f64], a: f64, cycles: usize) -> f64 {
    let idx: Vec<usize> = (0..s.len()).filter(|&i| s[i] >= a).collect();
    if idx.len() < 2 {
        return 0.0;
    }
    crossing_frequency(&upward_crossings(&idx, t, y), cycles)
}

/// The last window's amplitude so far and the window before's, of a run whose last sample will be at one of
/// `ends` (track positions, m): the samples of the last window for the larger end (those run so far are in the
/// last window for either end, as long as the run is before both), and the larger of the two windows before.
fn early_windows(s: &[f64], t: &[f64], y: &[f64], w: f64, ends: [f64; 2]) -> (f64, f64) {
    let hi_end = ends[0].max(ends[1]);
    let a_last = window_stats(s, t, y, hi_end - w, hi_end + 1.0).0;
    let a_before = ends
        .map(|e| window_stats(s, t, y, e - 2.0 * w, e - w).0)
        .into_iter()
        .fold(0.0f64, f64::max);
    (a_last, a_before)
}

/// The columns the criterion reads: track position, time and the leading wheelset's lateral displacement.
fn leading_lateral(hist: &History) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    Some((
        hist.column("s_m")?,
        hist.column("t_s")?,
        hist.column("wheelset_1_y_m")?,
    ))
}

/// The criterion on the amplitudes (m) of the last window and the one before: at least the threshold, and not
/// decayed below 80 % of the window before.
fn hunts(sc: &Scenario, a_end: f64, a_before: f64) -> bool {
    a_end >= sc.stability.hunting_amplitude && a_end >= 0.8 * a_before
}

/// Hunting criterion on a run's history: the leading wheelset's amplitude in the last window is above the
/// threshold and has not decayed below 80 % of the window before.
pub fn judge(hist: &History, sc: &Scenario) -> (bool, f64, f64, f64) {
    let Some((s, t, y)) = leading_lateral(hist) else {
        return (false, 0.0, 0.0, 0.0);
    };
    let Some(&end) = s.last() else {
        return (false, 0.0, 0.0, 0.0);
    };
    let w = sc.stability.window;
    let (a_end, f) = window_stats(&s, &t, &y, end - w, end + 1.0);
    let (a_before, _) = window_stats(&s, &t, &y, end - 2.0 * w, end - w);
    (hunts(sc, a_end, a_before), a_end, a_before, f)
}

/// Whether a run is certain to be judged hunting by [`judge`] at its end, from its history `hist` so far and the
/// track positions `ends` of the two samples that can be its last: true once the run is past both ends' window
/// boundaries (`end - window`), before either end, and the part of the last window it has run already has an
/// amplitude of at least the threshold and of 80 % of the window before's, for either end. The amplitude of a
/// window is half its peak-to-peak: over more samples it can only grow, so the whole last window meets the
/// criterion too, and the window before is complete. A run that fails later counts as hunting as well. So the
/// verdict is the whole run's, for the cost of the run up to here: a hunting run in case 4.4 is decided about a
/// cycle after its last window begins (about 255 m of 300 m). A stable verdict is never certain early: the last
/// window's amplitude may still grow. (Not covered: a whole run whose last two output samples are both missing,
/// each left out because its own right-hand side failed where the step's did not, or the last one dropped within
/// 1e-12 s of the end and the one before failed; one missing sample is covered, the two ends are for it.)
pub fn hunting_certain(hist: &History, sc: &Scenario, ends: [f64; 2]) -> bool {
    early_verdict(hist, sc, ends).is_some()
}

/// What [`early_verdict`] found where it is certain.
#[derive(Debug, Clone, Copy)]
struct EarlyVerdict {
    /// the ends it was given (m)
    ends: [f64; 2],
    /// track position of the last sample (m)
    at_m: f64,
    /// amplitude of the last window so far and that of the window before (m, [`early_windows`])
    a_last: f64,
    a_before: f64,
}

/// [`hunting_certain`] with what it found when it is certain.
fn early_verdict(hist: &History, sc: &Scenario, ends: [f64; 2]) -> Option<EarlyVerdict> {
    // before the columns are read: whether the run is where a verdict can be certain
    let is = hist.header.iter().position(|h| h == "s_m")?;
    let now = hist.rows.last()?[is];
    let w = sc.stability.window;
    let (lo_end, hi_end) = (ends[0].min(ends[1]), ends[0].max(ends[1]));
    if !(now >= hi_end - w && now < lo_end) {
        return None;
    }
    let (s, t, y) = leading_lateral(hist)?;
    let (a_last, a_before) = early_windows(&s, &t, &y, w, ends);
    hunts(sc, a_last, a_before).then_some(EarlyVerdict {
        ends,
        at_m: now,
        a_last,
        a_before,
    })
}

/// Simulates `sc` with adapter pair `pair` at `speed` over its distance and judges it; a run is stopped where
/// its verdict is certain ([`hunting_certain`], `verdict_at_m`).
pub fn hunt_run(
    sc: &Scenario,
    pair: (f64, f64),
    speed: f64,
    table: &ContactTable,
    opts: &Options,
) -> HuntRun {
    // what the rule found when it stopped the run
    let decided: std::cell::Cell<Option<EarlyVerdict>> = std::cell::Cell::new(None);
    let rule = |h: &History, ends: [f64; 2]| {
        let verdict = early_verdict(h, sc, ends);
        decided.set(verdict);
        verdict.is_some()
    };
    let res = run_variant_at(
        sc,
        pair,
        speed,
        None,
        table,
        sc.distance,
        opts,
        None,
        Some(&rule),
    );
    let (hist, summary, error) = outcome(res);
    let error = error.map(|e| e.to_string());
    let verdict_at_m = decided.get().map(|v| v.at_m);
    let (hunting, a_end, a_before, f) = match (decided.get(), leading_lateral(&hist)) {
        (Some(v), Some((s, t, y))) => {
            let from = v.ends[0].max(v.ends[1]) - 2.0 * sc.stability.window;
            let f = last_cycles_frequency(&s, &t, &y, from, 2);
            (true, v.a_last, v.a_before, f)
        }
        _ => judge(&hist, sc),
    };
    if crate::interrupt::cancelled() {
        log::debug!(
            "{} {}/{} at {speed:.3} m/s: stopped, it no longer decides the search",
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
        verdict_at_m,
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

/// The interior points of a section-search round in the bracket (`lo`, `hi`), ascending; None when the floats'
/// spacing leaves no distinct points strictly inside it (a tolerance below that spacing).
fn section_points(lo: f64, hi: f64) -> Option<Vec<f64>> {
    let n = SECTION_POINTS;
    let pts: Vec<f64> = (1..=n)
        .map(|i| lo + (hi - lo) * i as f64 / (n + 1) as f64)
        .collect();
    let inside = lo < pts[0] && pts.windows(2).all(|w| w[0] < w[1]) && pts[n - 1] < hi;
    inside.then_some(pts)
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

/// The runs of the search in the order it needs them, as far as the outcomes `known` decide it, and beyond that on
/// the guess that each run not yet known hunts, the outcome a search waits longest for (a hunting run goes flange
/// to flange to its end). The grid is walked up to its first hunting speed; its lowest speed not yet known is
/// guessed to hunt, and the section rounds in the bracket below it are listed with the grid speeds above it:
/// before them with `rounds_first`, else after them. A round's lowest point not yet known is guessed likewise: the
/// next round in the bracket below it, and after the rounds its other point (the deepest round's first), which is
/// needed only if the guess is wrong. Before, the other point came first: in case 4.4 a core then ran 31.33 m/s
/// (1.5 s, not needed) while 30.44 m/s, the search's last hunting run, waited. Every speed on the search's true
/// path is in the list once the outcomes before it are known, so a run not in the list cannot decide the search.
fn plan(
    grid: &[f64],
    tolerance: f64,
    known: &impl Fn(f64) -> Option<bool>,
    rounds_first: bool,
) -> Vec<f64> {
    let mut out = Vec::new();
    // the section rounds in (lo, hi), their outcomes known or guessed
    let rounds = |out: &mut Vec<f64>, mut lo: f64, mut hi: f64| {
        // the other points of rounds whose low point is guessed to hunt: needed only if that one is stable, so
        // after the rounds below it, the deepest round's first
        let mut others = Vec::new();
        while hi - lo > tolerance {
            let Some(pts) = section_points(lo, hi) else {
                break;
            };
            out.push(pts[0]);
            match known(pts[0]) {
                Some(true) => hi = pts[0],
                // the other point is needed if the low one is stable; the guess is that it hunts
                None => {
                    others.push(pts[1]);
                    hi = pts[0];
                }
                Some(false) => {
                    out.push(pts[1]);
                    match known(pts[1]) {
                        Some(false) => lo = pts[1],
                        Some(true) | None => {
                            lo = pts[0];
                            hi = pts[1];
                        }
                    }
                }
            }
        }
        out.extend(others.iter().rev());
    };
    for (i, &g) in grid.iter().enumerate() {
        out.push(g);
        match known(g) {
            Some(false) => continue,
            Some(true) => {
                if i > 0 {
                    rounds(&mut out, grid[i - 1], g);
                }
                return out;
            }
            None => {
                // guessed to hunt: the rounds below it and the grid above it, in the order asked for
                let mut below = Vec::new();
                if i > 0 {
                    rounds(&mut below, grid[i - 1], g);
                }
                let mut above = Vec::new();
                for &h in &grid[i + 1..] {
                    above.push(h);
                    if known(h) == Some(true) {
                        break;
                    }
                }
                if rounds_first {
                    out.extend(below);
                    out.extend(above);
                } else {
                    out.extend(above);
                    out.extend(below);
                }
                return out;
            }
        }
    }
    out
}

/// The searches of [`nonlinear_critical_speed`] run ahead of their outcomes, several at once (the friction pairs
/// of a case) on the threads of the pool: workers (as many as the pool has threads) take the first speed of a
/// search's [`plan`] not taken, and a run that drops out of its plan as outcomes come in is stopped at its next
/// step ([`crate::interrupt::run_cancellable`]) and forgotten; `started[k]` is called as a run of search k starts.
/// A free worker serves the search with the most work left (ties: the first search): its plan's runs not yet known
/// (running or not), each counted as long as its hunting runs so far, or before it has one as long as the longest
/// of the other searches'. By the plan's own guess every such run hunts, so the search with the long hunting runs
/// ahead starts them first. Counting the runs alone, without their durations, served case 4.4's softer pair's
/// four short runs before the other pair's last two long ones (6.67-6.96 s against 5.95-6.04 s). Before, each
/// search kept the threads it had started on: in case 4.4 the softer pair's short runs (0.2-0.5 s) held a core
/// while the other pair's hunting runs (2.1-2.2 s) waited for it. Within a search, its grid's lowest running
/// speed puts the rounds below it before the grid speeds above it once it has run longer than twice the median
/// stable run of that search so far: hunting runs go to their end and are the long ones, while a grid of stable
/// runs keeps the cores on its own speeds (with the rounds always first, a search in which nothing hunts took
/// 1.55-1.65 times as long). The order decides only which runs go first, never a result. A worker that finds
/// nothing to take leaves (its thread goes back to the pool); one that takes a speed while more are waiting calls
/// another in. When every speed of a plan is known, the plan is its search's true path, and the runs are read
/// from it as the search one round after the other reads them: the same runs and the same result on any number of
/// threads, alone or with other searches.
fn search_ahead(searches: &[SearchSpec<'_>], started: &[&(dyn Fn() + Sync)]) -> Vec<Vec<HuntRun>> {
    use std::collections::HashMap;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, Mutex};
    #[derive(Default)]
    struct One {
        done: HashMap<u64, HuntRun>,
        /// the runs going: their stop flags and when they started
        going: HashMap<u64, (Arc<AtomicBool>, std::time::Instant)>,
        /// how long the stable and the hunting runs done took (s)
        stable_s: Vec<f64>,
        hunting_s: Vec<f64>,
    }
    #[derive(Default)]
    struct State {
        searches: Vec<One>,
        workers: usize,
    }
    fn locked<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
        m.lock().unwrap_or_else(|e| e.into_inner())
    }
    let state = Mutex::new(State {
        searches: searches.iter().map(|_| One::default()).collect(),
        workers: 0,
    });
    let max_workers = rayon::current_num_threads().max(1);
    let plan_of = |k: usize, st: &One| {
        let grid = searches[k].grid;
        // the grid's lowest speed not yet known has gone longer than twice the median stable run: likely hunting
        let lowest = grid.iter().find(|g| !st.done.contains_key(&g.to_bits()));
        let rounds_first = match lowest.and_then(|g| st.going.get(&g.to_bits())) {
            Some((_, t0)) if !st.stable_s.is_empty() => {
                let mut d = st.stable_s.clone();
                d.sort_by(f64::total_cmp);
                t0.elapsed().as_secs_f64() > 2.0 * d[d.len() / 2]
            }
            _ => false,
        };
        plan(
            grid,
            searches[k].tolerance,
            &|v: f64| st.done.get(&v.to_bits()).map(|r| r.hunting),
            rounds_first,
        )
    };
    /// The median of durations (s), None for none.
    fn median(d: &[f64]) -> Option<f64> {
        let mut d = d.to_vec();
        d.sort_by(f64::total_cmp);
        d.get(d.len() / 2).copied()
    }
    /// The next run to take: (search, speed) of the search with the most work left among those with a free run,
    /// and whether a free run is left after it. A search's work left: the runs of its plan not known (running or
    /// not), each as long as its hunting runs so far (the median), or, before one has hunted, as the longest of
    /// the other searches' (none known: all alike).
    fn choose(
        st: &State,
        plan_of: &impl Fn(usize, &One) -> Vec<f64>,
    ) -> (Option<(usize, f64)>, bool) {
        let hunt: Vec<Option<f64>> = st.searches.iter().map(|o| median(&o.hunting_s)).collect();
        let longest = hunt.iter().flatten().copied().fold(1.0f64, f64::max);
        let mut best: Option<(usize, f64, f64)> = None;
        let mut free_runs = 0;
        for (k, one) in st.searches.iter().enumerate() {
            let plan = plan_of(k, one);
            let unknown = plan.iter().filter(|v| !one.done.contains_key(&v.to_bits()));
            let left = unknown.clone().count() as f64 * hunt[k].unwrap_or(longest);
            let mut free = unknown.filter(|v| !one.going.contains_key(&v.to_bits()));
            if let Some(&v) = free.next() {
                free_runs += 1 + free.count();
                if best.is_none_or(|(_, l, _)| left > l) {
                    best = Some((k, left, v));
                }
            }
        }
        (best.map(|(k, _, v)| (k, v)), free_runs > 1)
    }
    fn worker<'s>(
        s: &rayon::Scope<'s>,
        state: &'s Mutex<State>,
        searches: &'s [SearchSpec<'s>],
        started: &'s [&'s (dyn Fn() + Sync)],
        plan_of: &'s (impl Fn(usize, &One) -> Vec<f64> + Sync),
        max_workers: usize,
    ) {
        loop {
            let (k, v, flag) = {
                let mut st = locked(state);
                let (next, more) = choose(&st, plan_of);
                let Some((k, v)) = next else {
                    st.workers -= 1;
                    return;
                };
                let flag = Arc::new(AtomicBool::new(false));
                st.searches[k]
                    .going
                    .insert(v.to_bits(), (Arc::clone(&flag), std::time::Instant::now()));
                if more && st.workers < max_workers {
                    st.workers += 1;
                    s.spawn(move |s| worker(s, state, searches, started, plan_of, max_workers));
                }
                (k, v, flag)
            };
            (started[k])();
            log::debug!("search {k}: {v:.3} m/s starts");
            let r = crate::interrupt::run_cancellable(&flag, || (searches[k].run)(v));
            log::debug!(
                "search {k}: {v:.3} m/s ends ({}{})",
                if r.hunting { "hunting" } else { "stable" },
                if flag.load(Ordering::SeqCst) {
                    ", stopped"
                } else {
                    ""
                }
            );
            let mut st = locked(state);
            let one = &mut st.searches[k];
            let took = one
                .going
                .remove(&v.to_bits())
                .map_or(0.0, |(_, t0)| t0.elapsed().as_secs_f64());
            // a run stopped because it left the plan is forgotten: its verdict is that of a part of the run (the
            // speed cannot come back into the plan, its bracket being decided against it, but if it did it would
            // run again)
            if !flag.load(Ordering::SeqCst) {
                if r.hunting {
                    one.hunting_s.push(took);
                } else {
                    one.stable_s.push(took);
                }
                one.done.insert(v.to_bits(), r);
            }
            let plan = plan_of(k, one);
            for (key, (f, _)) in &one.going {
                if !plan.iter().any(|p| p.to_bits() == *key) {
                    f.store(true, Ordering::SeqCst);
                }
            }
        }
    }
    rayon::scope(|s| {
        locked(&state).workers = 1;
        worker(s, &state, searches, started, &plan_of, max_workers);
    });
    let st = state.into_inner().unwrap_or_else(|e| e.into_inner());
    // every speed of each plan is known now: the plan is the search's true path; its runs in the order the search
    // one round after the other records them (a round's points up to its first hunting one)
    st.searches
        .iter()
        .enumerate()
        .map(|(k, one)| {
            plan_of(k, one)
                .iter()
                .map(|v| {
                    one.done
                        .get(&v.to_bits())
                        .cloned()
                        .expect("a known speed of the plan")
                })
                .collect()
        })
        .collect()
}

/// What a search found: its runs in the order they decide it, the speeds tried, and the final bracket (the lowest
/// hunting speed and the highest stable one below it; None where the grid has none).
struct Searched {
    runs: Vec<HuntRun>,
    speeds_tried: Vec<f64>,
    hunting: Option<f64>,
    stable: Option<f64>,
}

/// One search of [`searches`]: its grid, tolerance and runs (the progress bar counts them as they start and `run`
/// as they end).
struct SearchSpec<'a> {
    grid: &'a [f64],
    tolerance: f64,
    run: &'a (dyn Fn(f64) -> HuntRun + Sync),
    progress: Option<&'a indicatif::ProgressBar>,
}

/// The searches of [`nonlinear_critical_speeds`]: each the grid up to its first hunting speed, then section-search
/// rounds on the bracket to its tolerance, one after the other. With `lookahead`, the runs of all of them are
/// taken ahead of their outcomes on the pool's threads ([`search_ahead`]); the runs and the results are the same
/// either way.
fn searches(specs: &[SearchSpec<'_>], lookahead: bool) -> Vec<Searched> {
    if !lookahead {
        return specs
            .iter()
            .map(|sp| search_in_rounds(sp.grid, sp.tolerance, &|v| (sp.run)(v), sp.progress))
            .collect();
    }
    // the runs ahead of their outcomes; a bar grows when more runs start than it has room for (every run
    // started, also one stopped on the way, ends and counts)
    let counts: Vec<std::sync::atomic::AtomicU64> = specs
        .iter()
        .map(|_| std::sync::atomic::AtomicU64::new(0))
        .collect();
    let started: Vec<Box<dyn Fn() + Sync + '_>> = specs
        .iter()
        .zip(&counts)
        .map(|(sp, count)| {
            let room = sp.progress.and_then(|p| p.length()).unwrap_or(0);
            Box::new(move || {
                let n = count.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                if let Some(p) = sp.progress {
                    if n > room {
                        p.inc_length(1);
                    }
                }
            }) as Box<dyn Fn() + Sync + '_>
        })
        .collect();
    let started: Vec<&(dyn Fn() + Sync)> = started.iter().map(|f| &**f).collect();
    let all_runs = search_ahead(specs, &started);
    specs
        .iter()
        .zip(all_runs)
        .map(|(sp, runs)| {
            if let Some(p) = sp.progress {
                p.set_length(p.position());
            }
            // the search one round after the other, reading the runs instead of running them: the same
            // bookkeeping. A speed it starts that does not decide it (a grid speed above the first hunting one,
            // or a round's point above a hunting one, taken before that one ended) reads as not run, and is left
            // out as it would be; the assertion below checks that no such placeholder is kept
            let by_speed: std::collections::HashMap<u64, &HuntRun> =
                runs.iter().map(|r| (r.speed_m_s.to_bits(), r)).collect();
            let read = |v: f64| match by_speed.get(&v.to_bits()) {
                Some(r) => (*r).clone(),
                None => HuntRun {
                    speed_m_s: v,
                    hunting: false,
                    amplitude_end_mm: f64::NAN,
                    amplitude_before_mm: f64::NAN,
                    freq_hz: f64::NAN,
                    wall_time_s: 0.0,
                    steps: 0,
                    error: Some("not run: it does not decide the search".into()),
                    verdict_at_m: None,
                },
            };
            let out = search_in_rounds(sp.grid, sp.tolerance, &read, None);
            assert!(
                out.runs.len() == runs.len()
                    && out
                        .runs
                        .iter()
                        .zip(&runs)
                        .all(|(a, b)| a.speed_m_s == b.speed_m_s),
                "the search's runs are those run ahead"
            );
            out
        })
        .collect()
}

/// One search of [`searches`].
#[cfg(test)]
fn search(
    grid: &[f64],
    tolerance: f64,
    run: &(impl Fn(f64) -> HuntRun + Sync),
    progress: Option<&indicatif::ProgressBar>,
    lookahead: bool,
) -> Searched {
    let spec = SearchSpec {
        grid,
        tolerance,
        run,
        progress,
    };
    searches(&[spec], lookahead)
        .pop()
        .expect("one search, one result")
}

/// The search one round after the other (see [`search`]).
fn search_in_rounds(
    grid: &[f64],
    tolerance: f64,
    run: &(impl Fn(f64) -> HuntRun + Sync),
    progress: Option<&indicatif::ProgressBar>,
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
            while hi - l > tolerance {
                // a tolerance below the floats' spacing: the bracket cannot shrink further
                let Some(pts) = section_points(l, hi) else {
                    break;
                };
                // as the grid: the points above the first hunting one do not move the bracket
                if let Some(p) = progress {
                    p.inc_length(pts.len() as u64);
                }
                let (rs, started) = grid_up_to_first_hunting(&pts, run);
                if let Some(p) = progress {
                    p.set_length(
                        p.length()
                            .unwrap_or(0)
                            .saturating_sub((pts.len() - started) as u64),
                    );
                }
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
    nonlinear_critical_speeds(sc, &[pair], table, opts, &[progress])
        .pop()
        .expect("one pair, one result")
}

/// The nonlinear critical speeds of `sc` for the friction `pairs` over the scenario's `[stability]` grid, their
/// searches at the same time on the pool's threads ([`search_ahead`]); each pair's result is the one it has alone.
/// `progress`: a bar per pair (or none), as long as `pairs`.
pub fn nonlinear_critical_speeds(
    sc: &Scenario,
    pairs: &[(f64, f64)],
    table: &ContactTable,
    opts: &Options,
    progress: &[Option<&indicatif::ProgressBar>],
) -> Vec<NonlinearCritical> {
    assert_eq!(
        pairs.len(),
        progress.len(),
        "a progress bar (or none) per pair"
    );
    let start = std::time::Instant::now();
    let st = sc.stability;
    let grid = super::speed_grid(st.v_min, st.v_max, st.v_step);
    // when each pair's last run ended (s from the start)
    let ended: Vec<std::sync::Mutex<f64>> =
        pairs.iter().map(|_| std::sync::Mutex::new(0.0)).collect();
    let run_one = |k: usize, v: f64| {
        let r = hunt_run(sc, pairs[k], v, table, opts);
        if let Some(p) = progress[k] {
            p.inc(1);
        }
        let mut e = ended[k].lock().unwrap_or_else(|e| e.into_inner());
        *e = e.max(start.elapsed().as_secs_f64());
        r
    };
    let runs: Vec<Box<dyn Fn(f64) -> HuntRun + Sync + '_>> = (0..pairs.len())
        .map(|k| Box::new(move |v: f64| run_one(k, v)) as Box<dyn Fn(f64) -> HuntRun + Sync + '_>)
        .collect();
    let specs: Vec<SearchSpec<'_>> = runs
        .iter()
        .zip(progress)
        .map(|(run, &p)| SearchSpec {
            grid: &grid,
            tolerance: st.tolerance,
            run: &**run,
            progress: p,
        })
        .collect();
    let found = searches(&specs, true);
    pairs
        .iter()
        .zip(found)
        .zip(&ended)
        .map(|((&pair, found), ended)| {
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
                wall_time_s: *ended.lock().unwrap_or_else(|e| e.into_inner()),
            }
        })
        .collect()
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

    /// The frequency of the last cycles: exact on a sinusoid sampled as a run's history (the crossings are
    /// interpolated linearly, so to the sampling's second order), that of the last cycles where the frequency
    /// changes, and 0 with fewer than two upward crossings.
    #[test]
    fn last_cycles_frequency_reads_the_latest_cycles() {
        let v = 30.0;
        let s: Vec<f64> = (0..=1200).map(|k| 0.25 * k as f64).collect();
        let t: Vec<f64> = s.iter().map(|s| s / v).collect();
        // 3 Hz up to 200 m, 4 Hz after (phase continuous)
        let phase = |t: f64| {
            let t0 = 200.0 / v;
            2.0 * std::f64::consts::PI
                * if t < t0 {
                    3.0 * t
                } else {
                    3.0 * t0 + 4.0 * (t - t0)
                }
        };
        let y: Vec<f64> = t.iter().map(|&t| 6e-3 * phase(t).sin()).collect();
        let f = last_cycles_frequency(&s, &t, &y, 150.0, 2);
        assert!((f - 4.0).abs() < 2e-3, "{f}");
        let f_old = last_cycles_frequency(&s[..700], &t[..700], &y[..700], 0.0, 2);
        assert!((f_old - 3.0).abs() < 2e-3, "{f_old}");
        assert_eq!(last_cycles_frequency(&s, &t, &y, 299.0, 2), 0.0);
    }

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
            verdict_at_m: None,
        }
    }

    /// The search with each round's next one run ahead of its outcome gives the runs and the bracket of the rounds
    /// one after the other, alone and with the other searches in one scheduler: with 1, 2 and 4 threads, for hunting that sets in at a speed (between grid points, at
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
        let runs_started = AtomicUsize::new(0);
        let runs_stopped = AtomicUsize::new(0);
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
        for (name, hunts) in &patterns {
            let run = |v: f64| {
                // hunting runs are the long ones, as in the wagon's searches; a run looks at its stop flag as it
                // goes, and one stopped on the way ends at once with the wrong verdict, which must not be read
                let us = if hunts(v) { 400 } else { 50 } + (v * 37.0) as u64 % 200;
                runs_started.fetch_add(1, Ordering::SeqCst);
                for _ in 0..us / 10 {
                    if crate::interrupt::cancelled() {
                        runs_stopped.fetch_add(1, Ordering::SeqCst);
                        return fake(v, !hunts(v));
                    }
                    std::thread::sleep(std::time::Duration::from_micros(10));
                }
                fake(v, hunts(v))
            };
            // the tolerance of case 4.4, and none at all (rounds until the floats' spacing ends them)
            for tol in [0.25, 0.0] {
                let one_after_the_other = summary(&search(&grid, tol, &run, None, false));
                for threads in [1, 2, 4] {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap();
                    let ahead = pool.install(|| summary(&search(&grid, tol, &run, None, true)));
                    assert_eq!(
                        ahead, one_after_the_other,
                        "{name}, tolerance {tol}, {threads} threads"
                    );
                    // as the wagon's searches are called: several at once in one pool
                    let nested: Vec<_> = pool.install(|| {
                        use rayon::prelude::*;
                        (0..3)
                            .into_par_iter()
                            .map(|_| summary(&search(&grid, tol, &run, None, true)))
                            .collect()
                    });
                    assert!(
                        nested.iter().all(|n| *n == one_after_the_other),
                        "{name}, nested"
                    );
                }
                // the bracket itself: a hunting speed over a stable one, within the tolerance
                let (speeds, _, hi, lo) = one_after_the_other;
                if let (Some(hi), Some(lo)) = (hi, lo) {
                    assert!(
                        hunts(hi) && !hunts(lo) && hi - lo <= tol.max(1e-12),
                        "{name}: ({lo}, {hi})"
                    );
                }
                // no speed twice
                let mut seen: Vec<u64> = speeds.iter().map(|(v, _)| v.to_bits()).collect();
                seen.sort_unstable();
                assert!(
                    seen.windows(2).all(|w| w[0] != w[1]),
                    "{name}: a speed run twice"
                );
            }
        }
        // all the patterns' searches at once in one scheduler, as the friction pairs of a case run: each gives what
        // it gives alone
        let runs: Vec<Box<dyn Fn(f64) -> HuntRun + Sync + '_>> = patterns
            .iter()
            .map(|(_, hunts)| {
                Box::new(move |v: f64| {
                    let us = if hunts(v) { 400 } else { 50 } + (v * 37.0) as u64 % 200;
                    std::thread::sleep(std::time::Duration::from_micros(us));
                    fake(v, hunts(v))
                }) as Box<dyn Fn(f64) -> HuntRun + Sync + '_>
            })
            .collect();
        for tol in [0.25, 0.0] {
            let specs: Vec<SearchSpec<'_>> = runs
                .iter()
                .map(|run| SearchSpec {
                    grid: &grid,
                    tolerance: tol,
                    run: &**run,
                    progress: None,
                })
                .collect();
            let alone: Vec<_> = specs
                .iter()
                .map(|sp| summary(&search_in_rounds(sp.grid, tol, &|v| (sp.run)(v), None)))
                .collect();
            for threads in [1, 2, 4] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let together: Vec<_> = pool
                    .install(|| searches(&specs, true))
                    .iter()
                    .map(summary)
                    .collect();
                for ((name, _), (a, b)) in patterns.iter().zip(alone.iter().zip(&together)) {
                    assert_eq!(
                        a, b,
                        "{name} among the others, tolerance {tol}, {threads} threads"
                    );
                }
            }
        }
        // the runs were taken ahead of their outcomes: some of them were stopped on the way
        let (started, stopped) = (runs_started.into_inner(), runs_stopped.into_inner());
        assert!(
            stopped > 0 && stopped < started,
            "{stopped} of {started} runs stopped"
        );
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
