//! Linear studies: the eigenvalues of the linearised wagon at one speed, and the linear critical speed on straight
//! track or in a curve (about the steady curving state found anew at every speed tried).

use super::{write_json, StudyError};
use crate::layout::{ElementLayout, N_DOF};
use crate::scenario::Scenario;
use crate::simulate;
use crate::stability::{
    self, eigenvalues, eigenvector, label_mode, max_growth, LinearSettings, LinearStudy, ModeInfo,
    WagonLinear,
};
use crate::system::SystemConfig;
use std::path::Path;

/// How the friction elements enter the linear model, and which of the scenario's adapter friction pairs.
#[derive(Debug, Clone, Default)]
pub struct LinearChoice {
    pub settings: LinearSettings,
    /// index into the scenario's adapter friction pairs (0 = the first)
    pub pair: usize,
    /// single elements treated as sliding whatever `settings` say (`adapter_1L`, `wedge_2R_front`, `bowl_1`, ...)
    pub sliding_elements: Vec<String>,
}

/// A curve to linearise in: curvature (1/m, positive to the left) and superelevation (m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Curve {
    pub curvature_1_m: f64,
    pub superelevation_m: f64,
}

/// The speeds searched (m/s): the grid `v_min, v_min + step, ..., v_max` and the bisection's tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedSearch {
    pub v_min: f64,
    pub v_max: f64,
    pub step: f64,
    pub tol: f64,
}

/// The system configuration of the scenario's vehicle with the chosen friction pair: read and built once, then
/// cloned for every linearisation.
pub fn inputs(sc: &Scenario, choice: &LinearChoice) -> Result<SystemConfig, StudyError> {
    let pair = *sc
        .adapter_pairs
        .get(choice.pair)
        .ok_or_else(|| StudyError::Argument {
            name: "--pair",
            value: choice.pair.to_string(),
            expected: format!(
                "an index below {} (case {} has {} adapter friction pair(s))",
                sc.adapter_pairs.len(),
                sc.case,
                sc.adapter_pairs.len()
            ),
        })?;
    let table = simulate::scenario_table(sc)?;
    Ok(simulate::system_config(sc, pair, &table))
}

/// The linearisation about the centred equilibrium on straight track, or about the steady curving state at
/// `speed` in `curve`, with the choice's single sliding elements applied.
pub fn build(
    cfg: SystemConfig,
    choice: &LinearChoice,
    curve: Option<(Curve, f64)>,
) -> Result<WagonLinear, StudyError> {
    let mut w = match curve {
        None => WagonLinear::straight(cfg, choice.settings)?,
        Some((c, v)) => {
            let (w, residual) =
                WagonLinear::curving(cfg, choice.settings, c.curvature_1_m, c.superelevation_m, v)?;
            log::info!(
                "steady curving state at {v} m/s: RMS acceleration left {residual:.3e} (m/s^2, rad/s^2)"
            );
            w
        }
    };
    apply_sliding(&mut w, &choice.sliding_elements)?;
    Ok(w)
}

/// Marks the named elements as sliding in `w`.
pub fn apply_sliding(w: &mut WagonLinear, names: &[String]) -> Result<(), StudyError> {
    let layout = ElementLayout::new();
    for name in names.iter().map(|n| n.trim()).filter(|n| !n.is_empty()) {
        let find = |list: &[&str]| list.iter().position(|n| *n == name);
        if let Some(k) = find(layout.adapter_names()) {
            w.elements.adapter_stuck[k] = false;
        } else if let Some(k) = find(layout.wedge_names()) {
            w.elements.wedge_stuck[k] = false;
        } else if let Some(k) = find(layout.bowl_names()) {
            w.elements.bowl_stuck[k] = false;
        } else if let Some(k) = find(layout.side_bearer_names()) {
            w.elements.side_bearer_stuck[k] = false;
        } else {
            return Err(StudyError::Argument {
                name: "--sliding-elements",
                value: format!("`{name}`"),
                expected: format!(
                    "element names: adapters {}, wedges {}, bowls {}, side bearers {}",
                    layout.adapter_names().join(" "),
                    layout.wedge_names().join(" "),
                    layout.bowl_names().join(" "),
                    layout.side_bearer_names().join(" ")
                ),
            });
        }
    }
    Ok(())
}

/// All modes of the linearised wagon at `speed`, labelled, least damped first.
pub fn eigen(
    sc: &Scenario,
    choice: &LinearChoice,
    speed: f64,
    curve: Option<Curve>,
) -> Result<Vec<ModeInfo>, StudyError> {
    let cfg = inputs(sc, choice)?;
    let mut w = build(cfg, choice, curve.map(|c| (c, speed)))?;
    Ok(w.modes(speed)?)
}

/// The linear critical speed on straight track, with the root locus over the grid.
pub fn critical_speed(
    sc: &Scenario,
    choice: &LinearChoice,
    search: &SpeedSearch,
) -> Result<LinearStudy, StudyError> {
    let cfg = inputs(sc, choice)?;
    let mut w = build(cfg, choice, None)?;
    Ok(stability::linear_study(
        &mut w,
        search.v_min,
        search.v_max,
        search.step,
        search.tol,
    )?)
}

/// `critical_speed.json` of the linear critical speed in a curve.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CurvingReport {
    pub case: String,
    pub method: &'static str,
    pub track: Curve,
    pub critical_speed_m_s: Option<f64>,
    pub mode_label: String,
    pub tolerance_m_s: f64,
    pub speeds_tried: Vec<f64>,
    pub max_real_part_1_s: Vec<f64>,
}

impl CurvingReport {
    pub fn write(&self, dir: &Path) -> Result<(), StudyError> {
        super::create_dir(dir)?;
        write_json(&dir.join("critical_speed.json"), self)
    }
}

/// The linear critical speed in `curve`: at every speed the steady curving state is found anew (a run into the
/// curve and Newton), the grid in parallel, then bisection (the search of every linear study,
/// [`stability::search_parallel`]).
pub fn curving_critical_speed(
    sc: &Scenario,
    choice: &LinearChoice,
    curve: Curve,
    search: &SpeedSearch,
) -> Result<CurvingReport, StudyError> {
    let cfg = inputs(sc, choice)?;
    // largest real part and the label of its mode, at the curving state of speed v
    let growth = |_: &mut (), v: f64| -> Result<(f64, String), StudyError> {
        let mut w = build(cfg.clone(), choice, Some((curve, v)))?;
        let m = w.matrix(v)?;
        let ls = eigenvalues(&m, v)?;
        let (g, l) = max_growth(&ls);
        let shape = eigenvector(&m, l, N_DOF);
        Ok((g, label_mode(&shape, &w.labeller()).0))
    };
    let grid = stability::speed_grid(search.v_min, search.v_max, search.step);
    let s = stability::search_parallel(&grid, search.tol, &mut (), || Ok(()), growth)?;
    let mode_label = s
        .critical
        .critical_speed_m_s
        .and_then(|vc| s.at(vc).cloned())
        .unwrap_or_default();
    Ok(CurvingReport {
        case: sc.case.clone(),
        method: "linear",
        track: curve,
        critical_speed_m_s: s.critical.critical_speed_m_s,
        mode_label,
        tolerance_m_s: s.critical.tolerance_m_s,
        speeds_tried: s.critical.speeds_tried,
        max_real_part_1_s: s.critical.max_real_part,
    })
}
