//! Time simulations of a case: every variant (adapter friction pair x speed), in parallel, each into its own
//! folder with its history, plots and summary; with several variants the first one's outputs, a summary of all and
//! a plot of every variant's leading wheelset also go to the top folder.

use super::{write_json, StudyError};
use crate::integrate::Options;
use crate::output::{line_plot_svg, write_plot};
use crate::scenario::Scenario;
use crate::simulate::{self, RunSummary};
use std::path::{Path, PathBuf};

/// What to run: the scenario's distance or a shorter one, with these integrator options.
#[derive(Debug, Clone, Copy)]
pub struct RunSettings {
    pub distance_m: f64,
    pub options: Options,
}

/// The summary.json of a case with several variants: the first variant's fields at the top level, then all.
#[derive(Debug, Clone, serde::Serialize)]
struct AllVariants<'a> {
    #[serde(flatten)]
    first: &'a RunSummary,
    variants: &'a [RunSummary],
}

/// The runs of a case: the summary of each variant, in the order friction pairs x speeds.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub summaries: Vec<RunSummary>,
    /// the folder of each variant
    pub folders: Vec<PathBuf>,
}

/// The folder of variant (`pair`, `speed`) under `out`: `out` itself for a case with one variant.
pub fn variant_folder(sc: &Scenario, out: &Path, pair: (f64, f64), speed: f64) -> PathBuf {
    if sc.speeds.len() > 1 {
        out.join(format!("mu_{}_{}_v{}", pair.0, pair.1, speed))
    } else if sc.adapter_pairs.len() > 1 {
        out.join(format!("mu_{}_{}", pair.0, pair.1))
    } else {
        out.to_path_buf()
    }
}

/// Runs every variant of `sc` into `out` (see the module's text). `progress(distance, pair, speed)` gives each
/// variant's progress bar. A variant that fails numerically keeps its outputs so far; the others run on, and the
/// first failure is returned after everything is written ([`StudyError::Partial`]).
pub fn run(
    sc: &Scenario,
    settings: &RunSettings,
    out: &Path,
    progress: impl Fn(f64, (f64, f64), f64) -> indicatif::ProgressBar + Sync,
) -> Result<RunReport, StudyError> {
    use rayon::prelude::*;
    let max = crate::scenario::MAX_DISTANCE;
    if !(settings.distance_m.is_finite() && settings.distance_m > 0.0 && settings.distance_m <= max)
    {
        return Err(StudyError::Argument {
            name: "--distance-m",
            value: settings.distance_m.to_string(),
            expected: format!("a positive distance of at most {max} m"),
        });
    }
    let table = simulate::scenario_table(sc)?;
    // variants: every friction pair at every speed; with more than one they run in parallel (rayon)
    let variants: Vec<((f64, f64), f64)> = sc
        .adapter_pairs
        .iter()
        .flat_map(|&p| sc.speeds.iter().map(move |&v| (p, v)))
        .collect();
    if variants.is_empty() {
        return Err(StudyError::Argument {
            name: "friction.adapter / speeds_m_s",
            value: format!("case {}", sc.case),
            expected: "at least one adapter friction pair and one speed".into(),
        });
    }
    let results: Vec<_> = variants
        .par_iter()
        .map(|&(pair, speed)| {
            let pb = progress(settings.distance_m, pair, speed);
            let res = simulate::run_variant_at(
                sc,
                pair,
                speed,
                None,
                &table,
                settings.distance_m,
                &settings.options,
                Some(&pb),
                None,
            );
            pb.finish_and_clear();
            // what the run left, whether it failed or not
            simulate::outcome(res)
        })
        .collect();
    let mut report = RunReport {
        summaries: Vec::new(),
        folders: Vec::new(),
    };
    let mut failure = None;
    let mut lines: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (k, ((hist, summary, err), &(pair, speed))) in
        results.into_iter().zip(&variants).enumerate()
    {
        let dir = variant_folder(sc, out, pair, speed);
        if let (Some(sx), Some(y)) = (hist.column("s_m"), hist.column("wheelset_1_y_m")) {
            lines.push((
                format!("{}/{} at {speed} m/s", pair.0, pair.1),
                sx.into_iter().zip(y.into_iter().map(|v| 1e3 * v)).collect(),
            ));
        }
        simulate::write_outputs(&dir, &hist, &summary)?;
        if variants.len() > 1 && k == 0 {
            simulate::write_outputs(out, &hist, &summary)?;
        }
        log::info!(
            "case {} {}/{}: {} m in {:.2} s wall ({} steps, {} rejected); {} -> {}",
            sc.case,
            pair.0,
            pair.1,
            summary.distance_m,
            summary.wall_time_s,
            summary.steps,
            summary.rejected_steps,
            summary
                .adapters
                .iter()
                .map(|a| format!("{} stuck {:.0} %", a.name, 100.0 * a.stuck_fraction))
                .collect::<Vec<_>>()
                .join(", "),
            dir.display()
        );
        report.summaries.push(summary);
        report.folders.push(dir);
        if let Some(e) = err {
            failure.get_or_insert(e);
        }
    }
    if variants.len() > 1 {
        // the leading wheelset of every variant in one plot (the paper's Figs. 22-23 side by side)
        let series = crate::output::named_series(&lines);
        let svg = line_plot_svg(
            &format!(
                "case {}: lateral displacement of the leading wheelset",
                sc.case
            ),
            "distance [m]",
            "wheelset 1 lateral displacement [mm]",
            &series,
        )?;
        write_plot(&out.join("wheelset_1_lateral_all_variants"), &svg)?;
        write_json(
            &out.join("summary.json"),
            &AllVariants {
                first: &report.summaries[0],
                variants: &report.summaries,
            },
        )?;
    }
    match failure {
        Some(e) => Err(StudyError::Partial {
            case: sc.case.clone(),
            out: out.to_path_buf(),
            source: Box::new(e),
        }),
        None => Ok(report),
    }
}
