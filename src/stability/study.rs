//! The linear study on straight track (the eigenvalues over a speed grid, the critical speed and its mode) and its
//! report: critical_speed.json, root_locus.csv and the plots.

use super::eigen::{damping_ratio, eigenvalues, eigenvector, max_growth, NEUTRAL};
use super::label::label_mode;
use super::linearise::{ElementState, LinearSettings, WagonLinear};
use super::search::{search_parallel, speed_grid, CriticalSpeed};
use super::StabilityError;
use crate::layout::N_DOF;
use nalgebra::Complex;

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
    let cfg = w.sys.cfg.clone();
    let (settings, elements) = (w.settings, w.elements);
    let search = search_parallel(
        &grid,
        tol,
        w,
        || -> Result<WagonLinear, StabilityError> {
            let mut wl = WagonLinear::straight(cfg.clone(), settings)?;
            // the caller's per-element choices, not the settings' defaults
            wl.elements = elements;
            Ok(wl)
        },
        |wl, v| -> Result<(f64, Vec<Complex<f64>>), StabilityError> {
            let a = wl.matrix(v)?;
            let ls = eigenvalues(&a, v)?;
            Ok((max_growth(&ls).0, ls))
        },
    )?;
    let critical = search.critical.clone();
    // the root locus: the grid's eigenvalues (the bisection's are not on the grid)
    let locus: Vec<(f64, Vec<Complex<f64>>)> =
        search.evaluated.into_iter().take(grid.len()).collect();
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

/// One element's state in a linearisation, as reported.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ElementReport {
    pub name: String,
    pub state: ElementState,
    #[serde(rename = "sliding_damping_N_s_m")]
    pub sliding_damping: f64,
}

/// `critical_speed.json` of a linear study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LinearReport {
    pub case: String,
    pub method: &'static str,
    pub critical_speed_m_s: Option<f64>,
    pub mode_label: String,
    pub mode_freq_hz: Option<f64>,
    pub tolerance_m_s: f64,
    pub speeds_tried: Vec<f64>,
    pub max_real_part_1_s: Vec<f64>,
    pub settings: LinearSettings,
    pub elements: Vec<ElementReport>,
}

impl LinearReport {
    pub fn new(case: &str, s: &LinearStudy) -> LinearReport {
        LinearReport {
            case: case.to_string(),
            method: "linear",
            critical_speed_m_s: s.critical.critical_speed_m_s,
            mode_label: s.mode_label.clone(),
            mode_freq_hz: s.mode_freq_hz,
            tolerance_m_s: s.critical.tolerance_m_s,
            speeds_tried: s.critical.speeds_tried.clone(),
            max_real_part_1_s: s.critical.max_real_part.clone(),
            settings: s.settings,
            elements: s
                .elements
                .iter()
                .map(|(n, st, c)| ElementReport {
                    name: n.clone(),
                    state: *st,
                    sliding_damping: *c,
                })
                .collect(),
        }
    }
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
    let json = LinearReport::new(case, s);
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
