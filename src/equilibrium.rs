//! Static (and steady curving) equilibrium of the wagon by Newton iteration on the generated Jacobian.
//!
//! Until the wheel/rail contact and friction laws are wired in, the non-smooth elements are replaced by linear
//! springs ([`StandIns`]): a vertical spring under each wheel, weak longitudinal and lateral springs at each
//! contact for the creep forces, and the stick stiffness of each side frame/adapter friction element. The
//! equilibrium solves `f(q, 0) - G(q)' K e(q) = 0`.

use crate::layout::{comp, ElementLayout, N_DOF, N_ELEMENTS};
use crate::wagon::{Sparse, TrackInputs, Wagon};
use nalgebra::{DMatrix, DVector};

/// Stiffnesses (N/m) of the linear springs that stand in for the non-smooth elements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandIns {
    /// Side frame / adapter friction element, longitudinal: the stick stiffness k_s of paper eq. 9. Default 5e7 N/m,
    /// inside the 1e7..1e8 N/m range of docs/reference/three_piece_truck_parameters.md (pre-slip travel 0.1-0.5 mm).
    pub adapter_long: f64,
    /// As `adapter_long`, lateral.
    pub adapter_lat: f64,
    /// Wheel/rail vertical contact: a linearised Hertz stiffness. Default 1e9 N/m: d(N)/d(delta) = 1.5 N/delta of
    /// a Hertz contact with about 0.1 mm approach at an 80 kN wheel load.
    pub wheel_vertical: f64,
    /// Longitudinal stand-in for the creep force (holds the wheelset's x, pitch and yaw in statics, where creep
    /// forces vanish). Default 1e7 N/m; it carries no load on straight track.
    pub wheel_long: f64,
    /// Lateral stand-in for the creep force, as `wheel_long`.
    pub wheel_lat: f64,
}

impl Default for StandIns {
    fn default() -> Self {
        StandIns {
            adapter_long: 5e7,
            adapter_lat: 5e7,
            wheel_vertical: 1e9,
            wheel_long: 1e7,
            wheel_lat: 1e7,
        }
    }
}

impl StandIns {
    /// The vertical wheel loads Q (N, positive in compression) that the wheels' stand-in springs carry at the
    /// element kinematics `e`, in the order of `layout.wheels`.
    pub fn wheel_loads(&self, layout: &ElementLayout, e: &[f64; N_ELEMENTS]) -> [f64; 8] {
        std::array::from_fn(|i| -self.wheel_vertical * e[layout.wheels[i] + comp::WHEEL_CZ])
    }

    /// Stiffness of each element component (zero for components that carry no stand-in).
    pub fn stiffness(&self, layout: &ElementLayout) -> [f64; N_ELEMENTS] {
        let mut k = [0.0; N_ELEMENTS];
        for &a in &layout.adapters {
            k[a + comp::ADAPTER_DX] = self.adapter_long;
            k[a + comp::ADAPTER_DY] = self.adapter_lat;
        }
        for &w in &layout.wheels {
            k[w + comp::WHEEL_CX] = self.wheel_long;
            k[w + comp::WHEEL_CY] = self.wheel_lat;
            k[w + comp::WHEEL_CZ] = self.wheel_vertical;
        }
        k
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EquilibriumError {
    #[error("static equilibrium: Newton did not converge in {iterations} iterations (residual {residual:.3e} N, largest at state `{worst}`); hint: check stiffness values for zeros that leave a body free")]
    NotConverged {
        iterations: usize,
        residual: f64,
        worst: &'static str,
    },
    #[error("static equilibrium: singular Jacobian at iteration {iteration}; a degree of freedom is unrestrained (zero stiffness?)")]
    Singular { iteration: usize },
}

/// An equilibrium state with the loads that are read off it.
#[derive(Debug, Clone)]
pub struct Equilibrium {
    pub q: [f64; N_DOF],
    pub iterations: usize,
    /// Largest generalised force residual (N or N m).
    pub residual: f64,
    /// Element kinematics at the equilibrium.
    pub e: [f64; N_ELEMENTS],
    /// Vertical wheel loads Q (N, positive in compression), in the order of `layout::ElementLayout::wheels`.
    pub wheel_loads: [f64; 8],
    /// Normal forces of the side frame / adapter contacts (N), in the order of `ElementLayout::adapters`.
    pub adapter_loads: [f64; 8],
}

/// Solves the static (V = 0) or steady (V > 0, constant curvature and cant) equilibrium with the stand-ins.
///
/// The springs are unloaded at q = 0, so there the structure lacks the gravitational stiffness that its preload
/// gives (the side frames hang from the adapters as pendulums): Newton is started on straight level track, where the
/// load is vertical, and the curve and speed are then reached by continuation in a few steps. Modes that nothing
/// holds in statics (the whole wagon rolling forward) are regularised by a shift of 1e-9 of the largest stiffness.
pub fn solve(
    wagon: &mut Wagon,
    track: &TrackInputs,
    speed: f64,
    stand_ins: &StandIns,
) -> Result<Equilibrium, EquilibriumError> {
    let layout = ElementLayout::new();
    let k = stand_ins.stiffness(&layout);
    let mut q = [0.0; N_DOF];
    let straight = TrackInputs::straight();
    let mut it_total = newton(wagon, &mut q, &straight, 0.0, &k)?.0;
    let needs_continuation = speed != 0.0 || track.0.iter().any(|&x| x != 0.0);
    let mut residual = 0.0;
    if needs_continuation {
        let steps = 4;
        for s in 1..=steps {
            let lam = s as f64 / steps as f64;
            let mut t = TrackInputs::straight();
            for (ti, &x) in t.0.iter_mut().zip(track.0.iter()) {
                *ti = lam * x;
            }
            let (it, r) = newton(wagon, &mut q, &t, lam.sqrt() * speed, &k)?;
            it_total += it;
            residual = r;
        }
    }
    let (mut e, mut e_dot) = ([0.0; N_ELEMENTS], [0.0; N_ELEMENTS]);
    wagon.elements(&q, &[0.0; N_DOF], track, &mut e, &mut e_dot);
    Ok(finish(q, it_total, residual, e, &layout, stand_ins))
}

/// The static equilibrium at rest on straight level track with the default stand-ins: where every run, the rig
/// tests and the equilibrium report start.
pub fn at_rest(wagon: &mut Wagon) -> Result<Equilibrium, EquilibriumError> {
    solve(wagon, &TrackInputs::straight(), 0.0, &StandIns::default())
}

/// The equilibrium's residual at fixed track and speed, for [`crate::newton`]: the residual and its Jacobian come
/// from one evaluation, so the Jacobian of the last residual is kept.
struct Statics<'a> {
    wagon: &'a mut Wagon,
    track: &'a TrackInputs,
    speed: f64,
    k: &'a [f64; N_ELEMENTS],
    e: [f64; N_ELEMENTS],
    e_dot: [f64; N_ELEMENTS],
    df_dq: Sparse,
    df_dqd: Sparse,
    g: Sparse,
    jac: DMatrix<f64>,
}

impl crate::newton::NewtonProblem for Statics<'_> {
    type Error = std::convert::Infallible;
    fn residual(&mut self, x: &[f64], r: &mut [f64]) -> Result<(), Self::Error> {
        let q: [f64; N_DOF] = std::array::from_fn(|i| x[i]);
        let mut f = [0.0; N_DOF];
        let res = residual_and_jacobian(
            self.wagon,
            &q,
            &[0.0; N_DOF],
            self.track,
            self.speed,
            self.k,
            &mut f,
            &mut self.e,
            &mut self.e_dot,
            &mut self.df_dq,
            &mut self.df_dqd,
            &mut self.g,
            &mut self.jac,
        );
        r.copy_from_slice(res.as_slice());
        Ok(())
    }
    fn jacobian(&mut self, _x: &[f64], jac: &mut DMatrix<f64>) -> Result<(), Self::Error> {
        jac.copy_from(&self.jac);
        Ok(())
    }
}

/// Newton iteration from `q` at fixed track and speed; returns (iterations, final residual).
fn newton(
    wagon: &mut Wagon,
    q: &mut [f64; N_DOF],
    track: &TrackInputs,
    speed: f64,
    k: &[f64; N_ELEMENTS],
) -> Result<(usize, f64), EquilibriumError> {
    use crate::newton::{NewtonOptions, Norm, Stop};
    let scale = wagon.params().total_mass() * crate::GRAVITY;
    let mut p = Statics {
        df_dq: wagon.new_df_dq(),
        df_dqd: wagon.new_df_dqd(),
        g: wagon.new_de_dq(),
        wagon,
        track,
        speed,
        k,
        e: [0.0; N_ELEMENTS],
        e_dot: [0.0; N_ELEMENTS],
        jac: DMatrix::<f64>::zeros(N_DOF, N_DOF),
    };
    let opts = NewtonOptions {
        tol: 1e-9 * scale,
        norm: Norm::Max,
        max_iter: 50,
        diagonal_shift: 1e-9,
        max_halvings: 0,
    };
    let Ok(rep) = crate::newton::solve(&mut p, q, &opts);
    match rep.stop {
        Stop::Converged => Ok((rep.iterations, rep.residual)),
        Stop::Singular => Err(EquilibriumError::Singular {
            iteration: rep.iterations,
        }),
        Stop::MaxIterations | Stop::NoDescent => Err(EquilibriumError::NotConverged {
            iterations: rep.iterations,
            residual: rep.residual,
            worst: crate::layout::state_name(rep.worst),
        }),
    }
}

/// Residual `f(q, qd) - G' K e` of the smooth model with linear stand-ins of stiffness `k` per element component,
/// and its Jacobian `df/dq - G' K G` (the term `dG/dq' K e` is left out) in `jac`.
#[allow(clippy::too_many_arguments)]
pub fn residual_and_jacobian(
    wagon: &mut Wagon,
    q: &[f64; N_DOF],
    qd: &[f64; N_DOF],
    track: &TrackInputs,
    speed: f64,
    k: &[f64; N_ELEMENTS],
    f: &mut [f64; N_DOF],
    e: &mut [f64; N_ELEMENTS],
    e_dot: &mut [f64; N_ELEMENTS],
    df_dq: &mut Sparse,
    df_dqd: &mut Sparse,
    g: &mut Sparse,
    jac: &mut DMatrix<f64>,
) -> DVector<f64> {
    wagon.forces(q, qd, track, speed, f);
    wagon.forces_jac(q, qd, track, speed, df_dq, df_dqd);
    wagon.elements(q, qd, track, e, e_dot);
    wagon.elements_jac(q, track, g);
    let fe: Vec<f64> = e.iter().zip(k).map(|(x, k)| k * x).collect();
    let mut r = f.to_vec();
    g.mul_t_add(-1.0, &fe, &mut r);
    // J = df/dq - G' K G (the term dG/dq' K e is left out: the iteration converges without it)
    jac.fill(0.0);
    df_dq.for_each(|i, j, v| jac[(i, j)] += v);
    let gd = g.to_dense();
    let kg = DMatrix::from_fn(N_ELEMENTS, N_DOF, |i, j| k[i] * gd[(i, j)]);
    *jac -= gd.transpose() * kg;
    DVector::from_vec(r)
}

fn finish(
    q: [f64; N_DOF],
    iterations: usize,
    residual: f64,
    e: [f64; N_ELEMENTS],
    layout: &ElementLayout,
    s: &StandIns,
) -> Equilibrium {
    let wheel_loads = s.wheel_loads(layout, &e);
    let mut adapter_loads = [0.0; 8];
    for (i, &a) in layout.adapters.iter().enumerate() {
        adapter_loads[i] = e[a + comp::ADAPTER_NORMAL_FORCE];
    }
    Equilibrium {
        q,
        iterations,
        residual,
        e,
        wheel_loads,
        adapter_loads,
    }
}
