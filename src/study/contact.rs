//! Contact geometry studies: the contact table of a wheel and rail profile (optionally with a yaw dimension) with its
//! plots, and the equivalent conicity curve against amplitude.

use super::{create_dir, StudyError};
use crate::contact::conicity::DeltaR;
use crate::contact::table::{self, ContactTable, TableOptions};
use crate::output::{line_plot_svg, write_plot, Series};
use std::path::Path;

/// The yaw dimension of a table: angles from -max to +max (rad) by step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YawRange {
    pub max_rad: f64,
    pub step_rad: f64,
}

/// Generates the table of `wheel` on `rail` (names or files, [`crate::contact::load_profile`]), writes it to
/// `out` (CSV) and its plots beside it (`<stem>_delta_r`, ...), and returns the table at zero yaw.
pub fn contact_table(
    wheel: &str,
    rail: &str,
    options: &TableOptions,
    yaw: Option<YawRange>,
    out: &Path,
) -> Result<ContactTable, StudyError> {
    let (w, r) = (
        crate::contact::load_profile(wheel).map_err(table::TableError::from)?,
        crate::contact::load_profile(rail).map_err(table::TableError::from)?,
    );
    if let Some(d) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        create_dir(d)?;
    }
    let t = match yaw {
        Some(y) => {
            if !((0.0..=0.2).contains(&y.max_rad)
                && y.step_rad.is_finite()
                && y.step_rad > 0.0
                && y.max_rad / y.step_rad <= 500.0)
            {
                return Err(StudyError::Argument {
                    name: "--yaw-max-mrad / --yaw-step-mrad",
                    value: format!("{} / {}", y.max_rad * 1e3, y.step_rad * 1e3),
                    expected: "0 to 200 mrad, a positive step, at most 500 steps".into(),
                });
            }
            let n = (y.max_rad / y.step_rad).round() as i64;
            let yaws: Vec<f64> = (-n..=n).map(|k| k as f64 * y.step_rad).collect();
            let started = std::time::Instant::now();
            let yt = table::generate_yaw(&w, &r, options, &yaws)?;
            log::info!(
                "{} shifts x {} yaw angles in {:.2} s",
                yt.tables[0].rows.len(),
                yaws.len(),
                started.elapsed().as_secs_f64()
            );
            yt.write(out)?;
            yt.at_zero().clone()
        }
        None => {
            let t = table::generate(&w, &r, options)?;
            t.write(out)?;
            t
        }
    };
    let stem = out.with_extension("");
    t.write_plots(&stem)?;
    log::info!(
        "{}: {} lateral positions, {} with two-point contact; plots {}_*.svg",
        out.display(),
        t.rows.len(),
        t.rows
            .iter()
            .filter(|r| r.left2.is_some() || r.right2.is_some())
            .count(),
        stem.display()
    );
    Ok(t)
}

/// The equivalent conicity (EN 15302 regression) at each amplitude (m); None where the data do not reach.
#[derive(Debug, Clone)]
pub struct ConicityCurve {
    pub name: String,
    pub points: Vec<(f64, Option<f64>)>,
}

/// The conicity of `dr` at each of `amplitudes` (m); `name` labels the plot.
pub fn conicity_curve(dr: &DeltaR, amplitudes: &[f64], name: &str) -> ConicityCurve {
    use rayon::prelude::*;
    // the amplitudes in parallel (each its own centre search)
    let results: Vec<(f64, Result<f64, String>)> = amplitudes
        .par_iter()
        .map(|&a| (a, dr.equivalent_conicity(a).map_err(|e| e.to_string())))
        .collect();
    let unreachable: Vec<&String> = results
        .iter()
        .filter_map(|(_, r)| r.as_ref().err())
        .collect();
    let points = results
        .iter()
        .map(|(a, r)| (*a, r.as_ref().ok().copied()))
        .collect();
    if let Some(first) = unreachable.first() {
        log::warn!(
            "{} amplitude(s) not reached by the data ({first}); reported as `unreachable`, not extrapolated",
            unreachable.len()
        );
    }
    ConicityCurve {
        name: name.to_string(),
        points,
    }
}

impl ConicityCurve {
    /// CSV `amplitude_mm,tan_gamma_e`, `unreachable` where the data do not reach.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("amplitude_mm,tan_gamma_e\n");
        for &(a, c) in &self.points {
            let amp = a * 1e3;
            match c {
                Some(c) => s.push_str(&format!("{amp:.3},{c:.6}\n")),
                None => s.push_str(&format!("{amp:.3},unreachable\n")),
            }
        }
        s
    }

    /// The curve as `<stem>.svg` and `<stem>.png`.
    pub fn write_plot(&self, stem: &Path) -> Result<(), StudyError> {
        let points: Vec<(f64, f64)> = self
            .points
            .iter()
            .filter_map(|&(a, c)| c.map(|c| (a * 1e3, c)))
            .collect();
        let svg = line_plot_svg(
            &format!("equivalent conicity (EN 15302 regression): {}", self.name),
            "amplitude [mm] (half the peak-to-peak motion about its centre)",
            "tan(gamma_e) [-]",
            &[Series {
                name: &self.name,
                points,
            }],
        )?;
        write_plot(stem, &svg)?;
        Ok(())
    }
}
