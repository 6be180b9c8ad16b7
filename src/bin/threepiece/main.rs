//! The threepiece command line: parses the arguments ([`args`]), checks the numbers it is given (naming the
//! argument), and dispatches to the library's studies ([`threepiece::study`]), which compute and write.
//!
//! Exit codes: 0 success, 1 a run that failed (bad input file or value, numerical failure), 2 a bad command line
//! (clap: an unknown command or option, a value that does not parse, a choice not among the listed ones).

mod args;

use anyhow::{Context, Result};
use args::*;
use clap::Parser;
use std::io::Write;
use std::path::Path;
use threepiece::contact::conicity::DeltaR;
use threepiece::contact::load_profile;
use threepiece::contact::table;
use threepiece::equilibrium;
use threepiece::layout::{self, ElementLayout};
use threepiece::params::Params;
use threepiece::scenario::Scenario;
use threepiece::stability::{MAX_SPEED, MIN_SPEED};
use threepiece::study::{self, linear::SpeedSearch};
use threepiece::wagon::Wagon;

fn main() -> std::process::ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let cli = Cli::parse();
    // SIGTERM / SIGINT: runs stop at their next step and keep their outputs (a second signal ends at once)
    if let Err(e) = threepiece::interrupt::install() {
        log::warn!("cannot install the signal handlers: {e}");
    }
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // one readable line: the error and its causes, no backtrace
            eprintln!("threepiece: error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        None => {
            // the paper's cases into out/<case>; a case that fails does not stop the others
            let mut failed = Vec::new();
            for (case, _, _) in threepiece::scenario::BUILTIN {
                let args = RunArgs {
                    case: case.to_string(),
                    out: Path::new("out").join(case),
                    distance_m: None,
                    rtol: None,
                    jac_age: None,
                    energy_norm: false,
                    lock: Default::default(),
                    integrator: None,
                    step_ms: None,
                };
                if let Err(e) = run_case(&args) {
                    eprintln!("threepiece: error: {e:#}");
                    failed.push(*case);
                }
                // a signal stops the whole job, not only the case it arrived in
                if threepiece::interrupt::requested() {
                    break;
                }
            }
            anyhow::ensure!(
                failed.is_empty(),
                "case(s) {} failed (their outputs so far are in out/)",
                failed.join(", ")
            );
        }
        Some(Command::Equilibrium { params, out }) => equilibrium_report(&params, &out)?,
        Some(Command::Run(a)) => run_case(&a)?,
        Some(Command::Cases { print: None }) => {
            let mut so = std::io::stdout().lock();
            for (name, desc, _) in threepiece::scenario::BUILTIN {
                writeln!(so, "{name:6} {desc}")?;
            }
        }
        Some(Command::Cases { print: Some(name) }) => {
            let cases = threepiece::scenario::BUILTIN;
            let Some((_, _, text)) = cases.iter().find(|(n, _, _)| *n == name) else {
                anyhow::bail!(
                    "cases --print {name}: no such built-in case (known: {})",
                    cases
                        .iter()
                        .map(|(n, _, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            };
            write!(std::io::stdout().lock(), "{}", text.trim_start())?;
        }
        Some(Command::ContactTable(a)) => contact_table(&a)?,
        Some(Command::Eigen(a)) => eigen(&a)?,
        Some(Command::ParameterStudy(a)) => parameter_study(&a)?,
        Some(Command::CriticalSpeed(a)) => critical_speed(&a)?,
        Some(Command::Conicity(a)) => conicity(&a)?,
        Some(Command::TruckTest(a)) => truck_test(&a)?,
        Some(Command::Profiles) => profiles()?,
        Some(Command::Info { params }) => info(&params)?,
        Some(Command::Sweep(a)) => sweep(&a)?,
        Some(Command::Sensitivity(a)) => sensitivity(&a)?,
        Some(Command::Merge(a)) => {
            let t = threepiece::sweep::merge::merge(&a.dirs, &a.out)?;
            log::info!("merged {} cases into {}", t.rows(), a.out.display());
        }
    }
    Ok(())
}

/// A progress bar of `len` `unit`s with a message in front (indicatif).
fn progress_bar(len: u64, unit: &str, msg: String) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new(len);
    let template = format!("{{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{elapsed}})");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        pb.set_style(style);
    }
    pb.set_message(msg);
    pb
}

fn contact_table(a: &ContactTableArgs) -> Result<()> {
    let yaw = match (a.yaw_max_mrad, a.yaw_step_mrad) {
        (Some(max), Some(step)) => Some(study::contact::YawRange {
            max_rad: max * 1e-3,
            step_rad: step * 1e-3,
        }),
        _ => None,
    };
    study::contact::contact_table(&a.wheel, &a.rail, &a.geometry.options()?, yaw, &a.out)?;
    Ok(())
}

fn conicity(a: &ConicityArgs) -> Result<()> {
    let (dr, name) = if let Some(f) = &a.delta_r {
        let text = std::fs::read_to_string(f)
            .with_context(|| format!("{}: cannot read the Delta-r file", f.display()))?;
        let pts = threepiece::contact::profile::parse_two_column(&text, &f.display().to_string())?;
        let dr = DeltaR::new(pts.iter().map(|(y, d)| (y * 1e-3, d * 1e-3)).collect())
            .with_context(|| format!("{}", f.display()))?;
        (dr, f.display().to_string())
    } else if let (Some(w), Some(r)) = (&a.wheel, &a.rail) {
        let t = table::generate(&load_profile(w)?, &load_profile(r)?, &a.geometry.options()?)?;
        (DeltaR::new(t.delta_r())?, format!("{w} on {r}"))
    } else {
        anyhow::bail!("give either --delta-r FILE or --wheel W --rail R");
    };
    let amplitudes: Vec<f64> = parse_range(&a.amplitudes_mm)?
        .into_iter()
        .map(|mm| mm * 1e-3)
        .collect();
    let curve = study::contact::conicity_curve(&dr, &amplitudes, &name);
    std::io::stdout()
        .lock()
        .write_all(curve.to_csv().as_bytes())?;
    if let Some(stem) = &a.plot {
        curve.write_plot(stem)?;
    }
    Ok(())
}

fn equilibrium_report(set: &str, out: &Path) -> Result<()> {
    let params = Params::builtin_or_file(set)?;
    let mut wagon = Wagon::new(&params);
    let eq = equilibrium::at_rest(&mut wagon)?;
    let layout = ElementLayout::new();
    let weight = params.total_mass() * threepiece::GRAVITY;
    let mut csv = String::from("element,load_N\n");
    for (n, q) in layout.wheel_names().iter().zip(&eq.wheel_loads) {
        csv += &format!("{n},{q:.3}\n");
    }
    for (n, q) in layout.adapter_names().iter().zip(&eq.adapter_loads) {
        csv += &format!("{n},{q:.3}\n");
    }
    let name = Path::new(set)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(set);
    let path = out.join(format!("equilibrium_{name}.csv"));
    threepiece::output::write_atomic(&path, &csv)
        .with_context(|| format!("writing {}", path.display()))?;
    let sum: f64 = eq.wheel_loads.iter().sum();
    let mut so = std::io::stdout().lock();
    writeln!(so, "{} ({}): weight {:.1} kN, wheel loads sum {:.1} kN, each {:.2} kN, adapter loads {:.2} kN; car body sinks {:.1} mm; {} Newton iterations -> {}",
        set, params.source.display(), weight / 1e3, sum / 1e3, eq.wheel_loads[0] / 1e3, eq.adapter_loads[0] / 1e3,
        -1e3 * eq.q[layout::dof(layout::body::CARBODY, layout::Dof::Z)], eq.iterations, path.display())?;
    Ok(())
}

fn eigen(a: &EigenArgs) -> Result<()> {
    anyhow::ensure!(
        a.speed.is_finite() && a.speed >= MIN_SPEED && a.speed <= MAX_SPEED,
        "--speed {}: expected a speed from {MIN_SPEED} to {MAX_SPEED} m/s (the linearised creep forces grow as 1/V: \
         at rest the wheel/rail coupling is singular)",
        a.speed
    );
    let sc = Scenario::load(&a.case)?;
    let modes = study::linear::eigen(&sc, &a.linear.choice(), a.speed, a.curve.curve()?)?;
    let mut so = std::io::stdout().lock();
    writeln!(so, "re,im,freq_hz,damping_ratio,label")?;
    for m in &modes {
        writeln!(
            so,
            "{:.9e},{:.9e},{:.6},{:.6},{}",
            m.eigenvalue.re, m.eigenvalue.im, m.freq_hz, m.damping_ratio, m.label
        )?;
    }
    Ok(())
}

/// The speed range of a search (`--v-min`, `--v-max`) and the step and tolerance given on the command line.
fn check_speed_range(v_min: f64, v_max: f64, step: Option<f64>, tol: Option<f64>) -> Result<()> {
    use threepiece::stability::{
        grid_step_ok, speed_range_ok, tolerance_ok, MAX_GRID_SPEEDS, MIN_TOLERANCE,
    };
    anyhow::ensure!(
        speed_range_ok(v_min, v_max),
        "--v-min {v_min} --v-max {v_max}: expected {MIN_SPEED} <= v-min < v-max <= {MAX_SPEED} m/s"
    );
    if let Some(v) = step {
        anyhow::ensure!(
            grid_step_ok(v_max - v_min, v),
            "--v-step {v}: expected a positive value (m/s), at most {MAX_GRID_SPEEDS} speeds over the range"
        );
    }
    if let Some(v) = tol {
        anyhow::ensure!(
            tolerance_ok(v_max - v_min, v),
            "--tol {v}: expected at least {MIN_TOLERANCE:e} m/s (and at most 1e9 times less than the range)"
        );
    }
    Ok(())
}

fn critical_speed(a: &CriticalArgs) -> Result<()> {
    let mut sc = Scenario::load(&a.case)?;
    if let Some(m) = a.integrator {
        anyhow::ensure!(
            a.method == Method::Nonlinear,
            "--integrator {}: the integrator applies to --method nonlinear (the linear method integrates nothing)",
            m.name()
        );
    }
    integrator_args(&mut sc, &a.lock, a.integrator)?;
    if let Some(rtol) = a.rtol {
        anyhow::ensure!(
            a.method == Method::Nonlinear,
            "--rtol {rtol}: the integrator's tolerance applies to --method nonlinear (the linear method integrates \
             nothing)"
        );
        sc.rtol = checked_rtol(rtol)?;
    }
    let st = &mut sc.stability;
    st.v_min = a.v_min.unwrap_or(st.v_min);
    st.v_max = a.v_max.unwrap_or(st.v_max);
    check_speed_range(st.v_min, st.v_max, a.v_step, a.tol)?;
    let (v_min, v_max) = (st.v_min, st.v_max);
    let choice = a.linear.choice();
    match (a.method, a.curve.curve()?) {
        (Method::Linear, Some(curve)) => {
            let search = SpeedSearch {
                v_min,
                v_max,
                step: a.v_step.unwrap_or(2.0),
                tol: a.tol.unwrap_or(0.01),
            };
            let mut r = study::linear::curving_critical_speed(&sc, &choice, curve, &search)?;
            r.case = a.case.clone();
            r.write(&a.out)?;
            log::info!(
                "case {} in the curve (R {:.0} m, {:.0} mm): linear critical speed {} ({}), {} speeds",
                a.case,
                1.0 / curve.curvature_1_m.abs(),
                1e3 * curve.superelevation_m,
                study::speed_or_none(r.critical_speed_m_s, v_max),
                r.mode_label,
                r.speeds_tried.len()
            );
        }
        (Method::Linear, None) => {
            let search = SpeedSearch {
                v_min,
                v_max,
                step: a.v_step.unwrap_or(1.0),
                tol: a.tol.unwrap_or(0.01),
            };
            let report = study::linear::critical_speed(&sc, &choice, &search)?;
            std::fs::create_dir_all(&a.out)
                .with_context(|| format!("creating {}", a.out.display()))?;
            threepiece::stability::write_linear_study(&a.out, &a.case, &report)?;
            log::info!(
                "case {}: linear critical speed {} ({}), {} speeds, into {}",
                a.case,
                study::speed_or_none(report.critical.critical_speed_m_s, v_max),
                report.mode_label,
                report.critical.speeds_tried.len(),
                a.out.display()
            );
        }
        (Method::Nonlinear, _) => {
            st.v_step = a.v_step.unwrap_or(st.v_step);
            st.tolerance = a.tol.unwrap_or(st.tolerance);
            // the pairs are searched at the same time: one bar each
            let bars = indicatif::MultiProgress::new();
            let report = study::nonlinear::critical_speed(&sc, a.ramp, &a.out, |n, pair| {
                bars.add(progress_bar(
                    n as u64,
                    "simulations",
                    format!(
                        "case {} adapters {}/{}: nonlinear critical speed",
                        sc.case, pair.0, pair.1
                    ),
                ))
            })?;
            report.write(&a.out)?;
        }
    }
    Ok(())
}

fn parameter_study(a: &StudyArgs) -> Result<()> {
    let pairs = parse_pairs(&a.pairs)?;
    let mut base = Scenario::load(&a.case)?;
    integrator_args(&mut base, &a.lock, a.integrator)?;
    let vehicles: Vec<String> = a
        .vehicles
        .split(',')
        .map(|v| v.trim().to_string())
        .collect();
    let pb = progress_bar(
        (pairs.len() * vehicles.len()) as u64,
        "searches",
        "parameter study".into(),
    );
    let report = study::parameter::run(&base, &vehicles, &pairs, Some(&pb))?;
    pb.finish_and_clear();
    report.write(&a.out)?;
    Ok(())
}

/// A relative tolerance given on the command line, in the range the scenario files take.
fn checked_rtol(rtol: f64) -> Result<f64> {
    anyhow::ensure!(
        rtol.is_finite() && rtol > 0.0 && rtol <= 0.1,
        "--rtol {rtol}: expected a relative tolerance in (0, 0.1]"
    );
    Ok(rtol)
}

/// The command line's locking and integrator over the scenario's (`Scenario::method` then gives the default for
/// that locking: auto, or ros2 where it locks), refusing the locking with an explicit method.
fn integrator_args(
    sc: &mut Scenario,
    lock: &LockArgs,
    integrator: Option<threepiece::integrate::Method>,
) -> Result<()> {
    sc.lock_modes = lock.apply(sc.lock_modes);
    if integrator.is_some() {
        sc.method = integrator;
    }
    no_lock_with_explicit(sc.method(), sc.lock_modes)
}

/// Refuses the friction branches' locking with an explicit integrator, which evaluates each stage's own.
fn no_lock_with_explicit(method: threepiece::integrate::Method, lock: bool) -> Result<()> {
    anyhow::ensure!(
        !lock || method.takes_locking(),
        "integrator {}: an explicit method (bs32 and rk4, and auto, which runs bs32 in turns) evaluates each \
         stage's own friction branches, so locking them (--lock-modes, or the scenario's `[integrator] lock_modes = \
         true`) does not apply; pass --no-lock-modes",
        method.name()
    );
    Ok(())
}

/// The explicit integrators' settings (`--integrator rk4|bs32`, `--step-ms`), and the refusal of the settings that
/// do not apply to the chosen integrator (the locking's: [`integrator_args`]).
fn explicit_options(a: &RunArgs, opts: &mut threepiece::integrate::Options) -> Result<()> {
    let method = opts.method;
    let name = method.name();
    if !method.is_explicit() {
        anyhow::ensure!(
            a.step_ms.is_none(),
            "--step-ms: a fixed step is for the explicit integrators (`--integrator rk4` or `bs32`); {name} sets \
             its steps by the tolerance (--rtol)"
        );
        return Ok(());
    }
    anyhow::ensure!(
        a.jac_age.is_none(),
        "--jac-age: the explicit integrator {name} reuses no Jacobian between steps"
    );
    if let Some(ms) = a.step_ms {
        anyhow::ensure!(
            ms.is_finite() && ms > 0.0 && ms <= 10.0,
            "--step-ms {ms}: expected a step in (0, 10] ms"
        );
        opts.fixed_step = Some(1e-3 * ms);
    }
    let fixed = opts.fixed_step.is_some() || method == threepiece::integrate::Method::Rk4;
    anyhow::ensure!(
        !(fixed && a.rtol.is_some()),
        "--rtol: {name} with fixed steps has no tolerance; set the step with --step-ms"
    );
    anyhow::ensure!(
        !(fixed && a.energy_norm),
        "--energy-norm: {name} with fixed steps has no error norm"
    );
    let default_rtol = threepiece::integrate::Options::default().rtol;
    if fixed && opts.rtol != default_rtol {
        log::warn!(
            "the scenario's [integrator] rtol = {:e} is not used: {name} takes fixed steps",
            opts.rtol
        );
    }
    Ok(())
}

fn run_case(a: &RunArgs) -> Result<()> {
    let mut sc = Scenario::load(&a.case)?;
    // the distance is checked by the study (`study::run::run`), before anything is built
    let distance = a.distance_m.unwrap_or(sc.distance);
    let rtol = checked_rtol(a.rtol.unwrap_or(sc.rtol))?;
    let mut opts = threepiece::integrate::Options::default().with_rtol(rtol);
    if let Some(a) = a.jac_age {
        anyhow::ensure!(a >= 1, "--jac-age must be at least 1");
        opts.jac_age_max = a;
    }
    opts.energy_norm = a.energy_norm;
    integrator_args(&mut sc, &a.lock, a.integrator)?;
    opts.lock_modes = sc.lock_modes;
    opts.method = sc.method();
    explicit_options(a, &mut opts)?;
    let settings = study::run::RunSettings {
        distance_m: distance,
        options: opts,
    };
    let multi = indicatif::MultiProgress::new();
    study::run::run(&sc, &settings, &a.out, |distance, pair, speed| {
        multi.add(progress_bar(
            distance as u64,
            "m",
            format!(
                "case {} adapters {}/{} at {speed} m/s",
                sc.case, pair.0, pair.1
            ),
        ))
    })?;
    Ok(())
}

fn truck_test(a: &TruckTestArgs) -> Result<()> {
    let friction = match &a.friction {
        Some(f) => threepiece::friction::FrictionParams::load(f)?,
        None => threepiece::friction::FrictionParams::builtin(),
    };
    let amp_mrad = a
        .amplitude_mrad
        .unwrap_or(study::truck::default_amplitude_mrad(a.test));
    anyhow::ensure!(
        amp_mrad.is_finite() && amp_mrad > 0.0 && amp_mrad <= 100.0,
        "--amplitude-mrad {amp_mrad}: expected a value above 0 and at most 100"
    );
    let r = study::truck::run(a.test, &a.params, &friction, a.truck, amp_mrad)?;
    r.write(&a.out)?;
    log::info!(
        "truck-test {}: elastic {:.3e} N m/rad, breakout {:?} N m, loop {:.2} J, max {:.0} N m -> {}",
        a.test.name(),
        r.elastic_stiffness,
        r.breakout_moment,
        r.loop_energy,
        r.max_moment,
        a.out.display()
    );
    Ok(())
}

fn profiles() -> Result<()> {
    let mut so = std::io::stdout().lock();
    writeln!(so, "name,kind,file,source,licence,description")?;
    for p in threepiece::contact::SHIPPED {
        let kind = match p.kind {
            threepiece::contact::profile::ProfileKind::Wheel => "wheel",
            threepiece::contact::profile::ProfileKind::Rail => "rail",
        };
        let q = |t: &str| format!("\"{}\"", t.replace('"', "'"));
        writeln!(
            so,
            "{},{kind},{},{},{},{}",
            p.name,
            p.file,
            q(p.source),
            q(p.licence),
            q(p.description)
        )?;
    }
    Ok(())
}

fn info(params: &str) -> Result<()> {
    let p = Params::builtin_or_file(params)?;
    let mut so = std::io::stdout().lock();
    writeln!(so, "state layout (q index: body.dof):")?;
    for i in 0..layout::N_DOF {
        writeln!(so, "  {i:2}  {}", layout::state_name(i))?;
    }
    writeln!(so, "parameters ({}):", p.source.display())?;
    for (info, v) in threepiece_generated::wagon::PARAMS.iter().zip(&p.values) {
        writeln!(
            so,
            "  {:32} {:>14} {:10} {}",
            info.name, v, info.unit, info.description
        )?;
    }
    Ok(())
}

fn sweep(a: &SweepArgs) -> Result<()> {
    use threepiece::sweep::{self, exec, Shard, Sweep};
    if let Some(j) = a.jobs {
        anyhow::ensure!(j >= 1, "--jobs {j}: expected at least 1");
    }
    let sw = Sweep::load(&a.file)?;
    if a.slurm {
        anyhow::ensure!(
            a.shard.is_none(),
            "--shard: not with --slurm (each array task takes its own)"
        );
        let shards = a.shards.unwrap_or(1);
        anyhow::ensure!(
            (1..=sw.cases.len()).contains(&shards),
            "--shards {shards}: expected 1 to {} (the sweep's cases)",
            sw.cases.len()
        );
        let s = sweep::slurm::submit(&sw, &a.out, shards, a.jobs.unwrap_or(1), a.wait)?;
        log::info!(
            "{} cases: job array {} ({}), merge job {} ({})",
            sw.cases.len(),
            s.array_job,
            s.array_script.display(),
            s.merge_job,
            s.merge_script.display()
        );
        if a.wait {
            // the merged table
            let path = a.out.join("results.csv");
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            std::io::stdout().lock().write_all(text.as_bytes())?;
        }
        return Ok(());
    }
    anyhow::ensure!(
        a.shards.is_none(),
        "--shards: only with --slurm (use --shard I/N to run one shard)"
    );
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::from_env()?.unwrap_or(Shard::ALL),
    };
    let pb = progress_bar(0, "cases", format!("sweep {}", a.file.display()));
    let res = exec::run(
        &sw,
        &a.out,
        &exec::RunOptions {
            shard,
            jobs: a.jobs,
        },
        Some(&pb),
    );
    pb.finish_and_clear();
    let o = res?;
    log::info!(
        "sweep {} shard {shard}: {} cases ({} complete before, {} run now, {} failed) -> {}",
        a.file.display(),
        o.total,
        o.reused,
        o.ran,
        o.failed,
        a.out.join("results.csv").display()
    );
    Ok(())
}

fn sensitivity(a: &SensitivityArgs) -> Result<()> {
    let sc = Scenario::load(&a.case)?;
    let st = &sc.stability;
    let search = SpeedSearch {
        v_min: a.v_min.unwrap_or(st.v_min),
        v_max: a.v_max.unwrap_or(st.v_max),
        step: a.v_step.unwrap_or(1.0),
        tol: a.tol.unwrap_or(0.01),
    };
    check_speed_range(search.v_min, search.v_max, a.v_step, a.tol)?;
    if let Some(v) = a.speed {
        anyhow::ensure!(
            (MIN_SPEED..=MAX_SPEED).contains(&v),
            "--speed {v}: expected a speed from {MIN_SPEED} to {MAX_SPEED} m/s"
        );
    }
    let opts = study::sensitivity::SensitivityOptions {
        choice: a.linear.choice(),
        search,
        speed: a.speed,
        params: a
            .params
            .as_deref()
            .map(|l| l.split(',').map(|n| n.trim().to_string()).collect()),
        rel_step: a.rel_step,
        derivatives: a.derivatives,
    };
    let r = study::sensitivity::run(&sc, &opts)?;
    r.write(&a.out)?;
    let top: Vec<String> = r
        .parameters
        .iter()
        .take(3)
        .map(|p| format!("{} {:+.3}", p.parameter, p.elasticity))
        .collect();
    log::info!(
        "case {}: {} at {:.2} m/s ({}), {} parameters in {:.2} s (linearisation and search {:.2} s); largest elasticities {} -> {}",
        a.case,
        if r.critical_speed_m_s.is_some() { "critical speed" } else { "damping ratio" },
        r.speed_m_s,
        r.mode_label,
        r.parameters.len(),
        r.sensitivity_wall_time_s,
        r.search_wall_time_s,
        top.join(", "),
        a.out.display()
    );
    Ok(())
}
