//! Track irregularities: sinusoidal (cross-level for case 4.1, alignment for case 4.4), random irregularities
//! synthesised from the FRA power spectral densities (classes 1 to 6), and measured irregularities from CSV.
//!
//! Components (m), positive as the axes: alignment (lateral shift of the track centreline, + left), cross-level
//! (left rail height minus right rail height, + left rail high), vertical profile (mean rail height, + up), gauge
//! (gauge widening). They give each rail's offsets: left rail `(align + gauge/2, profile + cross/2)`, right rail
//! `(align - gauge/2, profile - cross/2)`.
//!
//! FRA spectra (Federal Railroad Administration; as given by Garg & Dukkipati, Dynamics of Railway Vehicle Systems,
//! 1984, section 4, and Hamid & Yang 1981), in cm^2/(rad/m) with the spatial frequency Omega in rad/m:
//!
//! - vertical profile: `S = k A_v Omega_c^2 / (Omega^2 (Omega^2 + Omega_c^2))`
//! - alignment: `S = k A_a Omega_c^2 / (Omega^2 (Omega^2 + Omega_c^2))`
//! - cross-level and gauge: `S = 4 k A_v Omega_c^2 / ((Omega^2 + Omega_c^2)(Omega^2 + Omega_s^2))`
//!
//! with k = 0.25, Omega_c = 0.8245 rad/m and, per class, (A_v, A_a) in cm^2 rad/m and Omega_s in rad/m:
//! 1: (1.2107, 3.3634, 0.6046), 2: (1.0181, 1.2107, 0.9308), 3: (0.6816, 0.4128, 0.8520), 4: (0.5376, 0.3027, 1.1312),
//! 5: (0.2095, 0.0762, 0.8209), 6: (0.0339, 0.0339, 0.4380). Omega_s differs per class (Garg & Dukkipati's table; two
//! independent open implementations agree); earlier versions used class 6's 0.4380 for every class, which gave class 5
//! about 2.4 times its cross-level and gauge variance. (The other constants recalled from those books, which were not
//! at hand to re-check: see README.)
//! Synthesis: a sum of N cosines at Omega_k spread over [Omega_min, Omega_max] with amplitudes
//! `sqrt(2 S(Omega_k) dOmega)` and phases uniform in [0, 2 pi) from a seeded generator (SplitMix64: its stream is
//! fixed by its definition, so a seed gives the same track on every platform and version).

use std::path::{Path, PathBuf};

/// Offsets of both rails at one distance (m): lateral (+ left) and vertical (+ up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RailOffsets {
    pub left_y: f64,
    pub left_z: f64,
    pub right_y: f64,
    pub right_z: f64,
}

impl RailOffsets {
    /// The track centreline's lateral offset (alignment) (m).
    pub fn alignment(&self) -> f64 {
        0.5 * (self.left_y + self.right_y)
    }
    /// Mean vertical offset (m).
    pub fn vertical(&self) -> f64 {
        0.5 * (self.left_z + self.right_z)
    }
    /// Cross-level: left minus right height (m).
    pub fn cross_level(&self) -> f64 {
        self.left_z - self.right_z
    }
}

/// Which irregularity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    Alignment,
    CrossLevel,
    Vertical,
    Gauge,
}

/// FRA track class constants (A_v, A_a) in cm^2 rad/m.
pub const FRA_CLASSES: [(f64, f64); 6] = [
    (1.2107, 3.3634),
    (1.0181, 1.2107),
    (0.6816, 0.4128),
    (0.5376, 0.3027),
    (0.2095, 0.0762),
    (0.0339, 0.0339),
];
pub const FRA_K: f64 = 0.25;
pub const FRA_OMEGA_C: f64 = 0.8245;
/// Omega_s (rad/m) of the cross-level and gauge spectra, per class 1..=6.
pub const FRA_OMEGA_S: [f64; 6] = [0.6046, 0.9308, 0.8520, 1.1312, 0.8209, 0.4380];

/// The FRA PSD of a component for track class 1..=6 at spatial frequency `omega` (rad/m), in m^2/(rad/m).
pub fn fra_psd(component: Component, class: usize, omega: f64) -> f64 {
    let (av, aa) = FRA_CLASSES[class.clamp(1, 6) - 1];
    let (k, wc, ws) = (FRA_K, FRA_OMEGA_C, FRA_OMEGA_S[class.clamp(1, 6) - 1]);
    let w2 = omega * omega;
    let cm2 = match component {
        Component::Vertical => k * av * wc * wc / (w2 * (w2 + wc * wc)),
        Component::Alignment => k * aa * wc * wc / (w2 * (w2 + wc * wc)),
        Component::CrossLevel | Component::Gauge => {
            4.0 * k * av * wc * wc / ((w2 + wc * wc) * (w2 + ws * ws))
        }
    };
    cm2 * 1e-4
}

/// A sum of cosines: `sum a_k cos(omega_k s + phase_k)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Harmonics {
    pub omega: Vec<f64>,
    pub amplitude: Vec<f64>,
    pub phase: Vec<f64>,
}

impl Harmonics {
    pub fn at(&self, s: f64) -> f64 {
        self.jet(s)[0]
    }

    /// [`Harmonics::at`] and its first and second derivatives in s.
    pub fn jet(&self, s: f64) -> [f64; 3] {
        let mut j = [0.0; 3];
        for ((w, a), p) in self.omega.iter().zip(&self.amplitude).zip(&self.phase) {
            let (sn, cs) = (w * s + p).sin_cos();
            j[0] += a * cs;
            j[1] -= a * w * sn;
            j[2] -= a * w * w * cs;
        }
        j
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a small generator whose output is fixed by its definition.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Synthesises one component from the FRA PSD of `class` over [omega_min, omega_max] (rad/m) with `n` harmonics.
pub fn synthesise(
    component: Component,
    class: usize,
    omega_min: f64,
    omega_max: f64,
    n: usize,
    rng: &mut SplitMix64,
) -> Harmonics {
    let dw = (omega_max - omega_min) / n as f64;
    let mut h = Harmonics {
        omega: Vec::with_capacity(n),
        amplitude: Vec::with_capacity(n),
        phase: Vec::with_capacity(n),
    };
    for k in 0..n {
        // a random position inside each band avoids an exactly periodic track
        let w = omega_min + (k as f64 + rng.next_f64()) * dw;
        h.omega.push(w);
        h.amplitude
            .push((2.0 * fra_psd(component, class, w) * dw).sqrt());
        h.phase.push(2.0 * std::f64::consts::PI * rng.next_f64());
    }
    h
}

/// A sinusoidal irregularity of one component over a stretch of track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid {
    pub component: Component,
    /// amplitude (m): half the peak-to-peak
    pub amplitude: f64,
    /// wavelength (m)
    pub wavelength: f64,
    /// start distance (m) and number of whole wavelengths (zero before and after)
    pub start: f64,
    pub cycles: f64,
}

impl Sinusoid {
    pub fn at(&self, s: f64) -> f64 {
        self.jet(s)[0]
    }

    /// [`Sinusoid::at`] and its first and second derivatives in s (zero outside the stretch: the slope jumps at
    /// its ends, where the rail has a kink).
    pub fn jet(&self, s: f64) -> [f64; 3] {
        let x = s - self.start;
        if x < 0.0 || x > self.cycles * self.wavelength {
            return [0.0; 3];
        }
        let k = 2.0 * std::f64::consts::PI / self.wavelength;
        let sn = (2.0 * std::f64::consts::PI * x / self.wavelength).sin();
        [
            self.amplitude * sn,
            self.amplitude * k * (k * x).cos(),
            -self.amplitude * k * k * sn,
        ]
    }
}

#[derive(Debug, thiserror::Error)]
pub enum IrregularityError {
    #[error("{file}: cannot read the irregularity file: {error}")]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error("{file}, line {line}: {message}")]
    Parse {
        file: PathBuf,
        line: usize,
        message: String,
    },
}

/// Measured irregularities: columns `s_m, alignment_mm, crosslevel_mm, vertical_mm, gauge_mm`; in between a cubic
/// Hermite curve through the rows with the slopes of the neighbouring rows (Catmull-Rom for uneven spacing; one-sided
/// at the first and last row), so the rails have no kink at a row: a kink would be a jump of the rails' velocity
/// under a wheel, which the contact damping turns into a force jump. Linear data are reproduced exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    pub s: Vec<f64>,
    /// per row: alignment, cross-level, vertical, gauge (m)
    pub values: Vec<[f64; 4]>,
}

impl Measured {
    pub fn read(path: &Path) -> Result<Measured, IrregularityError> {
        let text = std::fs::read_to_string(path).map_err(|error| IrregularityError::Io {
            file: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Measured, IrregularityError> {
        let perr = |line: usize, message: String| IrregularityError::Parse {
            file: path.to_path_buf(),
            line,
            message,
        };
        let mut m = Measured {
            s: Vec::new(),
            values: Vec::new(),
        };
        for (k, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || (k == 0 && line.starts_with('s')) {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != 5 {
                return Err(perr(k + 1, format!("{} columns, expected 5: s_m,alignment_mm,crosslevel_mm,vertical_mm,gauge_mm", f.len())));
            }
            let mut v = [0.0; 5];
            for (i, x) in f.iter().enumerate() {
                v[i] = x
                    .parse()
                    .map_err(|_| perr(k + 1, format!("`{x}` is not a number")))?;
            }
            if let Some(&last) = m.s.last() {
                if v[0] <= last {
                    return Err(perr(
                        k + 1,
                        format!("distance {} m does not increase", v[0]),
                    ));
                }
            }
            m.s.push(v[0]);
            m.values
                .push([v[1] * 1e-3, v[2] * 1e-3, v[3] * 1e-3, v[4] * 1e-3]);
        }
        if m.s.len() < 2 {
            return Err(perr(1, "fewer than two rows".into()));
        }
        Ok(m)
    }

    /// Values at s; zero outside the measured stretch.
    pub fn at(&self, s: f64) -> [f64; 4] {
        self.jet(s)[0]
    }

    /// The slope of row `i`'s component `k`: central over its neighbours, one-sided at the ends.
    fn row_slope(&self, i: usize, k: usize) -> f64 {
        let n = self.s.len();
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        (self.values[b][k] - self.values[a][k]) / (self.s[b] - self.s[a])
    }

    /// Values, slopes and second derivatives at s (zero outside the measured stretch).
    pub fn jet(&self, s: f64) -> [[f64; 4]; 3] {
        let n = self.s.len();
        if s < self.s[0] || s > self.s[n - 1] {
            return [[0.0; 4]; 3];
        }
        let i = self.s.partition_point(|&x| x <= s).clamp(1, n - 1);
        let h = self.s[i] - self.s[i - 1];
        let t = (s - self.s[i - 1]) / h;
        let mut j = [[0.0; 4]; 3];
        for k in 0..4 {
            let c = crate::contact::table::cubic_hermite(
                [self.values[i - 1][k], self.values[i][k]],
                [self.row_slope(i - 1, k), self.row_slope(i, k)],
                h,
                t,
            );
            for d in 0..3 {
                j[d][k] = c[d];
            }
        }
        j
    }
}

/// Random components sampled every `ds` (m) from `s0`, read back by Catmull-Rom interpolation (continuous first
/// derivative): summing a thousand cosines per component at every evaluation would cost ten times the rest of the
/// right-hand side. At 0.05 m the interpolation error is below 0.1 % at the shortest wavelength, 1 m.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sampled {
    pub s0: f64,
    pub ds: f64,
    /// per sample: alignment, cross-level, vertical, gauge (m), including the fade in/out
    pub values: Vec<[f64; 4]>,
}

impl Sampled {
    /// The components at s, their slopes d/ds (the Catmull-Rom cubic's derivative, continuous) and second
    /// derivatives.
    fn at(&self, s: f64) -> [[f64; 4]; 3] {
        let u = (s - self.s0) / self.ds;
        let n = self.values.len();
        if u < 0.0 || n < 4 || u > (n - 1) as f64 {
            return [[0.0; 4]; 3];
        }
        let i = (u.floor() as usize).min(n - 2);
        let t = u - i as f64;
        let p = |k: isize| self.values[(i as isize + k).clamp(0, n as isize - 1) as usize];
        let (p0, p1, p2, p3) = (p(-1), p(0), p(1), p(2));
        let mut j = [[0.0; 4]; 3];
        for c in 0..4 {
            let (a, b, cc, d) = (p0[c], p1[c], p2[c], p3[c]);
            let (c1, c2, c3) = (
                cc - a,
                2.0 * a - 5.0 * b + 4.0 * cc - d,
                3.0 * (b - cc) + d - a,
            );
            j[0][c] = 0.5 * (2.0 * b + c1 * t + c2 * t * t + c3 * t * t * t);
            j[1][c] = 0.5 * (c1 + 2.0 * c2 * t + 3.0 * c3 * t * t) / self.ds;
            j[2][c] = 0.5 * (2.0 * c2 + 6.0 * c3 * t) / (self.ds * self.ds);
        }
        j
    }
}

fn component_index(c: Component) -> usize {
    match c {
        Component::Alignment => 0,
        Component::CrossLevel => 1,
        Component::Vertical => 2,
        Component::Gauge => 3,
    }
}

/// All irregularities of a track (they add up).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Irregularities {
    pub sinusoids: Vec<Sinusoid>,
    /// synthesised random components: (component, harmonics), starting at `random_start` (m)
    pub random: Vec<(Component, Harmonics)>,
    pub random_start: f64,
    pub random_end: f64,
    /// the random components sampled (built by [`Irregularities::fra`]); evaluated instead of the harmonics
    pub sampled: Option<Sampled>,
    pub measured: Option<Measured>,
}

impl Irregularities {
    /// FRA random irregularities of `class` (all four components) between `start` and `end` (m), wavelengths
    /// 1 to 125 m (0.05 to 2 pi rad/m, the paper's case 4.2), reproducible from `seed`.
    pub fn fra(class: usize, seed: u64, start: f64, end: f64) -> Irregularities {
        let mut rng = SplitMix64(seed);
        let comps = [
            Component::Alignment,
            Component::CrossLevel,
            Component::Vertical,
            Component::Gauge,
        ];
        let random = comps
            .iter()
            .map(|&c| {
                (
                    c,
                    synthesise(c, class, 0.05, 2.0 * std::f64::consts::PI, 1000, &mut rng),
                )
            })
            .collect();
        let mut irr = Irregularities {
            random,
            random_start: start,
            random_end: end,
            ..Default::default()
        };
        let ds = 0.05;
        let n = ((end - start) / ds).ceil() as usize + 1;
        let values = irr.sample_random(ds, n);
        irr.sampled = Some(Sampled {
            s0: start,
            ds,
            values,
        });
        irr
    }

    /// [`Irregularities::random_components`] at `random_start + j ds`, j = 0..n, by advancing each harmonic's
    /// phasor with one complex multiplication per sample (re-seeded with cos/sin every 1000 samples, so the
    /// round-off stays near 1e-13 of the amplitude) instead of a cosine per harmonic and sample: 20 times faster.
    /// The harmonics advance together, sample by sample (independent updates the compiler vectorises; the
    /// component's value is their sum with four partial sums): another 4 to 5 times.
    fn sample_random(&self, ds: f64, n: usize) -> Vec<[f64; 4]> {
        let mut values = vec![[0.0; 4]; n];
        for (c, h) in &self.random {
            let ci = component_index(*c);
            let m = h.omega.len();
            let (rs, rc): (Vec<f64>, Vec<f64>) = h.omega.iter().map(|w| (w * ds).sin_cos()).unzip();
            let (mut zr, mut zi) = (vec![0.0; m], vec![0.0; m]);
            for (j, v) in values.iter_mut().enumerate() {
                if j % 1000 == 0 {
                    for k in 0..m {
                        let (si, co) = (h.omega[k] * (j as f64 * ds) + h.phase[k]).sin_cos();
                        zr[k] = co;
                        zi[k] = si;
                    }
                }
                let mut acc = [0.0f64; 4];
                let (a4, z4) = (h.amplitude.chunks_exact(4), zr.chunks_exact(4));
                let tail: f64 = a4
                    .remainder()
                    .iter()
                    .zip(z4.remainder())
                    .map(|(a, z)| a * z)
                    .sum();
                for (a, z) in a4.zip(z4) {
                    for q in 0..4 {
                        acc[q] += a[q] * z[q];
                    }
                }
                v[ci] += (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail;
                for k in 0..m {
                    let nr = zr[k] * rc[k] - zi[k] * rs[k];
                    zi[k] = zr[k] * rs[k] + zi[k] * rc[k];
                    zr[k] = nr;
                }
            }
        }
        for (j, v) in values.iter_mut().enumerate() {
            let s = self.random_start + j as f64 * ds;
            let ramp = if s >= self.random_start && s <= self.random_end {
                ((s - self.random_start) / 10.0)
                    .min((self.random_end - s) / 10.0)
                    .clamp(0.0, 1.0)
            } else {
                0.0
            };
            for x in v.iter_mut() {
                *x *= ramp;
            }
        }
        values
    }

    /// The random components by their harmonics, with a 10 m fade in and out, with their first and second
    /// derivatives in s (the fade is linear: its slope jumps at its ends).
    fn random_components(&self, s: f64) -> [[f64; 4]; 3] {
        let mut j = [[0.0; 4]; 3];
        if s >= self.random_start && s <= self.random_end {
            // fade in and out over 10 m so that the track starts and ends smooth
            let (up, down) = ((s - self.random_start) / 10.0, (self.random_end - s) / 10.0);
            let ramp = up.min(down).clamp(0.0, 1.0);
            let ramp_slope = if ramp >= 1.0 {
                0.0
            } else if up <= down {
                0.1
            } else {
                -0.1
            };
            for (c, h) in &self.random {
                let x = s - self.random_start;
                let i = component_index(*c);
                let [a, da, dda] = h.jet(x);
                j[0][i] += ramp * a;
                j[1][i] += ramp * da + ramp_slope * a;
                j[2][i] += ramp * dda + 2.0 * ramp_slope * da;
            }
        }
        j
    }

    /// Components (alignment, cross-level, vertical, gauge) at s (m).
    pub fn components(&self, s: f64) -> [f64; 4] {
        self.components_jet(s)[0]
    }

    /// Components (alignment, cross-level, vertical, gauge) at s (m), their slopes d/ds (-) and their second
    /// derivatives (1/m).
    pub fn components_jet(&self, s: f64) -> [[f64; 4]; 3] {
        let mut j = match &self.sampled {
            Some(g) => g.at(s),
            None => self.random_components(s),
        };
        for si in &self.sinusoids {
            for (d, v) in si.jet(s).iter().enumerate() {
                j[d][component_index(si.component)] += v;
            }
        }
        if let Some(m) = &self.measured {
            let x = m.jet(s);
            for d in 0..3 {
                for k in 0..4 {
                    j[d][k] += x[d][k];
                }
            }
        }
        j
    }

    /// Rail offsets at s (m).
    pub fn rails(&self, s: f64) -> RailOffsets {
        self.rails_jet(s)[0]
    }

    /// Rail offsets at s (m), their slopes d/ds (-) and their second derivatives (1/m): a wheel running at speed V
    /// sees its rail move at V times the slope, and the rail's direction turn at V times the second derivative.
    pub fn rails_jet(&self, s: f64) -> [RailOffsets; 3] {
        self.components_jet(s).map(|[a, c, z, g]| RailOffsets {
            left_y: a + 0.5 * g,
            left_z: z + 0.5 * c,
            right_y: a - 0.5 * g,
            right_z: z - 0.5 * c,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cross-level and gauge spectra take each class's own Omega_s (Garg & Dukkipati's table): at long
    /// wavelengths S -> 4 k A_v / Omega_s^2, and class 5's cross-level variance over the band falls to about 1/2.4 of
    /// what class 6's Omega_s gave it.
    #[test]
    fn cross_level_spectrum_uses_the_class_omega_s() {
        let table = [0.6046, 0.9308, 0.8520, 1.1312, 0.8209, 0.4380];
        for class in 1..=6 {
            let (av, _) = FRA_CLASSES[class - 1];
            let s0 = fra_psd(Component::CrossLevel, class, 1e-6) * 1e4;
            let ws = table[class - 1];
            assert!(
                (s0 - 4.0 * FRA_K * av / (ws * ws)).abs() < 1e-6 * s0,
                "class {class}"
            );
        }
        let var = |ws: f64| -> f64 {
            let (w0, w1, n) = (0.05, 2.0 * std::f64::consts::PI, 100_000);
            let wc = FRA_OMEGA_C;
            (0..n)
                .map(|k| {
                    let w = w0 + (k as f64 + 0.5) * (w1 - w0) / n as f64;
                    let w2 = w * w;
                    1.0 / ((w2 + wc * wc) * (w2 + ws * ws)) * (w1 - w0) / n as f64
                })
                .sum()
        };
        let ratio = var(0.4380) / var(0.8209);
        assert!(
            (ratio - 2.4).abs() < 0.2,
            "class 6's Omega_s gave {ratio:.2} times the variance"
        );
    }

    #[test]
    fn synthesised_variance_matches_the_psd_integral() {
        // independent reference: the variance is the integral of the one-sided PSD over the band
        for c in [
            Component::Alignment,
            Component::CrossLevel,
            Component::Vertical,
        ] {
            let (w0, w1) = (0.05, 2.0 * std::f64::consts::PI);
            let n = 200_000;
            let integral: f64 = (0..n)
                .map(|k| {
                    fra_psd(c, 4, w0 + (k as f64 + 0.5) * (w1 - w0) / n as f64) * (w1 - w0)
                        / n as f64
                })
                .sum();
            // average over several seeds and a long track
            let mut var = 0.0;
            let seeds = 4;
            for seed in 0..seeds {
                let h = synthesise(c, 4, w0, w1, 1000, &mut SplitMix64(seed));
                let m = 8000;
                var += (0..m).map(|k| h.at(k as f64 * 0.5).powi(2)).sum::<f64>()
                    / m as f64
                    / seeds as f64;
            }
            assert!(
                (var / integral - 1.0).abs() < 0.1,
                "{c:?}: variance {var:e}, PSD integral {integral:e}"
            );
        }
    }

    #[test]
    fn sampled_track_equals_its_harmonics() {
        let irr = Irregularities::fra(4, 7, 0.0, 200.0);
        let exact = Irregularities {
            sampled: None,
            ..irr.clone()
        };
        let mut worst: f64 = 0.0;
        let mut rms = 0.0;
        for k in 0..4000 {
            let s = 12.0 + k as f64 * 0.0437;
            let (a, b) = (irr.components(s), exact.components(s));
            for c in 0..4 {
                worst = worst.max((a[c] - b[c]).abs());
                rms += b[c] * b[c];
            }
        }
        let rms = (rms / 16000.0).sqrt();
        assert!(
            worst < 1e-2 * rms,
            "interpolation error {worst:e} against rms {rms:e}"
        );
    }

    #[test]
    fn same_seed_same_track() {
        let a = Irregularities::fra(4, 42, 0.0, 200.0);
        let b = Irregularities::fra(4, 42, 0.0, 200.0);
        let c = Irregularities::fra(4, 43, 0.0, 200.0);
        assert_eq!(a.rails(123.4), b.rails(123.4));
        assert_ne!(a.rails(123.4), c.rails(123.4));
        // better classes are smoother
        let rms = |cls: usize| {
            let t = Irregularities::fra(cls, 1, 0.0, 500.0);
            ((0..500)
                .map(|k| t.rails(k as f64).alignment().powi(2))
                .sum::<f64>()
                / 500.0)
                .sqrt()
        };
        assert!(rms(6) < rms(4) && rms(4) < rms(1));
    }

    #[test]
    fn sinusoid_and_rail_offsets() {
        let s = Sinusoid {
            component: Component::CrossLevel,
            amplitude: 0.01,
            wavelength: 20.0,
            start: 10.0,
            cycles: 3.0,
        };
        assert_eq!(s.at(5.0), 0.0);
        assert!((s.at(15.0) - 0.01).abs() < 1e-15);
        assert_eq!(s.at(80.0), 0.0);
        let irr = Irregularities {
            sinusoids: vec![s],
            ..Default::default()
        };
        let r = irr.rails(15.0);
        assert!((r.cross_level() - 0.01).abs() < 1e-15 && r.left_z > 0.0 && r.right_z < 0.0);
        let m = Measured::parse(
            "s_m,alignment_mm,crosslevel_mm,vertical_mm,gauge_mm\n0,0,0,0,0\n10,2,0,0,0\n",
            Path::new("m.csv"),
        )
        .unwrap();
        assert!((m.at(5.0)[0] - 1e-3).abs() < 1e-15);
        assert!(Measured::parse("0,1\n", Path::new("bad.csv")).is_err());
    }

    #[test]
    fn phasor_sampling_equals_the_cosine_sums() {
        let irr = Irregularities::fra(4, 7, 10.0, 400.0);
        let fast = irr.sample_random(0.05, 5000);
        let mut worst = 0.0f64;
        for (j, v) in fast.iter().enumerate().step_by(7) {
            let exact = irr.random_components(10.0 + j as f64 * 0.05)[0];
            for c in 0..4 {
                worst = worst.max((v[c] - exact[c]).abs());
            }
        }
        assert!(worst < 1e-12, "worst difference {worst:e} m");
    }

    /// The slopes that the contact's rail velocities take (V d/ds) and the second derivatives (the rails' turn) are
    /// the derivatives of the offsets and of the slopes: against central differences over 1e-5 m, for each source
    /// (FRA samples, the harmonics themselves with their fade, a sinusoid, a measured file), away from the points
    /// where a slope or a second derivative jumps.
    #[test]
    fn rail_slopes_are_the_derivatives_of_the_offsets() {
        let fra = Irregularities::fra(5, 3, 10.0, 200.0);
        let harmonics = Irregularities {
            sampled: None,
            ..fra.clone()
        };
        let sinusoid = Irregularities {
            sinusoids: vec![Sinusoid {
                component: Component::Vertical,
                amplitude: 0.005,
                wavelength: 8.0,
                start: 20.0,
                cycles: 4.0,
            }],
            ..Default::default()
        };
        let measured = Irregularities {
            measured: Some(
                Measured::parse(
                    "s_m,alignment_mm,crosslevel_mm,vertical_mm,gauge_mm\n0,0,0,0,0\n50,2,-3,1,0.5\n70,1,2,-1,0\n100,0,0,0,0\n",
                    Path::new("m.csv"),
                )
                .unwrap(),
            ),
            ..Default::default()
        };
        let eps = 1e-5;
        let parts = |r: RailOffsets| [r.left_y, r.left_z, r.right_y, r.right_z];
        for (name, irr) in [
            ("fra", &fra),
            ("harmonics", &harmonics),
            ("sinusoid", &sinusoid),
            ("measured", &measured),
        ] {
            let (mut largest, mut largest_2) = (0.0f64, 0.0f64);
            for k in 0..400 {
                // not on a sample (every 0.05 m from 10 m, where the second derivative jumps), a fade's end, a
                // sinusoid's ends or a measured row
                let s = 12.3456 + 0.4567 * k as f64;
                let u = (s - 10.0) / 0.05;
                if (u - u.round()).abs() < 0.01 {
                    continue;
                }
                let [r, dr, ddr] = irr.rails_jet(s);
                let (p, m) = (irr.rails_jet(s + eps), irr.rails_jet(s - eps));
                assert_eq!(r, irr.rails(s));
                for c in 0..4 {
                    for (d, what) in [(1, "slope"), (2, "second derivative")] {
                        let got = parts([r, dr, ddr][d])[c];
                        let fd = (parts(p[d - 1])[c] - parts(m[d - 1])[c]) / (2.0 * eps);
                        assert!(
                            (got - fd).abs() < 1e-6 * (1.0 + fd.abs()) + 1e-8,
                            "{name} at {s} m: {what} {got:e}, differences {fd:e}"
                        );
                    }
                    largest = largest.max(parts(dr)[c].abs());
                    largest_2 = largest_2.max(parts(ddr)[c].abs());
                }
            }
            // the check saw slopes and second derivatives, not only zeros
            assert!(
                largest > 1e-5 && largest_2 > 1e-7,
                "{name}: largest {largest:e}, {largest_2:e}"
            );
        }
    }

    /// A measured file is read back through its rows with a continuous slope (no kink at a row), and linear data
    /// are reproduced exactly.
    #[test]
    fn measured_irregularity_is_smooth_through_its_rows() {
        let m = Measured::parse(
            "s_m,alignment_mm,crosslevel_mm,vertical_mm,gauge_mm\n0,0,0,0,0\n5,2,-1,0,0\n12,1,3,0,0\n20,-2,0,0,0\n",
            Path::new("m.csv"),
        )
        .unwrap();
        for (i, &si) in m.s.iter().enumerate() {
            assert_eq!(m.at(si), m.values[i], "through row {i}");
        }
        for &si in &m.s[1..m.s.len() - 1] {
            let (l, r) = (m.jet(si - 1e-9)[1], m.jet(si + 1e-9)[1]);
            for k in 0..4 {
                assert!(
                    (l[k] - r[k]).abs() < 1e-9,
                    "slope jumps at {si} m: {} {}",
                    l[k],
                    r[k]
                );
            }
        }
        // linear data (uneven rows): the line itself
        let lin = Measured::parse(
            "0,0,0,0,0\n3,3,0,0,0\n10,10,0,0,0\n11,11,0,0,0\n",
            Path::new("l.csv"),
        )
        .unwrap();
        for k in 0..110 {
            let s = 0.1 * k as f64;
            let j = lin.jet(s);
            assert!(
                (j[0][0] - 1e-3 * s).abs() < 1e-15
                    && (j[1][0] - 1e-3).abs() < 1e-15
                    && j[2][0].abs() < 1e-12
            );
        }
    }
}
