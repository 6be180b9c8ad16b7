//! The wagon model at run time: the generated functions with their parameter vector and workspaces.
//!
//! All buffers are allocated once, in [`Wagon::new`]; the evaluation calls allocate nothing. Sparse outputs come
//! as [`Sparse`] values over the generated CSC patterns.
//!
//! Equations of motion of the smooth model: `M qdd = f(q, qd, track, V)`; a non-smooth element with force `f_e`
//! (positive in the sense of its relative displacement e, e.g. `f_e = k e` for a spring) adds `-G' f_e` with
//! `G = de/dq` from [`Wagon::elements_jac`].

use crate::layout::{N_DOF, N_ELEMENTS, N_PARAMS, N_TRACK};
use crate::params::Params;
use threepiece_generated::wagon as gen;

/// A sparse matrix in compressed column storage over a fixed, generated pattern.
#[derive(Debug, Clone)]
pub struct Sparse {
    pub nrow: usize,
    pub ncol: usize,
    pub colind: &'static [usize],
    pub row: &'static [usize],
    pub values: Vec<f64>,
}

impl Sparse {
    /// An all-zero matrix with a generated output's CSC pattern.
    pub(crate) fn new(
        nrow: usize,
        ncol: usize,
        colind: &'static [usize],
        row: &'static [usize],
    ) -> Sparse {
        Sparse {
            nrow,
            ncol,
            colind,
            row,
            values: vec![0.0; row.len()],
        }
    }

    /// Calls `f(row, col, value)` for every stored entry.
    pub fn for_each(&self, mut f: impl FnMut(usize, usize, f64)) {
        for c in 0..self.ncol {
            for k in self.colind[c]..self.colind[c + 1] {
                f(self.row[k], c, self.values[k]);
            }
        }
    }

    /// Dense copy (nalgebra, column-major).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        let mut m = nalgebra::DMatrix::zeros(self.nrow, self.ncol);
        self.for_each(|r, c, v| m[(r, c)] = v);
        m
    }

    /// y += alpha * A x
    pub fn mul_add(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        for c in 0..self.ncol {
            let xc = alpha * x[c];
            for k in self.colind[c]..self.colind[c + 1] {
                y[self.row[k]] += self.values[k] * xc;
            }
        }
    }

    /// y += alpha * A' x
    pub fn mul_t_add(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        for c in 0..self.ncol {
            let mut s = 0.0;
            for k in self.colind[c]..self.colind[c + 1] {
                s += self.values[k] * x[self.row[k]];
            }
            y[c] += alpha * s;
        }
    }
}

/// Track inputs of the generated functions, per body: curvature (1/m, > 0 turning left), cant angle (rad, roll of
/// the track plane about +x), cant rate (rad/m), torsion (1/m), each at the body's own station.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackInputs(pub [f64; N_TRACK]);

impl TrackInputs {
    /// Straight, level track.
    pub fn straight() -> Self {
        TrackInputs([0.0; N_TRACK])
    }

    /// The same curvature, cant, cant rate and torsion at every body (a circular curve without transition).
    pub fn uniform(curvature: f64, cant: f64, cant_rate: f64, torsion: f64) -> Self {
        let mut t = [0.0; N_TRACK];
        for b in 0..N_TRACK / 4 {
            t[4 * b] = curvature;
            t[4 * b + 1] = cant;
            t[4 * b + 2] = cant_rate;
            t[4 * b + 3] = torsion;
        }
        TrackInputs(t)
    }
}

/// The diagonal of the generated mass matrix at `p`.
fn mass_diagonal(p: &[f64; N_PARAMS]) -> [f64; N_DOF] {
    let mut mass = [0.0; gen::mass_matrix::MASS_NNZ];
    gen::mass_matrix::eval(p, &mut mass, &mut [0.0; gen::mass_matrix::N_WORK]);
    let mut mass_diag = [0.0; N_DOF];
    for c in 0..N_DOF {
        for k in gen::mass_matrix::MASS_COLIND[c]..gen::mass_matrix::MASS_COLIND[c + 1] {
            debug_assert_eq!(
                gen::mass_matrix::MASS_ROW[k],
                c,
                "the mass matrix is diagonal"
            );
            mass_diag[c] = mass[k];
        }
    }
    mass_diag
}

/// `forces_elements` writes G over `elements_jac`'s pattern (the same expression, so the same sparsity).
const _: () = {
    use gen::elements_jac as a;
    use gen::forces_elements as b;
    assert!(a::DE_DQ_NNZ == b::DE_DQ_NNZ && a::DE_DQ_NROW == b::DE_DQ_NROW);
    let mut j = 0;
    while j < a::DE_DQ_COLIND.len() {
        assert!(a::DE_DQ_COLIND[j] == b::DE_DQ_COLIND[j]);
        j += 1;
    }
    let mut k = 0;
    while k < a::DE_DQ_NNZ {
        assert!(a::DE_DQ_ROW[k] == b::DE_DQ_ROW[k]);
        k += 1;
    }
};

/// The wagon model with one parameter set, ready to evaluate.
pub struct Wagon {
    p: Box<[f64; N_PARAMS]>,
    mass_diag: [f64; N_DOF],
    w_forces: Box<[f64; gen::forces::N_WORK]>,
    w_forces_jac: Box<[f64; gen::forces_jac::N_WORK]>,
    w_elements: Box<[f64; gen::elements::N_WORK]>,
    w_elements_jac: Box<[f64; gen::elements_jac::N_WORK]>,
    w_forces_elements: Box<[f64; gen::forces_elements::N_WORK]>,
    w_energy: Box<[f64; gen::energy::N_WORK]>,
    params: Params,
    /// the fixed-model build (`generated/src/wagon/fixed_loaded`, the parameters folded into constants) is used
    /// for [`Wagon::forces`], [`Wagon::elements`], [`Wagon::elements_jac`] and [`Wagon::forces_elements`]: the
    /// parameters equal its values
    fixed: bool,
    /// a step `dp` in parameter space taken to first order (see [`Wagon::set_param_tangent`]), and whether the
    /// fixed-model build was selected before it
    tangent: Option<(Box<[f64; N_PARAMS]>, bool)>,
}

/// Whether [`Wagon::new`] may select the fixed-model build: yes unless the environment variable
/// `THREEPIECE_FIXED` is `0` (for comparisons with the parametric code).
fn fixed_allowed() -> bool {
    std::env::var_os("THREEPIECE_FIXED").is_none_or(|v| v != "0")
}

impl Wagon {
    pub fn new(params: &Params) -> Wagon {
        let mut p = Box::new([0.0; N_PARAMS]);
        p.copy_from_slice(&params.values);
        let mass_diag = mass_diagonal(&p);
        Wagon {
            p,
            mass_diag,
            w_forces: Box::new([0.0; gen::forces::N_WORK]),
            w_forces_jac: Box::new([0.0; gen::forces_jac::N_WORK]),
            w_elements: Box::new([0.0; gen::elements::N_WORK]),
            w_elements_jac: Box::new([0.0; gen::elements_jac::N_WORK]),
            w_forces_elements: Box::new([0.0; gen::forces_elements::N_WORK]),
            w_energy: Box::new([0.0; gen::energy::N_WORK]),
            params: params.clone(),
            fixed: fixed_allowed() && gen::fixed_loaded::matches(&params.values),
            tangent: None,
        }
    }

    /// Takes a step `dp` in parameter space to first order (None: back to the parameters themselves): from then on
    /// [`Wagon::forces`], [`Wagon::forces_jac`], [`Wagon::elements`] and [`Wagon::elements_jac`] return their values
    /// at the parameters plus their exact first-order change `(d/dp) dp`, from the generated `forces_dp`,
    /// `forces_jac_dp`, `elements_dp` and `elements_jac_dp` (at the point of evaluation), and [`Wagon::mass_diag`]
    /// is the mass matrix at `p + dp` (linear in p). A central difference over `+dp` and `-dp` of anything built from
    /// these functions is then its exact derivative along dp in the generated terms, to second order in the
    /// evaluation point's own step. The parametric functions are used (not the fixed-model build).
    pub fn set_param_tangent(&mut self, dp: Option<&[f64; N_PARAMS]>) {
        match dp {
            Some(d) => {
                let mut pd = *self.p;
                for (a, b) in pd.iter_mut().zip(d) {
                    *a += b;
                }
                self.mass_diag = mass_diagonal(&pd);
                let was_fixed = self.tangent.as_ref().map_or(self.fixed, |t| t.1);
                self.tangent = Some((Box::new(*d), was_fixed));
                self.fixed = false;
            }
            None => {
                self.mass_diag = mass_diagonal(&self.p);
                if let Some((_, was_fixed)) = self.tangent.take() {
                    self.fixed = was_fixed;
                }
            }
        }
    }

    /// `d(G' lam)/dq` at q with the element forces `lam` held fixed (66 x 66, dense): the term of the equilibrium
    /// residual's Jacobian that comes from the change of G (generated `elements_jac_t_dq`).
    pub fn elements_jac_t_dq(
        &self,
        q: &[f64; N_DOF],
        track: &TrackInputs,
        lam: &[f64; N_ELEMENTS],
    ) -> nalgebra::DMatrix<f64> {
        use gen::elements_jac_t_dq as h;
        let mut m = Sparse::new(
            h::DGTL_DQ_NROW,
            h::DGTL_DQ_NCOL,
            &h::DGTL_DQ_COLIND,
            &h::DGTL_DQ_ROW,
        );
        h::eval(
            q,
            &track.0,
            &self.p,
            lam,
            m.values
                .as_mut_slice()
                .try_into()
                .expect("pattern of d(G' lam)/dq"),
            &mut [0.0; h::N_WORK],
        );
        m.to_dense()
    }

    /// df/dp (66 x 53, dense) at (q, qd) (generated `forces_dp`).
    pub fn forces_dp(
        &self,
        q: &[f64; N_DOF],
        qd: &[f64; N_DOF],
        track: &TrackInputs,
        speed: f64,
    ) -> nalgebra::DMatrix<f64> {
        self.forces_dp_sparse(q, qd, track, speed).to_dense()
    }

    fn forces_dp_sparse(
        &self,
        q: &[f64; N_DOF],
        qd: &[f64; N_DOF],
        track: &TrackInputs,
        speed: f64,
    ) -> Sparse {
        use gen::forces_dp as d;
        let mut m = Sparse::new(
            d::DF_DP_NROW,
            d::DF_DP_NCOL,
            &d::DF_DP_COLIND,
            &d::DF_DP_ROW,
        );
        d::eval(
            q,
            qd,
            &track.0,
            &[speed],
            &self.p,
            m.values
                .as_mut_slice()
                .try_into()
                .expect("pattern of df/dp"),
            &mut [0.0; d::N_WORK],
        );
        m
    }

    /// de/dp (148 x 53, dense) at q (generated `elements_dp`).
    pub fn elements_dp(&self, q: &[f64; N_DOF], track: &TrackInputs) -> nalgebra::DMatrix<f64> {
        self.elements_dp_sparse(q, track).to_dense()
    }

    fn elements_dp_sparse(&self, q: &[f64; N_DOF], track: &TrackInputs) -> Sparse {
        use gen::elements_dp as d;
        let mut m = Sparse::new(
            d::DE_DP_NROW,
            d::DE_DP_NCOL,
            &d::DE_DP_COLIND,
            &d::DE_DP_ROW,
        );
        d::eval(
            q,
            &track.0,
            &self.p,
            m.values
                .as_mut_slice()
                .try_into()
                .expect("pattern of de/dp"),
            &mut [0.0; d::N_WORK],
        );
        m
    }

    /// The derivative of G = de/dq along `dp` (over G's pattern, generated `elements_jac_dp`).
    pub fn elements_jac_dp(
        &self,
        q: &[f64; N_DOF],
        track: &TrackInputs,
        dp: &[f64; N_PARAMS],
    ) -> Sparse {
        use gen::elements_jac_dp as d;
        let mut g = self.new_de_dq();
        d::eval(
            q,
            &track.0,
            &self.p,
            dp,
            g.values
                .as_mut_slice()
                .try_into()
                .expect("pattern of de/dq"),
            &mut [0.0; d::N_WORK],
        );
        g
    }

    /// True when the right-hand side's functions run the fixed-model build (see [`Wagon::set_fixed`]).
    pub fn is_fixed(&self) -> bool {
        self.fixed
    }

    /// Selects the fixed-model build (when the parameters match it; returns whether it is used) or the parametric
    /// functions.
    pub fn set_fixed(&mut self, on: bool) -> bool {
        self.fixed = on && gen::fixed_loaded::matches(&self.p[..]);
        self.fixed
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The parameter vector in generated order.
    pub fn param_vector(&self) -> &[f64; N_PARAMS] {
        &self.p
    }

    /// Diagonal of the (constant, diagonal) mass matrix: kg for translations, kg m^2 for rotations.
    pub fn mass_diag(&self) -> &[f64; N_DOF] {
        &self.mass_diag
    }

    /// A zeroed matrix over the sparsity pattern of df/dq.
    pub fn new_df_dq(&self) -> Sparse {
        use gen::forces_jac as j;
        Sparse::new(
            j::DF_DQ_NROW,
            j::DF_DQ_NCOL,
            &j::DF_DQ_COLIND,
            &j::DF_DQ_ROW,
        )
    }

    /// A zeroed matrix over the sparsity pattern of df/dqd.
    pub fn new_df_dqd(&self) -> Sparse {
        use gen::forces_jac as j;
        Sparse::new(
            j::DF_DQD_NROW,
            j::DF_DQD_NCOL,
            &j::DF_DQD_COLIND,
            &j::DF_DQD_ROW,
        )
    }

    /// A zeroed matrix over the sparsity pattern of de/dq.
    pub fn new_de_dq(&self) -> Sparse {
        use gen::elements_jac as j;
        Sparse::new(
            j::DE_DQ_NROW,
            j::DE_DQ_NCOL,
            &j::DE_DQ_COLIND,
            &j::DE_DQ_ROW,
        )
    }

    /// Generalised forces of the smooth model (N, N m): gravity, centrifugal, springs, dampers, gyroscopic.
    pub fn forces(
        &mut self,
        q: &[f64; N_DOF],
        qd: &[f64; N_DOF],
        track: &TrackInputs,
        speed: f64,
        f: &mut [f64; N_DOF],
    ) {
        if self.fixed {
            gen::fixed_loaded::forces::eval(q, qd, &track.0, &[speed], f, &mut self.w_forces);
        } else {
            gen::forces::eval(q, qd, &track.0, &[speed], &self.p, f, &mut self.w_forces);
        }
        if let Some(dp) = self.tangent.as_ref().map(|t| &*t.0) {
            self.forces_dp_sparse(q, qd, track, speed)
                .mul_add(1.0, dp, f);
        }
    }

    /// df/dq and df/dqd (sparse, over the patterns of [`Wagon::new_df_dq`] and [`Wagon::new_df_dqd`]).
    pub fn forces_jac(
        &mut self,
        q: &[f64; N_DOF],
        qd: &[f64; N_DOF],
        track: &TrackInputs,
        speed: f64,
        df_dq: &mut Sparse,
        df_dqd: &mut Sparse,
    ) {
        use gen::forces_jac as j;
        let a: &mut [f64; j::DF_DQ_NNZ] = df_dq
            .values
            .as_mut_slice()
            .try_into()
            .expect("pattern of df/dq");
        let b: &mut [f64; j::DF_DQD_NNZ] = df_dqd
            .values
            .as_mut_slice()
            .try_into()
            .expect("pattern of df/dqd");
        j::eval(
            q,
            qd,
            &track.0,
            &[speed],
            &self.p,
            a,
            b,
            &mut self.w_forces_jac,
        );
        if let Some(dp) = self.tangent.as_ref().map(|t| &*t.0) {
            // the directional derivatives have their parents' patterns (tests/param_derivatives.rs)
            use gen::forces_jac_dp as d;
            let (mut da, mut db) = ([0.0; d::DDF_DQ_NNZ], [0.0; d::DDF_DQD_NNZ]);
            d::eval(
                q,
                qd,
                &track.0,
                &[speed],
                &self.p,
                dp,
                &mut da,
                &mut db,
                &mut [0.0; d::N_WORK],
            );
            for (x, y) in a.iter_mut().zip(da) {
                *x += y;
            }
            for (x, y) in b.iter_mut().zip(db) {
                *x += y;
            }
        }
    }

    /// Element kinematics: relative displacements e and velocities e_dot = G qd (see `layout::ElementLayout`).
    pub fn elements(
        &mut self,
        q: &[f64; N_DOF],
        qd: &[f64; N_DOF],
        track: &TrackInputs,
        e: &mut [f64; N_ELEMENTS],
        e_dot: &mut [f64; N_ELEMENTS],
    ) {
        if self.fixed {
            gen::fixed_loaded::elements::eval(q, qd, &track.0, e, e_dot, &mut self.w_elements);
        } else {
            gen::elements::eval(q, qd, &track.0, &self.p, e, e_dot, &mut self.w_elements);
        }
        if let Some(dp) = self.tangent.as_ref().map(|t| &*t.0) {
            // e_dot = G qd, so its change along dp is (dG/dp dp) qd
            self.elements_dp_sparse(q, track).mul_add(1.0, dp, e);
            self.elements_jac_dp(q, track, dp).mul_add(1.0, qd, e_dot);
        }
    }

    /// G = de/dq (sparse, over the pattern of [`Wagon::new_de_dq`]).
    pub fn elements_jac(&mut self, q: &[f64; N_DOF], track: &TrackInputs, g: &mut Sparse) {
        use gen::elements_jac as j;
        let a: &mut [f64; j::DE_DQ_NNZ] = g
            .values
            .as_mut_slice()
            .try_into()
            .expect("pattern of de/dq");
        if self.fixed {
            gen::fixed_loaded::elements_jac::eval(q, &track.0, a, &mut self.w_elements_jac);
        } else {
            j::eval(q, &track.0, &self.p, a, &mut self.w_elements_jac);
        }
        if let Some(dp) = self.tangent.as_ref().map(|t| &*t.0) {
            let d = self.elements_jac_dp(q, track, dp);
            for (x, y) in g.values.iter_mut().zip(&d.values) {
                *x += y;
            }
        }
    }

    /// [`Wagon::forces`], [`Wagon::elements`] and [`Wagon::elements_jac`] at once, the same values bit for bit:
    /// one generated function over the same expressions, whose common subexpressions (the bodies' sines and
    /// cosines, rotations, attachment points) it evaluates once. With a parameter tangent set, the three.
    #[allow(clippy::too_many_arguments)] // the state, the track, and the four outputs of one evaluation
    pub fn forces_elements(
        &mut self,
        q: &[f64; N_DOF],
        qd: &[f64; N_DOF],
        track: &TrackInputs,
        speed: f64,
        f: &mut [f64; N_DOF],
        e: &mut [f64; N_ELEMENTS],
        e_dot: &mut [f64; N_ELEMENTS],
        g: &mut Sparse,
    ) {
        if self.tangent.is_some() {
            self.forces(q, qd, track, speed, f);
            self.elements(q, qd, track, e, e_dot);
            self.elements_jac(q, track, g);
            return;
        }
        use gen::forces_elements as j;
        let a: &mut [f64; j::DE_DQ_NNZ] = g
            .values
            .as_mut_slice()
            .try_into()
            .expect("pattern of de/dq");
        if self.fixed {
            gen::fixed_loaded::forces_elements::eval(
                q,
                qd,
                &track.0,
                &[speed],
                f,
                e,
                e_dot,
                a,
                &mut self.w_forces_elements,
            );
        } else {
            j::eval(
                q,
                qd,
                &track.0,
                &[speed],
                &self.p,
                f,
                e,
                e_dot,
                a,
                &mut self.w_forces_elements,
            );
        }
    }

    /// (kinetic energy, potential energy of the smooth model) in J. The potential holds the springs and the
    /// gravity/centrifugal potential; dampers and gyroscopic moments have none.
    pub fn energy(
        &mut self,
        q: &[f64; N_DOF],
        qd: &[f64; N_DOF],
        track: &TrackInputs,
        speed: f64,
    ) -> (f64, f64) {
        let mut out = [0.0; 2];
        gen::energy::eval(
            q,
            qd,
            &track.0,
            &[speed],
            &self.p,
            &mut out,
            &mut self.w_energy,
        );
        (out[0], out[1])
    }
}
