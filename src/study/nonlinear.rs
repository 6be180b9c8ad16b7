//! The nonlinear critical speed of a case by simulation, for each of its adapter friction pairs (and optionally the
//! ramp-down procedure), with its report `critical_speed.json`.

use super::{create_dir, write_json, write_text, StudyError};
use crate::integrate::Options;
use crate::scenario::{Scenario, StabilitySettings};
use crate::stability::nonlinear::{self, NonlinearCritical, RampDown};
use std::path::Path;

/// One friction pair's result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PairResult {
    #[serde(flatten)]
    pub critical: NonlinearCritical,
    /// the ramp-down procedure's result, when asked for
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ramp_down: Option<RampDown>,
}

/// `critical_speed.json` of the nonlinear method: the first pair's result at the top level (as for a case with one
/// pair), and with several pairs all of them and the reduction of the critical speed from the first to the last.
#[derive(Debug, Clone, serde::Serialize)]
pub struct NonlinearReport {
    #[serde(flatten)]
    pub first: PairResult,
    pub case: String,
    pub method: &'static str,
    pub stability: StabilitySettings,
    /// the integrator's relative tolerance and discontinuity locking in every run (the scenario's `[integrator]`,
    /// or `critical-speed --rtol`, `--lock-modes`)
    pub rtol: f64,
    pub lock_modes: bool,
    /// the runs' integrator (`[integrator] method`, or `critical-speed --integrator`)
    pub integrator: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reduction_percent: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub variants: Option<Vec<PairResult>>,
}

impl NonlinearReport {
    pub fn write(&self, dir: &Path) -> Result<(), StudyError> {
        create_dir(dir)?;
        write_json(&dir.join("critical_speed.json"), self)
    }
}

/// The integrator options of a nonlinear study: the defaults at the scenario's relative tolerance, with its
/// discontinuity locking and its integrator (`[integrator] method`).
pub fn options(sc: &Scenario) -> Options {
    Options {
        lock_modes: sc.lock_modes,
        method: sc.method(),
        ..Options::default().with_rtol(sc.rtol)
    }
}

/// Refuses an integrator without error control for a search: RK4's fixed step comes from the spectrum at a run's
/// start, and a search's runs (hunting, flange contact, and a ramp's falling speed, where the creep's damping grows
/// as 1/V) change it; the error-controlled ones follow the motion.
pub fn check_searchable(sc: &Scenario) -> Result<(), StudyError> {
    if sc.method() == crate::integrate::Method::Rk4 {
        return Err(StudyError::Argument {
            name: "integrator.method",
            value: format!("rk4 (case {})", sc.case),
            expected: "an error-controlled integrator for a critical-speed search (bs32, ros2 or ros34pw2): rk4's \
                       fixed step is set at a run's start and is not held to the motion's stiffness after it"
                .into(),
        });
    }
    Ok(())
}

/// Refuses a scenario whose two stability windows do not fit in its distance.
pub fn check_windows(sc: &Scenario) -> Result<(), StudyError> {
    if 2.0 * sc.stability.window < sc.distance {
        Ok(())
    } else {
        Err(StudyError::Argument {
            name: "stability.window_m",
            value: format!("{} m (case {})", sc.stability.window, sc.case),
            expected: format!("two windows to fit in distance_m {} m", sc.distance),
        })
    }
}

/// The nonlinear critical speed of every adapter friction pair of `sc` over its `[stability]` grid; with `ramp`
/// also the ramp-down from `v_max` to `v_min`, whose history goes to `out/ramp_mu_<static>_<kinetic>/`.
pub fn critical_speed(
    sc: &Scenario,
    ramp: bool,
    out: &Path,
    progress: impl Fn(usize, (f64, f64)) -> indicatif::ProgressBar,
) -> Result<NonlinearReport, StudyError> {
    check_windows(sc)?;
    check_searchable(sc)?;
    if sc.adapter_pairs.is_empty() {
        return Err(StudyError::Argument {
            name: "friction.adapter",
            value: "[]".into(),
            expected: "at least one adapter friction pair".into(),
        });
    }
    let opts = options(sc);
    if ramp && opts.lock_modes && sc.rtol > 5e-4 {
        // measured (docs/performance.md, ninth session): case 4.4 with 0.4/0.3, hunting dies at 30.4 m/s locked
        // against 27.1 m/s unlocked at rtol 1e-3 (30.6 against 27.9 at 2e-3), and at 26.6-26.9 m/s for both at
        // rtol 5e-4 and 1e-4
        log::warn!(
            "case {}: the ramp-down with the friction laws' branches locked ([integrator] lock_modes) is not \
             accurate at rtol {:e}: in case 4.4 its hunting died 3.3 m/s above the unlocked ramp's at rtol 1e-3 \
             (both agree within 0.2 m/s at 5e-4 and 1e-4); run it with --no-lock-modes or an rtol of 5e-4 or \
             less",
            sc.case,
            sc.rtol
        );
    }
    let table = crate::simulate::scenario_table(sc)?;
    let st = sc.stability;
    let n_grid = crate::stability::speed_grid(st.v_min, st.v_max, st.v_step).len();
    let mut pairs = Vec::new();
    // the pairs' searches at the same time, in one scheduler (each one's runs as when alone, so the results are the
    // same): a search's rounds wait for their longest run, and the other pair's runs fill the cores meanwhile; a
    // free core goes to the search with the most work left (`nonlinear::nonlinear_critical_speeds`). Measured on
    // case 4.4 (2 cores, 3 interleaved rounds), with the rounds' order of `nonlinear::plan`: 5.95-6.04 s against
    // 6.53-6.57 s with each search on the threads it started on (an earlier session measured the pairs at once
    // against one after the other: 5.3 s against 6.5-6.9 s)
    let bars: Vec<indicatif::ProgressBar> = sc
        .adapter_pairs
        .iter()
        .map(|&pair| progress(n_grid, pair))
        .collect();
    let bar_refs: Vec<Option<&indicatif::ProgressBar>> = bars.iter().map(Some).collect();
    let searched =
        nonlinear::nonlinear_critical_speeds(sc, &sc.adapter_pairs, &table, &opts, &bar_refs);
    for ((&pair, r), pb) in sc.adapter_pairs.iter().zip(searched).zip(bars) {
        pb.finish_and_clear();
        // runs stopped by a signal look like failed runs: no verdict from them
        super::check_interrupt(&sc.case)?;
        log::info!(
            "case {} {}/{}: nonlinear critical speed {} ({} simulations, {:.0} s wall)",
            sc.case,
            pair.0,
            pair.1,
            super::speed_or_none(r.critical_speed_m_s, st.v_max),
            r.simulations,
            r.wall_time_s
        );
        let ramp_down = if ramp {
            let (rd, hist) = nonlinear::ramp_down(sc, pair, st.v_max, st.v_min, &table, &opts);
            super::check_interrupt(&sc.case)?;
            let dir = out.join(format!("ramp_mu_{}_{}", pair.0, pair.1));
            create_dir(&dir)?;
            write_text(&dir.join("history.csv"), &hist.to_csv())?;
            log::info!(
                "case {} {}/{}: ramp-down {} -> {} m/s: hunting dies at {}",
                sc.case,
                pair.0,
                pair.1,
                st.v_max,
                st.v_min,
                rd.critical_speed_m_s
                    .map(|v| format!("{v:.2} m/s"))
                    .unwrap_or_else(|| "(not found)".into())
            );
            Some(rd)
        } else {
            None
        };
        pairs.push(PairResult {
            critical: r,
            ramp_down,
        });
    }
    let reduction_percent = match (
        pairs.first().and_then(|p| p.critical.critical_speed_m_s),
        pairs.last().and_then(|p| p.critical.critical_speed_m_s),
    ) {
        (Some(a), Some(b)) if pairs.len() > 1 => Some(100.0 * (a - b) / a),
        _ => None,
    };
    Ok(NonlinearReport {
        first: pairs[0].clone(),
        case: sc.case.clone(),
        method: "nonlinear",
        stability: st,
        rtol: sc.rtol,
        lock_modes: sc.lock_modes,
        integrator: sc.method().name(),
        reduction_percent,
        variants: (pairs.len() > 1).then_some(pairs),
    })
}
