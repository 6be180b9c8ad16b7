//! Sensitivity of the linear critical speed (or, below it, of the least damped mode's damping ratio) to every
//! vehicle parameter: which parameter moves the hunting speed, and by how much.
//!
//! At the critical speed `V_c` the critical eigenvalue `lambda` of the state matrix `A(V, p)` has `Re lambda = 0`.
//! With its right and left eigenvectors ([`crate::stability::sensitivity`]),
//! `d lambda/dp = w^H (dA/dp) v / (w^H v)` and `dV_c/dp = -Re(d lambda/dp) / Re(d lambda/dV)`, one eigen-analysis
//! for all parameters. The elasticity `(p / V_c) dV_c/dp` is the percentage change of the critical speed per
//! percent of the parameter.
//!
//! `dA/dp` is the total derivative of the linearisation, which is taken about the static equilibrium q0(p), with
//! the wheels' static loads and the sliding elements' equivalent dampers read off it. By default
//! ([`Derivatives::Generated`]) it comes from the generated derivatives:
//! - `dq0/dp` by the implicit function theorem on the equilibrium's residual
//!   ([`WagonLinear::equilibrium_tangent`]: `forces_dp`, `elements_dp`, `elements_jac_dp`, `elements_jac_t_dq`);
//! - the state matrix at the tangent point `(q0 + h dq0/dp, p + h)` and at `(q0 - h dq0/dp, p - h)`
//!   ([`WagonLinear::matrix_tangent`]), where the generated terms (`forces`, `forces_jac`, `elements`,
//!   `elements_jac`, the mass matrix) take the parameter step to first order from `forces_dp`, `forces_jac_dp`,
//!   `elements_dp` and `elements_jac_dp`; their central difference is exact in the generated terms, and a
//!   difference only through the runtime's laws (the contact linearisation at the static loads there, the
//!   equivalent dampers at the element loads there).
//!
//! Two parameters are read by the runtime's contact itself (the wheel radius: a new contact table; the contact
//! semi-spacing: the contact point), and for them, as for every parameter with [`Derivatives::Differences`], `A`
//! is rebuilt at the stepped values (equilibrium by Newton, contact table, loads) and differenced. Default relative
//! step 1e-3 (forward or backward where the parameter's constraint forbids a rebuilt step). `dA/dV` is a central
//! difference in speed.

use super::linear::{self, LinearChoice, SpeedSearch};
use super::{create_dir, write_json, write_text, StudyError};
use crate::layout::N_DOF;
use crate::scenario::Scenario;
use crate::stability::sensitivity::{damping_ratio_derivative, EigenPair};
use crate::stability::{self, eigenvalues, label_mode, StabilityError, WagonLinear};
use nalgebra::{Complex, DMatrix};
use std::path::Path;
use threepiece_generated::wagon::PARAMS;

/// What to differentiate, and how.
#[derive(Debug, Clone)]
pub struct SensitivityOptions {
    pub choice: LinearChoice,
    /// the critical speed search (straight track)
    pub search: SpeedSearch,
    /// None: the critical speed's sensitivity; Some(V): the least damped mode's damping ratio at V (m/s)
    pub speed: Option<f64>,
    /// the parameters (`section.name`); None for every vehicle parameter
    pub params: Option<Vec<String>>,
    /// relative step of the central differences of A
    pub rel_step: f64,
    /// how dA/dp is taken
    pub derivatives: Derivatives,
}

/// How the study takes dA/dp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Derivatives {
    /// from the generated parameter derivatives and the equilibrium's implicit-function derivative (the default;
    /// see the module's text)
    Generated,
    /// central differences of the whole linearisation rebuilt at each stepped parameter value (equilibrium found
    /// again by Newton, contact table rebuilt): the independent check of `Generated`
    Differences,
}

impl std::str::FromStr for Derivatives {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        crate::parse_choice(
            s,
            &[
                ("generated", Derivatives::Generated),
                ("differences", Derivatives::Differences),
            ],
        )
    }
}

/// The vehicle parameters that the runtime reads itself besides the generated model (the wheel radius: the contact
/// table and the contact point; the contact semi-spacing: the contact point): their dA/dp is always taken by
/// rebuilding the linearisation.
const RUNTIME_PARAMS: [&str; 2] = ["wheelset.wheel_radius", "wheelset.contact_semi_spacing"];

/// One parameter's row.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ParameterRow {
    /// as in the parameter files: `section.name`
    pub parameter: String,
    pub unit: &'static str,
    pub value: f64,
    /// dV_c/dp (m/s per unit), or d zeta/dp (per unit) in the damping ratio study
    pub derivative: f64,
    /// (p / V_c) dV_c/dp, or (p / zeta) d zeta/dp
    pub elasticity: f64,
    /// d lambda/dp (1/s per unit)
    pub dlambda_dp_re: f64,
    pub dlambda_dp_im: f64,
    /// the step (in the parameter's unit) and how dA/dp was taken: `generated` (the central tangent of the
    /// generated derivatives; `generated forward` or `generated backward` where the parameter's constraint refuses
    /// the other side), `central`, `forward`, `backward` (differences of the rebuilt linearisation), or why there is
    /// none (the derivatives are then NaN)
    pub step: f64,
    pub difference: String,
}

/// `sensitivity.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SensitivityReport {
    pub case: String,
    /// "critical_speed" or "damping_ratio"
    pub quantity: &'static str,
    /// the linear critical speed (critical speed study)
    pub critical_speed_m_s: Option<f64>,
    /// the speed of the eigen-analysis: V_c, or the given speed
    pub speed_m_s: f64,
    pub mode_label: String,
    pub eigenvalue_re_1_s: f64,
    pub eigenvalue_im_1_s: f64,
    pub mode_freq_hz: f64,
    pub damping_ratio: f64,
    /// Re(d lambda/dV) at V_c (1/s per m/s): how fast the mode loses damping with speed
    pub dre_dv: Option<f64>,
    pub method: &'static str,
    pub settings: stability::LinearSettings,
    /// ranked by |elasticity|, largest first
    pub parameters: Vec<ParameterRow>,
    /// the linearisation's build and (critical speed study) the search (s)
    pub search_wall_time_s: f64,
    /// the table: every parameter's dA/dp and d lambda/dp (s)
    pub sensitivity_wall_time_s: f64,
}

/// `sensitivity.json`'s `method`, by [`Derivatives`].
fn method_text(d: Derivatives) -> &'static str {
    match d {
        Derivatives::Generated => {
            "d lambda/dp = w^H (dA/dp) v / (w^H v) at the eigenvalue; dA/dp along each parameter from the generated \
             derivatives (forces_dp, forces_jac_dp, elements_dp, elements_jac_dp) with the equilibrium's \
             implicit-function derivative dq0/dp (forces_dp, elements_dp, elements_jac_dp, elements_jac_t_dq), a \
             central difference only through the runtime's element and contact laws; the wheel radius and the \
             contact semi-spacing (read by the runtime's contact) by central differences of the rebuilt \
             linearisation; dA/dV by central differences"
        }
        Derivatives::Differences => {
            "d lambda/dp = w^H (dA/dp) v / (w^H v) at the eigenvalue; dA/dp (and dA/dV) by central differences of \
             the assembled linearisation, the equilibrium and contact linearisation found again at each step"
        }
    }
}

/// The sensitivity study of `sc` (see the module's text).
pub fn run(sc: &Scenario, opts: &SensitivityOptions) -> Result<SensitivityReport, StudyError> {
    use rayon::prelude::*;
    if !(opts.rel_step.is_finite() && opts.rel_step > 0.0 && opts.rel_step < 0.1) {
        return Err(StudyError::Argument {
            name: "--rel-step",
            value: opts.rel_step.to_string(),
            expected: "a relative step in (0, 0.1)".into(),
        });
    }
    let names: Vec<&'static str> = match &opts.params {
        None => PARAMS.iter().map(|i| i.name).collect(),
        Some(list) => {
            if list.is_empty() {
                return Err(StudyError::Argument {
                    name: "--params",
                    value: "(empty)".into(),
                    expected: "at least one parameter name".into(),
                });
            }
            list.iter()
                .map(|n| {
                    PARAMS
                        .iter()
                        .find(|i| i.name == n.trim())
                        .map(|i| i.name)
                        .ok_or_else(|| StudyError::Argument {
                            name: "--params",
                            value: format!("`{}`", n.trim()),
                            expected: format!(
                                "vehicle parameters as named in the parameter files: {}",
                                PARAMS.iter().map(|i| i.name).collect::<Vec<_>>().join(", ")
                            ),
                        })
                })
                .collect::<Result<_, _>>()?
        }
    };
    let t0 = std::time::Instant::now();
    let cfg = linear::inputs(sc, &opts.choice)?;
    let mut w = linear::build(cfg, &opts.choice, None)?;
    let (speed, critical) = match opts.speed {
        Some(v) => (v, None),
        None => {
            let s = &opts.search;
            let study = stability::linear_study(&mut w, s.v_min, s.v_max, s.step, s.tol)?;
            // unstable already at the lowest speed searched: that speed is the range's end, not a crossing
            if study
                .critical
                .max_real_part
                .first()
                .is_some_and(|&g| g > 0.0)
            {
                return Err(StudyError::Argument {
                    name: "--v-min",
                    value: format!("{} m/s", s.v_min),
                    expected: format!(
                        "a lowest speed at which case {} is stable (it is unstable there already: the critical \
                         speed is lower)",
                        sc.case
                    ),
                });
            }
            match study.critical.critical_speed_m_s {
                Some(vc) => (vc, Some(vc)),
                None => {
                    return Err(StudyError::Argument {
                        name: "--v-min/--v-max",
                        value: format!("{}-{} m/s", s.v_min, s.v_max),
                        expected: format!(
                            "a range in which case {} has a linear critical speed (none found; give --speed V \
                             for the damping ratio's sensitivity below it, or other element states)",
                            sc.case
                        ),
                    })
                }
            }
        }
    };
    let search_wall = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    let a = w.matrix(speed)?;
    let ls = eigenvalues(&a, speed)?;
    let l = match critical {
        // the mode that crosses: the largest real part
        Some(_) => stability::max_growth(&ls).1,
        // the least damped mode (eigenvalues come least damped first), rigid-body modes left out
        None => ls
            .iter()
            .copied()
            .find(|l| l.norm() >= stability::NEUTRAL)
            .ok_or(StabilityError::NoConvergence {
                n: a.nrows(),
                speed,
            })?,
    };
    let pair = EigenPair::new(&a, l).ok_or_else(|| StudyError::Argument {
        name: "mode",
        value: format!("{l}"),
        expected: "a simple eigenvalue (this one is defective: no first-order sensitivity)".into(),
    })?;
    let mode_label = label_mode(&stability::eigenvector(&a, l, N_DOF), &w.labeller()).0;
    let dre_dv = match critical {
        Some(vc) => {
            let h = opts.rel_step.max(1e-4) * vc;
            let da = (w.matrix(vc + h)? - w.matrix(vc - h)?) / (2.0 * h);
            let g = pair.derivative(&da).re;
            // the mode must lose damping with speed at V_c (a crossing from stable to unstable)
            if g.is_nan() || g <= 0.0 {
                return Err(StudyError::Argument {
                    name: "mode",
                    value: format!("Re(d lambda/dV) = {g:e} 1/s per m/s at {vc} m/s"),
                    expected: "a mode whose damping falls with speed at the critical speed".into(),
                });
            }
            Some(g)
        }
        None => None,
    };
    let lam = pair.lambda;
    let zeta = stability::damping_ratio(lam);
    let dq0 = match opts.derivatives {
        Derivatives::Generated => Some(w.equilibrium_tangent()?),
        Derivatives::Differences => None,
    };
    // the gapped side bearer refuses a spring or a preload (System::new): those two are rebuilt, to be refused
    let gapped = matches!(
        sc.friction.side_bearer.kind,
        crate::friction::SideBearerKind::Gapped { .. }
    );
    let rebuilt_only = |name: &str| {
        RUNTIME_PARAMS.contains(&name)
            || (gapped && ["side_bearer.kz", "side_bearer.preload"].contains(&name))
    };
    // one linearisation per worker for the tangent matrices (each leaves it as it was); None: not needed
    let worker = || -> Option<Result<WagonLinear, String>> {
        dq0.as_ref()?;
        Some(
            linear::inputs(sc, &opts.choice)
                .and_then(|cfg| linear::build(cfg, &opts.choice, None))
                .map_err(|e| crate::error_chain(&e)),
        )
    };
    let nan = || DMatrix::from_element(a.nrows(), a.ncols(), f64::NAN);
    let rows: Vec<ParameterRow> = names
        .par_iter()
        .map_init(worker, |wl, &name| {
            let k = PARAMS
                .iter()
                .position(|i| i.name == name)
                .expect("a known name");
            let info = &PARAMS[k];
            let value = sc.params.get(name).expect("a known name");
            let h = opts.rel_step * if value != 0.0 { value.abs() } else { 1.0 };
            // the linearisation at the stepped value; Err: why there is none (a value the constraint refuses, an
            // equilibrium that cannot be found)
            let matrix_at = |x: f64| -> Result<DMatrix<f64>, String> {
                let mut s2 = sc.clone();
                s2.params.set(name, x).map_err(|e| e.to_string())?;
                let build = || -> Result<DMatrix<f64>, StudyError> {
                    let cfg = linear::inputs(&s2, &opts.choice)?;
                    let mut w2: WagonLinear = linear::build(cfg, &opts.choice, None)?;
                    Ok(w2.matrix(speed)?)
                };
                build().map_err(|e| crate::error_chain(&e))
            };
            let tangent = match (&dq0, rebuilt_only(name)) {
                (Some(dq0), false) => {
                    Some(match wl.as_mut() {
                        Some(Ok(wl)) => {
                            // the tangent at s times the step (s = 1, 0, -1)
                            let mut at = |s: f64| {
                                let mut dp = [0.0; crate::layout::N_PARAMS];
                                dp[k] = s * h;
                                let dq: [f64; N_DOF] = std::array::from_fn(|i| s * h * dq0[(i, k)]);
                                wl.matrix_tangent(speed, &dp, &dq)
                                    .map_err(|e| crate::error_chain(&e))
                            };
                            // one-sided where the parameter's constraint refuses a step, as the rebuilt differences
                            let allowed = |x: f64| sc.params.clone().set(name, x).is_ok();
                            let r = match (allowed(value + h), allowed(value - h)) {
                                (true, true) => at(1.0)
                                    .and_then(|u| Ok((u - at(-1.0)?) / (2.0 * h)))
                                    .map(|d| (d, "generated")),
                                (true, false) => at(1.0)
                                    .and_then(|u| Ok((u - at(0.0)?) / h))
                                    .map(|d| (d, "generated forward")),
                                (false, true) => at(0.0)
                                    .and_then(|u| Ok((u - at(-1.0)?) / h))
                                    .map(|d| (d, "generated backward")),
                                (false, false) => {
                                    Err("the constraint refuses a step either way".to_string())
                                }
                            };
                            match r {
                                Ok((d, kind)) => (d, kind.to_string()),
                                Err(e) => (nan(), format!("none: {e}")),
                            }
                        }
                        Some(Err(e)) => (nan(), format!("none: {e}")),
                        None => (nan(), "none: no linearisation for the tangent".to_string()),
                    })
                }
                _ => None,
            };
            let (da, difference) = if let Some(t) = tangent {
                t
            } else {
                match (matrix_at(value + h), matrix_at(value - h)) {
                    (Ok(up), Ok(down)) => ((up - down) / (2.0 * h), "central".to_string()),
                    (Ok(up), Err(_)) => ((up - &a) / h, "forward".into()),
                    (Err(_), Ok(down)) => ((&a - down) / h, "backward".into()),
                    (Err(e), Err(_)) => (nan(), format!("none: {e}")),
                }
            };
            let dl: Complex<f64> = pair.derivative(&da);
            let (derivative, elasticity) = match (critical, dre_dv) {
                (Some(vc), Some(g)) => {
                    let d = -dl.re / g;
                    (d, value / vc * d)
                }
                _ => {
                    let d = damping_ratio_derivative(lam, dl);
                    (d, value / zeta * d)
                }
            };
            if difference.starts_with("none") {
                log::warn!("sensitivity to {name}: {difference}");
            }
            ParameterRow {
                parameter: name.to_string(),
                unit: info.unit,
                value,
                derivative,
                elasticity,
                dlambda_dp_re: dl.re,
                dlambda_dp_im: dl.im,
                step: h,
                difference,
            }
        })
        .collect();
    let mut parameters = rows;
    parameters.sort_by(|a, b| {
        let key = |r: &ParameterRow| {
            if r.elasticity.is_finite() {
                r.elasticity.abs()
            } else {
                -1.0
            }
        };
        key(b).total_cmp(&key(a))
    });
    Ok(SensitivityReport {
        case: sc.case.clone(),
        quantity: if critical.is_some() {
            "critical_speed"
        } else {
            "damping_ratio"
        },
        critical_speed_m_s: critical,
        speed_m_s: speed,
        mode_label,
        eigenvalue_re_1_s: lam.re,
        eigenvalue_im_1_s: lam.im,
        mode_freq_hz: lam.im / (2.0 * std::f64::consts::PI),
        damping_ratio: zeta,
        dre_dv,
        method: method_text(opts.derivatives),
        settings: opts.choice.settings,
        parameters,
        search_wall_time_s: search_wall,
        sensitivity_wall_time_s: t1.elapsed().as_secs_f64(),
    })
}

impl SensitivityReport {
    /// `sensitivity.csv`: `parameter,unit,value,dvc_dp,elasticity` (or `dzeta_dp` in the damping ratio study),
    /// ranked by |elasticity|.
    pub fn to_csv(&self) -> String {
        let d = if self.quantity == "critical_speed" {
            "dvc_dp"
        } else {
            "dzeta_dp"
        };
        let mut s = format!("parameter,unit,value,{d},elasticity\n");
        for r in &self.parameters {
            s += &format!(
                "{},{},{},{:e},{}\n",
                r.parameter, r.unit, r.value, r.derivative, r.elasticity
            );
        }
        s
    }

    /// `sensitivity.csv`, `sensitivity.json` and the tornado plot `sensitivity.svg/.png` of the ten largest
    /// elasticities into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), StudyError> {
        create_dir(dir)?;
        write_text(&dir.join("sensitivity.csv"), &self.to_csv())?;
        write_json(&dir.join("sensitivity.json"), self)?;
        let bars: Vec<(String, f64)> = self
            .parameters
            .iter()
            .filter(|r| r.elasticity.is_finite())
            .take(10)
            .map(|r| (r.parameter.clone(), r.elasticity))
            .collect();
        let (title, x) = match self.critical_speed_m_s {
            Some(vc) => (
                format!(
                    "case {}: critical speed {vc:.2} m/s ({}), the 10 largest elasticities",
                    self.case, self.mode_label
                ),
                "elasticity (p / V_c) dV_c/dp",
            ),
            None => (
                format!(
                    "case {} at {} m/s: damping ratio {:.4} ({}), the 10 largest elasticities",
                    self.case, self.speed_m_s, self.damping_ratio, self.mode_label
                ),
                "elasticity (p / zeta) d zeta/dp",
            ),
        };
        if !bars.is_empty() {
            let svg = crate::output::tornado_svg(&title, x, &bars)?;
            crate::output::write_plot(&dir.join("sensitivity"), &svg)?;
        }
        Ok(())
    }
}
