//! The threepiece command line.
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::{Path, PathBuf};
use threepiece::contact::conicity::DeltaR;
use threepiece::contact::profile::Profile;
use threepiece::contact::table::{self, TableOptions};
use threepiece::equilibrium::{self, StandIns};
use threepiece::layout::{self, ElementLayout};
use threepiece::output::Series;
use threepiece::params::Params;
use threepiece::wagon::{TrackInputs, Wagon};

/// Dynamics of freight wagons on three-piece trucks (the C66 model of Xia, Cole & Wolfs).
///
/// With no command, runs the paper's built-in cases (4.1, 4.2, 4.3, 4.4) into out/<case>.
#[derive(Parser)]
#[command(version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Static equilibrium on straight level track (wheel/rail contact and adapter friction as linear stand-ins).
    Equilibrium {
        /// Parameter set: `loaded`, `empty` (built in) or the path of a TOML parameter file.
        #[arg(long, default_value = "loaded")]
        params: String,
        /// Folder for equilibrium_<name>.csv.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
    /// Print the state layout, the element layout and the parameters of a parameter set.
    Info {
        #[arg(long, default_value = "loaded")]
        params: String,
    },
    /// Contact table (the paper's WRKIN) of a wheel and a rail profile, written as CSV with SVG plots of Delta-r,
    /// contact angles and contact positions beside it (TABLE_delta_r.svg, ...).
    ///
    /// W and R are profile files (.prw/.prr SIMPACK, else two columns y z in mm, SIMPACK axes: y to the field
    /// side, z down) or the built-in names `s1002` (the shipped Manchester benchmark S1002), `s1002-analytic`
    /// (EN 13715 definition) and `uic60` (the shipped Manchester UIC60, already inclined 1:40).
    ContactTable(ContactTableArgs),
    /// Run a built-in case (see `cases`) or a scenario file: time histories (history.csv, history.parquet), plots
    /// (SVG, PNG) and summary.json in --out. A case with several adapter friction pairs (or speeds) runs each, in
    /// parallel, into its own sub-folder (mu_<static>_<kinetic>, or mu_<static>_<kinetic>_v<speed>) and puts the
    /// first one's outputs, and a summary of all, in --out.
    Run(RunArgs),
    /// List the built-in cases.
    Cases,
    /// Eigenvalues of the wagon linearised about its centred equilibrium on straight track (or, with
    /// --curve-radius-m, about its steady curving state) at --speed, as CSV
    /// `re,im,freq_hz,damping_ratio,label` on standard output, one row per eigenvalue (one of each conjugate
    /// pair), least damped first. re, im in 1/s; label: the body group and coordinates that dominate the mode.
    Eigen(EigenArgs),
    /// Critical speed: `linear` (default) = the lowest speed at which an eigenvalue's damping crosses zero
    /// (bracketed on a speed grid, bisection to 0.01 m/s); `nonlinear` = simulation over the sinusoidal
    /// alignment of the paper's Fig. 21 then perfect track, at grid speeds in parallel until the leading
    /// wheelset's oscillation does not decay, refined by a parallel section search (--ramp adds the ramp-down
    /// procedure). Writes critical_speed.json (and plots) into --out.
    CriticalSpeed(CriticalArgs),
    /// Parameter study: the nonlinear critical speed (the procedure of `critical-speed --method nonlinear`) over a
    /// grid of adapter friction pairs, for the empty and the loaded wagon, on the track of a case (default 4.4).
    /// Writes parameter_study.csv, parameter_study.json and the plot parameter_study.svg/.png into --out.
    ParameterStudy(StudyArgs),
    /// Equivalent conicity (EN 15302, linear regression method) against amplitude, as CSV
    /// `amplitude_mm,tan_gamma_e`, from a Delta-r file (--delta-r) or from profiles (--wheel, --rail).
    Conicity(ConicityArgs),
    /// Virtual truck tests on a rig: `warp` (the bolster yawed against its side frames: the wedges' warp loop) or
    /// `rotation` (the truck yawed under the car body on its centre bowl and side bearers: EN 14363's bogie
    /// rotational resistance), through the quasi-static cycle 0 -> +A -> -A -> +A. Writes warp.csv / rotation.csv
    /// (`angle_rad,moment_Nm`), summary.json and a plot of the loop into --out.
    TruckTest(TruckTestArgs),
    /// List the shipped wheel and rail profiles (usable by name as --wheel / --rail) with their source and licence,
    /// as CSV `name,kind,file,source,licence,description`.
    Profiles,
}

#[derive(clap::Args)]
struct TruckTestArgs {
    /// `warp` or `rotation`
    test: String,
    /// vehicle parameters: `loaded`, `empty` (built in) or a TOML parameter file
    #[arg(long, default_value = "empty")]
    params: String,
    /// friction parameter file (default: the built-in params/friction.toml)
    #[arg(long)]
    friction: Option<PathBuf>,
    /// amplitude of the imposed angle (mrad); default 5 (warp), 30 (rotation)
    #[arg(long)]
    amplitude_mrad: Option<f64>,
    /// which truck: 1 (leading) or 2 (trailing)
    #[arg(long, default_value_t = 1)]
    truck: usize,
    /// output folder
    #[arg(long, default_value = "out/truck-test")]
    out: PathBuf,
}

#[derive(clap::Args)]
struct RunArgs {
    /// built-in case name (`threepiece cases`) or scenario file (TOML)
    case: String,
    /// output folder
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// run only this far (m) instead of the scenario's distance
    #[arg(long)]
    distance_m: Option<f64>,
    /// relative tolerance of the integrator (default: the scenario's, 1e-3)
    #[arg(long)]
    rtol: Option<f64>,
    /// steps between Jacobian evaluations of the integrator (default 20)
    #[arg(long)]
    jac_age: Option<usize>,
}

#[derive(clap::Args)]
struct LinearArgs {
    /// adapters in the linear model: `stuck` (stick spring and damper) or `sliding` (equivalent damping)
    #[arg(long, default_value = "stuck")]
    adapters: threepiece::stability::ElementState,
    /// wedge faces in the linear model: `stuck` or `sliding`
    #[arg(long, default_value = "stuck")]
    wedges: threepiece::stability::ElementState,
    /// centre bowls and side bearers in the linear model: `stuck` or `sliding`
    #[arg(long, default_value = "stuck")]
    bearings: threepiece::stability::ElementState,
    /// sliding velocity amplitude (m/s) for the equivalent damping 4 mu_k N / (pi v) of sliding elements
    #[arg(long, default_value_t = 0.05)]
    sliding_velocity: f64,
    /// which of the scenario's adapter friction pairs (0 = the first)
    #[arg(long, default_value_t = 0)]
    pair: usize,
    /// single elements to treat as sliding, comma separated (`adapter_1L,wedge_2R_front,bowl_1,sidebearer_1L`),
    /// whatever --adapters, --wedges and --bearings say
    #[arg(long)]
    sliding_elements: Option<String>,
}

#[derive(clap::Args)]
struct EigenArgs {
    /// built-in case name (`threepiece cases`) or scenario file (TOML): its vehicle and friction
    case: String,
    /// forward speed (m/s)
    #[arg(long)]
    speed: f64,
    #[command(flatten)]
    curve: CurveArgs,
    #[command(flatten)]
    linear: LinearArgs,
}

#[derive(clap::Args)]
struct CurveArgs {
    /// linearise about the steady curving state in a curve of this radius (m) instead of straight track
    #[arg(long)]
    curve_radius_m: Option<f64>,
    /// the curve's superelevation (mm), with --curve-radius-m
    #[arg(long, default_value_t = 0.0)]
    cant_mm: f64,
    /// the curve's direction, `left` or `right`, with --curve-radius-m
    #[arg(long, default_value = "left")]
    curve_direction: String,
}

impl CurveArgs {
    /// (curvature 1/m, superelevation m) of the curve, or None for straight track.
    fn curve(&self) -> Result<Option<(f64, f64)>> {
        let Some(r) = self.curve_radius_m else {
            return Ok(None);
        };
        anyhow::ensure!(
            r > 0.0,
            "--curve-radius-m {r}: expected a radius greater than zero (m)"
        );
        anyhow::ensure!(
            self.cant_mm >= 0.0,
            "--cant-mm {}: expected zero or more",
            self.cant_mm
        );
        let sign = match self.curve_direction.as_str() {
            "left" => 1.0,
            "right" => -1.0,
            d => anyhow::bail!("--curve-direction {d}: expected `left` or `right`"),
        };
        Ok(Some((sign / r, 1e-3 * self.cant_mm)))
    }
}

#[derive(clap::Args)]
struct CriticalArgs {
    /// built-in case name or scenario file (TOML)
    case: String,
    /// `linear` (eigenvalues) or `nonlinear` (simulation)
    #[arg(long, default_value = "linear")]
    method: String,
    /// output folder
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// speed range searched (m/s): lowest, highest, grid step (default: the scenario's [stability] table, else
    /// 2, 60 and 1 (linear) or 2 (nonlinear))
    #[arg(long)]
    v_min: Option<f64>,
    #[arg(long)]
    v_max: Option<f64>,
    #[arg(long)]
    v_step: Option<f64>,
    /// bracket tolerance (m/s); default 0.01 (linear), the scenario's (0.25) for nonlinear
    #[arg(long)]
    tol: Option<f64>,
    /// nonlinear: also run the ramp-down procedure from --v-max down to --v-min for comparison
    #[arg(long)]
    ramp: bool,
    /// linear only: the critical speed in a curve (a steady curving state at every speed tried)
    #[command(flatten)]
    curve: CurveArgs,
    #[command(flatten)]
    linear: LinearArgs,
}

#[derive(clap::Args)]
struct StudyArgs {
    /// the case whose track, irregularity and [stability] search are used
    #[arg(long, default_value = "4.4")]
    case: String,
    /// adapter friction pairs static/kinetic, comma separated
    #[arg(long, default_value = "0.5/0.4,0.4/0.3,0.3/0.25,0.25/0.2")]
    pairs: String,
    /// vehicles: built-in `empty`, `loaded` or parameter files, comma separated
    #[arg(long, default_value = "empty,loaded")]
    vehicles: String,
    /// output folder
    #[arg(long, default_value = "out/parameter_study")]
    out: PathBuf,
}

#[derive(clap::Args)]
struct ProfileArgs {
    /// track gauge (mm), measured --gauge-depth-mm below the rail top
    #[arg(long, default_value_t = 1435.0)]
    gauge_mm: f64,
    /// depth below the rail top at which the gauge is measured (mm)
    #[arg(long, default_value_t = 14.0)]
    gauge_depth_mm: f64,
    /// distance between the flange backs of the two wheels (mm)
    #[arg(long, default_value_t = 1360.0)]
    flange_back_mm: f64,
    /// lateral position of the flange back in the wheel file's coordinates (mm)
    #[arg(long, default_value_t = -70.0, allow_negative_numbers = true)]
    flange_back_position_mm: f64,
    /// nominal rolling radius (mm): the wheel radius at the profile's z = 0
    #[arg(long, default_value_t = 460.0)]
    r0_mm: f64,
    /// rail inclination applied to the rail profile, as an angle in rad or as `1:N`; 0 when the file is inclined
    #[arg(long, default_value = "0")]
    rail_inclination: String,
    /// largest wheelset shift (mm)
    #[arg(long, default_value_t = 10.0)]
    y_max_mm: f64,
    /// step of the wheelset shift (mm)
    #[arg(long, default_value_t = 0.1)]
    y_step_mm: f64,
}

#[derive(clap::Args)]
struct ContactTableArgs {
    /// wheel profile: file or built-in name
    #[arg(long)]
    wheel: String,
    /// rail profile: file or built-in name
    #[arg(long)]
    rail: String,
    /// output CSV
    #[arg(long)]
    out: PathBuf,
    /// add a yaw dimension: rows for every shift at every yaw from -Y to +Y mrad (with --yaw-step-mrad), a
    /// `yaw_rad` column first and `left_contact_x_mm`, `right_contact_x_mm` (the contact points ahead of the wheels'
    /// centres) last
    #[arg(long, requires = "yaw_step_mrad")]
    yaw_max_mrad: Option<f64>,
    /// step of the yaw angles (mrad)
    #[arg(long, requires = "yaw_max_mrad")]
    yaw_step_mrad: Option<f64>,
    #[command(flatten)]
    geometry: ProfileArgs,
}

#[derive(clap::Args)]
struct ConicityArgs {
    /// two columns: lateral shift y (mm), Delta r = r_left - r_right (mm); whitespace or comma separated
    #[arg(long, conflicts_with_all = ["wheel", "rail"])]
    delta_r: Option<PathBuf>,
    /// wheel profile (with --rail): the Delta-r function comes from their contact table
    #[arg(long, requires = "rail")]
    wheel: Option<String>,
    #[arg(long, requires = "wheel")]
    rail: Option<String>,
    /// amplitudes as FROM:STEP:TO (mm); the amplitude is half the peak-to-peak lateral motion
    #[arg(long, default_value = "1:0.1:7")]
    amplitudes_mm: String,
    /// also write the curve as a plot, STEM.svg and STEM.png (the CSV still goes to standard output)
    #[arg(long)]
    plot: Option<PathBuf>,
    #[command(flatten)]
    geometry: ProfileArgs,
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

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    threepiece::output::write_atomic(path, text)
        .with_context(|| format!("writing {}", path.display()))
}

fn load_profile(name: &str) -> Result<Profile> {
    if name == "s1002-analytic" {
        return Ok(threepiece::contact::profile::s1002(1e-4));
    }
    if let Some(s) = threepiece::contact::shipped(name) {
        return Ok(s.profile()?);
    }
    Ok(threepiece::contact::profile::read_profile(Path::new(name))?)
}

fn parse_inclination(s: &str) -> Result<f64> {
    if let Some((a, b)) = s.split_once(':') {
        let (a, b): (f64, f64) = (a.trim().parse()?, b.trim().parse()?);
        anyhow::ensure!(
            b > 0.0 && a >= 0.0,
            "--rail-inclination `{s}`: expected 1:N with N > 0"
        );
        Ok((a / b).atan())
    } else {
        s.trim()
            .parse::<f64>()
            .with_context(|| format!("--rail-inclination `{s}`: expected an angle in rad or 1:N"))
    }
}

impl ProfileArgs {
    fn options(&self) -> Result<TableOptions> {
        for (name, v) in [
            ("--gauge-mm", self.gauge_mm),
            ("--r0-mm", self.r0_mm),
            ("--y-step-mm", self.y_step_mm),
            ("--flange-back-mm", self.flange_back_mm),
        ] {
            anyhow::ensure!(
                v.is_finite() && v > 0.0,
                "{name} = {v}: expected a positive length in mm"
            );
        }
        anyhow::ensure!(
            self.y_max_mm >= 0.0 && self.gauge_depth_mm >= 0.0,
            "--y-max-mm and --gauge-depth-mm must not be negative"
        );
        Ok(TableOptions {
            gauge: self.gauge_mm * 1e-3,
            gauge_depth: self.gauge_depth_mm * 1e-3,
            flange_back: self.flange_back_mm * 1e-3,
            flange_back_position: self.flange_back_position_mm * 1e-3,
            r0: self.r0_mm * 1e-3,
            rail_inclination: parse_inclination(&self.rail_inclination)?,
            y_max: self.y_max_mm * 1e-3,
            y_step: self.y_step_mm * 1e-3,
            ..TableOptions::default()
        })
    }
}

fn contact_table(a: &ContactTableArgs) -> Result<()> {
    let (w, r) = (load_profile(&a.wheel)?, load_profile(&a.rail)?);
    if let Some(d) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let t = if let (Some(ymax), Some(step)) = (a.yaw_max_mrad, a.yaw_step_mrad) {
        anyhow::ensure!(
            (0.0..=200.0).contains(&ymax),
            "--yaw-max-mrad {ymax}: expected 0 to 200 mrad"
        );
        anyhow::ensure!(
            step.is_finite() && step > 0.0 && ymax / step <= 500.0,
            "--yaw-step-mrad {step}: expected a positive step, at most 500 steps to --yaw-max-mrad"
        );
        let n = (ymax / step).round() as i64;
        let yaws: Vec<f64> = (-n..=n).map(|k| k as f64 * step * 1e-3).collect();
        let started = std::time::Instant::now();
        let yt = table::generate_yaw(&w, &r, &a.geometry.options()?, &yaws)?;
        log::info!(
            "{} shifts x {} yaw angles in {:.2} s",
            yt.tables[0].rows.len(),
            yaws.len(),
            started.elapsed().as_secs_f64()
        );
        yt.write(&a.out)?;
        yt.at_zero().clone()
    } else {
        let t = table::generate(&w, &r, &a.geometry.options()?)?;
        t.write(&a.out)?;
        t
    };
    let stem = a.out.with_extension("");
    let mm = |x: f64| x * 1e3;
    let plots: [(&str, &str, &str, Vec<Series>); 3] = [
        (
            "delta_r",
            "Rolling radius difference",
            "Delta r = r_left - r_right [mm]",
            vec![Series {
                name: "Delta r",
                points: t
                    .rows
                    .iter()
                    .map(|r| (mm(r.y), mm(r.left.radius - r.right.radius)))
                    .collect(),
            }],
        ),
        (
            "contact_angles",
            "Contact angles (positive leaning towards the track centre)",
            "contact angle [rad]",
            vec![
                Series {
                    name: "left",
                    points: t.rows.iter().map(|r| (mm(r.y), r.left.angle)).collect(),
                },
                Series {
                    name: "right",
                    points: t.rows.iter().map(|r| (mm(r.y), r.right.angle)).collect(),
                },
            ],
        ),
        (
            "contact_positions",
            "Contact positions on the wheels (profile coordinate)",
            "wheel profile y of the contact [mm]",
            vec![
                Series {
                    name: "left",
                    points: t
                        .rows
                        .iter()
                        .map(|r| (mm(r.y), mm(r.left.wheel_y)))
                        .collect(),
                },
                Series {
                    name: "right",
                    points: t
                        .rows
                        .iter()
                        .map(|r| (mm(r.y), mm(r.right.wheel_y)))
                        .collect(),
                },
            ],
        ),
    ];
    for (name, title, ylabel, series) in plots {
        let svg = threepiece::output::line_plot_svg(
            title,
            "wheelset lateral shift y [mm] (positive to the left)",
            ylabel,
            &series,
        )
        .map_err(anyhow::Error::msg)?;
        let mut p = stem.as_os_str().to_owned();
        p.push(format!("_{name}"));
        threepiece::output::write_plot(Path::new(&p), &svg).map_err(anyhow::Error::msg)?;
    }
    let two = t
        .rows
        .iter()
        .filter(|r| r.left2.is_some() || r.right2.is_some())
        .count();
    log::info!(
        "{}: {} lateral positions, {} with two-point contact; plots {}_*.svg",
        a.out.display(),
        t.rows.len(),
        two,
        stem.display()
    );
    Ok(())
}

fn parse_range(s: &str) -> Result<Vec<f64>> {
    let p: Vec<f64> = s
        .split(':')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("--amplitudes-mm `{s}`: expected FROM:STEP:TO in mm"))?;
    anyhow::ensure!(
        p.len() == 3 && p.iter().all(|x| x.is_finite()) && p[1] > 0.0 && p[2] >= p[0] && p[0] > 0.0,
        "--amplitudes-mm `{s}`: expected FROM:STEP:TO, finite, with 0 < FROM <= TO and STEP > 0"
    );
    let n = ((p[2] - p[0]) / p[1] + 1e-9).floor();
    anyhow::ensure!(
        n <= 100_000.0,
        "--amplitudes-mm `{s}`: {n} amplitudes; at most 100000"
    );
    let n = n as usize;
    Ok((0..=n).map(|k| p[0] + k as f64 * p[1]).collect())
}

fn conicity(a: &ConicityArgs) -> Result<()> {
    let dr = if let Some(f) = &a.delta_r {
        let text = std::fs::read_to_string(f)
            .with_context(|| format!("{}: cannot read the Delta-r file", f.display()))?;
        let pts = threepiece::contact::profile::parse_two_column(&text, &f.display().to_string())?;
        DeltaR::new(pts.iter().map(|(y, d)| (y * 1e-3, d * 1e-3)).collect())
            .with_context(|| format!("{}", f.display()))?
    } else if let (Some(w), Some(r)) = (&a.wheel, &a.rail) {
        let t = table::generate(&load_profile(w)?, &load_profile(r)?, &a.geometry.options()?)?;
        DeltaR::new(t.delta_r())?
    } else {
        anyhow::bail!("give either --delta-r FILE or --wheel W --rail R");
    };
    let mut so = std::io::stdout().lock();
    writeln!(so, "amplitude_mm,tan_gamma_e")?;
    let mut unreachable = Vec::new();
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for amp in parse_range(&a.amplitudes_mm)? {
        match dr.equivalent_conicity(amp * 1e-3) {
            Ok(c) => {
                writeln!(so, "{amp:.3},{c:.6}")?;
                pts.push((amp, c));
            }
            Err(e) => {
                writeln!(so, "{amp:.3},unreachable")?;
                unreachable.push(e.to_string());
            }
        }
    }
    if let Some(first) = unreachable.first() {
        log::warn!("{} amplitude(s) not reached by the data ({first}); reported as `unreachable`, not extrapolated", unreachable.len());
    }
    if let Some(stem) = &a.plot {
        let name = match (&a.wheel, &a.rail) {
            (Some(w), Some(r)) => format!("{w} on {r}"),
            _ => a
                .delta_r
                .as_ref()
                .map(|f| f.display().to_string())
                .unwrap_or_default(),
        };
        let svg = threepiece::output::line_plot_svg(
            &format!("equivalent conicity (EN 15302 regression): {name}"),
            "amplitude [mm] (half the peak-to-peak motion about its centre)",
            "tan(gamma_e) [-]",
            &[threepiece::output::Series {
                name: &name,
                points: pts,
            }],
        )
        .map_err(anyhow::Error::msg)?;
        threepiece::output::write_plot(stem, &svg).map_err(anyhow::Error::msg)?;
    }
    Ok(())
}

fn equilibrium_report(set: &str, out: &Path) -> Result<()> {
    let params = Params::builtin_or_file(set)?;
    let mut wagon = Wagon::new(&params);
    let eq = equilibrium::solve(
        &mut wagon,
        &TrackInputs::straight(),
        0.0,
        &StandIns::default(),
    )?;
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
    write_atomic(&path, &csv)?;
    let sum: f64 = eq.wheel_loads.iter().sum();
    let mut so = std::io::stdout().lock();
    writeln!(so, "{} ({}): weight {:.1} kN, wheel loads sum {:.1} kN, each {:.2} kN, adapter loads {:.2} kN; car body sinks {:.1} mm; {} Newton iterations -> {}",
        set, params.source.display(), weight / 1e3, sum / 1e3, eq.wheel_loads[0] / 1e3, eq.adapter_loads[0] / 1e3,
        -1e3 * eq.q[layout::dof(layout::body::CARBODY, layout::Dof::Z)], eq.iterations, path.display())?;
    Ok(())
}

fn wagon_linear(case: &str, l: &LinearArgs) -> Result<threepiece::stability::WagonLinear> {
    wagon_linear_on(case, l, None)
}

/// The linearised wagon of a case: on straight track, or about its steady curving state at
/// `curve = (curvature 1/m, superelevation m, speed m/s)`.
fn wagon_linear_on(
    case: &str,
    l: &LinearArgs,
    curve: Option<(f64, f64, f64)>,
) -> Result<threepiece::stability::WagonLinear> {
    let (cfg, settings) = linear_inputs(case, l)?;
    build_linear(cfg, settings, l, curve)
}

/// The system configuration (scenario, friction pair, contact table) and the linearisation settings of a case:
/// read and generated once, then cloned for every linearisation built from them.
fn linear_inputs(
    case: &str,
    l: &LinearArgs,
) -> Result<(
    threepiece::system::SystemConfig,
    threepiece::stability::LinearSettings,
)> {
    use threepiece::scenario::Scenario;
    use threepiece::simulate;
    let sc = Scenario::load(case)?;
    let pair = *sc.adapter_pairs.get(l.pair).ok_or_else(|| {
        anyhow::anyhow!(
            "--pair {}: case {} has {} adapter friction pair(s)",
            l.pair,
            sc.case,
            sc.adapter_pairs.len()
        )
    })?;
    let table = simulate::scenario_table(&sc)?;
    let settings = threepiece::stability::LinearSettings {
        adapters: l.adapters,
        wedges: l.wedges,
        bearings: l.bearings,
        sliding_velocity_m_s: l.sliding_velocity,
    };
    Ok((simulate::system_config(&sc, pair, &table), settings))
}

/// Builds the linearisation (straight or curving) and applies --sliding-elements.
fn build_linear(
    cfg: threepiece::system::SystemConfig,
    settings: threepiece::stability::LinearSettings,
    l: &LinearArgs,
    curve: Option<(f64, f64, f64)>,
) -> Result<threepiece::stability::WagonLinear> {
    let mut w = match curve {
        None => threepiece::stability::WagonLinear::straight(cfg, settings)?,
        Some((kappa, h, v)) => {
            let (w, residual) =
                threepiece::stability::WagonLinear::curving(cfg, settings, kappa, h, v)?;
            log::info!(
                "steady curving state at {v} m/s: RMS acceleration left {residual:.3e} (m/s^2, rad/s^2)"
            );
            w
        }
    };
    if let Some(list) = &l.sliding_elements {
        let layout = threepiece::layout::ElementLayout::new();
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            if let Some(k) = layout.adapter_names().iter().position(|n| *n == name) {
                w.elements.adapter_stuck[k] = false;
            } else if let Some(k) = layout.wedge_names().iter().position(|n| *n == name) {
                w.elements.wedge_stuck[k] = false;
            } else if let Some(k) = layout.bowl_names().iter().position(|n| *n == name) {
                w.elements.bowl_stuck[k] = false;
            } else if let Some(k) = layout.side_bearer_names().iter().position(|n| *n == name) {
                w.elements.side_bearer_stuck[k] = false;
            } else {
                anyhow::bail!(
                    "--sliding-elements: `{name}` is not an element; adapters {}, wedges {}, bowls {}, side \
                     bearers {}",
                    layout.adapter_names().join(" "),
                    layout.wedge_names().join(" "),
                    layout.bowl_names().join(" "),
                    layout.side_bearer_names().join(" ")
                );
            }
        }
    }
    Ok(w)
}

fn eigen(a: &EigenArgs) -> Result<()> {
    anyhow::ensure!(
        a.speed.is_finite() && a.speed >= threepiece::stability::MIN_SPEED && a.speed <= 200.0,
        "--speed {}: expected a speed from {} to 200 m/s (the linearised creep forces grow as 1/V: at rest the \
         wheel/rail coupling is singular)",
        a.speed,
        threepiece::stability::MIN_SPEED
    );
    let curve = match a.curve.curve()? {
        None => None,
        Some((kappa, h)) => {
            anyhow::ensure!(
                a.speed > 0.0,
                "--speed: the curving state needs a positive speed"
            );
            Some((kappa, h, a.speed))
        }
    };
    let mut w = wagon_linear_on(&a.case, &a.linear, curve)?;
    let modes = w.modes(a.speed)?;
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

fn critical_speed(a: &CriticalArgs) -> Result<()> {
    let mut sc = threepiece::scenario::Scenario::load(&a.case)?;
    let st = &mut sc.stability;
    st.v_min = a.v_min.unwrap_or(st.v_min);
    st.v_max = a.v_max.unwrap_or(st.v_max);
    anyhow::ensure!(
        st.v_min.is_finite()
            && st.v_max.is_finite()
            && st.v_min >= threepiece::stability::MIN_SPEED
            && st.v_max > st.v_min
            && st.v_max <= 200.0,
        "--v-min {} --v-max {}: expected {} <= v-min < v-max <= 200 m/s",
        st.v_min,
        st.v_max,
        threepiece::stability::MIN_SPEED
    );
    for (name, v) in [("--v-step", a.v_step), ("--tol", a.tol)] {
        if let Some(v) = v {
            anyhow::ensure!(
                v.is_finite() && v > 0.0 && (st.v_max - st.v_min) / v <= 100_000.0,
                "{name} {v}: expected a positive value (m/s), at most 100000 steps over the range"
            );
        }
    }
    match a.method.as_str() {
        "linear" if a.curve.curve()?.is_some() => {
            let (kappa, h) = a.curve.curve()?.unwrap();
            curving_critical_speed(a, st.v_min, st.v_max, kappa, h)?
        }
        "linear" => {
            let mut w = wagon_linear(&a.case, &a.linear)?;
            let step = a.v_step.unwrap_or(1.0);
            let tol = a.tol.unwrap_or(0.01);
            let (v_min, v_max) = (st.v_min, st.v_max);
            let report = threepiece::stability::linear_study(&mut w, v_min, v_max, step, tol)?;
            std::fs::create_dir_all(&a.out)?;
            threepiece::stability::write_linear_study(&a.out, &a.case, &report)?;
            log::info!(
                "case {}: linear critical speed {} ({}), {} speeds, into {}",
                a.case,
                report
                    .critical
                    .critical_speed_m_s
                    .map(|v| format!("{v:.2} m/s"))
                    .unwrap_or_else(|| format!("none up to {v_max} m/s")),
                report.mode_label,
                report.critical.speeds_tried.len(),
                a.out.display()
            );
        }
        "nonlinear" => {
            st.v_step = a.v_step.unwrap_or(st.v_step);
            st.tolerance = a.tol.unwrap_or(st.tolerance);
            nonlinear_critical(&sc, a)?
        }
        m => anyhow::bail!("--method {m}: expected `linear` or `nonlinear`"),
    }
    Ok(())
}

/// The linear critical speed in a curve: at every speed the steady curving state is found anew (a run into the
/// curve and Newton), the grid in parallel, then bisection.
fn curving_critical_speed(
    a: &CriticalArgs,
    v_min: f64,
    v_max: f64,
    kappa: f64,
    h: f64,
) -> Result<()> {
    use rayon::prelude::*;
    use threepiece::stability::{self, eigenvalues, max_growth};
    let (cfg, settings) = linear_inputs(&a.case, &a.linear)?;
    // largest real part and the label of its mode, at the curving state of speed v
    let growth = |v: f64| -> Result<(f64, String)> {
        let mut w = build_linear(cfg.clone(), settings, &a.linear, Some((kappa, h, v)))?;
        let m = w.matrix(v)?;
        let ls = eigenvalues(&m, v)?;
        let (g, l) = max_growth(&ls);
        let v_ = stability::eigenvector(&m, l, threepiece::layout::N_DOF);
        Ok((g, stability::label_mode(&v_, &w.labeller()).0))
    };
    let step = a.v_step.unwrap_or(2.0);
    let tol = a.tol.unwrap_or(0.01);
    let grid = stability::speed_grid(v_min, v_max, step);
    let on_grid: Vec<(f64, f64, String)> = grid
        .par_iter()
        .map(|&v| growth(v).map(|(g, l)| (v, g, l)))
        .collect::<Result<_>>()?;
    let known: Vec<(f64, f64)> = on_grid.iter().map(|x| (x.0, x.1)).collect();
    let mut labels: Vec<(f64, String)> = on_grid.iter().map(|x| (x.0, x.2.clone())).collect();
    let cs = stability::critical_speed_reusing(&grid, tol, &known, |v| -> Result<f64> {
        let (g, l) = growth(v)?;
        labels.push((v, l));
        Ok(g)
    })?;
    let label = cs
        .critical_speed_m_s
        .and_then(|vc| labels.iter().find(|x| x.0 == vc).map(|x| x.1.clone()))
        .unwrap_or_default();
    std::fs::create_dir_all(&a.out)?;
    let json = serde_json::json!({
        "case": a.case,
        "method": "linear",
        "track": {"curvature_1_m": kappa, "superelevation_m": h},
        "critical_speed_m_s": cs.critical_speed_m_s,
        "mode_label": label,
        "tolerance_m_s": cs.tolerance_m_s,
        "speeds_tried": cs.speeds_tried,
        "max_real_part_1_s": cs.max_real_part,
    });
    write_atomic(
        &a.out.join("critical_speed.json"),
        &serde_json::to_string_pretty(&json)?,
    )?;
    log::info!(
        "case {} in the curve (R {:.0} m, {:.0} mm): linear critical speed {} ({label}), {} speeds",
        a.case,
        1.0 / kappa.abs(),
        1e3 * h,
        cs.critical_speed_m_s
            .map(|v| format!("{v:.2} m/s"))
            .unwrap_or_else(|| format!("none up to {v_max} m/s")),
        cs.speeds_tried.len()
    );
    Ok(())
}

fn nonlinear_critical(sc: &threepiece::scenario::Scenario, a: &CriticalArgs) -> Result<()> {
    use threepiece::stability::nonlinear;
    let opts = threepiece::integrate::Options::default().tighter(1e-3 / sc.rtol);
    let table = threepiece::simulate::scenario_table(sc)?;
    std::fs::create_dir_all(&a.out)?;
    let st = sc.stability;
    anyhow::ensure!(
        2.0 * st.window < sc.distance,
        "case {}: stability.window_m {} m: two windows must fit in distance_m {} m",
        sc.case,
        st.window,
        sc.distance
    );
    let n_grid = threepiece::stability::speed_grid(st.v_min, st.v_max, st.v_step).len();
    let mut variants = Vec::new();
    for &pair in &sc.adapter_pairs {
        let pb = progress_bar(
            n_grid as u64,
            "simulations",
            format!(
                "case {} adapters {}/{}: nonlinear critical speed",
                sc.case, pair.0, pair.1
            ),
        );
        let r = nonlinear::nonlinear_critical_speed(sc, pair, &table, &opts, Some(&pb));
        pb.finish_and_clear();
        log::info!(
            "case {} {}/{}: nonlinear critical speed {} ({} simulations, {:.0} s wall)",
            sc.case,
            pair.0,
            pair.1,
            r.critical_speed_m_s
                .map(|v| format!("{v:.2} m/s"))
                .unwrap_or_else(|| format!("none up to {} m/s", st.v_max)),
            r.simulations,
            r.wall_time_s
        );
        let mut v = serde_json::to_value(&r)?;
        if a.ramp {
            let (rd, hist) = nonlinear::ramp_down(sc, pair, st.v_max, st.v_min, &table, &opts);
            let dir = a.out.join(format!("ramp_mu_{}_{}", pair.0, pair.1));
            std::fs::create_dir_all(&dir)?;
            write_atomic(&dir.join("history.csv"), &hist.to_csv())?;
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
            v["ramp_down"] = serde_json::to_value(&rd)?;
        }
        variants.push(v);
    }
    let mut top = variants[0].clone();
    top["case"] = serde_json::json!(sc.case);
    top["method"] = serde_json::json!("nonlinear");
    top["stability"] = serde_json::to_value(st)?;
    if variants.len() > 1 {
        let c: Vec<Option<f64>> = variants
            .iter()
            .map(|v| v["critical_speed_m_s"].as_f64())
            .collect();
        if let (Some(a0), Some(Some(b))) = (c[0], c.last()) {
            top["reduction_percent"] = serde_json::json!(100.0 * (a0 - b) / a0);
        }
        top["variants"] = serde_json::Value::Array(variants);
    }
    write_atomic(
        &a.out.join("critical_speed.json"),
        &serde_json::to_string_pretty(&top)?,
    )?;
    Ok(())
}

fn parse_pairs(s: &str) -> Result<Vec<(f64, f64)>> {
    s.split(',')
        .map(|p| {
            let (a, b) = p.trim().split_once('/').ok_or_else(|| {
                anyhow::anyhow!("--pairs: `{p}` is not static/kinetic (e.g. 0.4/0.3)")
            })?;
            let (a, b): (f64, f64) = (a.trim().parse()?, b.trim().parse()?);
            anyhow::ensure!(
                (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b) && a >= b,
                "--pairs: `{p}`: expected coefficients in [0, 1] with static not below kinetic"
            );
            Ok((a, b))
        })
        .collect()
}

fn parameter_study(a: &StudyArgs) -> Result<()> {
    use threepiece::output::{line_plot_svg, write_plot, Series};
    use threepiece::stability::nonlinear;
    let pairs = parse_pairs(&a.pairs)?;
    let base = threepiece::scenario::Scenario::load(&a.case)?;
    anyhow::ensure!(
        2.0 * base.stability.window < base.distance,
        "case {}: two stability windows must fit in its distance",
        base.case
    );
    let opts = threepiece::integrate::Options::default().tighter(1e-3 / base.rtol);
    std::fs::create_dir_all(&a.out)?;
    let mut csv = String::from(
        "vehicle,mu_static,mu_kinetic,critical_speed_m_s,highest_stable_m_s,simulations,wall_time_s\n",
    );
    let mut results = Vec::new();
    let mut series = Vec::new();
    let total = pairs.len() * a.vehicles.split(',').count();
    let pb = progress_bar(total as u64, "searches", "parameter study".into());
    for vehicle in a.vehicles.split(',').map(str::trim) {
        let mut sc = base.clone();
        sc.params = Params::builtin_or_file(vehicle)?;
        let table = threepiece::simulate::scenario_table(&sc)?;
        let mut pts = Vec::new();
        for &pair in &pairs {
            let r = nonlinear::nonlinear_critical_speed(&sc, pair, &table, &opts, None);
            pb.inc(1);
            let fmt = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_default();
            csv.push_str(&format!(
                "{vehicle},{},{},{},{},{},{:.1}\n",
                pair.0,
                pair.1,
                fmt(r.critical_speed_m_s),
                fmt(r.highest_stable_m_s),
                r.simulations,
                r.wall_time_s
            ));
            log::info!(
                "{vehicle} {}/{}: nonlinear critical speed {} ({} simulations)",
                pair.0,
                pair.1,
                fmt(r.critical_speed_m_s),
                r.simulations
            );
            if let Some(v) = r.critical_speed_m_s {
                pts.push((pair.1, v));
            }
            let mut j = serde_json::to_value(&r)?;
            j["vehicle"] = serde_json::json!(vehicle);
            results.push(j);
        }
        series.push((vehicle.to_string(), pts));
    }
    pb.finish_and_clear();
    write_atomic(&a.out.join("parameter_study.csv"), &csv)?;
    write_atomic(
        &a.out.join("parameter_study.json"),
        &serde_json::to_string_pretty(&serde_json::json!({
            "case": base.case, "stability": base.stability, "results": results}))?,
    )?;
    let s: Vec<Series> = series
        .iter()
        .map(|(n, p)| Series {
            name: n,
            points: p.clone(),
        })
        .collect();
    if s.iter().any(|x| !x.points.is_empty()) {
        let svg = line_plot_svg(
            &format!(
                "Nonlinear critical speed against adapter friction (case {} track)",
                base.case
            ),
            "kinetic adapter friction coefficient (static as in the CSV)",
            "critical speed [m/s]",
            &s,
        )
        .map_err(anyhow::Error::msg)?;
        write_plot(&a.out.join("parameter_study"), &svg).map_err(anyhow::Error::msg)?;
    }
    Ok(())
}

/// Exit codes: 0 success, 1 a run that failed (bad input file, numerical failure), 2 bad command line (clap).
#[allow(clippy::result_large_err)] // the variants' outcomes carry their histories so far, on purpose
fn run_case(a: &RunArgs) -> Result<()> {
    use threepiece::scenario::Scenario;
    use threepiece::simulate;
    let sc = Scenario::load(&a.case)?;
    let distance = a.distance_m.unwrap_or(sc.distance);
    anyhow::ensure!(distance > 0.0, "--distance-m must be positive");
    let mut opts = threepiece::integrate::Options::default();
    let rtol = a.rtol.unwrap_or(sc.rtol);
    anyhow::ensure!(
        rtol.is_finite() && rtol > 0.0 && rtol <= 0.1,
        "--rtol {rtol}: expected a relative tolerance in (0, 0.1]"
    );
    opts = opts.tighter(opts.rtol / rtol);
    if let Some(a) = a.jac_age {
        anyhow::ensure!(a >= 1, "--jac-age must be at least 1");
        opts.jac_age_max = a;
    }
    let table = simulate::scenario_table(&sc)?;
    let mut summaries = Vec::new();
    let mut failure = None;
    // variants: every friction pair at every speed; with more than one they run in parallel (rayon)
    let variants: Vec<((f64, f64), f64)> = sc
        .adapter_pairs
        .iter()
        .flat_map(|&p| sc.speeds.iter().map(move |&v| (p, v)))
        .collect();
    let multi = indicatif::MultiProgress::new();
    let results: Vec<_> = {
        use rayon::prelude::*;
        variants
            .par_iter()
            .map(|&(pair, speed)| {
                let pb = multi.add(progress_bar(
                    distance as u64,
                    "m",
                    format!(
                        "case {} adapters {}/{} at {speed} m/s",
                        sc.case, pair.0, pair.1
                    ),
                ));
                let res = simulate::run_variant_at(
                    &sc,
                    pair,
                    speed,
                    None,
                    &table,
                    distance,
                    &opts,
                    Some(&pb),
                );
                pb.finish_and_clear();
                res
            })
            .collect()
    };
    let mut lines: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (k, (res, &(pair, speed))) in results.into_iter().zip(&variants).enumerate() {
        let (hist, summary, err) = simulate::outcome(res);
        let dir = if sc.speeds.len() > 1 {
            a.out.join(format!("mu_{}_{}_v{}", pair.0, pair.1, speed))
        } else if sc.adapter_pairs.len() > 1 {
            a.out.join(format!("mu_{}_{}", pair.0, pair.1))
        } else {
            a.out.clone()
        };
        if let (Some(sx), Some(y)) = (hist.column("s_m"), hist.column("wheelset_1_y_m")) {
            lines.push((
                format!("{}/{} at {speed} m/s", pair.0, pair.1),
                sx.into_iter()
                    .zip(y.into_iter().map(|v| 1e3 * v))
                    .collect::<Vec<_>>(),
            ));
        }
        simulate::write_outputs(&dir, &hist, &summary)?;
        if variants.len() > 1 && k == 0 {
            simulate::write_outputs(&a.out, &hist, &summary)?;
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
        summaries.push(summary);
        if let Some(e) = err {
            failure.get_or_insert(e);
        }
    }
    if variants.len() > 1 {
        // the leading wheelset of every variant in one plot (the paper's Figs. 22-23 side by side)
        let series: Vec<threepiece::output::Series> = lines
            .iter()
            .map(|(n, p)| threepiece::output::Series {
                name: n,
                points: p.clone(),
            })
            .collect();
        let svg = threepiece::output::line_plot_svg(
            &format!(
                "case {}: lateral displacement of the leading wheelset",
                sc.case
            ),
            "distance [m]",
            "wheelset 1 lateral displacement [mm]",
            &series,
        )
        .map_err(anyhow::Error::msg)?;
        threepiece::output::write_plot(&a.out.join("wheelset_1_lateral_all_variants"), &svg)
            .map_err(anyhow::Error::msg)?;
    }
    if summaries.len() > 1 || variants.len() > 1 {
        let mut top = serde_json::to_value(&summaries[0])?;
        top["variants"] = serde_json::to_value(&summaries)?;
        write_atomic(
            &a.out.join("summary.json"),
            &serde_json::to_string_pretty(&top)?,
        )?;
    }
    if let Some(e) = failure {
        return Err(anyhow::Error::new(e).context(format!(
            "case {}: outputs so far are in {}",
            sc.case,
            a.out.display()
        )));
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // one readable line: the error and its causes, no backtrace
            eprintln!("threepiece: error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}

fn truck_test(a: &TruckTestArgs) -> Result<()> {
    use threepiece::trucktest::{self, RigTest};
    let test = match a.test.as_str() {
        "warp" => RigTest::Warp,
        "rotation" => RigTest::Rotation,
        other => {
            anyhow::bail!("truck-test: `{other}` is not a test; expected `warp` or `rotation`")
        }
    };
    let params = Params::builtin_or_file(&a.params)?;
    let friction = match &a.friction {
        Some(f) => threepiece::friction::FrictionParams::load(f)?,
        None => threepiece::friction::FrictionParams::builtin(),
    };
    let amp_mrad = a.amplitude_mrad.unwrap_or(match test {
        RigTest::Warp => 5.0,
        RigTest::Rotation => 30.0,
    });
    anyhow::ensure!(
        amp_mrad.is_finite() && amp_mrad > 0.0 && amp_mrad <= 100.0,
        "--amplitude-mrad {amp_mrad}: expected a value above 0 and at most 100"
    );
    let r = trucktest::run(test, &params, &friction, a.truck, amp_mrad * 1e-3)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let name = match test {
        RigTest::Warp => "warp",
        RigTest::Rotation => "rotation",
    };
    let mut csv = String::from("angle_rad,moment_Nm\n");
    for (x, m) in r.angle.iter().zip(&r.moment) {
        csv.push_str(&format!("{x:e},{m:e}\n"));
    }
    write_atomic(&a.out.join(format!("{name}.csv")), &csv)?;
    let mut summary = serde_json::json!({
        "test": name,
        "params": a.params,
        "truck": a.truck,
        "amplitude_rad": amp_mrad * 1e-3,
        "elastic_stiffness_Nm_per_rad": r.elastic_stiffness,
        "breakout_moment_Nm": r.breakout_moment,
        "loop_energy_J": r.loop_energy,
        "max_moment_Nm": r.max_moment,
    });
    if test == RigTest::Rotation {
        summary["x_factor"] = serde_json::json!(r.x_factor());
        summary["x_factor_definition"] = serde_json::json!(
            "EN 14363 bogie rotational resistance X = M_z / (2a* 2Q_0): largest yaw moment over the bogie \
             wheelbase 2a* times the static axle load 2Q_0"
        );
        summary["wheelbase_m"] = serde_json::json!(r.wheelbase);
        summary["axle_load_N"] = serde_json::json!(r.axle_load);
    }
    write_atomic(
        &a.out.join("summary.json"),
        &serde_json::to_string_pretty(&summary)?,
    )?;
    let pts: Vec<(f64, f64)> = r
        .angle
        .iter()
        .zip(&r.moment)
        .map(|(x, m)| (x * 1e3, m * 1e-3))
        .collect();
    let svg = threepiece::output::line_plot_svg(
        &format!("truck {} {name} test ({})", a.truck, a.params),
        if test == RigTest::Warp {
            "warp angle: bolster yaw against the side frames [mrad]"
        } else {
            "truck yaw against the car body [mrad]"
        },
        "moment [kN m]",
        &[threepiece::output::Series { name, points: pts }],
    )
    .map_err(anyhow::Error::msg)?;
    threepiece::output::write_plot(&a.out.join(name), &svg).map_err(anyhow::Error::msg)?;
    log::info!(
        "truck-test {name}: elastic {:.3e} N m/rad, breakout {:?} N m, loop {:.2} J, max {:.0} N m -> {}",
        r.elastic_stiffness,
        r.breakout_moment,
        r.loop_energy,
        r.max_moment,
        a.out.display()
    );
    Ok(())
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
                };
                if let Err(e) = run_case(&args) {
                    eprintln!("threepiece: error: {e:#}");
                    failed.push(*case);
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
        Some(Command::Cases) => {
            let mut so = std::io::stdout().lock();
            for (name, desc, _) in threepiece::scenario::BUILTIN {
                writeln!(so, "{name:6} {desc}")?;
            }
        }
        Some(Command::ContactTable(a)) => contact_table(&a)?,
        Some(Command::Eigen(a)) => eigen(&a)?,
        Some(Command::ParameterStudy(a)) => parameter_study(&a)?,
        Some(Command::CriticalSpeed(a)) => critical_speed(&a)?,
        Some(Command::Conicity(a)) => conicity(&a)?,
        Some(Command::TruckTest(a)) => truck_test(&a)?,
        Some(Command::Profiles) => {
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
        }
        Some(Command::Info { params }) => {
            let p = Params::builtin_or_file(&params)?;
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
        }
    }
    Ok(())
}
