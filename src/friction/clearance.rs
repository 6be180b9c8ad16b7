//! Side frame / adapter clearances: longitudinal and lateral free play around the friction contact, then stiff
//! stops. The paper reports that the clearances allow about +-6 mm longitudinal and +-5 mm lateral relative
//! displacement (section 5); both are parameters. The stops act on the total relative displacement of adapter and
//! side frame (components dx, dy of the adapter element), each direction on its own (a rectangular free-play box),
//! in parallel with the friction element.

use super::{Mat2, Vec2};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// longitudinal free play each way (m)
    pub long: f64,
    /// lateral free play each way (m)
    pub lat: f64,
    /// stop stiffness (N/m)
    pub stop_stiffness: f64,
    /// stop damping while in contact (N s/m)
    pub stop_damping: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceEval {
    /// stop force in the sense of (dx, dy) (N): pushes the adapter back into its free play
    pub force: Vec2,
    pub df_dd: Mat2,
    pub df_dv: Mat2,
    /// whether each stop (longitudinal, lateral) is in contact
    pub hit: [bool; 2],
}

impl Clearance {
    /// Stop forces at relative displacement `d` and velocity `v` (x = longitudinal, y = lateral).
    #[inline]
    pub fn eval(&self, d: Vec2, v: Vec2) -> ClearanceEval {
        let mut e = ClearanceEval {
            force: Vec2::zeros(),
            df_dd: Mat2::zeros(),
            df_dv: Mat2::zeros(),
            hit: [false; 2],
        };
        for (i, gap) in [self.long, self.lat].into_iter().enumerate() {
            let pen = d[i].abs() - gap;
            if pen > 0.0 {
                let s = d[i].signum();
                // spring plus damper, never pulling (a unilateral stop)
                let f = self.stop_stiffness * pen + self.stop_damping * v[i] * s;
                if f > 0.0 {
                    e.force[i] = s * f;
                    e.df_dd[(i, i)] = self.stop_stiffness;
                    e.df_dv[(i, i)] = self.stop_damping;
                }
                e.hit[i] = true;
            }
        }
        e
    }
}
