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
                // a tolerance below the floats' spacing: the bracket cannot shrink further
                if mid <= lo || mid >= hi {
                    break;
                }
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

/// A search whose grid was evaluated in parallel: the critical speed and what every evaluation returned beside
/// its growth rate (eigenvalues, a mode label), grid speeds first (in grid order), then the bisection's.
#[derive(Debug, Clone)]
pub struct Search<T> {
    pub critical: CriticalSpeed,
    pub evaluated: Vec<(f64, T)>,
}

impl<T> Search<T> {
    /// What the evaluation at speed `v` returned, if `v` was evaluated.
    pub fn at(&self, v: f64) -> Option<&T> {
        self.evaluated.iter().find(|e| e.0 == v).map(|e| &e.1)
    }
}

/// The critical-speed search of every linear study: `eval(worker, v)` gives the largest real part at speed `v`
/// and a by-product. The grid is evaluated in parallel (rayon), split into one run of speeds per thread, each
/// with its own worker from `make` (a linearisation is mutable state); the bisection that follows is sequential,
/// on `main`.
pub fn search_parallel<W, T, E>(
    grid: &[f64],
    tol: f64,
    main: &mut W,
    make: impl Fn() -> Result<W, E> + Sync,
    eval: impl Fn(&mut W, f64) -> Result<(f64, T), E> + Sync,
) -> Result<Search<T>, E>
where
    T: Send,
    E: Send,
{
    use rayon::prelude::*;
    let chunk = grid
        .len()
        .div_ceil(rayon::current_num_threads().max(1))
        .max(1);
    let parts: Vec<Vec<(f64, f64, T)>> = grid
        .par_chunks(chunk)
        .map(|speeds| -> Result<Vec<(f64, f64, T)>, E> {
            let mut w = make()?;
            speeds
                .iter()
                .map(|&v| eval(&mut w, v).map(|(g, t)| (v, g, t)))
                .collect()
        })
        .collect::<Result<_, _>>()?;
    let on_grid: Vec<(f64, f64, T)> = parts.into_iter().flatten().collect();
    let known: Vec<(f64, f64)> = on_grid.iter().map(|x| (x.0, x.1)).collect();
    let mut evaluated: Vec<(f64, T)> = on_grid.into_iter().map(|x| (x.0, x.2)).collect();
    let critical = critical_speed_reusing(grid, tol, &known, |v| -> Result<f64, E> {
        let (g, t) = eval(main, v)?;
        evaluated.push((v, t));
        Ok(g)
    })?;
    Ok(Search {
        critical,
        evaluated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// growth(v) = v - 7.3 crosses zero at 7.3: bracketed on the grid 1, 2, ..., 10, bisected to 0.01.
    #[test]
    fn the_parallel_search_brackets_and_bisects() {
        let grid = speed_grid(1.0, 10.0, 1.0);
        let s = search_parallel(
            &grid,
            0.01,
            &mut (),
            || Ok::<(), ()>(()),
            |_, v| Ok((v - 7.3, v * 2.0)),
        )
        .unwrap();
        let vc = s.critical.critical_speed_m_s.unwrap();
        assert!(vc >= 7.3 && vc - 7.3 <= 0.01, "{vc}");
        // the search walks the grid to its first unstable speed (8), then bisects; every grid speed was evaluated
        // (in parallel) and the by-product belongs to its speed
        assert_eq!(&s.critical.speeds_tried[..8], &grid[..8]);
        let bisection = s.critical.speeds_tried.len() - 8;
        assert!(bisection >= 6, "1 m/s to 0.01 m/s takes 7 halvings");
        assert_eq!(s.evaluated.len(), grid.len() + bisection);
        assert_eq!(s.at(vc), Some(&(vc * 2.0)));
        // stable everywhere: no critical speed
        let s = search_parallel(
            &grid,
            0.01,
            &mut (),
            || Ok::<(), ()>(()),
            |_, v| Ok((-v, ())),
        )
        .unwrap();
        assert_eq!(s.critical.critical_speed_m_s, None);
    }
}
