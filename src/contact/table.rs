//! The contact table (the paper's WRKIN): rigid wheel and rail profiles, the wheelset shifted laterally over a range
//! that reaches flange contact on both sides; at each shift the roll angle and height at which both wheels touch
//! their rails, and on each wheel the contact point or points (tread and flange) with rolling radius, contact
//! angle, lateral position, principal relative curvatures and Hertz ellipse.
//!
//! Geometry (track frame: y to the left, z up; wheelset yaw 0): the left wheel's flange back is at
//! `flange_back/2` from the wheelset centre and its profile runs outwards; the left rail's gauge point (the
//! innermost point `gauge_depth` below its top) is at `gauge/2`, its top at z = 0. The right side is the mirror
//! image. For a shift y and roll phi, each side's lowest vertical gap between wheel and rail is found over the
//! wheel's points (0.1 mm apart, refined by a parabola); the roll is the root of gap_left(phi) = gap_right(phi)
//! and the height makes both zero.

use super::hertz::{self, Material};
use super::profile::Profile;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    Profile(#[from] super::profile::ProfileError),
    #[error("contact table: {rail}: {reason} {depth_mm} mm below the rail top, so the gauge point cannot be found")]
    GaugePoint {
        rail: String,
        depth_mm: f64,
        reason: &'static str,
    },
    #[error("contact table: options must be positive: y_step = {y_step} m, y_max = {y_max} m, r0 = {r0} m, gauge = {gauge} m")]
    Options {
        y_step: f64,
        y_max: f64,
        r0: f64,
        gauge: f64,
    },
    #[error("contact table: at y = {y_mm:.2} mm {reason}")]
    NoFit { y_mm: f64, reason: &'static str },
    #[error("contact table: yaw angles must be finite, increasing, within +-0.2 rad: {yaws:?}")]
    YawAngles { yaws: Vec<f64> },
    #[error("contact table: wheelset shift y = {y_mm:.3} mm is outside the table's range {min_mm:.3} .. {max_mm:.3} mm")]
    OutOfRange { y_mm: f64, min_mm: f64, max_mm: f64 },
    #[error("{file}: cannot read the contact table: {error}")]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error("{file}, line {line}: {message}")]
    Parse {
        file: PathBuf,
        line: usize,
        message: String,
    },
    #[error("contact table: wheelset yaw {yaw_mrad:.3} mrad is outside the table's range {min_mrad:.3} .. {max_mrad:.3} mrad (raise --yaw-max-mrad)")]
    YawOutOfRange {
        yaw_mrad: f64,
        min_mrad: f64,
        max_mrad: f64,
    },
}

/// Options of the table generator (SI units; the CLI takes mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableOptions {
    /// track gauge (m), between the gauge faces at `gauge_depth` below the rail top
    pub gauge: f64,
    pub gauge_depth: f64,
    /// distance between the two wheels' flange backs (m)
    pub flange_back: f64,
    /// lateral position of the flange back in the wheel profile's own coordinates (m), -0.070 for S1002
    pub flange_back_position: f64,
    /// nominal rolling radius (m): the wheel radius at the profile's z = 0
    pub r0: f64,
    /// rail inclination (rad) applied to the rail profile, top tilted towards the track centre; 0 when the
    /// profile is already inclined
    pub rail_inclination: f64,
    /// largest lateral shift (m) and step (m)
    pub y_max: f64,
    pub y_step: f64,
    /// a second local minimum of the gap no wider than this (m) is a second contact point
    pub two_point_gap: f64,
    pub material: Material,
    /// wheelset yaw angle (rad, positive turning the wheelset's front to the left) at which the table is made
    pub yaw: f64,
}

impl Default for TableOptions {
    fn default() -> Self {
        TableOptions {
            gauge: 1.435,
            gauge_depth: 0.014,
            flange_back: 1.360,
            flange_back_position: -0.070,
            r0: 0.460,
            rail_inclination: 0.0,
            y_max: 0.010,
            y_step: 0.0001,
            two_point_gap: 1e-5,
            material: Material::STEEL,
            yaw: 0.0,
        }
    }
}

/// Reference normal load (N) at which the table states the Hertz semi-axes; eq. 15 scales them.
pub const N_REF: f64 = 100e3;

/// One contact point on one wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// rolling radius (m)
    pub radius: f64,
    /// contact angle (rad), positive when the contact normal leans towards the track centre
    pub angle: f64,
    /// lateral position of the contact point from the track centreline (m)
    pub y: f64,
    /// lateral coordinate of the contact on the wheel profile (m, the profile's own axes)
    pub wheel_y: f64,
    /// principal relative curvatures (1/m): longitudinal A, lateral B
    pub curv_long: f64,
    pub curv_lat: f64,
    /// Hertz semi-axes (m) at the normal load `N_REF`: a in the rolling direction, b lateral
    pub a: f64,
    pub b: f64,
    /// Hertz approach (m) at `N_REF`: gives the Hertz constant `K_h = N_REF / approach^1.5` of eq. 14
    pub approach: f64,
    /// longitudinal position of the contact point ahead of the wheel's centre (m, positive forward): the flange lead
    /// of a yawed wheelset, zero at zero yaw
    pub x: f64,
}

/// One row of the table: a lateral shift.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// wheelset lateral shift (m), positive to the left
    pub y: f64,
    /// wheelset roll (rad) and the height of the axle centre above its nominal r0 (m)
    pub roll: f64,
    pub z: f64,
    pub left: ContactPoint,
    pub right: ContactPoint,
    pub left2: Option<ContactPoint>,
    pub right2: Option<ContactPoint>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ContactTable {
    /// the rows at zero yaw, on increasing shift
    pub rows: Vec<TableRow>,
    /// the same at every yaw angle of a yaw dimension, when the table has one (then the simulation interpolates in
    /// the wheelset's yaw as well)
    pub yaw: Option<Box<YawTable>>,
}

/// A wheel and its rail, placed: the wheel in wheelset coordinates (outwards positive, up), the rail on a uniform
/// grid in track coordinates (outwards positive, up), both for the left side (the right is its mirror).
struct Side {
    wheel_y: Vec<f64>,
    wheel_yp: Vec<f64>,
    wheel_z: Vec<f64>,
    rail_y0: f64,
    rail_dy: f64,
    rail_z: Vec<f64>,
    wheel: Profile,
    rail: Profile,
    rail_place: (f64, f64, f64), // (y offset, gauge point y_g, top z)
    fb_place: f64,
}

impl Side {
    fn new(wheel: &Profile, rail: &Profile, o: &TableOptions) -> Result<Side, TableError> {
        let rail = if o.rail_inclination != 0.0 {
            rail.rotated_as(-o.rail_inclination, super::profile::ProfileKind::Rail)?
        } else {
            rail.clone()
        };
        // rail top and gauge point
        let z_top = rail.z.iter().cloned().fold(f64::INFINITY, f64::min);
        let depth = z_top + o.gauge_depth;
        let k = rail
            .z
            .iter()
            .position(|&z| z <= depth)
            .ok_or_else(|| TableError::GaugePoint {
                rail: rail.source.clone(),
                depth_mm: o.gauge_depth * 1e3,
                reason: "no point within",
            })?;
        if k == 0 {
            return Err(TableError::GaugePoint {
                rail: rail.source.clone(),
                depth_mm: o.gauge_depth * 1e3,
                reason: "the profile's gauge side does not reach",
            });
        }
        let (y0, y1, z0, z1) = (rail.y[k - 1], rail.y[k], rail.z[k - 1], rail.z[k]);
        let y_g = y0 + (depth - z0) / (z1 - z0) * (y1 - y0);
        // the rail on a uniform 0.05 mm grid, in track coordinates (outwards, up)
        let fine = rail.resampled(5e-5);
        let off = o.gauge / 2.0 - y_g;
        let rail_z: Vec<f64> = fine.z.iter().map(|z| -(z - z_top)).collect();
        // wheel points every 0.1 mm in wheelset coordinates
        let wf = wheel.resampled(1e-4);
        let fb = o.flange_back / 2.0 - o.flange_back_position;
        let wheel_y: Vec<f64> = wf.y.iter().map(|y| fb + y).collect();
        let wheel_z: Vec<f64> = wf.z.iter().map(|z| -(o.r0 + z)).collect();
        Ok(Side {
            wheel_yp: wf.y.clone(),
            wheel_y,
            wheel_z,
            rail_y0: fine.y[0] + off,
            rail_dy: fine.y[1] - fine.y[0],
            rail_z,
            wheel: wheel.clone(),
            rail: rail.clone(),
            rail_place: (off, y_g, z_top),
            fb_place: fb,
        })
    }

    #[inline]
    fn rail_height(&self, y: f64) -> Option<f64> {
        let t = (y - self.rail_y0) / self.rail_dy;
        if t < 0.0 {
            return None;
        }
        let i = t as usize;
        if i + 1 >= self.rail_z.len() {
            return None;
        }
        let f = t - i as f64;
        Some(self.rail_z[i] + f * (self.rail_z[i + 1] - self.rail_z[i]))
    }

    /// Rail height slope (rise outwards) at y, from the grid.
    #[inline]
    fn rail_slope(&self, y: f64) -> f64 {
        let t = (y - self.rail_y0) / self.rail_dy;
        if t < 0.0 {
            return 0.0;
        }
        let i = t as usize;
        if i + 1 >= self.rail_z.len() {
            return 0.0;
        }
        (self.rail_z[i + 1] - self.rail_z[i]) / self.rail_dy
    }

    /// Gap of every wheel point for shift `y` (outwards positive), roll `phi` (lifting this side positive), yaw `psi`
    /// (of this side's frame) and axle height 0: (index of the minimum, the minimum), and the gaps.
    ///
    /// At a yaw angle each wheel profile point is a circle of radius r whose points at the angle theta from the
    /// bottom stand `r sin(theta) sin(psi)` further out: the circle touches the rail (a prism along the track) where its
    /// tangent is parallel to the rail surface, `tan(theta) = h'(y) sin(psi)` (h' the rail's rise outwards), ahead
    /// of the wheel's centre by `r sin(theta)`: the flange lead. Two fixed-point steps find theta; at zero yaw the gaps
    /// are those of the plane section.
    fn gaps(&self, y: f64, phi: f64, psi: f64, out: &mut Vec<f64>) -> (usize, f64) {
        let (s, c) = phi.sin_cos();
        out.clear();
        let mut best = (usize::MAX, f64::INFINITY);
        if psi == 0.0 {
            for (i, (&wy, &wz)) in self.wheel_y.iter().zip(&self.wheel_z).enumerate() {
                let yt = y + wy * c - wz * s;
                let g = match self.rail_height(yt) {
                    Some(zr) => wy * s + wz * c - zr,
                    None => f64::INFINITY,
                };
                out.push(g);
                if g < best.1 {
                    best = (i, g);
                }
            }
            return best;
        }
        let (sp, cp) = psi.sin_cos();
        // the yaw lowers a circle's gap by at most r (1 - cos theta) and moves it sideways by r sin(theta) sin(psi)
        // over a rail no steeper than 3: points whose plane gap lies further than that above the best so far cannot
        // be the contact (nor a second one within 0.01 mm), and keep their plane gap
        let amax = 3.0 * sp.abs();
        let margin = |r: f64| r * amax * amax + 3.0 * r * amax * sp.abs() + 1e-4;
        for (i, (&wy, &wz)) in self.wheel_y.iter().zip(&self.wheel_z).enumerate() {
            let r = -wz;
            let y0 = y + (wy * c - wz * s) * cp;
            let g_plane = match self.rail_height(y0) {
                Some(zr) => wy * s - r * c - zr,
                None => f64::INFINITY,
            };
            if g_plane > best.1 + margin(r) {
                out.push(g_plane);
                continue;
            }
            // tan(theta) = a: sin = a / sqrt(1 + a^2), cos = 1 / sqrt(1 + a^2) (no trigonometry in the inner loop)
            let mut yt = y0;
            let mut cos_th = 1.0f64;
            for _ in 0..2 {
                let a = self.rail_slope(yt) * sp;
                cos_th = 1.0 / (1.0 + a * a).sqrt();
                yt = y0 + r * a * cos_th * sp;
            }
            let g = match self.rail_height(yt) {
                Some(zr) => wy * s - r * cos_th * c - zr,
                None => f64::INFINITY,
            };
            out.push(g);
            if g < best.1 {
                best = (i, g);
            }
        }
        best
    }

    /// Contact point details at the minimum gap index `i` (with parabola refinement) for shift y and roll phi.
    fn point(
        &self,
        y: f64,
        phi: f64,
        psi: f64,
        gaps: &[f64],
        i: usize,
        o: &TableOptions,
    ) -> ContactPoint {
        let t = if i > 0 && i + 1 < gaps.len() && gaps[i - 1].is_finite() && gaps[i + 1].is_finite()
        {
            let (gm, g0, gp) = (gaps[i - 1], gaps[i], gaps[i + 1]);
            let den = gm - 2.0 * g0 + gp;
            if den > 0.0 {
                (0.5 * (gm - gp) / den).clamp(-1.0, 1.0)
            } else {
                0.0
            }
        } else {
            0.0
        };
        let dy = self.wheel_yp[1] - self.wheel_yp[0];
        let yp = self.wheel_yp[i] + t * dy;
        let zp = self.wheel.z_at(yp).unwrap_or(self.wheel_z[i]);
        let radius = o.r0 + zp;
        let (slope_w, curv_w) = self.wheel.slope_curvature(yp, 1.5e-3);
        // contact angle: slope of the wheel surface in track coordinates (wheel z is downwards, so the surface
        // height rises outwards by -dz/dy), plus the roll. Yawed, the contact sits at theta around the wheel, where
        // the surface normal has no longitudinal part: tan(theta) = -r' tan(psi) with r' = dr/dy = slope_w, and the
        // normal's lateral slope is r' (sin^2 psi / cos psi + cos psi / cos theta)
        let (sp, cp) = psi.sin_cos();
        let th = (-slope_w * sp / cp).atan();
        let angle = (-slope_w * (sp * sp / cp + cp / th.cos())).atan() + phi;
        let wy = self.fb_place + yp;
        let wz = -radius;
        let (s, c) = phi.sin_cos();
        let y_track = y + (wy * c - wz * s) * cp + radius * th.sin() * sp;
        // rail curvature at the contact, in the rail profile's coordinates
        let (off, _, _) = self.rail_place;
        let (_, curv_r) = self.rail.slope_curvature(y_track - off, 1.5e-3);
        let curv_long = 0.5 * angle.cos() / radius;
        // convex positive: the rail head (z down) is convex where z'' > 0, the wheel where z'' < 0
        let mut curv_lat = 0.5 * (curv_r - curv_w);
        if curv_lat < 1e-3 * curv_long {
            curv_lat = 1e-3 * curv_long; // conformal beyond Hertz: keep the ellipse finite (documented clamp)
        }
        let e = hertz::ellipse(N_REF, curv_long, curv_lat, &o.material);
        ContactPoint {
            radius,
            angle,
            y: y_track,
            wheel_y: yp,
            curv_long,
            curv_lat,
            a: e.a,
            b: e.b,
            approach: e.delta,
            x: radius * th.sin() * cp,
        }
    }

    /// The deepest local minimum of the gaps at least 3 mm of wheel profile away from `i`, if within `tol`.
    fn second(&self, gaps: &[f64], i: usize, tol: f64) -> Option<usize> {
        let g0 = gaps[i];
        let sep = 30; // samples of 0.1 mm
        let mut best: Option<(usize, f64)> = None;
        for k in 1..gaps.len() - 1 {
            if k.abs_diff(i) < sep || !gaps[k].is_finite() {
                continue;
            }
            if gaps[k] <= gaps[k - 1] && gaps[k] <= gaps[k + 1] && gaps[k] - g0 <= tol {
                // a true local minimum, separated from the main contact by a gap that opens in between
                let lo = k.min(i);
                let hi = k.max(i);
                let ridge = gaps[lo..=hi]
                    .iter()
                    .cloned()
                    .fold(f64::NEG_INFINITY, f64::max);
                if ridge > gaps[k] + 1e-7 && best.is_none_or(|b| gaps[k] < b.1) {
                    best = Some((k, gaps[k]));
                }
            }
        }
        best.map(|b| b.0)
    }
}

/// Generates the contact table of a wheel profile on a rail profile (both in SIMPACK axes, the same pair on both
/// sides).
pub fn generate(
    wheel: &Profile,
    rail: &Profile,
    o: &TableOptions,
) -> Result<ContactTable, TableError> {
    if !(o.y_step > 0.0 && o.y_max >= 0.0 && o.r0 > 0.0 && o.gauge > 0.0) {
        return Err(TableError::Options {
            y_step: o.y_step,
            y_max: o.y_max,
            r0: o.r0,
            gauge: o.gauge,
        });
    }
    let side = Side::new(wheel, rail, o)?;
    let n = (o.y_max / o.y_step).round() as i64;
    let mut rows = Vec::with_capacity((2 * n + 1) as usize);
    let (mut gl, mut gr) = (Vec::new(), Vec::new());
    for k in -n..=n {
        let y = k as f64 * o.y_step;
        // left: shift +y outwards, roll +phi lifts it; right (mirror): shift -y, roll -phi
        let diff = |phi: f64, gl: &mut Vec<f64>, gr: &mut Vec<f64>| -> f64 {
            let (_, hl) = side.gaps(y, phi, o.yaw, gl);
            let (_, hr) = side.gaps(-y, -phi, -o.yaw, gr);
            hl - hr
        };
        // bracket and solve by the Illinois variant of regula falsi
        let (mut a, mut b) = (-0.05, 0.05);
        let (mut fa, mut fb) = (diff(a, &mut gl, &mut gr), diff(b, &mut gl, &mut gr));
        if !(fa.is_finite() && fb.is_finite()) {
            return Err(TableError::NoFit {
                y_mm: y * 1e3,
                reason: "the wheel profile reaches beyond the rail profile (profiles that never touch, or a gauge / \
                         flange-back distance that does not fit them)",
            });
        }
        if fa * fb > 0.0 {
            return Err(TableError::NoFit {
                y_mm: y * 1e3,
                reason: "no roll angle within +-0.05 rad lets both wheels touch: the profiles do not fit",
            });
        }
        let mut side_kept = 0;
        let mut phi = 0.0;
        for _ in 0..100 {
            phi = (a * fb - b * fa) / (fb - fa);
            let f = diff(phi, &mut gl, &mut gr);
            if f.abs() < 1e-12 || (b - a).abs() < 1e-13 {
                break;
            }
            if f * fb < 0.0 {
                a = b;
                fa = fb;
                side_kept = 0;
            } else {
                side_kept += 1;
                if side_kept >= 1 {
                    fa *= 0.5;
                }
            }
            b = phi;
            fb = f;
        }
        let (il, hl) = side.gaps(y, phi, o.yaw, &mut gl);
        let (ir, hr) = side.gaps(-y, -phi, -o.yaw, &mut gr);
        if !(hl.is_finite() && hr.is_finite()) {
            return Err(TableError::NoFit {
                y_mm: y * 1e3,
                reason: "the profiles never touch",
            });
        }
        let z = -0.5 * (hl + hr) - o.r0;
        // the gaps of the other points relative to the contact
        let left = side.point(y, phi, o.yaw, &gl, il, o);
        let right = side.point(-y, -phi, -o.yaw, &gr, ir, o);
        let left2 = side
            .second(&gl, il, o.two_point_gap)
            .map(|k| side.point(y, phi, o.yaw, &gl, k, o));
        let right2 = side
            .second(&gr, ir, o.two_point_gap)
            .map(|k| side.point(-y, -phi, -o.yaw, &gr, k, o));
        // the right side was computed in its mirror image: its lateral position changes sign back
        let mirror = |mut p: ContactPoint| {
            p.y = -p.y;
            p
        };
        rows.push(TableRow {
            y,
            roll: phi,
            z,
            left,
            right: mirror(right),
            left2,
            right2: right2.map(mirror),
        });
    }
    Ok(ContactTable { rows, yaw: None })
}

const POINT_COLS: [&str; 9] = [
    "radius_mm",
    "contact_angle_rad",
    "contact_y_mm",
    "wheel_y_mm",
    "curv_long_1pm",
    "curv_lat_1pm",
    "a_mm_at_100kN",
    "b_mm_at_100kN",
    "approach_mm_at_100kN",
];

fn point_values(p: &ContactPoint) -> [f64; 9] {
    [
        p.radius * 1e3,
        p.angle,
        p.y * 1e3,
        p.wheel_y * 1e3,
        p.curv_long,
        p.curv_lat,
        p.a * 1e3,
        p.b * 1e3,
        p.approach * 1e3,
    ]
}

fn point_from(v: &[f64]) -> ContactPoint {
    ContactPoint {
        radius: v[0] * 1e-3,
        angle: v[1],
        y: v[2] * 1e-3,
        wheel_y: v[3] * 1e-3,
        curv_long: v[4],
        curv_lat: v[5],
        a: v[6] * 1e-3,
        b: v[7] * 1e-3,
        approach: v[8] * 1e-3,
        x: 0.0,
    }
}

impl ContactTable {
    /// Writes the plots of the table beside `stem`: `<stem>_delta_r`, `<stem>_contact_angles` and
    /// `<stem>_contact_positions` (SVG and PNG), against the wheelset shift in mm.
    pub fn write_plots(&self, stem: &Path) -> Result<(), crate::output::OutputError> {
        use crate::output::{line_plot_svg, write_plot, Series};
        let mm = |x: f64| x * 1e3;
        let side = |name: &'static str, f: &dyn Fn(&TableRow) -> f64| Series {
            name,
            points: self.rows.iter().map(|r| (mm(r.y), f(r))).collect(),
        };
        let plots: [(&str, &str, &str, Vec<Series>); 3] = [
            (
                "delta_r",
                "Rolling radius difference",
                "Delta r = r_left - r_right [mm]",
                vec![side("Delta r", &|r| mm(r.left.radius - r.right.radius))],
            ),
            (
                "contact_angles",
                "Contact angles (positive leaning towards the track centre)",
                "contact angle [rad]",
                vec![
                    side("left", &|r| r.left.angle),
                    side("right", &|r| r.right.angle),
                ],
            ),
            (
                "contact_positions",
                "Contact positions on the wheels (profile coordinate)",
                "wheel profile y of the contact [mm]",
                vec![
                    side("left", &|r| mm(r.left.wheel_y)),
                    side("right", &|r| mm(r.right.wheel_y)),
                ],
            ),
        ];
        for (name, title, ylabel, series) in plots {
            let svg = line_plot_svg(
                title,
                "wheelset lateral shift y [mm] (positive to the left)",
                ylabel,
                &series,
            )?;
            let mut p = stem.as_os_str().to_owned();
            p.push(format!("_{name}"));
            write_plot(Path::new(&p), &svg)?;
        }
        Ok(())
    }

    /// CSV text: `y_mm,roll_rad,z_mm`, then for `left_`, `right_`, `left2_`, `right2_` the point columns
    /// (second points empty where there is none). Millimetres as the column names say.
    pub fn to_csv(&self) -> String {
        let mut head = vec!["y_mm".to_string(), "roll_rad".into(), "z_mm".into()];
        for pre in ["left_", "right_", "left2_", "right2_"] {
            head.extend(POINT_COLS.iter().map(|c| format!("{pre}{c}")));
        }
        let mut s = head.join(",") + "\n";
        for r in &self.rows {
            // shortest representations that read back to the same numbers
            let mut f = vec![
                format!("{}", r.y * 1e3),
                format!("{:e}", r.roll),
                format!("{:e}", r.z * 1e3),
            ];
            for p in [Some(r.left), Some(r.right), r.left2, r.right2] {
                match p {
                    Some(p) => f.extend(point_values(&p).iter().map(|v| format!("{v:e}"))),
                    None => f.extend(std::iter::repeat_n(String::new(), POINT_COLS.len())),
                }
            }
            s += &(f.join(",") + "\n");
        }
        s
    }

    /// Writes the CSV atomically (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<(), TableError> {
        write_csv(path, &self.to_csv())
    }

    /// Reads a table written by [`ContactTable::write`].
    pub fn read(path: &Path) -> Result<ContactTable, TableError> {
        let text = std::fs::read_to_string(path).map_err(|error| TableError::Io {
            file: path.to_path_buf(),
            error,
        })?;
        Self::from_csv(&text, path)
    }

    pub fn from_csv(text: &str, path: &Path) -> Result<ContactTable, TableError> {
        let perr = |line: usize, message: String| TableError::Parse {
            file: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text.lines();
        let head: Vec<&str> = lines
            .next()
            .ok_or_else(|| perr(1, "empty file".into()))?
            .split(',')
            .collect();
        let want = 3 + 4 * POINT_COLS.len();
        if head.len() != want || head[0] != "y_mm" {
            return Err(perr(
                1,
                format!("expected a header of {want} columns starting with y_mm"),
            ));
        }
        let mut rows = Vec::new();
        for (k, line) in lines.enumerate() {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != want {
                return Err(perr(k + 2, format!("{} fields, expected {want}", f.len())));
            }
            let num = |s: &str| -> Result<Option<f64>, TableError> {
                if s.is_empty() {
                    Ok(None)
                } else {
                    s.parse()
                        .map(Some)
                        .map_err(|_| perr(k + 2, format!("`{s}` is not a number")))
                }
            };
            let mut v = Vec::with_capacity(want);
            for s in &f {
                v.push(num(s)?);
            }
            let req =
                |i: usize| v[i].ok_or_else(|| perr(k + 2, format!("column {} is empty", head[i])));
            let point = |start: usize| -> Result<Option<ContactPoint>, TableError> {
                let vals: Option<Vec<f64>> =
                    v[start..start + POINT_COLS.len()].iter().cloned().collect();
                Ok(vals.map(|x| point_from(&x)))
            };
            let n = POINT_COLS.len();
            rows.push(TableRow {
                y: req(0)? * 1e-3,
                roll: req(1)?,
                z: req(2)? * 1e-3,
                left: point(3)?.ok_or_else(|| perr(k + 2, "left contact missing".into()))?,
                right: point(3 + n)?.ok_or_else(|| perr(k + 2, "right contact missing".into()))?,
                left2: point(3 + 2 * n)?,
                right2: point(3 + 3 * n)?,
            });
        }
        if rows.len() < 2 {
            return Err(perr(1, "a table needs at least two rows".into()));
        }
        Ok(ContactTable { rows, yaw: None })
    }

    /// Range of lateral shifts (m).
    pub fn range(&self) -> (f64, f64) {
        (self.rows[0].y, self.rows[self.rows.len() - 1].y)
    }

    /// Rolling radius difference r_left - r_right (m) at every row.
    pub fn delta_r(&self) -> Vec<(f64, f64)> {
        self.rows
            .iter()
            .map(|r| (r.y, r.left.radius - r.right.radius))
            .collect()
    }

    /// An interpolator over the main contacts' quantities (slopes computed once).
    pub fn interpolator(&self) -> TableInterp {
        let xs: Vec<f64> = self.rows.iter().map(|r| r.y).collect();
        let get: [fn(&TableRow) -> f64; 2 + 2 * SIDE_COLS] = [
            |r| r.roll,
            |r| r.z,
            |r| r.left.radius,
            |r| r.left.angle,
            |r| r.left.a,
            |r| r.left.b,
            |r| r.left.approach,
            |r| r.left.y,
            |r| r.left.x,
            |r| r.right.radius,
            |r| r.right.angle,
            |r| r.right.a,
            |r| r.right.b,
            |r| r.right.approach,
            |r| r.right.y,
            |r| r.right.x,
        ];
        let cols = get
            .iter()
            .map(|f| {
                let v: Vec<f64> = self.rows.iter().map(f).collect();
                let m = pchip_slopes(&xs, &v);
                (v, m)
            })
            .collect();
        TableInterp { xs, cols }
    }

    /// The main contacts' quantities at shift `y`, with continuous first derivatives (see [`TableInterp`]).
    pub fn interpolate(&self, y: f64) -> Result<Interpolated, TableError> {
        self.interpolator().at(y)
    }
}

const SIDE_COLS: usize = 7;

/// The table's smooth columns with their monotone cubic Hermite slopes (Fritsch & Carlson 1980): C1, no
/// overshoot at the jumps of the contact point (tread to flange).
#[derive(Debug, Clone)]
pub struct TableInterp {
    xs: Vec<f64>,
    cols: Vec<(Vec<f64>, Vec<f64>)>,
}

/// One contact's interpolated quantities, each (value, d/dy).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideValues {
    pub radius: (f64, f64),
    pub angle: (f64, f64),
    pub a: (f64, f64),
    pub b: (f64, f64),
    pub approach: (f64, f64),
    /// lateral position of the contact point from the track centreline (m)
    pub y: (f64, f64),
    /// longitudinal position of the contact point ahead of the wheel's centre (m)
    pub x: (f64, f64),
}

/// Table quantities at a shift: each (value, d/dy); with a yaw dimension also the slopes in the yaw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interpolated {
    pub roll: (f64, f64),
    pub z: (f64, f64),
    pub left: SideValues,
    pub right: SideValues,
    /// d/d(yaw) (per rad) of the rigid roll, the height and the left and right contact angles (zero for a table
    /// without a yaw dimension; piecewise constant, the interpolation in yaw being linear)
    pub yaw_slopes: YawSlopes,
}

/// The slopes in the wheelset's yaw of [`Interpolated`]'s rigid roll, height and contact angles (per rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct YawSlopes {
    pub roll: f64,
    pub z: f64,
    pub left_angle: f64,
    pub right_angle: f64,
}

impl TableInterp {
    /// Interpolates at shift `y` (m); an error outside the table's range (no extrapolation).
    pub fn at(&self, y: f64) -> Result<Interpolated, TableError> {
        let (lo, hi) = (self.xs[0], self.xs[self.xs.len() - 1]);
        if !(y >= lo - 1e-12 && y <= hi + 1e-12) {
            return Err(TableError::OutOfRange {
                y_mm: y * 1e3,
                min_mm: lo * 1e3,
                max_mm: hi * 1e3,
            });
        }
        let n = self.xs.len();
        let i = self.xs.partition_point(|&v| v <= y).clamp(1, n - 1) - 1;
        // one basis for all the columns (what `hermite` takes for each)
        let hh = self.xs[i + 1] - self.xs[i];
        let basis = HermiteBasis::new(hh, (y - self.xs[i]) / hh);
        Ok(Interpolated {
            yaw_slopes: YawSlopes::default(),
            roll: self.column_at(&basis, i, 0),
            z: self.column_at(&basis, i, 1),
            left: self.side_at(&basis, i, 2),
            right: self.side_at(&basis, i, 2 + SIDE_COLS),
        })
    }

    /// One side's columns from `o` in interval `i` at the point of `basis`.
    #[inline(always)]
    fn side_at(&self, basis: &HermiteBasis, i: usize, o: usize) -> SideValues {
        let c = |k: usize| self.column_at(basis, i, k);
        SideValues {
            radius: c(o),
            angle: c(o + 1),
            a: c(o + 2),
            b: c(o + 3),
            approach: c(o + 4),
            y: c(o + 5),
            x: c(o + 6),
        }
    }

    /// Column `k`'s value and slope in interval `i` at the point of `basis`.
    #[inline(always)]
    fn column_at(&self, basis: &HermiteBasis, i: usize, k: usize) -> (f64, f64) {
        let (ys, ms) = (&self.cols[k].0, &self.cols[k].1);
        basis.eval([ys[i], ys[i + 1]], [ms[i], ms[i + 1]])
    }
}

pub(crate) fn pchip_slopes(xs: &[f64], ys: &[f64]) -> Vec<f64> {
    let n = xs.len();
    let delta = |k: usize| (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]);
    (0..n)
        .map(|k| {
            if k == 0 {
                return delta(0);
            }
            if k == n - 1 {
                return delta(n - 2);
            }
            let (d0, d1) = (delta(k - 1), delta(k));
            if d0 * d1 <= 0.0 {
                return 0.0;
            }
            let (h0, h1) = (xs[k] - xs[k - 1], xs[k + 1] - xs[k]);
            let (w1, w2) = (2.0 * h1 + h0, h1 + 2.0 * h0);
            (w1 + w2) / (w1 / d0 + w2 / d1)
        })
        .collect()
}

#[inline]
pub(crate) fn hermite(xs: &[f64], ys: &[f64], ms: &[f64], i: usize, x: f64) -> (f64, f64) {
    let hh = xs[i + 1] - xs[i];
    HermiteBasis::new(hh, (x - xs[i]) / hh).eval([ys[i], ys[i + 1]], [ms[i], ms[i + 1]])
}

/// The cubic Hermite basis at the fraction `t` of an interval of length `hh`: the weights of the end values and
/// slopes in the value and in the first derivative (the slopes' weights times hh), the same for every column of a
/// table at one point, so taken once per lookup.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HermiteBasis {
    v: [f64; 4],
    d: [f64; 4],
    hh: f64,
}

impl HermiteBasis {
    #[inline]
    pub(crate) fn new(hh: f64, t: f64) -> HermiteBasis {
        let (t2, t3) = (t * t, t * t * t);
        HermiteBasis {
            v: [
                2.0 * t3 - 3.0 * t2 + 1.0,
                (t3 - 2.0 * t2 + t) * hh,
                -2.0 * t3 + 3.0 * t2,
                (t3 - t2) * hh,
            ],
            d: [
                6.0 * t2 - 6.0 * t,
                (3.0 * t2 - 4.0 * t + 1.0) * hh,
                -6.0 * t2 + 6.0 * t,
                (3.0 * t2 - 2.0 * t) * hh,
            ],
            hh,
        }
    }

    /// The cubic through values `y` with slopes `m` at the interval's ends: value and first derivative in x.
    #[inline]
    pub(crate) fn eval(&self, y: [f64; 2], m: [f64; 2]) -> (f64, f64) {
        let (w, u) = (&self.v, &self.d);
        let v = w[0] * y[0] + w[1] * m[0] + w[2] * y[1] + w[3] * m[1];
        let d = (u[0] * y[0] + u[1] * m[0] + u[2] * y[1] + u[3] * m[1]) / self.hh;
        (v, d)
    }
}

/// The cubic through values `y` with slopes `m` at the ends of an interval of length `hh`, at its fraction `t`:
/// value, first and second derivative in x.
#[inline]
pub(crate) fn cubic_hermite(y: [f64; 2], m: [f64; 2], hh: f64, t: f64) -> [f64; 3] {
    let (v, d) = HermiteBasis::new(hh, t).eval(y, m);
    let [m0, m1] = m;
    let dd = ((12.0 * t - 6.0) * y[0]
        + (6.0 * t - 4.0) * hh * m0
        + (-12.0 * t + 6.0) * y[1]
        + (6.0 * t - 2.0) * hh * m1)
        / (hh * hh);
    [v, d, dd]
}

/// Monotone piecewise cubic Hermite interpolation (Fritsch & Carlson 1980) of (xs, ys) at x: (value, derivative).
pub fn pchip(xs: &[f64], ys: &[f64], x: f64) -> (f64, f64) {
    let ms = pchip_slopes(xs, ys);
    let i = xs.partition_point(|&v| v <= x).clamp(1, xs.len() - 1) - 1;
    hermite(xs, ys, &ms, i, x)
}

/// Writes a table's CSV text to a temporary file beside `path`, then renames it.
fn write_csv(path: &Path, text: &str) -> Result<(), TableError> {
    let io = |error| TableError::Io {
        file: path.to_path_buf(),
        error,
    };
    let tmp = path.with_extension("csv.tmp");
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// A contact table in lateral shift and yaw (the paper's WRKIN): one [`ContactTable`] per yaw angle, on the same
/// shifts. Interpolated with the monotone cubic Hermite in the shift at the two bracketing yaw angles and linearly
/// between them.
#[derive(Debug, Clone, PartialEq)]
pub struct YawTable {
    /// yaw angles (rad), increasing, one of them 0
    pub yaws: Vec<f64>,
    pub tables: Vec<ContactTable>,
}

/// Generates the table at every yaw of `yaws` (rad, increasing; in parallel).
pub fn generate_yaw(
    wheel: &Profile,
    rail: &Profile,
    o: &TableOptions,
    yaws: &[f64],
) -> Result<YawTable, TableError> {
    use rayon::prelude::*;
    if yaws.is_empty()
        || yaws.windows(2).any(|w| w[1] <= w[0])
        || yaws.iter().any(|y| !y.is_finite() || y.abs() > 0.2)
    {
        return Err(TableError::YawAngles {
            yaws: yaws.to_vec(),
        });
    }
    let tables: Result<Vec<ContactTable>, TableError> = yaws
        .par_iter()
        .map(|&yaw| generate(wheel, rail, &TableOptions { yaw, ..*o }))
        .collect();
    Ok(YawTable {
        yaws: yaws.to_vec(),
        tables: tables?,
    })
}

impl YawTable {
    /// The table at zero yaw carrying this yaw dimension: what the simulation takes.
    pub fn into_table(self) -> ContactTable {
        let mut t = self.at_zero().clone();
        t.yaw = Some(Box::new(self));
        t
    }

    /// The table at zero yaw (or the one nearest it).
    pub fn at_zero(&self) -> &ContactTable {
        let k = (0..self.yaws.len())
            .min_by(|&a, &b| self.yaws[a].abs().total_cmp(&self.yaws[b].abs()))
            .unwrap_or(0);
        &self.tables[k]
    }

    /// CSV: `yaw_rad` first, then the columns of [`ContactTable::to_csv`], then `left_contact_x_mm` and
    /// `right_contact_x_mm` (the contact points ahead of the wheels' centres); rows for every shift at every yaw.
    pub fn to_csv(&self) -> String {
        let mut out = String::new();
        for (k, (yaw, t)) in self.yaws.iter().zip(&self.tables).enumerate() {
            let text = t.to_csv();
            let mut lines = text.lines();
            let head = lines.next().unwrap_or("");
            if k == 0 {
                out += &format!("yaw_rad,{head},left_contact_x_mm,right_contact_x_mm\n");
            }
            for (line, r) in lines.zip(&t.rows) {
                out += &format!(
                    "{yaw:e},{line},{:e},{:e}\n",
                    r.left.x * 1e3,
                    r.right.x * 1e3
                );
            }
        }
        out
    }

    /// Writes the CSV atomically.
    pub fn write(&self, path: &Path) -> Result<(), TableError> {
        write_csv(path, &self.to_csv())
    }

    pub fn interpolator(&self) -> YawInterp {
        YawInterp {
            yaws: self.yaws.clone(),
            interps: self.tables.iter().map(|t| t.interpolator()).collect(),
        }
    }
}

/// Interpolation of a [`YawTable`].
#[derive(Debug, Clone)]
pub struct YawInterp {
    yaws: Vec<f64>,
    interps: Vec<TableInterp>,
}

impl YawInterp {
    /// Values at shift `y` and yaw `yaw` (rad); slopes in y, and in yaw (`yaw_slopes`). An error outside either
    /// range.
    pub fn at(&self, y: f64, yaw: f64) -> Result<Interpolated, TableError> {
        let n = self.yaws.len();
        if n == 1 {
            return self.interps[0].at(y);
        }
        let (lo, hi) = (self.yaws[0], self.yaws[n - 1]);
        if !(yaw >= lo - 1e-12 && yaw <= hi + 1e-12) {
            return Err(TableError::YawOutOfRange {
                yaw_mrad: yaw * 1e3,
                min_mrad: lo * 1e3,
                max_mrad: hi * 1e3,
            });
        }
        let k = self.yaws.partition_point(|&v| v <= yaw).clamp(1, n - 1) - 1;
        let t = ((yaw - self.yaws[k]) / (self.yaws[k + 1] - self.yaws[k])).clamp(0.0, 1.0);
        let (a, b) = (self.interps[k].at(y)?, self.interps[k + 1].at(y)?);
        let mix = |p: (f64, f64), q: (f64, f64)| (p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1));
        let side = |p: SideValues, q: SideValues| SideValues {
            radius: mix(p.radius, q.radius),
            angle: mix(p.angle, q.angle),
            a: mix(p.a, q.a),
            b: mix(p.b, q.b),
            approach: mix(p.approach, q.approach),
            y: mix(p.y, q.y),
            x: mix(p.x, q.x),
        };
        let dyaw = self.yaws[k + 1] - self.yaws[k];
        Ok(Interpolated {
            roll: mix(a.roll, b.roll),
            z: mix(a.z, b.z),
            left: side(a.left, b.left),
            right: side(a.right, b.right),
            yaw_slopes: YawSlopes {
                roll: (b.roll.0 - a.roll.0) / dyaw,
                z: (b.z.0 - a.z.0) / dyaw,
                left_angle: (b.left.angle.0 - a.left.angle.0) / dyaw,
                right_angle: (b.right.angle.0 - a.right.angle.0) / dyaw,
            },
        })
    }
}
