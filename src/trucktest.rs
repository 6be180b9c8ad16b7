//! Virtual truck tests, as engineers run them on rigs and in VAMPIRE or Universal Mechanism: the warp (lozenging)
//! loop of a truck's bolster against its side frames, and the bogie rotational resistance of a truck against the car
//! body (EN 14363).
//!
//! Both impose a quasi-static angle cycle `0 -> +A -> -A -> +A` on the generated model's kinematics, starting from
//! the static equilibrium, and integrate the internal states of the elements that connect the two parts with the
//! same element laws as the simulation (explicit Euler in small steps, at a rate at which the fastest element point
//! moves at [`RIG_SPEED`], below the friction laws' `dv_r`: the faces slide through their static limit, the
//! quasi-static Coulomb force). The moment is the work rate of the element forces on the imposed motion,
//! `M = sum_r f_r de_r/dpsi`, so the loop's area is the energy the elements dissipate.
//!
//! - **Warp**: truck `t`'s bolster yaws by `psi` against its side frames, which keep their yaw and move along the track
//!   by `-+ psi b` (the parallelogram: the bolster ends and the side frames stay together at the pocket centres, which
//!   are the spring nests' points, so the nests are not sheared); the truck's four wedges resist by their column
//!   faces' lateral friction (lever: the faces' distance from the pocket centre) and by the normal forces at the faces'
//!   inner and outer edges (lever: half the face width).
//! - **Rotation**: truck `t`'s bolster yaws by `psi` under the car body; the centre bowl's friction moment and the side
//!   bearers' top-face friction resist. EN 14363's X-factor is the largest moment over the bogie wheelbase times the
//!   static axle load, `X = M_z / (2a* 2Q_0)`.

use crate::equilibrium::{self, EquilibriumError};
use crate::friction::{FrictionParams, Mode, SlopeMode, Vec2};
use crate::layout::{comp, param, Dof, ElementLayout, N_DOF, N_ELEMENTS};
use crate::params::Params;
use crate::system::{side_bearer_inputs, wedge_inputs};
use crate::wagon::{TrackInputs, Wagon};

/// Speed (m/s) of the fastest element point in a rig test: quasi-static (the laws' dv_r is 10 mm/s).
pub const RIG_SPEED: f64 = 1e-3;

#[derive(Debug, thiserror::Error)]
pub enum TruckTestError {
    #[error(transparent)]
    Equilibrium(#[from] EquilibriumError),
    #[error("truck test: truck {0}: expected 1 (leading) or 2 (trailing)")]
    Truck(usize),
    #[error("truck test: amplitude {mrad} mrad: expected a value above 0 and at most 100 mrad")]
    Amplitude { mrad: f64 },
    #[error("truck test: the moment became {moment} at angle {angle:e} rad (t = {t:.4} s); hint: a non-physical parameter (a zero stiffness or friction radius)")]
    NotFinite { moment: f64, angle: f64, t: f64 },
}

/// Which test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum RigTest {
    Warp,
    Rotation,
}

/// A rig test's result: the loop and its summary figures.
#[derive(Debug, Clone)]
pub struct RigLoop {
    pub test: RigTest,
    pub truck: usize,
    /// imposed angle (rad) and moment needed (N m), sampled along the cycle
    pub angle: Vec<f64>,
    pub moment: Vec<f64>,
    /// initial slope of the moment (N m/rad)
    pub elastic_stiffness: f64,
    /// the moment at which the first friction face leaves the stick state (N m), if any did
    pub breakout_moment: Option<f64>,
    /// area of the closed loop +A -> -A -> +A (J), the energy dissipated per cycle
    pub loop_energy: f64,
    /// largest |moment| (N m)
    pub max_moment: f64,
    /// static axle load 2 Q_0 of the truck's wheelsets (N) and its wheelbase 2a* (m)
    pub axle_load: f64,
    pub wheelbase: f64,
}

impl RigTest {
    /// `warp` or `rotation`: the test's name in file names and reports.
    pub fn name(self) -> &'static str {
        match self {
            RigTest::Warp => "warp",
            RigTest::Rotation => "rotation",
        }
    }
}

impl RigLoop {
    /// EN 14363's bogie rotational resistance factor X = M_z / (2a* 2Q_0).
    pub fn x_factor(&self) -> f64 {
        self.max_moment / (self.wheelbase * self.axle_load)
    }
}

/// Runs a rig test on truck `truck` (1 leading, 2 trailing) with amplitude `amplitude` (rad).
pub fn run(
    test: RigTest,
    params: &Params,
    friction: &FrictionParams,
    truck: usize,
    amplitude: f64,
) -> Result<RigLoop, TruckTestError> {
    if truck != 1 && truck != 2 {
        return Err(TruckTestError::Truck(truck));
    }
    if !(amplitude.is_finite() && amplitude > 0.0 && amplitude <= 0.1) {
        return Err(TruckTestError::Amplitude {
            mrad: amplitude * 1e3,
        });
    }
    let mut wagon = Wagon::new(params);
    let eq = equilibrium::at_rest(&mut wagon)?;
    let layout = ElementLayout::new();
    let yaw = crate::layout::dof(crate::layout::BOLSTERS[truck - 1], Dof::Yaw);
    // the imposed motion per unit angle
    let mut dq = [0.0; N_DOF];
    dq[yaw] = 1.0;
    let get = |i: usize| params.values[i];
    let b = get(param::NEST_SEMI_SPACING);
    let (x_w, r_f, y_sb) = (
        get(param::WEDGE_HALF_SPACING_X),
        friction.bowl.radius,
        get(param::SIDE_BEARER_SEMI_SPACING),
    );
    // elements of this truck: wedges (warp) or bowl and side bearers (rotation)
    let tag = format!("_{truck}");
    let wedges: Vec<usize> = (0..8)
        .filter(|&k| layout.wedge_names()[k].starts_with(&format!("wedge{tag}")))
        .collect();
    let bowl = (0..2)
        .find(|&k| layout.bowl_names()[k] == format!("bowl{tag}"))
        .expect("bowl");
    let bearers: Vec<usize> = (0..4)
        .filter(|&k| layout.side_bearer_names()[k].starts_with(&format!("sidebearer{tag}")))
        .collect();
    let lever = match test {
        RigTest::Warp => {
            for (&frame, sgn) in crate::layout::SIDEFRAMES[truck - 1].iter().zip([1.0, -1.0]) {
                let i = crate::layout::dof(frame, Dof::X);
                dq[i] = -sgn * b;
            }
            x_w.max(0.5 * get(param::WEDGE_FACE_WIDTH))
        }
        RigTest::Rotation => y_sb.max(r_f),
    };
    let rate = RIG_SPEED / lever;
    let h = match test {
        // the wedges' slope relaxation (1 ms in the built-in file) needs small steps
        RigTest::Warp => (0.02 * friction.wedge.slope_relaxation_time).min(2e-5),
        RigTest::Rotation => 1e-4,
    };
    let t_quarter = amplitude / rate;
    let t_end = 5.0 * t_quarter;
    // psi(t): 0 -> A (one quarter), A -> -A (two), -A -> A (two)
    let path = |t: f64| -> (f64, f64) {
        if t < t_quarter {
            (rate * t, rate)
        } else if t < 3.0 * t_quarter {
            (amplitude - rate * (t - t_quarter), -rate)
        } else {
            (-amplitude + rate * (t - 3.0 * t_quarter), rate)
        }
    };
    let fr = friction;
    let mut st_w: Vec<[f64; 3]> = wedges
        .iter()
        .map(|&k| {
            fr.wedge
                .initial_state(wedge_inputs(&eq.e, layout.wedges[k]))
        })
        .collect();
    let mut st_b = fr
        .bowl
        .initial_state(eq.e[layout.bowls[bowl] + comp::BOWL_YAW]);
    let mut st_s: Vec<Vec2> = bearers
        .iter()
        .map(|&k| {
            let e = layout.side_bearers[k];
            fr.side_bearer.initial_state(
                eq.e[e + comp::SIDE_BEARER_DX],
                eq.e[e + comp::SIDE_BEARER_DY],
            )
        })
        .collect();
    let (mut e, mut e_dot) = ([0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
    let mut de = [0.0; N_ELEMENTS];
    let track = TrackInputs::straight();
    let n_steps = (t_end / h).ceil() as usize;
    let sample_every = (n_steps / 4000).max(1);
    let mut out = RigLoop {
        test,
        truck,
        angle: Vec::new(),
        moment: Vec::new(),
        elastic_stiffness: 0.0,
        breakout_moment: None,
        loop_energy: 0.0,
        max_moment: 0.0,
        axle_load: 0.0,
        wheelbase: 2.0 * get(param::GEOMETRY_AXLE_HALF_SPACING),
    };
    // static axle load of the truck's wheelsets (both wheels of both, halved); the wheels are in the order of the
    // wheelsets, left then right, two wheelsets per truck
    let first = 4 * (truck - 1);
    out.axle_load = eq.wheel_loads[first..first + 4].iter().sum::<f64>() / 2.0;
    let mut prev_angle = 0.0;
    let mut prev_moment = 0.0;
    for step in 0..=n_steps {
        let t = step as f64 * h;
        let (psi, psi_rate) = path(t);
        let mut q = eq.q;
        let mut qd = [0.0; N_DOF];
        for i in 0..N_DOF {
            q[i] += psi * dq[i];
            qd[i] = psi_rate * dq[i];
        }
        wagon.elements(&q, &qd, &track, &mut e, &mut e_dot);
        // e_dot = G qd is linear in qd = psi_rate dq (psi_rate is never 0): the rates per unit angle, de/dpsi
        for (d, v) in de.iter_mut().zip(&e_dot) {
            *d = v / psi_rate;
        }
        let mut moment = 0.0;
        let mut sliding = false;
        match test {
            RigTest::Warp => {
                for (j, &k) in wedges.iter().enumerate() {
                    let wd = layout.wedges[k];
                    let front = layout.wedge_names()[k].ends_with("front");
                    let ev = fr.wedge.eval(
                        front,
                        wedge_inputs(&e, wd),
                        wedge_inputs(&e_dot, wd),
                        st_w[j],
                    );
                    let rows = wedge_inputs(&de, wd);
                    moment += (0..4).map(|r| ev.force[r] * rows[r]).sum::<f64>();
                    sliding |= ev.column.mode != Mode::Stick || ev.slope != SlopeMode::Holding;
                    for (s, r) in st_w[j].iter_mut().zip(ev.state_rate) {
                        *s += h * r;
                    }
                }
            }
            RigTest::Rotation => {
                let bo = layout.bowls[bowl];
                let ev = fr.bowl.eval(
                    e[bo + comp::BOWL_YAW],
                    e_dot[bo + comp::BOWL_YAW],
                    e[bo + comp::BOWL_NORMAL_FORCE],
                    st_b,
                );
                moment += ev.moment * de[bo + comp::BOWL_YAW];
                sliding |= fr.bowl.law.is_some() && ev.mode != Mode::Stick;
                st_b += h * ev.z_dot;
                for (j, &k) in bearers.iter().enumerate() {
                    let sb = layout.side_bearers[k];
                    let ev = fr.side_bearer.eval(
                        side_bearer_inputs(&e, sb),
                        side_bearer_inputs(&e_dot, sb),
                        st_s[j],
                    );
                    let rows = side_bearer_inputs(&de, sb);
                    moment += (0..3).map(|r| ev.force[r] * rows[r]).sum::<f64>();
                    sliding |= fr.side_bearer.law.is_some() && ev.mode != Mode::Stick;
                    st_s[j] += h * ev.z_dot;
                }
            }
        }
        if !moment.is_finite() {
            return Err(TruckTestError::NotFinite {
                moment,
                angle: psi,
                t,
            });
        }
        if sliding && out.breakout_moment.is_none() {
            out.breakout_moment = Some(moment);
        }
        if t >= t_quarter {
            // the closed loop +A -> -A -> +A
            out.loop_energy += 0.5 * (moment + prev_moment) * (psi - prev_angle);
        }
        if out.elastic_stiffness == 0.0 && psi >= 0.02 * amplitude && t < t_quarter {
            out.elastic_stiffness = moment / psi;
        }
        out.max_moment = out.max_moment.max(moment.abs());
        if step % sample_every == 0 || step == n_steps {
            out.angle.push(psi);
            out.moment.push(moment);
        }
        prev_angle = psi;
        prev_moment = moment;
    }
    Ok(out)
}
