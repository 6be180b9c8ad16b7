//! Equivalent conicity from the rolling radius difference function, by the linear regression method of EN 15302:
//! for an amplitude y^ the wheelset is taken through one period of a sinusoidal lateral motion
//! `y = y_c + y^ sin(tau)`, and `2 tan(gamma_e)` is the slope of the least-squares line of `Delta r` against `y` over
//! that motion (uniform in tau, which weights each shift by the time the wheelset spends there):
//! `tan(gamma_e) = 1/(2 pi y^) Integral_0^2pi Delta r(y_c + y^ sin tau) sin tau d tau`.
//!
//! The motion's centre `y_c` is where the wheelset oscillates of its own accord: the position about which the mean
//! of `Delta r` over the cycle vanishes (the least-squares line's offset is zero), so that a `Delta r` function that is
//! not odd (asymmetric wear, a wheel diameter difference, a rail cant error, a jump off the centre) is taken about
//! its own centre, and the amplitude is half the peak-to-peak motion about it. For odd functions `y_c = 0`. Where the
//! mean has several zeros the one nearest the shift at which `Delta r` itself vanishes (nearest zero shift) is taken;
//! an amplitude whose motion the data do not cover, or with no centre inside the data, is `unreachable`. For cones
//! (`Delta r = 2 gamma (y - y0)`) it returns gamma at every amplitude.

use super::table::{hermite, pchip_slopes};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConicityError {
    #[error("amplitude {amplitude_mm:.3} mm: the Delta-r data (half width {reach_mm:.3} mm) hold no oscillation of that amplitude about its own centre")]
    Unreachable { amplitude_mm: f64, reach_mm: f64 },
    #[error("Delta-r data: {n} points; at least 3 are needed")]
    TooFewPoints { n: usize },
    #[error("Delta-r data: a value is not a finite number")]
    NotFinite,
    #[error("Delta-r data: two points at the same lateral shift ({y_mm} mm)")]
    RepeatedShift { y_mm: f64 },
}

/// A rolling radius difference function `Delta r(y) = r_left - r_right` (m) on increasing y (m).
#[derive(Debug, Clone, PartialEq)]
pub struct DeltaR {
    pub y: Vec<f64>,
    pub dr: Vec<f64>,
    slopes: Vec<f64>,
}

impl DeltaR {
    pub fn new(mut pts: Vec<(f64, f64)>) -> Result<DeltaR, ConicityError> {
        if pts.len() < 3 {
            return Err(ConicityError::TooFewPoints { n: pts.len() });
        }
        if pts.iter().any(|(a, b)| !a.is_finite() || !b.is_finite()) {
            return Err(ConicityError::NotFinite);
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(w) = pts.windows(2).find(|w| w[1].0 <= w[0].0) {
            return Err(ConicityError::RepeatedShift { y_mm: w[0].0 * 1e3 });
        }
        let y: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let dr: Vec<f64> = pts.iter().map(|p| p.1).collect();
        let slopes = pchip_slopes(&y, &dr);
        Ok(DeltaR { y, dr, slopes })
    }

    /// The largest amplitude the data covers on both sides of zero shift (m).
    pub fn reach(&self) -> f64 {
        (-self.y[0]).min(self.y[self.y.len() - 1])
    }

    #[inline]
    fn at(&self, y: f64) -> f64 {
        let y = y.clamp(self.y[0], self.y[self.y.len() - 1]);
        let i = self
            .y
            .partition_point(|&v| v <= y)
            .clamp(1, self.y.len() - 1)
            - 1;
        hermite(&self.y, &self.dr, &self.slopes, i, y).0
    }

    /// The mean of Delta r and its first sine harmonic over the motion `y_c + a sin(tau)`.
    fn harmonics(&self, y_c: f64, a: f64) -> (f64, f64) {
        const N: usize = 4000;
        // sin(tau) at the N midpoints of the cycle, computed once per process (the same for every call)
        static SIN: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
        let sin = SIN.get_or_init(|| {
            (0..N)
                .map(|k| ((k as f64 + 0.5) / N as f64 * 2.0 * std::f64::consts::PI).sin())
                .collect()
        });
        let (mut m, mut s) = (0.0, 0.0);
        for &st in sin {
            let d = self.at(y_c + a * st);
            m += d;
            s += d * st;
        }
        (m / N as f64, s / N as f64)
    }

    /// The centre of the oscillation of amplitude `a` (m): the zero of the cycle's mean of Delta r nearest the zero of
    /// Delta r nearest zero shift; None when no centre lies where the data cover the whole motion.
    pub fn centre(&self, a: f64) -> Option<f64> {
        let (lo, hi) = (self.y[0] + a, self.y[self.y.len() - 1] - a);
        if lo > hi + 1e-15 {
            return None;
        }
        // where Delta r itself vanishes nearest zero shift (the rolling line), as the reference
        let mut y_ref = 0.0f64;
        let mut best = f64::INFINITY;
        for i in 0..self.y.len() - 1 {
            let (a0, a1) = (self.dr[i], self.dr[i + 1]);
            if a0 == 0.0 || a0 * a1 < 0.0 {
                let y0 = if a0 == 0.0 {
                    self.y[i]
                } else {
                    self.y[i] + (self.y[i + 1] - self.y[i]) * a0 / (a0 - a1)
                };
                if y0.abs() < best {
                    best = y0.abs();
                    y_ref = y0;
                }
            }
        }
        if lo >= hi {
            return (self.harmonics(lo, a).0.abs() <= 1e-12).then_some(lo);
        }
        let n = 200;
        let grid: Vec<(f64, f64)> = (0..=n)
            .map(|k| {
                let y = lo + (hi - lo) * k as f64 / n as f64;
                (y, self.harmonics(y, a).0)
            })
            .collect();
        let mut roots = Vec::new();
        for w in grid.windows(2) {
            let ((mut y0, mut m0), (mut y1, m1)) = (w[0], w[1]);
            if m0 == 0.0 {
                roots.push(y0);
                continue;
            }
            if m0 * m1 > 0.0 {
                continue;
            }
            for _ in 0..60 {
                let ym = 0.5 * (y0 + y1);
                let mm = self.harmonics(ym, a).0;
                if (mm > 0.0) == (m0 > 0.0) {
                    y0 = ym;
                    m0 = mm;
                } else {
                    y1 = ym;
                }
            }
            roots.push(0.5 * (y0 + y1));
        }
        if grid[n].1 == 0.0 {
            roots.push(grid[n].0);
        }
        roots
            .into_iter()
            .min_by(|p, q| (p - y_ref).abs().total_cmp(&(q - y_ref).abs()))
    }

    /// tan(gamma_e) at amplitude `amplitude` (m), about the oscillation's own centre.
    pub fn equivalent_conicity(&self, amplitude: f64) -> Result<f64, ConicityError> {
        let reach = 0.5 * (self.y[self.y.len() - 1] - self.y[0]);
        let unreachable = || ConicityError::Unreachable {
            amplitude_mm: amplitude * 1e3,
            reach_mm: reach * 1e3,
        };
        if !(amplitude > 0.0 && amplitude.is_finite()) || amplitude > reach + 1e-12 {
            return Err(unreachable());
        }
        let y_c = self.centre(amplitude).ok_or_else(unreachable)?;
        let (_, s) = self.harmonics(y_c, amplitude);
        Ok(s / amplitude)
    }
}
