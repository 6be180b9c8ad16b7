//! The linearisation: the wagon about its centred equilibrium on straight track or about its steady curving state,
//! with the friction elements as stuck (stick spring and damper) or sliding (equivalent viscous damping) elements.

use super::eigen::{modes, ModeInfo};
use super::label::WagonLabeller;
use super::StabilityError;
use crate::contact::creep::CreepLaw;
use crate::layout::{param, Dof, ElementLayout, N_DOF, N_STATE};
use crate::system::{LinearElements, System, SystemConfig, N_X};
use crate::track::{Irregularities, Track};
use nalgebra::DMatrix;

/// Stuck or sliding: how a friction element enters the linear model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ElementState {
    Stuck,
    Sliding,
}

impl std::str::FromStr for ElementState {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        crate::parse_choice(
            s,
            &[
                ("stuck", ElementState::Stuck),
                ("sliding", ElementState::Sliding),
            ],
        )
    }
}

/// wheel/rail coupling is singular (and the eigen-solver did not return at zero speed).
pub const MIN_SPEED: f64 = 0.1;

/// The highest speed a search or a linearisation takes (m/s): 720 km/h, above any freight wagon's.
pub const MAX_SPEED: f64 = 200.0;

/// The most speeds a search's grid may have over its range.
pub const MAX_GRID_SPEEDS: f64 = 100_000.0;

/// Whether `v_min`..`v_max` can be searched: finite and `MIN_SPEED <= v_min < v_max <= MAX_SPEED` (the command
/// line's `--v-min`/`--v-max` and a sweep's `[stability]` are held to the same range).
pub fn speed_range_ok(v_min: f64, v_max: f64) -> bool {
    v_min.is_finite()
        && v_max.is_finite()
        && v_min >= MIN_SPEED
        && v_max > v_min
        && v_max <= MAX_SPEED
}

/// Whether a grid step `step` (m/s) is positive and gives at most [`MAX_GRID_SPEEDS`] speeds over `span` (m/s).
pub fn grid_step_ok(span: f64, step: f64) -> bool {
    step.is_finite() && step > 0.0 && span / step <= MAX_GRID_SPEEDS
}

/// The smallest tolerance of a search (m/s).
pub const MIN_TOLERANCE: f64 = 1e-9;

/// Whether a search tolerance `tol` (m/s) ends a bisection over `span` (m/s): at least [`MIN_TOLERANCE`] and at
/// most 1e9 halvings' worth of the span.
pub fn tolerance_ok(span: f64, tol: f64) -> bool {
    tol.is_finite() && tol >= MIN_TOLERANCE && span / tol <= 1e9
}

/// Choices of the linearisation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LinearSettings {
    /// all eight adapters (side frame / adapter friction)
    pub adapters: ElementState,
    /// all eight wedge faces
    pub wedges: ElementState,
    /// the centre bowls' and side bearers' friction (stuck or sliding)
    pub bearings: ElementState,
    /// velocity amplitude (m/s) at which a sliding element's equivalent damping is taken: harmonic balance of
    /// a Coulomb force F = mu_k N against a sinusoidal sliding velocity of amplitude v_a gives
    /// c_eq = 4 mu_k N / (pi v_a) (the first harmonic of a square wave). Default 0.05 m/s: a 4 mm lateral
    /// wheelset oscillation at 2 Hz (2 pi x 2 x 0.004), the order of incipient hunting of a freight wagon.
    pub sliding_velocity_m_s: f64,
}

impl LinearSettings {
    /// A positive sliding velocity amplitude (the equivalent damping divides by it).
    pub fn check(&self) -> Result<(), StabilityError> {
        if self.sliding_velocity_m_s > 0.0 && self.sliding_velocity_m_s.is_finite() {
            Ok(())
        } else {
            Err(StabilityError::Setting {
                name: "sliding velocity amplitude (m/s)",
                value: self.sliding_velocity_m_s,
                expected: "a positive finite value",
            })
        }
    }
}

impl Default for LinearSettings {
    fn default() -> Self {
        LinearSettings {
            adapters: ElementState::Stuck,
            wedges: ElementState::Stuck,
            bearings: ElementState::Stuck,
            sliding_velocity_m_s: 0.05,
        }
    }
}

/// A speed at which the state matrix is taken: finite and from [`MIN_SPEED`] on.
fn check_speed(speed: f64) -> Result<(), StabilityError> {
    if speed.is_finite() && speed >= MIN_SPEED {
        Ok(())
    } else {
        Err(StabilityError::Speed {
            speed,
            min: MIN_SPEED,
        })
    }
}

/// The wagon linearised about its centred equilibrium on straight, perfect track.
pub struct WagonLinear {
    pub sys: System,
    pub x0: Vec<f64>,
    pub elements: LinearElements,
    pub settings: LinearSettings,
    /// normal force of each adapter at the equilibrium (N)
    pub adapter_normal: [f64; 8],
    /// about the static equilibrium on straight track ([`WagonLinear::straight`]), not a curving state
    straight: bool,
}

impl WagonLinear {
    /// Builds the linearisation of `cfg`'s vehicle (its track and irregularities are replaced by straight,
    /// perfect track; the creep law by Kalker's linear one).
    pub fn straight(
        mut cfg: SystemConfig,
        settings: LinearSettings,
    ) -> Result<WagonLinear, StabilityError> {
        settings.check()?;
        let b0 = cfg.params.values[param::WHEELSET_CONTACT_SEMI_SPACING];
        cfg.track = Track::straight(b0);
        cfg.irregularities = Irregularities::default();
        cfg.creep_law = CreepLaw::Linear;
        let (mut sys, x0) = System::new(cfg)?;
        let mut xdot = vec![0.0; N_X];
        sys.rhs(0.0, &x0, &mut xdot, true)?;
        let adapter_normal = sys.observed.adapter_normal;
        let elements = Self::elements(&sys, &settings, &adapter_normal);
        Ok(WagonLinear {
            sys,
            x0,
            elements,
            settings,
            adapter_normal,
            straight: true,
        })
    }

    /// The wagon linearised about its steady curving state in a curve of `curvature` (1/m, positive left) with
    /// `superelevation` (m) at `speed` (m/s). The state is found by running the wagon (its own creep law,
    /// friction laws) in from straight track over a 60 m transition and 160 m of the curve, and averaging the
    /// state over the last 40 m (the leading wheelset runs in flange contact with a small oscillation there); the
    /// creep law keeps its saturation, so the contact is linearised along its tangent at the curving creepages.
    /// The linearisation holds for that speed only. Returns also the RMS of the accelerations left at the
    /// averaged state (m/s^2, rad/s^2), a measure of how steady it is.
    pub fn curving(
        mut cfg: SystemConfig,
        settings: LinearSettings,
        curvature: f64,
        superelevation: f64,
        speed: f64,
    ) -> Result<(WagonLinear, f64), StabilityError> {
        use crate::track::Section;
        settings.check()?;
        if speed.is_nan() || speed <= 0.0 {
            return Err(StabilityError::Setting {
                name: "speed of the curving linearisation (m/s)",
                value: speed,
                expected: "a positive speed",
            });
        }
        let b0 = cfg.params.values[param::WHEELSET_CONTACT_SEMI_SPACING];
        let (lead_in, transition, body) = (10.0, 60.0, 160.0);
        cfg.track = Track::new(
            vec![
                Section::Straight { length: lead_in },
                Section::Transition {
                    length: transition,
                    curvature,
                    superelevation,
                },
                Section::Curve {
                    length: 1e6,
                    curvature,
                    superelevation,
                },
            ],
            b0,
        );
        cfg.irregularities = Irregularities::default();
        cfg.speed = speed;
        let (mut sys, mut x) = System::new(cfg)?;
        let dist = lead_in + transition + body;
        let avg_from = dist - 40.0;
        let mut acc = vec![0.0; N_X];
        let mut n = 0usize;
        // ROS2, the W-method, whose step grows on this quiet track (and which settled the linear results before auto
        // became the default)
        let opts = crate::integrate::Options {
            method: crate::integrate::Method::Ros2,
            ..Default::default()
        };
        crate::integrate::integrate(
            &mut sys,
            &mut x,
            0.0,
            dist / speed,
            0.1 / speed,
            &opts,
            |t, x, s| {
                if s.distance(t) >= avg_from {
                    for (a, v) in acc.iter_mut().zip(x) {
                        *a += v;
                    }
                    n += 1;
                }
            },
        )
        .map_err(|source| StabilityError::CurvingRun { source })?;
        let mut x0: Vec<f64> = acc.iter().map(|a| a / n.max(1) as f64).collect();
        // the track inputs of the curve body at t = 0 for every later evaluation
        sys.cfg.start = sys.distance(dist / speed);
        let mut residual = Self::polish(&mut sys, &mut x0)?;
        if residual > 1e-6 {
            // the average of a flange-contact oscillation can sit where Newton stalls: start again from the
            // run's last state and keep the better of the two
            let mut x1 = x.clone();
            let r1 = Self::polish(&mut sys, &mut x1)?;
            if r1 < residual {
                x0 = x1;
                residual = r1;
            }
        }
        let adapter_normal = sys.observed.adapter_normal;
        let elements = Self::elements(&sys, &settings, &adapter_normal);
        Ok((
            WagonLinear {
                sys,
                x0,
                elements,
                settings,
                adapter_normal,
                straight: false,
            },
            residual,
        ))
    }

    /// Newton iteration (with step halving, [`crate::newton`]) on the accelerations at zero velocity, the friction
    /// anchors held, from the averaged curving state to the equilibrium. The wheelsets' spin angles (pitch) carry no
    /// stiffness: they are left out, their spin-rate perturbations kept from the run. Returns the RMS acceleration
    /// left.
    fn polish(sys: &mut System, x: &mut [f64]) -> Result<f64, StabilityError> {
        use crate::newton::{NewtonOptions, NewtonProblem, Norm};
        let pitch: Vec<usize> = crate::layout::WHEELSETS
            .iter()
            .map(|&w| crate::layout::dof(w, Dof::Pitch))
            .collect();
        let free: Vec<usize> = (0..N_DOF).filter(|i| !pitch.contains(i)).collect();
        for i in 0..N_DOF {
            if !pitch.contains(&i) {
                x[N_DOF + i] = 0.0;
            }
        }
        /// The accelerations of the free coordinates as functions of their positions, the rest of x held.
        struct Steady<'a> {
            sys: &'a mut System,
            x: Vec<f64>,
            free: &'a [usize],
            xdot: Vec<f64>,
            jac: DMatrix<f64>,
        }
        impl Steady<'_> {
            fn set(&mut self, xf: &[f64]) {
                for (a, &i) in self.free.iter().enumerate() {
                    self.x[i] = xf[a];
                }
            }
        }
        impl NewtonProblem for Steady<'_> {
            type Error = StabilityError;
            fn residual(&mut self, xf: &[f64], r: &mut [f64]) -> Result<(), StabilityError> {
                self.set(xf);
                self.sys.rhs(0.0, &self.x, &mut self.xdot, false)?;
                for (a, &i) in self.free.iter().enumerate() {
                    r[a] = self.xdot[N_DOF + i];
                }
                Ok(())
            }
            fn jacobian(&mut self, xf: &[f64], j: &mut DMatrix<f64>) -> Result<(), StabilityError> {
                self.set(xf);
                self.sys.jacobian(0.0, &self.x, &mut self.jac)?;
                for (a, &i) in self.free.iter().enumerate() {
                    for (b, &k) in self.free.iter().enumerate() {
                        j[(a, b)] = self.jac[(N_DOF + i, k)];
                    }
                }
                Ok(())
            }
        }
        let mut xf: Vec<f64> = free.iter().map(|&i| x[i]).collect();
        let mut p = Steady {
            sys,
            x: x.to_vec(),
            free: &free,
            xdot: vec![0.0; N_X],
            jac: DMatrix::zeros(N_X, N_X),
        };
        let opts = NewtonOptions {
            tol: 1e-9,
            norm: Norm::Rms,
            max_iter: 30,
            diagonal_shift: 0.0,
            max_halvings: 20,
        };
        let rep = crate::newton::solve(&mut p, &mut xf, &opts)?;
        p.set(&xf);
        x.copy_from_slice(&p.x);
        let mut xdot = vec![0.0; N_X];
        sys.rhs(0.0, x, &mut xdot, true)?;
        Ok(rep.residual)
    }

    /// The linear elements of `settings` at the equilibrium's adapter normal forces.
    fn elements(
        sys: &System,
        settings: &LinearSettings,
        adapter_normal: &[f64; 8],
    ) -> LinearElements {
        let fr = sys.cfg.friction;
        let c_eq =
            |mu: f64, n: f64| 4.0 * mu * n / (std::f64::consts::PI * settings.sliding_velocity_m_s);
        let mu_a = fr.adapter.coefficients().1;
        let mu_w = fr.wedge.law.coefficients().1;
        let mu_b = fr.bowl.law.map_or(0.0, |l| l.coefficients().1);
        let mu_s = fr.side_bearer.law.map_or(0.0, |l| l.coefficients().1);
        let (bowl_load, sb_load) = (sys.observed.bowl_load, sys.observed.side_bearer_load);
        let stuck_b = settings.bearings == ElementState::Stuck;
        LinearElements {
            bowl_stuck: [stuck_b; 2],
            side_bearer_stuck: [stuck_b; 4],
            bowl_sliding_damping: std::array::from_fn(|k| c_eq(mu_b, bowl_load[k])),
            side_bearer_sliding_damping: std::array::from_fn(|k| c_eq(mu_s, sb_load[k])),
            adapter_stuck: [settings.adapters == ElementState::Stuck; 8],
            wedge_stuck: [settings.wedges == ElementState::Stuck; 8],
            adapter_sliding_damping: std::array::from_fn(|k| c_eq(mu_a, adapter_normal[k])),
            wedge_sliding_damping: [c_eq(mu_w, fr.wedge.normal_force); 8],
        }
    }

    /// The state matrix A (132 x 132, x = [q, qd]) at `speed` (m/s), from [`MIN_SPEED`] on.
    pub fn matrix(&mut self, speed: f64) -> Result<DMatrix<f64>, StabilityError> {
        check_speed(speed)?;
        Self::state_matrix(&mut self.sys, speed, &self.x0, self.elements)
    }

    /// The state matrix of `sys` at `speed` about the state `x` with the linear `elements`.
    fn state_matrix(
        sys: &mut System,
        speed: f64,
        x: &[f64],
        elements: LinearElements,
    ) -> Result<DMatrix<f64>, StabilityError> {
        sys.cfg.speed = speed;
        sys.linear = Some(elements);
        let mut jac = DMatrix::zeros(N_X, N_X);
        let r = sys.jacobian(0.0, x, &mut jac);
        sys.linear = None;
        r?;
        Ok(jac.view((0, 0), (N_STATE, N_STATE)).into_owned())
    }

    /// Refuses a derivative (`what`) of a curving linearisation: the steady curving state is found by a run, not
    /// from a residual.
    fn require_straight(&self, what: &'static str) -> Result<(), StabilityError> {
        if self.straight {
            Ok(())
        } else {
            Err(StabilityError::Derivative {
                what,
                why: "only about the static equilibrium on straight track (a steady curving state is found by a \
                      run, not from a residual)",
            })
        }
    }

    /// The derivative of the static equilibrium q0 in every parameter, `dq0/dp` (66 x 53), by the implicit function
    /// theorem on the equilibrium's residual `R(q, p) = f(q, 0, p) - G(q, p)' K e(q, p)` (the stand-ins of
    /// [`crate::equilibrium`], at rest on straight level track, as [`System::new`] solves it):
    /// `dR/dq dq0/dp = -dR/dp`, all from generated functions:
    /// - `dR/dq = df/dq - G' K G - d(G' K e)/dq` (`forces_jac`, `elements_jac`, `elements_jac_t_dq`);
    /// - `dR/dp = df/dp - G' K de/dp - (dG/dp)' K e` (`forces_dp`, `elements_dp`, `elements_jac_dp`).
    ///
    /// The one motion nothing holds in statics (the whole wagon rolling forward, which Newton regularises) is left
    /// out: the least-squares solution of smallest norm (singular values below 1e-10 of the largest dropped).
    /// Only about the straight equilibrium (not a curving state).
    pub fn equilibrium_tangent(&self) -> Result<DMatrix<f64>, StabilityError> {
        use crate::equilibrium::{residual_and_jacobian, StandIns};
        use crate::layout::{N_ELEMENTS, N_PARAMS};
        use crate::wagon::{TrackInputs, Wagon};
        self.require_straight("the equilibrium's derivative in the parameters")?;
        let mut wg = Wagon::new(&self.sys.cfg.params);
        let tr = TrackInputs::straight();
        let q0: [f64; N_DOF] = std::array::from_fn(|i| self.x0[i]);
        let zero = [0.0; N_DOF];
        let k = StandIns::default().stiffness(&ElementLayout::new());
        // the equilibrium's residual Jacobian as Newton has it, df/dq - G' K G, with e and G at q0
        let (mut dfq, mut dfqd, mut g) = (wg.new_df_dq(), wg.new_df_dqd(), wg.new_de_dq());
        let (mut f, mut e, mut e_dot) = ([0.0; N_DOF], [0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
        let mut jac = DMatrix::zeros(N_DOF, N_DOF);
        residual_and_jacobian(
            &mut wg, &q0, &zero, &tr, 0.0, &k, &mut f, &mut e, &mut e_dot, &mut dfq, &mut dfqd,
            &mut g, &mut jac,
        );
        let lam: [f64; N_ELEMENTS] = std::array::from_fn(|i| k[i] * e[i]);
        let gd = g.to_dense();
        let kg = DMatrix::from_fn(N_ELEMENTS, N_DOF, |i, j| k[i] * gd[(i, j)]);
        // with the term Newton leaves out, d(G' K e)/dq
        let rq = jac - wg.elements_jac_t_dq(&q0, &tr, &lam);
        let mut rp = wg.forces_dp(&q0, &zero, &tr, 0.0) - kg.transpose() * wg.elements_dp(&q0, &tr);
        for c in 0..N_PARAMS {
            let mut dp = [0.0; N_PARAMS];
            dp[c] = 1.0;
            let mut col = [0.0; N_DOF];
            wg.elements_jac_dp(&q0, &tr, &dp)
                .mul_t_add(1.0, &lam, &mut col);
            for (i, v) in col.iter().enumerate() {
                rp[(i, c)] -= v;
            }
        }
        let failed = |why: &'static str| StabilityError::Derivative {
            what: "the equilibrium's derivative in the parameters",
            why,
        };
        if !(rq.iter().all(|v| v.is_finite()) && rp.iter().all(|v| v.is_finite())) {
            return Err(failed(
                "the equilibrium's Jacobian or its parameter derivative is not finite at the equilibrium",
            ));
        }
        let svd = rq.try_svd(true, true, f64::EPSILON, 10_000).ok_or(failed(
            "the singular value decomposition of the equilibrium's Jacobian did not converge",
        ))?;
        let tol = 1e-10 * svd.singular_values.max();
        svd.solve(&(-rp), tol)
            .map_err(|_| failed("the singular value decomposition has no singular vectors"))
    }

    /// The state matrix at `speed` about the tangent point `(q0 + dq, p + dp)`: the generated terms with the
    /// parameters stepped by `dp` to first order ([`System::set_param_tangent`]), the wheels' static loads, the
    /// wheelsets' references and the friction anchors taken at `q0 + dq` ([`System::place_at`]), and the linear
    /// elements at the element loads there. The central difference of this over `(dq, dp)` and `(-dq, -dp)` with
    /// `dq = (dq0/dp) dp` is the total derivative of A along dp, to O(|dp|^2): the generated terms by their exact
    /// first-order change, the runtime's element and contact laws by a difference. Afterwards the parameters,
    /// static loads, references and anchors are those of the linearisation again (later matrices are unchanged;
    /// `sys.observed` holds the last point's quantities). Only about the straight equilibrium.
    pub fn matrix_tangent(
        &mut self,
        speed: f64,
        dp: &[f64; crate::layout::N_PARAMS],
        dq: &[f64; N_DOF],
    ) -> Result<DMatrix<f64>, StabilityError> {
        self.require_straight("the state matrix's parameter tangent")?;
        check_speed(speed)?;
        let q: [f64; N_DOF] = std::array::from_fn(|i| self.x0[i] + dq[i]);
        self.sys.set_param_tangent(Some(dp));
        let r = self.matrix_at_point(speed, &q);
        self.sys.set_param_tangent(None);
        let q0: [f64; N_DOF] = std::array::from_fn(|i| self.x0[i]);
        self.sys.place_at(&q0)?;
        r
    }

    fn matrix_at_point(
        &mut self,
        speed: f64,
        q: &[f64; N_DOF],
    ) -> Result<DMatrix<f64>, StabilityError> {
        let x = self.sys.place_at(q)?;
        let mut xdot = vec![0.0; N_X];
        self.sys.rhs(0.0, &x, &mut xdot, true)?;
        let adapter_normal = self.sys.observed.adapter_normal;
        // the equivalent dampers at the loads there; which elements stick or slide stays as chosen (single
        // sliding elements included)
        let mut elements = Self::elements(&self.sys, &self.settings, &adapter_normal);
        let chosen = &self.elements;
        elements.adapter_stuck = chosen.adapter_stuck;
        elements.wedge_stuck = chosen.wedge_stuck;
        elements.bowl_stuck = chosen.bowl_stuck;
        elements.side_bearer_stuck = chosen.side_bearer_stuck;
        Self::state_matrix(&mut self.sys, speed, &x, elements)
    }

    pub fn labeller(&self) -> WagonLabeller {
        WagonLabeller {
            mass: *self.sys.mass_diag(),
        }
    }

    /// All modes at `speed`, labelled.
    pub fn modes(&mut self, speed: f64) -> Result<Vec<ModeInfo>, StabilityError> {
        let a = self.matrix(speed)?;
        let lab = self.labeller();
        modes(&a, speed, Some(&lab))
    }

    /// Per element its state in this linearisation, for reports: (name, "stuck"|"sliding", c_eq N s/m).
    pub fn element_report(&self) -> Vec<(String, ElementState, f64)> {
        let l = ElementLayout::new();
        let st = |s: bool| {
            if s {
                ElementState::Stuck
            } else {
                ElementState::Sliding
            }
        };
        let mut v: Vec<(String, ElementState, f64)> = l
            .adapter_names()
            .iter()
            .enumerate()
            .map(|(k, n)| {
                (
                    n.to_string(),
                    st(self.elements.adapter_stuck[k]),
                    self.elements.adapter_sliding_damping[k],
                )
            })
            .collect();
        v.extend(l.wedge_names().iter().enumerate().map(|(k, n)| {
            (
                n.to_string(),
                st(self.elements.wedge_stuck[k]),
                self.elements.wedge_sliding_damping[k],
            )
        }));
        v.extend(l.bowl_names().iter().enumerate().map(|(k, n)| {
            (
                n.to_string(),
                st(self.elements.bowl_stuck[k]),
                self.elements.bowl_sliding_damping[k],
            )
        }));
        v.extend(l.side_bearer_names().iter().enumerate().map(|(k, n)| {
            (
                n.to_string(),
                st(self.elements.side_bearer_stuck[k]),
                self.elements.side_bearer_sliding_damping[k],
            )
        }));
        v
    }
}
