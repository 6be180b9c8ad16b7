//! The critical-speed search: the lowest speed at which the largest real part of the eigenvalues crosses zero,
//! bracketed on a speed grid (its values possibly computed beforehand, in parallel) and refined by bisection. One
//! search for every study: straight track, curves, the single wheelset.

/// Result of a linear critical-speed search.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CriticalSpeed {
    /// lowest speed (m/s) at which a mode's damping crosses zero; None if every speed of the sweep is stable
    pub critical_speed_m_s: Option<f64>,
    /// every speed evaluated, in order, with the largest real part there (1/s)
    pub speeds_tried: Vec<f64>,
    pub max_real_part: Vec<f64>,
    /// bracket width at the end (m/s)
    pub tolerance_m_s: f64,
}

/// The lowest speed of `grid` (ascending) where `growth(speed)` (the largest real part) becomes positive,
/// bracketed on the grid and refined by bisection to `tol` (m/s).
pub fn critical_speed<E>(
    grid: &[f64],
    tol: f64,
    growth: impl FnMut(f64) -> Result<f64, E>,
) -> Result<CriticalSpeed, E> {
    critical_speed_reusing(grid, tol, &[], growth)
}

/// As [`critical_speed`], with the largest real parts at some speeds already known (`known`: (speed, growth),
/// typically the grid computed in parallel beforehand): those are taken, `growth` is called for the others.
pub fn critical_speed_reusing<E>(
    grid: &[f64],
    tol: f64,
    known: &[(f64, f64)],
    mut growth: impl FnMut(f64) -> Result<f64, E>,
) -> Result<CriticalSpeed, E> {
    let mut out = CriticalSpeed {
        critical_speed_m_s: None,
        speeds_tried: Vec::new(),
        max_real_part: Vec::new(),
        tolerance_m_s: tol,
    };
    let mut eval = |v: f64, out: &mut CriticalSpeed| -> Result<f64, E> {
        let g = match known.iter().find(|k| k.0 == v) {
            Some(k) => k.1,
            None => growth(v)?,
        };
        out.speeds_tried.push(v);
        out.max_real_part.push(g);
        Ok(g)
    };
    let mut prev: Option<f64> = None;
    for &v in grid {
        if eval(v, &mut out)? > 0.0 {
            let Some(mut lo) = prev else {
                // unstable at the lowest speed of the grid
                out.critical_speed_m_s = Some(v);
                return Ok(out);
            };
            let mut hi = v;
            while hi - lo > tol {
                let mid = 0.5 * (lo + hi);
                if eval(mid, &mut out)? > 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            out.critical_speed_m_s = Some(hi);
            return Ok(out);
        }
        prev = Some(v);
    }
    Ok(out)
}

/// The speed grid `v_min, v_min + step, ..., v_max` (m/s).
pub fn speed_grid(v_min: f64, v_max: f64, step: f64) -> Vec<f64> {
    let n = ((v_max - v_min) / step + 1e-9).floor() as usize;
    (0..=n).map(|k| v_min + k as f64 * step).collect()
}
