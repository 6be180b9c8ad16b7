//! The virtual rig tests of a truck ([`crate::trucktest`]) with their outputs: `<test>.csv`
//! (`angle_rad,moment_Nm`), `summary.json` and the plot of the loop.

use super::{create_dir, write_json, write_text, StudyError};
use crate::friction::FrictionParams;
use crate::output::{line_plot_svg, write_plot, Series};
use crate::params::Params;
use crate::trucktest::{self, RigLoop, RigTest};
use std::path::Path;

/// The definition of the X-factor written beside it.
pub const X_FACTOR_DEFINITION: &str =
    "EN 14363 bogie rotational resistance X = M_z / (2a* 2Q_0): largest yaw \
     moment over the bogie wheelbase 2a* times the static axle load 2Q_0";

/// `summary.json` of a rig test.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TruckTestReport {
    pub test: RigTest,
    /// the vehicle: `empty`, `loaded` or a parameter file
    pub params: String,
    pub truck: usize,
    pub amplitude_rad: f64,
    #[serde(rename = "elastic_stiffness_Nm_per_rad")]
    pub elastic_stiffness: f64,
    #[serde(rename = "breakout_moment_Nm")]
    pub breakout_moment: Option<f64>,
    #[serde(rename = "loop_energy_J")]
    pub loop_energy: f64,
    #[serde(rename = "max_moment_Nm")]
    pub max_moment: f64,
    /// rotation test only
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_factor: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_factor_definition: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wheelbase_m: Option<f64>,
    #[serde(rename = "axle_load_N", skip_serializing_if = "Option::is_none")]
    pub axle_load: Option<f64>,
    /// the loop itself
    #[serde(skip)]
    pub result: Option<RigLoop>,
}

/// The default amplitude (mrad) of a test: 5 (warp), 30 (rotation).
pub fn default_amplitude_mrad(test: RigTest) -> f64 {
    match test {
        RigTest::Warp => 5.0,
        RigTest::Rotation => 30.0,
    }
}

/// Runs `test` on truck `truck` of vehicle `vehicle` (its name for the report) with `amplitude_mrad`.
pub fn run(
    test: RigTest,
    vehicle: &str,
    friction: &FrictionParams,
    truck: usize,
    amplitude_mrad: f64,
) -> Result<TruckTestReport, StudyError> {
    let params = Params::builtin_or_file(vehicle)?;
    let r = trucktest::run(test, &params, friction, truck, amplitude_mrad * 1e-3)?;
    let rotation = test == RigTest::Rotation;
    Ok(TruckTestReport {
        test,
        params: vehicle.to_string(),
        truck,
        amplitude_rad: amplitude_mrad * 1e-3,
        elastic_stiffness: r.elastic_stiffness,
        breakout_moment: r.breakout_moment,
        loop_energy: r.loop_energy,
        max_moment: r.max_moment,
        x_factor: rotation.then(|| r.x_factor()),
        x_factor_definition: rotation.then_some(X_FACTOR_DEFINITION),
        wheelbase_m: rotation.then_some(r.wheelbase),
        axle_load: rotation.then_some(r.axle_load),
        result: Some(r),
    })
}

impl TruckTestReport {
    pub fn write(&self, dir: &Path) -> Result<(), StudyError> {
        create_dir(dir)?;
        let name = self.test.name();
        let Some(r) = &self.result else {
            return write_json(&dir.join("summary.json"), self);
        };
        let mut csv = String::from("angle_rad,moment_Nm\n");
        for (x, m) in r.angle.iter().zip(&r.moment) {
            csv.push_str(&format!("{x:e},{m:e}\n"));
        }
        write_text(&dir.join(format!("{name}.csv")), &csv)?;
        write_json(&dir.join("summary.json"), self)?;
        let points: Vec<(f64, f64)> = r
            .angle
            .iter()
            .zip(&r.moment)
            .map(|(x, m)| (x * 1e3, m * 1e-3))
            .collect();
        let svg = line_plot_svg(
            &format!("truck {} {name} test ({})", self.truck, self.params),
            match self.test {
                RigTest::Warp => "warp angle: bolster yaw against the side frames [mrad]",
                RigTest::Rotation => "truck yaw against the car body [mrad]",
            },
            "moment [kN m]",
            &[Series { name, points }],
        )?;
        write_plot(&dir.join(name), &svg)?;
        Ok(())
    }
}
