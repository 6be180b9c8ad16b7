//! The nonlinear critical speed by simulation, as the paper does it (section 4.4): the wagon runs over the
//! scenario's track (the sinusoidal alignment irregularity of the paper's Fig. 21, then perfect track) at a speed;
//! if the leading wheelset's lateral oscillation at the end of the run has not decayed (a limit cycle: hunting),
//! the speed is unstable. Speeds of a grid run in parallel (rayon); the lowest hunting speed of the grid and the
//! stable one below it are then refined by parallel section search (with k workers, k interior points per round,
//! the bracket shrinks k + 1 times) to the scenario's tolerance.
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
    // the speeds up to the first hunting one; those above it that were not started leave the progress bar
    let up_to_first_hunting = |speeds: &[f64]| {
        let (rs, started) = grid_up_to_first_hunting(speeds, &run_one);
        if let Some(p) = progress {
            p.set_length(
                p.length()
                    .unwrap_or(0)
                    .saturating_sub((speeds.len() - started) as u64),
            );
        }
        rs
    };
    let mut runs = up_to_first_hunting(&grid);
    let mut out = NonlinearCritical {
        adapter_mu_static: pair.0,
        adapter_mu_kinetic: pair.1,
        critical_speed_m_s: None,
        highest_stable_m_s: None,
        mode_label: String::new(),
        speeds_tried: runs.iter().map(|r| r.speed_m_s).collect(),
        runs: Vec::new(),
        simulations: 0,
        wall_time_s: 0.0,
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
            let workers = SECTION_POINTS;
            while hi - l > st.tolerance {
                let pts: Vec<f64> = (1..=workers)
                    .map(|i| l + (hi - l) * i as f64 / (workers + 1) as f64)
                    .collect();
                // a tolerance below the floats' spacing: the bracket cannot shrink further
                if pts.iter().any(|&v| v <= l || v >= hi) {
                    break;
                }
                if let Some(p) = progress {
                    p.inc_length(pts.len() as u64);
                }
                // as the grid: the points above the first hunting one do not move the bracket
                let rs = up_to_first_hunting(&pts);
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
        out.critical_speed_m_s = Some(hi);
        out.highest_stable_m_s = lo;
        let f = runs
            .iter()
            .find(|r| r.speed_m_s == hi)
            .map(|r| r.freq_hz)
            .unwrap_or(0.0);
        out.mode_label = format!("leading wheelset hunting (limit cycle, {f:.2} Hz)");
    }
    out.simulations = runs.len();
    out.runs = runs;
    out.wall_time_s = start.elapsed().as_secs_f64();
    out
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
