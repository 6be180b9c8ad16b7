//! Running a scenario: one simulation per adapter friction pair, time histories, plots and a summary.

use crate::contact::creep::CreepLaw;
use crate::contact::table::{self, ContactTable, TableOptions};
use crate::contact::{default_rail, default_wheel};
use crate::friction::{FrictionLaw, Mode};
use crate::integrate::{IntegrationError, Options, Ros2, Stats};
use crate::layout::ElementLayout;
use crate::output::{line_plot_svg, write_atomic, Series};
use crate::scenario::Scenario;
use crate::system::{System, SystemConfig, SystemError};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    System(#[from] SystemError),
    #[error(transparent)]
    Integration(#[from] IntegrationError),
    #[error(transparent)]
    Table(#[from] table::TableError),
    #[error("{file}: cannot write: {error}")]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}

/// Normal damping of the wheel/rail contact (N s/m per wheel). The Hertz contact alone is undamped, which leaves the
/// wheelsets' bounce and roll on the rails (near 280 Hz: 2 x 1.45e9 N/m, the linearised eq. 14 at 90 kN, on 1120 kg)
/// ringing; 1e5 N s/m per wheel, the order of rail pad and track damping in vehicle-track models, gives that bounce
/// about 5 % of critical (2e5 / (2 sqrt(2.9e9 x 1120))) and is negligible for the running dynamics below 20 Hz.
pub const CONTACT_DAMPING: f64 = 1e5;

/// Per adapter, over the run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterSummary {
    pub name: String,
    /// fraction of the distance (output samples) in the stick mode (state 0) only
    pub stuck_fraction: f64,
    /// fraction at the static limit (state 1: the force at mu_s N, the anchor following the motion at up to dv_r)
    pub static_limit_fraction: f64,
    /// fraction sliding (state 2); the three fractions sum to 1
    pub slip_fraction: f64,
    /// the slider's total travel (m): the sum of |z(t_k+1) - z(t_k)| over the output samples (the integral of |z_dot|
    /// resolved at the output interval)
    pub slider_travel_m: f64,
    /// largest |relative displacement| of adapter against side frame (m)
    pub max_rel_disp_long_m: f64,
    pub max_rel_disp_lat_m: f64,
    /// whether a clearance stop was touched
    pub hit_stop: bool,
}

/// Per wedge (column face), over the run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WedgeSummary {
    pub name: String,
    /// the column face's friction law: stick, static limit, slip fractions (sum 1), as for the adapters
    pub stuck_fraction: f64,
    pub static_limit_fraction: f64,
    pub slip_fraction: f64,
    /// total travel of the column face's slider (m), sampled as for the adapters
    pub slider_travel_m: f64,
    /// fraction of the samples in which the wedge travels on its bolster slope
    pub slope_travel_fraction: f64,
    /// total travel of the wedge on its slope, vertical component (m)
    pub slope_travel_m: f64,
    /// smallest and largest column normal force (N)
    pub min_normal_force_n: f64,
    pub max_normal_force_n: f64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct RunSummary {
    pub case: String,
    pub adapter_mu_static: f64,
    pub adapter_mu_kinetic: f64,
    pub speed_m_s: f64,
    pub distance_m: f64,
    pub wall_time_s: f64,
    pub steps: usize,
    pub rejected_steps: usize,
    pub rhs_evaluations: usize,
    pub jacobian_evaluations: usize,
    pub factorisations: usize,
    pub adapters: Vec<AdapterSummary>,
    pub wedges: Vec<WedgeSummary>,
    pub error: Option<String>,
    pub max_carbody_lat_acc_m_s2: f64,
    pub mean_wheelset_1_y_m: f64,
    /// the integrator (`integrate::Method`'s name) and, where it took one, its fixed step (ms)
    pub integrator: &'static str,
    pub fixed_step_ms: Option<f64>,
}

/// The time histories of one run: a header and rows.
#[derive(Debug, Clone, Default)]
pub struct History {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl History {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }

    pub fn to_csv(&self) -> String {
        let mut s = self.header.join(",") + "\n";
        for r in &self.rows {
            let f: Vec<String> = r.iter().map(|v| format!("{v:e}")).collect();
            s += &(f.join(",") + "\n");
        }
        s
    }
}

/// The contact table the wagon runs on: the default S1002/UIC60 pair at the wagon's wheel radius.
pub fn default_table(r0: f64) -> Result<ContactTable, table::TableError> {
    table::generate(
        &default_wheel(),
        &default_rail(),
        &TableOptions {
            r0,
            y_max: 0.012,
            y_step: 1e-4,
            ..TableOptions::default()
        },
    )
}

/// The contact table of a scenario: its `[contact]` gauge, back-to-back and rail (the built-in S1002 wheel), at the
/// vehicle's wheel radius; with `yaw_max_mrad` (and `yaw_step_mrad`, default 1) a yaw dimension, interpolated in the
/// wheelset's yaw by the simulation.
///
/// The table is a function of the `[contact]` settings and the wheel radius alone: it is built once per process for
/// each pair of them (the last few are kept), so the cases of a sweep or a parameter study share it.
pub fn scenario_table(sc: &crate::scenario::Scenario) -> Result<ContactTable, table::TableError> {
    use std::sync::{Arc, Mutex};
    type Key = (crate::scenario::ContactSettings, u64);
    static MEMO: Mutex<Vec<(Key, Arc<ContactTable>)>> = Mutex::new(Vec::new());
    const KEEP: usize = 8;
    let r0 = sc.params.values[crate::layout::param::WHEELSET_WHEEL_RADIUS];
    let key = (sc.contact, r0.to_bits());
    let lock = || MEMO.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((_, t)) = lock().iter().find(|(k, _)| *k == key) {
        return Ok((**t).clone());
    }
    let t = build_scenario_table(sc.contact, r0)?;
    let mut memo = lock();
    if !memo.iter().any(|(k, _)| *k == key) {
        if memo.len() >= KEEP {
            memo.remove(0);
        }
        memo.push((key, Arc::new(t.clone())));
    }
    Ok(t)
}

fn build_scenario_table(
    c: crate::scenario::ContactSettings,
    r0: f64,
) -> Result<ContactTable, table::TableError> {
    use crate::scenario::RailChoice;
    if c == crate::scenario::ContactSettings::default() {
        return default_table(r0);
    }
    let rail = match c.rail {
        RailChoice::Uic60Benchmark => default_rail(),
        RailChoice::Uic60True => crate::contact::uic60_true_rail(),
    };
    let o = TableOptions {
        r0,
        gauge: c.gauge,
        flange_back: c.flange_back,
        rail_inclination: c.rail_inclination,
        y_max: 0.012,
        y_step: 1e-4,
        ..TableOptions::default()
    };
    if c.yaw_max > 0.0 {
        let n = (c.yaw_max / c.yaw_step).round() as i64;
        let yaws: Vec<f64> = (-n..=n).map(|k| k as f64 * c.yaw_step).collect();
        return Ok(table::generate_yaw(&default_wheel(), &rail, &o, &yaws)?.into_table());
    }
    table::generate(&default_wheel(), &rail, &o)
}

/// What a run left in either case: its history and summary, with the error when it failed.
pub type RunOutcome = Result<(History, RunSummary), (History, RunSummary, RunError)>;

/// A run's history and summary, and its error if it failed (a failed run keeps what it computed).
pub fn outcome(res: RunOutcome) -> (History, RunSummary, Option<RunError>) {
    match res {
        Ok((h, s)) => (h, s, None),
        Err((h, s, e)) => (h, s, Some(e)),
    }
}

/// The system of one variant (adapter friction pair) of a scenario.
pub fn system_config(sc: &Scenario, pair: (f64, f64), table: &ContactTable) -> SystemConfig {
    let mut friction = sc.friction;
    if let FrictionLaw::Xia(x) = &mut friction.adapter {
        x.mu_static = pair.0;
        x.mu_kinetic = pair.1;
    }
    SystemConfig {
        params: sc.params.clone(),
        friction,
        table: table.clone(),
        creep_law: CreepLaw::ShenHedrickElkins,
        wheel_rail_mu: sc.wheel_rail_mu,
        track: sc.track.clone(),
        irregularities: sc.irregularities.clone(),
        speed: sc.speed,
        start: 0.0,
        contact_damping: CONTACT_DAMPING,
    }
}

/// Runs one variant (adapter friction pair) of a scenario; `distance` may shorten it.
#[allow(clippy::result_large_err)]
// the error carries the history so far, on purpose: outputs are never lost Returns the history and the
/// summary; on a numerical failure the history so far and a summary with `error` set (and the error).
pub fn run_variant(
    sc: &Scenario,
    pair: (f64, f64),
    table: &ContactTable,
    distance: f64,
    opts: &Options,
    progress: Option<&indicatif::ProgressBar>,
) -> RunOutcome {
    run_variant_at(
        sc, pair, sc.speed, None, table, distance, opts, progress, None,
    )
}

/// A rule that may end a run before its distance: called with the history after each output sample and the track
/// positions of the two samples that can be the full run's last ([`crate::integrate::last_output_times`]);
/// true ends the run there (its summary's `distance_m` is then the distance run).
pub type StopRule<'a> = &'a dyn Fn(&History, [f64; 2]) -> bool;

/// As [`run_variant`] at `speed` (m/s) instead of the scenario's, optionally decelerating along `ramp` (then
/// the run ends at `distance` or when the ramp reaches its final speed, whichever comes first), and ending where
/// `stop` says so.
#[allow(clippy::result_large_err, clippy::too_many_arguments)] // as run_variant
pub fn run_variant_at(
    sc: &Scenario,
    pair: (f64, f64),
    speed: f64,
    ramp: Option<crate::system::Ramp>,
    table: &ContactTable,
    distance: f64,
    opts: &Options,
    progress: Option<&indicatif::ProgressBar>,
    stop: Option<StopRule<'_>>,
) -> RunOutcome {
    let mut cfg = system_config(sc, pair, table);
    cfg.speed = speed;
    let layout = ElementLayout::new();
    let mut summary = RunSummary {
        case: sc.case.clone(),
        adapter_mu_static: pair.0,
        adapter_mu_kinetic: pair.1,
        speed_m_s: speed,
        distance_m: distance,
        wall_time_s: 0.0,
        steps: 0,
        rejected_steps: 0,
        rhs_evaluations: 0,
        jacobian_evaluations: 0,
        factorisations: 0,
        adapters: Vec::new(),
        wedges: Vec::new(),
        error: None,
        max_carbody_lat_acc_m_s2: 0.0,
        mean_wheelset_1_y_m: 0.0,
        integrator: opts.method.name(),
        fixed_step_ms: None,
    };
    let mut hist = History::default();
    let (mut sys, mut x) = match System::new(cfg) {
        Ok(v) => v,
        Err(e) => {
            summary.error = Some(e.to_string());
            return Err((hist, summary, e.into()));
        }
    };
    sys.ramp = ramp;
    let names: Vec<String> = layout
        .adapter_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let wheels: Vec<String> = layout.wheel_names().iter().map(|s| s.to_string()).collect();
    let mut header = vec!["t_s".to_string(), "s_m".into(), "speed_m_s".into()];
    for n in &names {
        for c in [
            "flong_N",
            "flat_N",
            "fres_N",
            "fstatic_N",
            "fkinetic_N",
            "state",
            "dx_m",
            "dy_m",
        ] {
            header.push(format!("{n}_{c}"));
        }
    }
    let wedges: Vec<String> = layout.wedge_names().iter().map(|s| s.to_string()).collect();
    for n in &wedges {
        for c in ["fz_N", "normal_N", "state", "slope", "zy_m", "zz_m", "u_m"] {
            header.push(format!("{n}_{c}"));
        }
    }
    for n in &names {
        header.push(format!("{n}_zx_m"));
        header.push(format!("{n}_zy_m"));
    }
    for w in 1..=4 {
        header.push(format!("wheelset_{w}_y_m"));
        header.push(format!("wheelset_{w}_yaw_rad"));
    }
    for w in &wheels {
        header.push(format!("{w}_Y_N"));
        header.push(format!("{w}_Q_N"));
        header.push(format!("{w}_YQ"));
    }
    header.push("carbody_lat_acc_m_s2".into());
    hist.header = header;
    let ws_y: Vec<usize> = crate::layout::WHEELSETS
        .iter()
        .map(|&w| crate::layout::dof(w, crate::layout::Dof::Y))
        .collect();
    let duration = match ramp {
        None => distance / speed,
        Some(r) => {
            // the time at which the decelerating frame has covered `distance`, or the ramp's end
            let t_end = (speed - r.final_speed).max(0.0) / r.deceleration;
            let s_end = speed * t_end - 0.5 * r.deceleration * t_end * t_end;
            if s_end >= distance {
                let disc = (speed * speed - 2.0 * r.deceleration * distance).max(0.0);
                (speed - disc.sqrt()) / r.deceleration
            } else {
                t_end
            }
        }
    };
    if let Some(r) = ramp {
        summary.distance_m = sys.distance(duration) - sys.distance(0.0);
        log::debug!(
            "ramp {} -> {} m/s over {:.1} m",
            speed,
            r.final_speed,
            summary.distance_m
        );
    }
    let dt_out = sc.output_interval / speed;
    // the track positions of the samples that can be the last
    let ends =
        crate::integrate::last_output_times(0.0, duration, dt_out).map(|tl| sys.distance(tl));
    let mut stopped = false;
    let mut ros2 = Ros2::new(*opts);
    let res = ros2.integrate_until(&mut sys, &mut x, 0.0, duration, dt_out, |t, x, s| {
        let o = &s.observed;
        let mut row = Vec::with_capacity(hist.header.len());
        row.push(t);
        row.push(s.distance(t));
        row.push(s.speed_at(t));
        for k in 0..8 {
            let f = o.adapter_force[k];
            let n = o.adapter_normal[k];
            row.extend([f[0], f[1], f[0].hypot(f[1]), pair.0 * n, pair.1 * n]);
            row.push(match o.adapter_mode[k] {
                Some(Mode::Stick) | Some(Mode::Smooth) | None => 0.0,
                Some(Mode::StaticLimit) => 1.0,
                Some(Mode::Slip) => 2.0,
            });
            row.extend(o.adapter_disp[k]);
        }
        let code = |m: Option<Mode>| match m {
            Some(Mode::Stick) | Some(Mode::Smooth) | None => 0.0,
            Some(Mode::StaticLimit) => 1.0,
            Some(Mode::Slip) => 2.0,
        };
        for k in 0..8 {
            let zc = crate::system::Z_WEDGE + 3 * k;
            row.push(o.wedge_force[k][1]);
            row.push(o.wedge_normal[k][0] + o.wedge_normal[k][1]);
            row.push(code(o.wedge_mode[k]));
            row.push(match o.wedge_slope[k] {
                Some(crate::friction::SlopeMode::Down) => -1.0,
                Some(crate::friction::SlopeMode::Up) => 1.0,
                _ => 0.0,
            });
            row.push(x[zc]);
            row.push(x[zc + 1]);
            row.push(x[zc + 2]);
        }
        for k in 0..8 {
            let zc = crate::system::Z_ADAPTER + 2 * k;
            row.push(x[zc]);
            row.push(x[zc + 1]);
        }
        for &i in &ws_y {
            row.push(x[i]);
            row.push(x[i + 4]);
        }
        for w in 0..8 {
            let sgn = if w % 2 == 0 { 1.0 } else { -1.0 };
            let (y, q) = (o.wheel_y[w], o.wheel_q[w]);
            row.extend([y, q, if q > 0.0 { -sgn * y / q } else { 0.0 }]);
        }
        row.push(o.carbody_lat_acc);
        hist.rows.push(row);
        if let Some(p) = progress {
            p.set_position(s.distance(t).max(0.0) as u64);
        }
        if let Some(rule) = stop {
            if rule(&hist, ends) {
                stopped = true;
                return std::ops::ControlFlow::Break(());
            }
        }
        std::ops::ControlFlow::Continue(())
    });
    if stopped {
        if let (Some(first), Some(last)) = (hist.rows.first(), hist.rows.last()) {
            summary.distance_m = last[1] - first[1];
        }
    }
    // the statistics until the failure too
    fill_summary(&mut summary, &ros2.stats(), &hist, &names, &wedges, &sys);
    match res {
        Ok(_) => Ok((hist, summary)),
        Err(e) => {
            summary.error = Some(crate::error_chain(&e));
            Err((hist, summary, e.into()))
        }
    }
}

/// Fractions of the samples in the stick (0), static-limit (1) and slip (2) states.
fn mode_fractions(state: &[f64]) -> [f64; 3] {
    let n = state.len().max(1) as f64;
    let count = |lo: f64, hi: f64| state.iter().filter(|&&s| s >= lo && s < hi).count() as f64 / n;
    [count(-0.5, 0.5), count(0.5, 1.5), count(1.5, 2.5)]
}

/// Total variation of a sampled path in one or two components.
fn travel(a: &[f64], b: Option<&[f64]>) -> f64 {
    (1..a.len())
        .map(|k| {
            let da = a[k] - a[k - 1];
            let db = b.map_or(0.0, |b| b[k] - b[k - 1]);
            da.hypot(db)
        })
        .sum()
}

fn fill_summary(
    summary: &mut RunSummary,
    st: &Stats,
    hist: &History,
    names: &[String],
    wedges: &[String],
    sys: &System,
) {
    summary.wall_time_s = st.wall_time_s;
    summary.steps = st.steps;
    summary.rejected_steps = st.rejected;
    summary.rhs_evaluations = st.rhs_evals;
    summary.jacobian_evaluations = st.jac_evals;
    summary.fixed_step_ms = st.fixed_step.map(|h| 1e3 * h);
    summary.factorisations = st.factorisations;
    let n = hist.rows.len().max(1) as f64;
    for name in names {
        let col = |c: &str| hist.column(&format!("{name}_{c}")).unwrap_or_default();
        let fr = mode_fractions(&col("state"));
        let maxabs = |v: Vec<f64>| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        summary.adapters.push(AdapterSummary {
            name: name.clone(),
            stuck_fraction: fr[0],
            static_limit_fraction: fr[1],
            slip_fraction: fr[2],
            slider_travel_m: travel(&col("zx_m"), Some(&col("zy_m"))),
            max_rel_disp_long_m: maxabs(col("dx_m")),
            max_rel_disp_lat_m: maxabs(col("dy_m")),
            hit_stop: false,
        });
    }
    for name in wedges {
        let col = |c: &str| hist.column(&format!("{name}_{c}")).unwrap_or_default();
        let fr = mode_fractions(&col("state"));
        let normal = col("normal_N");
        let slope = col("slope");
        summary.wedges.push(WedgeSummary {
            name: name.clone(),
            stuck_fraction: fr[0],
            static_limit_fraction: fr[1],
            slip_fraction: fr[2],
            slider_travel_m: travel(&col("zy_m"), Some(&col("zz_m"))),
            slope_travel_fraction: slope.iter().filter(|s| **s != 0.0).count() as f64 / n,
            slope_travel_m: travel(&col("u_m"), None),
            min_normal_force_n: normal.iter().cloned().fold(f64::INFINITY, f64::min),
            max_normal_force_n: normal.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        });
    }
    // stops: from the clearances, by the recorded displacements
    let c = sys.cfg.friction.clearance;
    for a in summary.adapters.iter_mut() {
        a.hit_stop = a.max_rel_disp_long_m > c.long || a.max_rel_disp_lat_m > c.lat;
    }
    if let Some(acc) = hist.column("carbody_lat_acc_m_s2") {
        summary.max_carbody_lat_acc_m_s2 = acc.iter().fold(0.0, |m, x| m.max(x.abs()));
    }
    if let Some(y) = hist.column("wheelset_1_y_m") {
        summary.mean_wheelset_1_y_m = y.iter().sum::<f64>() / n;
    }
}

/// Writes a run's outputs into `dir`: `history.csv`, `history.parquet` (the same columns), the plots,
/// `summary.json`, each atomically.
pub fn write_outputs(dir: &Path, hist: &History, summary: &RunSummary) -> Result<(), RunError> {
    let w = |name: &str, text: &str| {
        write_atomic(&dir.join(name), text).map_err(|error| RunError::Io {
            file: dir.join(name),
            error,
        })
    };
    w("history.csv", &hist.to_csv())?;
    crate::output::write_parquet_atomic(&dir.join("history.parquet"), &hist.header, &hist.rows)?;
    let s = hist.column("s_m").unwrap_or_default();
    let col = |c: &str| hist.column(c).unwrap_or_default();
    let xy = |v: Vec<f64>, scale: f64| -> Vec<(f64, f64)> {
        s.iter().zip(v).map(|(a, b)| (*a, b * scale)).collect()
    };
    let a = "adapter_1R";
    let title_mu = format!(
        "(adapter friction {}/{})",
        summary.adapter_mu_static, summary.adapter_mu_kinetic
    );
    let plots = [
        (
            "friction_forces.svg",
            format!("Friction forces, right adapter of the leading wheelset {title_mu}"),
            "force [kN]",
            vec![
                Series {
                    name: "longitudinal",
                    points: xy(col(&format!("{a}_flong_N")), 1e-3),
                },
                Series {
                    name: "lateral",
                    points: xy(col(&format!("{a}_flat_N")), 1e-3),
                },
            ],
        ),
        (
            "resultant_friction.svg",
            format!("Resultant friction force against the static and kinetic limits {title_mu}"),
            "force [kN]",
            vec![
                Series {
                    name: "resultant",
                    points: xy(col(&format!("{a}_fres_N")), 1e-3),
                },
                Series {
                    name: "static limit mu_s N",
                    points: xy(col(&format!("{a}_fstatic_N")), 1e-3),
                },
                Series {
                    name: "kinetic limit mu_k N",
                    points: xy(col(&format!("{a}_fkinetic_N")), 1e-3),
                },
            ],
        ),
        (
            "relative_displacement.svg",
            format!("Relative displacement of frame and adapter, right side {title_mu}"),
            "displacement [mm]",
            vec![
                Series {
                    name: "longitudinal",
                    points: xy(col(&format!("{a}_dx_m")), 1e3),
                },
                Series {
                    name: "lateral",
                    points: xy(col(&format!("{a}_dy_m")), 1e3),
                },
            ],
        ),
        (
            "wheelset_lateral.svg",
            format!("Lateral displacement of the first and second wheelsets {title_mu}"),
            "lateral displacement [mm]",
            vec![
                Series {
                    name: "wheelset 1",
                    points: xy(col("wheelset_1_y_m"), 1e3),
                },
                Series {
                    name: "wheelset 2",
                    points: xy(col("wheelset_2_y_m"), 1e3),
                },
            ],
        ),
    ];
    for (file, title, ylabel, series) in plots {
        if s.len() < 2 {
            break;
        }
        let svg = line_plot_svg(&title, "distance [m]", ylabel, &series)?;
        crate::output::write_plot(&dir.join(file.trim_end_matches(".svg")), &svg)?;
    }
    let json = serde_json::to_string_pretty(summary).expect("summary serialises");
    w("summary.json", &json)?;
    Ok(())
}
