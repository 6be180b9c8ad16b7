//! Mode labels: the body group and coordinates that dominate a mode shape (mass-weighted), its class (lateral or
//! vertical, by the left/right mirror) and, for paired bodies, whether the twins move in phase.

use crate::layout::{Dof, N_DOF};
use nalgebra::{Complex, DVector};

/// Whether a mode moves the lateral coordinates (lateral, roll, yaw) or the vertical ones (longitudinal,
/// vertical, pitch). On straight track left/right symmetry makes every mode one or the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModeClass {
    Lateral,
    Vertical,
}

/// Which truck a body belongs to (1 = leading, in the direction of travel).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Truck {
    Leading,
    Trailing,
}

impl Truck {
    pub fn other(self) -> Truck {
        match self {
            Truck::Leading => Truck::Trailing,
            Truck::Trailing => Truck::Leading,
        }
    }
}

impl std::fmt::Display for Truck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Truck::Leading => "leading truck",
            Truck::Trailing => "trailing truck",
        })
    }
}

/// The body groups a mode is named after: the car body, per truck its bolster, its pair of side frames and its
/// two wheelsets; `Wheelset` is the single-wheelset model's one body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyGroup {
    CarBody,
    Bolster(Truck),
    SideFrames(Truck),
    Wheelsets(Truck),
    Wheelset,
}

impl BodyGroup {
    /// The group of the wagon's body `i` (in the order of the state vector, [`crate::layout::bodies`]).
    pub fn of_wagon_body(i: usize) -> BodyGroup {
        use crate::layout::body;
        let truck = |t1: bool| if t1 { Truck::Leading } else { Truck::Trailing };
        match i {
            body::CARBODY => BodyGroup::CarBody,
            body::BOLSTER_1 | body::BOLSTER_2 => BodyGroup::Bolster(truck(i == body::BOLSTER_1)),
            body::SIDEFRAME_1L | body::SIDEFRAME_1R | body::SIDEFRAME_2L | body::SIDEFRAME_2R => {
                BodyGroup::SideFrames(truck(i == body::SIDEFRAME_1L || i == body::SIDEFRAME_1R))
            }
            _ => BodyGroup::Wheelsets(truck(i == body::WHEELSET_1 || i == body::WHEELSET_2)),
        }
    }

    pub fn truck(self) -> Option<Truck> {
        match self {
            BodyGroup::Bolster(t) | BodyGroup::SideFrames(t) | BodyGroup::Wheelsets(t) => Some(t),
            BodyGroup::CarBody | BodyGroup::Wheelset => None,
        }
    }

    /// The same group of the other truck (None for groups outside the trucks).
    pub fn other_truck(self) -> Option<BodyGroup> {
        Some(match self {
            BodyGroup::Bolster(t) => BodyGroup::Bolster(t.other()),
            BodyGroup::SideFrames(t) => BodyGroup::SideFrames(t.other()),
            BodyGroup::Wheelsets(t) => BodyGroup::Wheelsets(t.other()),
            BodyGroup::CarBody | BodyGroup::Wheelset => return None,
        })
    }

    /// The group's own word, without its truck: `bolster`, `side frames`, `wheelsets`.
    fn part(self) -> &'static str {
        match self {
            BodyGroup::CarBody => "car body",
            BodyGroup::Bolster(_) => "bolster",
            BodyGroup::SideFrames(_) => "side frames",
            BodyGroup::Wheelsets(_) => "wheelsets",
            BodyGroup::Wheelset => "wheelset",
        }
    }

    /// The label's head when the mode moves this group in both trucks alike: `both trucks, wheelsets`.
    pub fn both_trucks(self) -> String {
        format!("both trucks, {}", self.part())
    }
}

impl std::fmt::Display for BodyGroup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.truck() {
            Some(t) => write!(f, "{t} {}", self.part()),
            None => f.write_str(self.part()),
        }
    }
}

/// Names the dominant body group and coordinates of a mode shape.
pub trait Labeller {
    /// number of coordinates (length of q)
    fn n_q(&self) -> usize;
    /// mass or inertia of coordinate i (weights the amplitudes)
    fn weight(&self, i: usize) -> f64;
    /// (body group, coordinate) of coordinate i
    fn coordinate(&self, i: usize) -> (BodyGroup, Dof);
    /// The left/right mirror of the coordinates as a signed permutation (mirrored[i] = sign[i] x[perm[i]]), when
    /// the model has bodies on both sides; None: each coordinate is lateral or vertical by its own kind.
    fn mirror(&self) -> Option<crate::layout::Mirror> {
        None
    }
    /// For a coordinate of a body with a mirror twin, the twin's index (side frames: left and right).
    fn twin(&self, i: usize) -> Option<usize> {
        self.mirror().map(|m| m.perm[i]).filter(|&j| j != i)
    }
}

/// The 11-body wagon's labels: car body, per truck (leading = 1) the bolster, the side frames, the wheelsets.
pub struct WagonLabeller {
    pub mass: [f64; N_DOF],
}

impl Labeller for WagonLabeller {
    fn n_q(&self) -> usize {
        N_DOF
    }
    fn weight(&self, i: usize) -> f64 {
        self.mass[i]
    }
    fn coordinate(&self, i: usize) -> (BodyGroup, Dof) {
        (BodyGroup::of_wagon_body(i / 6), Dof::ALL[i % 6])
    }
    fn mirror(&self) -> Option<crate::layout::Mirror> {
        Some(crate::layout::state_mirror())
    }
}

fn dof_word(d: Dof) -> &'static str {
    match d {
        Dof::X => "longitudinal",
        Dof::Y => "lateral",
        Dof::Z => "vertical",
        Dof::Roll => "roll",
        Dof::Pitch => "pitch",
        Dof::Yaw => "yaw",
    }
}

/// Label, class and lateral share of mode shape `v` (its first `n_q` entries are the coordinates).
pub fn label_mode(v: &DVector<Complex<f64>>, lab: &dyn Labeller) -> (String, ModeClass, f64) {
    let n = lab.n_q();
    let share: Vec<f64> = (0..n).map(|i| lab.weight(i) * v[i].norm_sqr()).collect();
    let total: f64 = share.iter().sum::<f64>().max(f64::MIN_POSITIVE);
    let coords: Vec<(BodyGroup, Dof)> = (0..n).map(|i| lab.coordinate(i)).collect();
    // lateral = antisymmetric under the left/right mirror M: the share of (v - M v) / 2 in the weighted norm
    let mirror = lab.mirror();
    let lateral: f64 = match &mirror {
        None => {
            (0..n)
                .filter(|&i| coords[i].1.is_antisymmetric())
                .map(|i| share[i])
                .sum::<f64>()
                / total
        }
        Some(m) => {
            let anti: f64 = (0..n)
                .map(|i| {
                    let mv = v[m.perm[i]] * m.sign[i];
                    lab.weight(i) * ((v[i] - mv) * 0.5).norm_sqr()
                })
                .sum();
            anti / total
        }
    };
    let class = if lateral >= 0.5 {
        ModeClass::Lateral
    } else {
        ModeClass::Vertical
    };
    // group shares (in first-appearance order)
    let mut groups: Vec<(BodyGroup, f64)> = Vec::new();
    for i in 0..n {
        match groups.iter_mut().find(|g| g.0 == coords[i].0) {
            Some(g) => g.1 += share[i],
            None => groups.push((coords[i].0, share[i])),
        }
    }
    let Some((group, gshare)) = groups.iter().max_by(|a, b| a.1.total_cmp(&b.1)).copied() else {
        return (String::new(), class, lateral);
    };
    // the same group of the other truck nearly as large: both trucks
    let both = group
        .other_truck()
        .is_some_and(|other| groups.iter().any(|g| g.0 == other && g.1 > 0.5 * gshare));
    let mut dofs: Vec<(Dof, f64, usize)> = Vec::new();
    for i in 0..n {
        if coords[i].0 == group {
            match dofs.iter_mut().find(|d| d.0 == coords[i].1) {
                Some(d) => d.1 += share[i],
                None => dofs.push((coords[i].1, share[i], i)),
            }
        }
    }
    dofs.sort_by(|a, b| b.1.total_cmp(&a.1));
    let main: Vec<(Dof, f64, usize)> = dofs
        .iter()
        .take(2)
        .filter(|d| d.1 >= 0.2 * gshare)
        .cloned()
        .collect();
    let has = |d: Dof| main.iter().find(|m| m.0 == d).map(|m| m.2);
    let label = if group == BodyGroup::CarBody {
        match (has(Dof::Y), has(Dof::Roll)) {
            (Some(iy), Some(ir)) => {
                // roll centre height above the centre of gravity: y - z roll = 0 at z = y / roll
                let zc = (v[iy] / v[ir]).re;
                if zc < 0.0 {
                    "car body lower sway".to_string()
                } else {
                    "car body upper sway".to_string()
                }
            }
            _ => match main.first().map(|m| m.0) {
                Some(Dof::Z) => "car body bounce".to_string(),
                Some(Dof::Pitch) => "car body pitch".to_string(),
                Some(Dof::Yaw) => "car body yaw".to_string(),
                Some(Dof::Y) => "car body lateral".to_string(),
                Some(Dof::Roll) => "car body roll".to_string(),
                _ => "car body longitudinal".to_string(),
            },
        }
    } else {
        let words: Vec<&str> = main.iter().map(|m| dof_word(m.0)).collect();
        let g = if both {
            group.both_trucks()
        } else {
            group.to_string()
        };
        let mut l = format!("{g} {}", words.join("/"));
        // a pair of bodies (side frames): do the twins move in phase or against each other?
        if let Some(&(_, _, i)) = main.first() {
            if let Some(j) = lab.twin(i) {
                if v[j].norm() > 0.0 {
                    let ph = (v[i] / v[j]).re;
                    l.push_str(if ph >= 0.0 {
                        " in phase"
                    } else {
                        " anti-phase"
                    });
                }
            }
        }
        l
    };
    (label, class, lateral)
}
