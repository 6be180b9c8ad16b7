//! The named state layout of the wagon model: which index of q is which body and degree of freedom, which index
//! of the element vector is which element component, and the left/right mirror map.
//!
//! Axis convention (everywhere in threepiece; see `model/threepiece_model/wagon.py`): each body in its own moving
//! track frame, x forward, y to the left, z up; roll about x, pitch about y, yaw about z. Positions in m, angles in
//! rad. Body names: `carbody`, `bolster_1`/`_2` (1 = leading truck), `sideframe_1L` ... (L = left, y > 0),
//! `wheelset_1` ... `wheelset_4` (1 = leading).

use threepiece_generated::wagon as gen;

/// Number of bodies (from the model).
pub const N_BODIES: usize = gen::N_BODIES;
/// Degrees of freedom (length of q and of qd; from the model).
pub const N_DOF: usize = gen::N_DOF;
/// Length of the state vector [q, qd] of the smooth model.
pub const N_STATE: usize = 2 * N_DOF;
/// Length of the element vector e.
pub const N_ELEMENTS: usize = gen::ELEMENTS_NAMES.len();
/// Number of model parameters.
pub const N_PARAMS: usize = gen::N_PARAMS;
/// Number of track inputs (4 per body).
pub const N_TRACK: usize = 4 * N_BODIES;

/// The wheelsets' bodies, leading first.
pub const WHEELSETS: [usize; 4] = [
    body::WHEELSET_1,
    body::WHEELSET_2,
    body::WHEELSET_3,
    body::WHEELSET_4,
];
/// The bolsters' bodies, per truck (leading first).
pub const BOLSTERS: [usize; 2] = [body::BOLSTER_1, body::BOLSTER_2];
/// The side frames' bodies, per truck (leading first), left then right.
pub const SIDEFRAMES: [[usize; 2]; 2] = [
    [body::SIDEFRAME_1L, body::SIDEFRAME_1R],
    [body::SIDEFRAME_2L, body::SIDEFRAME_2R],
];

/// Index in q of body `body`'s (a [`body`] index) degree of freedom `d`.
pub const fn dof(body: usize, d: Dof) -> usize {
    6 * body + d as usize
}

/// A body's degree of freedom, in the order of q.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dof {
    X = 0,
    Y = 1,
    Z = 2,
    Roll = 3,
    Pitch = 4,
    Yaw = 5,
}

impl Dof {
    pub const ALL: [Dof; 6] = [Dof::X, Dof::Y, Dof::Z, Dof::Roll, Dof::Pitch, Dof::Yaw];

    /// True for the DOFs that change sign under the left/right mirror (y -> -y): lateral, roll, yaw.
    pub fn is_antisymmetric(self) -> bool {
        matches!(self, Dof::Y | Dof::Roll | Dof::Yaw)
    }
}

/// Body names in the order of the state vector.
pub fn bodies() -> &'static [&'static str; N_BODIES] {
    &gen::BODIES
}

/// Index in q of `body`'s degree of freedom, or None for an unknown body name.
pub fn dof_index(body: &str, dof: Dof) -> Option<usize> {
    gen::BODIES
        .iter()
        .position(|b| *b == body)
        .map(|i| 6 * i + dof as usize)
}

/// Name of state component i (`carbody.y`, `wheelset_3.yaw`, ...).
pub fn state_name(i: usize) -> &'static str {
    gen::STATE_NAMES[i]
}

/// Index of element component `name` (`adapter_1L.dx`, `wheel_2R.cz`, ...).
pub fn element_index(name: &str) -> Option<usize> {
    gen::ELEMENTS_NAMES.iter().position(|n| *n == name)
}

/// Index of the first component of each element group, and the number of components per element.
#[derive(Debug, Clone)]
pub struct ElementLayout {
    /// adapters (side frame / adapter friction surfaces), 8, with components dx, dy, dz, normal_force
    pub adapters: Vec<usize>,
    /// wedge friction surfaces, 8, with components dx, dy, dz
    pub wedges: Vec<usize>,
    /// wheel/rail contacts, 8, with components cx, cy, cz, y, z, roll, yaw
    pub wheels: Vec<usize>,
    /// centre bowls, 2, with components yaw, normal_force
    pub bowls: Vec<usize>,
    /// side bearers, 4, with components dx, dy, dz, normal_force
    pub side_bearers: Vec<usize>,
}

impl ElementLayout {
    pub fn new() -> Self {
        ElementLayout {
            adapters: comp::ADAPTERS.to_vec(),
            wedges: comp::WEDGES.to_vec(),
            wheels: comp::WHEELS.to_vec(),
            bowls: comp::BOWLS.to_vec(),
            side_bearers: comp::SIDE_BEARERS.to_vec(),
        }
    }

    pub fn adapter_names(&self) -> &'static [&'static str] {
        &gen::ELEMENTS_ADAPTERS
    }

    pub fn wedge_names(&self) -> &'static [&'static str] {
        &gen::ELEMENTS_WEDGES
    }

    pub fn wheel_names(&self) -> &'static [&'static str] {
        &gen::ELEMENTS_WHEELS
    }

    pub fn bowl_names(&self) -> &'static [&'static str] {
        &gen::ELEMENTS_BOWLS
    }

    pub fn side_bearer_names(&self) -> &'static [&'static str] {
        &gen::ELEMENTS_SIDE_BEARERS
    }
}

impl Default for ElementLayout {
    fn default() -> Self {
        Self::new()
    }
}

/// Index of each body in the state vector (`body::WHEELSET_1`), emitted from the model.
pub use gen::body;
/// Offsets of the components inside one element (`ADAPTER_NORMAL_FORCE`, `WHEEL_CY`, ...), emitted from the model.
pub use gen::element as comp;
/// Index of each parameter in the parameter vector (`param::WHEELSET_WHEEL_RADIUS`), emitted from the model.
pub use gen::param;

/// Swap the side letter of a left/right name: `sideframe_1L` <-> `sideframe_1R`, `wheel_2R.cy` -> `wheel_2L.cy`.
pub fn mirror_name(name: &str) -> String {
    let (head, tail) = match name.find('.') {
        Some(i) => (&name[..i], &name[i..]),
        None => (name, ""),
    };
    let mut parts: Vec<String> = head.split('_').map(str::to_string).collect();
    for p in parts.iter_mut() {
        if p.len() >= 2 && p.chars().next().is_some_and(|c| c.is_ascii_digit()) {
            if p.ends_with('L') {
                p.pop();
                p.push('R');
            } else if p.ends_with('R') {
                p.pop();
                p.push('L');
            }
        }
    }
    format!("{}{}", parts.join("_"), tail)
}

/// The left/right mirror (y -> -y) as a signed permutation: mirrored[i] = sign[i] * x[perm[i]].
#[derive(Debug, Clone)]
pub struct Mirror {
    pub perm: Vec<usize>,
    pub sign: Vec<f64>,
}

impl Mirror {
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        self.perm
            .iter()
            .zip(&self.sign)
            .map(|(&j, &s)| s * x[j])
            .collect()
    }
}

/// Mirror of the generalised coordinates (and velocities, forces: same map).
pub fn state_mirror() -> Mirror {
    let mut perm = Vec::with_capacity(N_DOF);
    let mut sign = Vec::with_capacity(N_DOF);
    for b in gen::BODIES.iter() {
        let m = mirror_name(b);
        let j = gen::BODIES
            .iter()
            .position(|x| *x == m)
            .expect("mirror body exists");
        for d in Dof::ALL {
            perm.push(6 * j + d as usize);
            sign.push(if d.is_antisymmetric() { -1.0 } else { 1.0 });
        }
    }
    Mirror { perm, sign }
}

/// Mirror of the element vector: left and right elements swap, lateral components change sign.
pub fn element_mirror() -> Mirror {
    let mut perm = Vec::with_capacity(N_ELEMENTS);
    let mut sign = Vec::with_capacity(N_ELEMENTS);
    for n in gen::ELEMENTS_NAMES.iter() {
        let m = mirror_name(n);
        perm.push(element_index(&m).expect("mirror element exists"));
        let comp = n.rsplit('.').next().unwrap_or("");
        let anti = matches!(comp, "dy" | "cy" | "y" | "roll" | "yaw");
        sign.push(if anti { -1.0 } else { 1.0 });
    }
    Mirror { perm, sign }
}

/// Mirror of the track inputs: curvature, cant angle, cant rate and torsion all change sign.
pub fn track_mirror(track: &[f64; N_TRACK]) -> [f64; N_TRACK] {
    let mut out = [0.0; N_TRACK];
    let m = state_mirror();
    for b in 0..N_BODIES {
        let j = m.perm[6 * b] / 6;
        for k in 0..4 {
            out[4 * b + k] = -track[4 * j + k];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_names() {
        assert_eq!(mirror_name("sideframe_1L"), "sideframe_1R");
        assert_eq!(mirror_name("wheel_3R.cy"), "wheel_3L.cy");
        assert_eq!(mirror_name("wedge_2L_front.dz"), "wedge_2R_front.dz");
        assert_eq!(mirror_name("carbody"), "carbody");
        assert_eq!(mirror_name("wheelset_2"), "wheelset_2");
    }

    #[test]
    fn mirror_is_an_involution() {
        for m in [state_mirror(), element_mirror()] {
            let x: Vec<f64> = (0..m.perm.len()).map(|i| i as f64 + 1.0).collect();
            assert_eq!(m.apply(&m.apply(&x)), x);
        }
    }

    #[test]
    fn indices() {
        assert_eq!(dof_index("carbody", Dof::X), Some(0));
        assert_eq!(dof_index("wheelset_4", Dof::Yaw), Some(65));
        assert_eq!(state_name(65), "wheelset_4.yaw");
        let l = ElementLayout::new();
        assert_eq!(
            (l.adapters.len(), l.wedges.len(), l.wheels.len()),
            (8, 8, 8)
        );
        assert_eq!((l.bowls.len(), l.side_bearers.len()), (2, 4));
    }

    /// The component offsets of `comp` name the components the generated model lists, in its order.
    #[test]
    #[allow(clippy::type_complexity)]
    fn component_offsets_follow_the_model() {
        let groups: [(&[&str], &[(usize, &str)]); 5] = [
            (
                &gen::ELEMENTS_ADAPTER_COMPONENTS,
                &[
                    (comp::ADAPTER_DX, "dx"),
                    (comp::ADAPTER_DY, "dy"),
                    (comp::ADAPTER_DZ, "dz"),
                    (comp::ADAPTER_NORMAL_FORCE, "normal_force"),
                ],
            ),
            (
                &gen::ELEMENTS_WEDGE_COMPONENTS,
                &[
                    (comp::WEDGE_DX, "dx"),
                    (comp::WEDGE_DY, "dy"),
                    (comp::WEDGE_DZ, "dz"),
                    (comp::WEDGE_DX_INNER, "dx_inner"),
                    (comp::WEDGE_DX_OUTER, "dx_outer"),
                ],
            ),
            (
                &gen::ELEMENTS_WHEEL_COMPONENTS,
                &[
                    (comp::WHEEL_CX, "cx"),
                    (comp::WHEEL_CY, "cy"),
                    (comp::WHEEL_CZ, "cz"),
                    (comp::WHEEL_Y, "y"),
                    (comp::WHEEL_Z, "z"),
                    (comp::WHEEL_ROLL, "roll"),
                    (comp::WHEEL_YAW, "yaw"),
                ],
            ),
            (
                &gen::ELEMENTS_BOWL_COMPONENTS,
                &[
                    (comp::BOWL_YAW, "yaw"),
                    (comp::BOWL_NORMAL_FORCE, "normal_force"),
                ],
            ),
            (
                &gen::ELEMENTS_SIDE_BEARER_COMPONENTS,
                &[
                    (comp::SIDE_BEARER_DX, "dx"),
                    (comp::SIDE_BEARER_DY, "dy"),
                    (comp::SIDE_BEARER_DZ, "dz"),
                    (comp::SIDE_BEARER_NORMAL_FORCE, "normal_force"),
                ],
            ),
        ];
        for (names, offsets) in groups {
            assert_eq!(names.len(), offsets.len());
            for &(k, n) in offsets {
                assert_eq!(names[k], n);
            }
        }
    }

    /// The emitted seam agrees with the model's names: every element start plus every component offset names
    /// `<element>.<component>` in the element vector, the body indices name the bodies, the parameter indices the
    /// parameters, and N_DOF is six coordinates per body.
    #[test]
    #[allow(clippy::type_complexity)]
    fn the_emitted_layout_matches_the_model() {
        let groups: [(&[usize], &[&str], &[&str]); 5] = [
            (
                &comp::ADAPTERS,
                &gen::ELEMENTS_ADAPTERS,
                &gen::ELEMENTS_ADAPTER_COMPONENTS,
            ),
            (
                &comp::WEDGES,
                &gen::ELEMENTS_WEDGES,
                &gen::ELEMENTS_WEDGE_COMPONENTS,
            ),
            (
                &comp::WHEELS,
                &gen::ELEMENTS_WHEELS,
                &gen::ELEMENTS_WHEEL_COMPONENTS,
            ),
            (
                &comp::BOWLS,
                &gen::ELEMENTS_BOWLS,
                &gen::ELEMENTS_BOWL_COMPONENTS,
            ),
            (
                &comp::SIDE_BEARERS,
                &gen::ELEMENTS_SIDE_BEARERS,
                &gen::ELEMENTS_SIDE_BEARER_COMPONENTS,
            ),
        ];
        let mut covered = 0;
        for (starts, members, comps) in groups {
            assert_eq!(starts.len(), members.len());
            for (&s, m) in starts.iter().zip(members) {
                for (k, c) in comps.iter().enumerate() {
                    assert_eq!(gen::ELEMENTS_NAMES[s + k], format!("{m}.{c}"));
                    covered += 1;
                }
            }
        }
        assert_eq!(
            covered, N_ELEMENTS,
            "every element component belongs to one group"
        );
        for (i, b) in gen::BODIES.iter().enumerate() {
            assert_eq!(dof_index(b, Dof::X), Some(6 * i));
        }
        assert_eq!((body::CARBODY, body::WHEELSET_4), (0, N_BODIES - 1));
        assert_eq!(gen::BODIES[body::SIDEFRAME_2L], "sideframe_2L");
        assert_eq!(N_DOF, 6 * N_BODIES);
        assert_eq!(gen::STATE_NAMES.len(), N_DOF);
        for (idx, name) in [
            (param::WHEELSET_WHEEL_RADIUS, "wheelset.wheel_radius"),
            (
                param::WHEELSET_CONTACT_SEMI_SPACING,
                "wheelset.contact_semi_spacing",
            ),
            (param::CARBODY_MASS, "carbody.mass"),
            (param::SIDE_BEARER_PRELOAD, "side_bearer.preload"),
        ] {
            assert_eq!(gen::PARAMS[idx].name, name);
        }
    }
}
