//! The linear study on straight track (the eigenvalues over a speed grid, the critical speed and its mode) and its
//! report: critical_speed.json, root_locus.csv and the plots.

use super::eigen::{damping_ratio, eigenvalues, eigenvector, max_growth, NEUTRAL};
use super::label::label_mode;
use super::linearise::{ElementState, LinearSettings, WagonLinear};
use super::search::{critical_speed_reusing, speed_grid, CriticalSpeed};
use super::StabilityError;
use crate::layout::N_DOF;
use nalgebra::Complex;

type SpeedEigenvalues = (f64, Vec<Complex<f64>>);

/// A linear critical-speed study: the sweep (root locus) and the critical speed with its mode.
#[derive(Debug, Clone)]
pub struct LinearStudy {
    pub critical: CriticalSpeed,
    /// label of the mode that goes unstable (at the critical speed); empty if none
    pub mode_label: String,
    /// its frequency at the critical speed (Hz)
    pub mode_freq_hz: Option<f64>,
    /// eigenvalues at each speed of the grid
    pub locus: Vec<(f64, Vec<Complex<f64>>)>,
    pub settings: LinearSettings,
    pub elements: Vec<(String, ElementState, f64)>,
}

/// Eigenvalues over the speed grid and the linear critical speed of the wagon on straight track (each worker
/// builds its own straight-track linearisation with `w`'s element choices).
pub fn linear_study(
    w: &mut WagonLinear,
    v_min: f64,
    v_max: f64,
    step: f64,
    tol: f64,
) -> Result<LinearStudy, StabilityError> {
    for (name, value) in [
        ("speed step (m/s)", step),
        ("bisection tolerance (m/s)", tol),
    ] {
        if !(value > 0.0 && value.is_finite()) {
            return Err(StabilityError::Setting {
                name,
                value,
                expected: "a positive finite value",
            });
        }
    }
    let grid = speed_grid(v_min, v_max, step);
    // the grid in parallel (rayon), one linearisation per worker; the bisection after it is sequential
    use rayon::prelude::*;
    let cfg = w.sys.cfg.clone();
    let settings = w.settings;
    let elements = w.elements;
    let chunk = grid
        .len()
        .div_ceil(rayon::current_num_threads().max(1))
        .max(1);
    let parts: Vec<Vec<SpeedEigenvalues>> = grid
        .par_chunks(chunk)
        .map(|speeds| -> Result<Vec<SpeedEigenvalues>, StabilityError> {
            let mut wl = WagonLinear::straight(cfg.clone(), settings)?;
            // the caller's per-element choices, not the settings' defaults
            wl.elements = elements;
            speeds
                .iter()
                .map(|&v| {
                    let a = wl.matrix(v)?;
                    Ok((v, eigenvalues(&a, v)?))
                })
                .collect()
        })
        .collect::<Result<_, _>>()?;
    let locus: Vec<(f64, Vec<Complex<f64>>)> = parts.into_iter().flatten().collect();
    // bracket on the grid already computed, then bisect
    let known: Vec<(f64, f64)> = locus.iter().map(|(v, ls)| (*v, max_growth(ls).0)).collect();
    let critical =
        critical_speed_reusing(&grid, tol, &known, |v| -> Result<f64, StabilityError> {
            let a = w.matrix(v)?;
            Ok(max_growth(&eigenvalues(&a, v)?).0)
        })?;
    let (mut mode_label, mut mode_freq_hz) = (String::new(), None);
    if let Some(vc) = critical.critical_speed_m_s {
        let a = w.matrix(vc)?;
        let ls = eigenvalues(&a, vc)?;
        let (_, l) = max_growth(&ls);
        let v = eigenvector(&a, l, N_DOF);
        mode_label = label_mode(&v, &w.labeller()).0;
        mode_freq_hz = Some(l.im / (2.0 * std::f64::consts::PI));
    }
    Ok(LinearStudy {
        critical,
        mode_label,
        mode_freq_hz,
        locus,
        settings: w.settings,
        elements: w.element_report(),
    })
}

/// Writes `critical_speed.json`, `root_locus.csv` and the plots `root_locus` and `damping_vs_speed` (SVG, PNG).
pub fn write_linear_study(
    dir: &std::path::Path,
    case: &str,
    s: &LinearStudy,
) -> Result<(), StabilityError> {
    use crate::output::{scatter_plot_svg, write_atomic, write_plot, Series};
    let io = |f: &str, source: std::io::Error| StabilityError::Io {
        path: dir.join(f),
        source,
    };
    let json = serde_json::json!({
        "case": case,
        "method": "linear",
        "critical_speed_m_s": s.critical.critical_speed_m_s,
        "mode_label": s.mode_label,
        "mode_freq_hz": s.mode_freq_hz,
        "tolerance_m_s": s.critical.tolerance_m_s,
        "speeds_tried": s.critical.speeds_tried,
        "max_real_part_1_s": s.critical.max_real_part,
        "settings": s.settings,
        "elements": s.elements.iter().map(|(n, st, c)| serde_json::json!({
            "name": n, "state": st, "sliding_damping_N_s_m": c})).collect::<Vec<_>>(),
    });
    let text = serde_json::to_string_pretty(&json)?;
    write_atomic(&dir.join("critical_speed.json"), &text)
        .map_err(|e| io("critical_speed.json", e))?;
    let mut csv = String::from("speed_m_s,re_1_s,im_1_s,freq_hz,damping_ratio\n");
    for (v, ls) in &s.locus {
        for l in ls {
            csv.push_str(&format!(
                "{v},{:.9e},{:.9e},{:.6},{:.6}\n",
                l.re,
                l.im,
                l.im / (2.0 * std::f64::consts::PI),
                damping_ratio(*l)
            ));
        }
    }
    write_atomic(&dir.join("root_locus.csv"), &csv).map_err(|e| io("root_locus.csv", e))?;
    // the running-dynamics range: below 20 Hz, damping ratio up to 0.5
    let mut stable = Series {
        name: "damping > 0",
        points: Vec::new(),
    };
    let mut unstable = Series {
        name: "damping < 0",
        points: Vec::new(),
    };
    let mut locus_pts = Series {
        name: "eigenvalues (all speeds)",
        points: Vec::new(),
    };
    for (v, ls) in &s.locus {
        for l in ls
            .iter()
            .filter(|l| l.im / (2.0 * std::f64::consts::PI) < 20.0 && l.norm() >= NEUTRAL)
        {
            let z = damping_ratio(*l);
            if z <= 0.5 {
                if z < 0.0 {
                    unstable.points.push((*v, z));
                } else {
                    stable.points.push((*v, z));
                }
            }
            if l.re > -30.0 {
                locus_pts
                    .points
                    .push((l.re, l.im / (2.0 * std::f64::consts::PI)));
            }
        }
    }
    let title = format!("case {case}: damping ratio of the modes below 20 Hz");
    let svg = scatter_plot_svg(
        &title,
        "speed (m/s)",
        "damping ratio (-)",
        &[stable, unstable],
    )?;
    write_plot(&dir.join("damping_vs_speed"), &svg)?;
    let title = format!(
        "case {case}: root locus, speeds {}..{} m/s",
        s.locus.first().map(|l| l.0).unwrap_or(0.0),
        s.locus.last().map(|l| l.0).unwrap_or(0.0)
    );
    let svg = scatter_plot_svg(&title, "real part (1/s)", "frequency (Hz)", &[locus_pts])?;
    write_plot(&dir.join("root_locus"), &svg)?;
    Ok(())
}
