//! Parameter study: the nonlinear critical speed over a grid of adapter friction pairs, for several vehicles, on
//! the track of one case. Writes parameter_study.csv, parameter_study.json and the plot parameter_study.svg/.png.

use super::{create_dir, write_json, write_text, StudyError};
use crate::output::{line_plot_svg, write_plot, Series};
use crate::params::Params;
use crate::scenario::{Scenario, StabilitySettings};
use crate::stability::nonlinear::{self, NonlinearCritical};
use std::path::Path;

/// One search of the study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StudyRow {
    #[serde(flatten)]
    pub critical: NonlinearCritical,
    pub vehicle: String,
}

/// `parameter_study.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ParameterStudy {
    pub case: String,
    pub stability: StabilitySettings,
    /// the searches' integrator settings, as `critical_speed.json` records them
    pub rtol: f64,
    pub lock_modes: bool,
    pub integrator: &'static str,
    pub results: Vec<StudyRow>,
}

/// Runs the study: every vehicle (`empty`, `loaded` or a parameter file) with every pair (static, kinetic).
pub fn run(
    base: &Scenario,
    vehicles: &[String],
    pairs: &[(f64, f64)],
    progress: Option<&indicatif::ProgressBar>,
) -> Result<ParameterStudy, StudyError> {
    super::nonlinear::check_windows(base)?;
    if vehicles.is_empty() || pairs.is_empty() {
        return Err(StudyError::Argument {
            name: if vehicles.is_empty() {
                "--vehicles"
            } else {
                "--pairs"
            },
            value: "(empty)".into(),
            expected: "at least one entry".into(),
        });
    }
    use rayon::prelude::*;
    super::nonlinear::check_searchable(base)?;
    let opts = super::nonlinear::options(base);
    let mut cases = Vec::new();
    for vehicle in vehicles {
        let mut sc = base.clone();
        sc.params = Params::builtin_or_file(vehicle)?;
        let table = crate::simulate::scenario_table(&sc)?;
        cases.push((vehicle, sc, table));
    }
    // every search at the same time (each one's runs as when alone, so the results are the same): the searches'
    // rounds wait for their longest run, and the other searches' runs fill the cores meanwhile
    let jobs: Vec<(usize, (f64, f64))> = (0..cases.len())
        .flat_map(|c| pairs.iter().map(move |&p| (c, p)))
        .collect();
    let found: Vec<NonlinearCritical> = jobs
        .par_iter()
        .map(|&(c, pair)| {
            let (_, sc, table) = &cases[c];
            let r = nonlinear::nonlinear_critical_speed(sc, pair, table, &opts, None);
            if let Some(pb) = progress {
                pb.inc(1);
            }
            r
        })
        .collect();
    super::check_interrupt(&base.case)?;
    let mut results = Vec::new();
    let mut found = found.into_iter();
    for (vehicle, _, _) in &cases {
        for &pair in pairs {
            let r = found.next().expect("one search per vehicle and pair");
            log::info!(
                "{vehicle} {}/{}: nonlinear critical speed {} ({} simulations)",
                pair.0,
                pair.1,
                fmt(r.critical_speed_m_s),
                r.simulations
            );
            results.push(StudyRow {
                critical: r,
                vehicle: vehicle.to_string(),
            });
        }
    }
    Ok(ParameterStudy {
        case: base.case.clone(),
        stability: base.stability,
        rtol: base.rtol,
        lock_modes: base.lock_modes,
        integrator: base.method().name(),
        results,
    })
}

fn fmt(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.3}")).unwrap_or_default()
}

impl ParameterStudy {
    /// The CSV `vehicle,mu_static,mu_kinetic,critical_speed_m_s,highest_stable_m_s,simulations,wall_time_s`.
    pub fn to_csv(&self) -> String {
        let mut csv = String::from(
            "vehicle,mu_static,mu_kinetic,critical_speed_m_s,highest_stable_m_s,simulations,wall_time_s\n",
        );
        for row in &self.results {
            let r = &row.critical;
            csv.push_str(&format!(
                "{},{},{},{},{},{},{:.1}\n",
                row.vehicle,
                r.adapter_mu_static,
                r.adapter_mu_kinetic,
                fmt(r.critical_speed_m_s),
                fmt(r.highest_stable_m_s),
                r.simulations,
                r.wall_time_s
            ));
        }
        csv
    }

    /// Writes parameter_study.csv, parameter_study.json and, when a pair hunts, the plot of the critical speed
    /// against the kinetic coefficient, one line per vehicle.
    pub fn write(&self, dir: &Path) -> Result<(), StudyError> {
        create_dir(dir)?;
        write_text(&dir.join("parameter_study.csv"), &self.to_csv())?;
        write_json(&dir.join("parameter_study.json"), self)?;
        let mut lines: Vec<(&str, Vec<(f64, f64)>)> = Vec::new();
        for row in &self.results {
            if !lines.iter().any(|l| l.0 == row.vehicle) {
                lines.push((&row.vehicle, Vec::new()));
            }
            if let Some(v) = row.critical.critical_speed_m_s {
                if let Some(l) = lines.iter_mut().find(|l| l.0 == row.vehicle) {
                    l.1.push((row.critical.adapter_mu_kinetic, v));
                }
            }
        }
        let series: Vec<Series> = lines
            .into_iter()
            .map(|(name, points)| Series { name, points })
            .collect();
        if series.iter().any(|s| !s.points.is_empty()) {
            let svg = line_plot_svg(
                &format!(
                    "Nonlinear critical speed against adapter friction (case {} track)",
                    self.case
                ),
                "kinetic adapter friction coefficient (static as in the CSV)",
                "critical speed [m/s]",
                &series,
            )?;
            write_plot(&dir.join("parameter_study"), &svg)?;
        }
        Ok(())
    }
}
