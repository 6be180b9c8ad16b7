//! One wheel's contact during a simulation: table lookup at the wheelset's lateral shift, the normal force of
//! paper eq. 14 from the static load and the dynamic penetration, the ellipse of eq. 15, and the creep forces with
//! their derivatives. Nothing is allocated per call.

use super::creep::{self, ContactPatch, CreepForces, CreepLaw, Creepages, WheelKinematics};
use super::hertz::{self, Material};
use super::table::{ContactTable, SideValues, TableError, TableInterp, YawInterp, N_REF};

/// `N_REF^(2/3)`: `K_h^(2/3) = N_REF^(2/3) / approach` for the table's approach at `N_REF`.
const N_REF_23: f64 = 2154.434690031883;

/// Which wheel of the wheelset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// The per-wheel contact model: a contact table and the tangential law.
#[derive(Debug, Clone)]
pub struct WheelContact {
    interp: TableInterp,
    /// the table's yaw dimension, when it has one
    yaw_interp: Option<YawInterp>,
    pub law: CreepLaw,
    /// wheel/rail friction coefficient (paper: 0.3)
    pub mu: f64,
    pub material: Material,
}

/// What a wheel's evaluation needs from the simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelInput {
    pub side: Side,
    /// wheelset lateral shift relative to the track (m), positive to the left
    pub y: f64,
    /// the static normal load of this contact to the power 2/3 (N^(2/3)), [`WheelInput::load_23`]: the Hertz
    /// force's reference, constant for a wheel (taken once, not at every evaluation)
    pub static_load_23: f64,
    /// dynamic penetration (m), positive into the rail
    pub penetration: f64,
    pub speed: f64,
    pub r0: f64,
    /// material-point velocity of the wheel at the contact relative to the moving frame (m/s)
    pub vx: f64,
    pub vy: f64,
    /// wheelset yaw (rad) and yaw rate (rad/s)
    pub yaw: f64,
    pub yaw_rate: f64,
    /// track curvature at the wheelset (1/m) and the contact's lateral distance from the track centre (m)
    pub curvature: f64,
    pub contact_y: f64,
}

impl WheelInput {
    /// A static normal load (N; negative counts as zero) to the power 2/3, for [`WheelInput::static_load_23`].
    pub fn load_23(static_load: f64) -> f64 {
        let n0 = static_load.max(0.0).cbrt();
        n0 * n0
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelOutput {
    /// normal force (N) and its derivative with respect to the penetration (N/m)
    pub normal: f64,
    pub dnormal_dpen: f64,
    /// the table's values at this shift, each (value, d/dy)
    pub contact: SideValues,
    pub creepages: Creepages,
    /// tangential forces on the wheel in the contact frame, with d/d(xi_x, xi_y, spin, N)
    pub forces: CreepForces,
}

impl WheelContact {
    pub fn new(table: &ContactTable, law: CreepLaw, mu: f64, material: Material) -> WheelContact {
        WheelContact {
            interp: table.interpolator(),
            yaw_interp: table.yaw.as_ref().map(|y| y.interpolator()),
            law,
            mu,
            material,
        }
    }

    /// The table's interpolated values at shift `y` (m) and wheelset yaw `yaw` (rad; used when the table has a yaw
    /// dimension).
    #[inline]
    pub fn table_at(&self, y: f64, yaw: f64) -> Result<super::table::Interpolated, TableError> {
        match &self.yaw_interp {
            Some(yi) => yi.at(y, yaw),
            None => self.interp.at(y),
        }
    }

    /// Evaluates one wheel; an error when the shift is outside the table.
    #[inline]
    pub fn eval(&self, inp: &WheelInput) -> Result<WheelOutput, TableError> {
        let t = self.table_at(inp.y, inp.yaw)?;
        Ok(self.eval_at(inp, &t))
    }

    /// As [`WheelContact::eval`], with the table already looked up at `inp.y` and `inp.yaw` (both wheels of a
    /// wheelset share one lookup).
    #[inline]
    pub fn eval_at(&self, inp: &WheelInput, t: &super::table::Interpolated) -> WheelOutput {
        let angle = match inp.side {
            Side::Left => t.left.angle.0,
            Side::Right => t.right.angle.0,
        };
        self.eval_at_with(inp, t, libm::sincos(angle))
    }

    /// As [`WheelContact::eval_at`], with the sine and cosine of the table's contact angle on this side given (the
    /// caller has them).
    #[inline(always)]
    pub fn eval_at_with(
        &self,
        inp: &WheelInput,
        t: &super::table::Interpolated,
        angle_sin_cos: (f64, f64),
    ) -> WheelOutput {
        let c = match inp.side {
            Side::Left => t.left,
            Side::Right => t.right,
        };
        // K_h = N_REF / approach^(3/2), so K_h^(2/3) = N_REF^(2/3) / approach
        let kh23 = N_REF_23 / c.approach.0;
        let (normal, dnormal_dpen) =
            hertz::normal_force_23(inp.static_load_23, kh23, inp.penetration);
        let kin = WheelKinematics {
            speed: inp.speed,
            r0: inp.r0,
            radius: c.radius.0,
            contact_angle: c.angle.0,
            side: if inp.side == Side::Left { 1.0 } else { -1.0 },
            vx: inp.vx,
            vy: inp.vy,
            yaw: inp.yaw,
            yaw_rate: inp.yaw_rate,
            curvature: inp.curvature,
            contact_y: inp.contact_y,
        };
        let creepages = kin.creepages_with(angle_sin_cos);
        let patch = ContactPatch {
            a_ref: c.a.0,
            b_ref: c.b.0,
            n_ref: N_REF,
            mu: self.mu,
            material: self.material,
        };
        let forces = creep::forces(self.law, &patch, &creepages, normal);
        WheelOutput {
            normal,
            dnormal_dpen,
            contact: c,
            creepages,
            forces,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_constant_is_n_ref_to_the_two_thirds() {
        assert!((N_REF_23 - N_REF.powf(2.0 / 3.0)).abs() <= 1e-15 * N_REF_23);
    }
}
