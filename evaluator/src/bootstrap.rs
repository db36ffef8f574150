//! Bootstrap confidence intervals of a mean over instances: resample the instances with
//! replacement, take the mean of each resample, report the 2.5 % and 97.5 % percentiles of those
//! means. A paired difference is the same on the per-instance differences. Seeded and
//! dependency-free (SplitMix64), so the same scores give the same intervals everywhere.
use serde::{Deserialize, Serialize};

/// How intervals are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Bootstrap {
    /// Resamples per interval.
    pub resamples: usize,
    /// Seed; each interval mixes in its own label so that intervals are independent.
    pub seed: u64,
}

impl Default for Bootstrap {
    fn default() -> Bootstrap {
        Bootstrap {
            resamples: 1000,
            seed: 0,
        }
    }
}

/// A mean over `n` instances with its 95 % percentile interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Instances averaged.
    pub n: usize,
    /// The mean.
    pub mean: f64,
    /// Lower end of the 95 % interval.
    pub lo: f64,
    /// Upper end of the 95 % interval.
    pub hi: f64,
}

/// SplitMix64: tiny, fast and good enough to draw resample indices.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in 0..n (multiply-shift; the bias is below 2^-32 for any n that fits memory).
    fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next()) * n as u128) >> 64) as usize
    }
}

/// FNV-1a of a label: the per-interval stream mixed into the seed.
fn stream(label: &str) -> u64 {
    label.bytes().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3)
    })
}

/// The `q`-quantile of sorted values, linear between neighbours.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos - pos.floor());
    match sorted.get(i + 1) {
        Some(&next) => sorted[i] + frac * (next - sorted[i]),
        None => sorted[i],
    }
}

/// The mean of `values` with its bootstrap interval; None when there are no values. `label`
/// names the interval (row, metric, group) and seeds its own stream.
pub fn mean_ci(values: &[f64], b: &Bootstrap, label: &str) -> Option<Estimate> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if b.resamples == 0 {
        return Some(Estimate {
            n,
            mean,
            lo: mean,
            hi: mean,
        });
    }
    let mut rng = SplitMix(b.seed ^ stream(label));
    let mut means: Vec<f64> = (0..b.resamples)
        .map(|_| (0..n).map(|_| values[rng.below(n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    Some(Estimate {
        n,
        mean,
        lo: quantile(&means, 0.025),
        hi: quantile(&means, 0.975),
    })
}

/// The mean difference `a − b` over paired values with its bootstrap interval (instances are
/// resampled as pairs, so what the two rows share cancels).
pub fn paired_ci(pairs: &[(f64, f64)], b: &Bootstrap, label: &str) -> Option<Estimate> {
    let d: Vec<f64> = pairs.iter().map(|(x, y)| x - y).collect();
    mean_ci(&d, b, label)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize, seed: u64) -> Vec<f64> {
        let mut r = SplitMix(seed);
        (0..n).map(|_| (r.next() % 1000) as f64 / 1000.0).collect()
    }

    #[test]
    fn interval_covers_the_mean_and_narrows_with_more_instances() {
        let b = Bootstrap::default();
        let small = mean_ci(&values(20, 1), &b, "x").unwrap();
        let large = mean_ci(&values(2000, 1), &b, "x").unwrap();
        for e in [small, large] {
            assert!(e.lo <= e.mean && e.mean <= e.hi, "{e:?}");
            assert!(e.lo >= 0.0 && e.hi <= 1.0, "{e:?}");
        }
        assert_eq!((small.n, large.n), (20, 2000));
        // Width shrinks like 1/√n: 100× the instances, about a tenth of the width.
        let (ws, wl) = (small.hi - small.lo, large.hi - large.lo);
        assert!(wl < ws / 4.0, "{ws} vs {wl}");
        // Uniform on [0, 1): σ ≈ 0.289, so the 95 % width at n = 2000 is ≈ 0.025.
        assert!((0.015..0.035).contains(&wl), "{wl}");
    }

    #[test]
    fn seeded_deterministic_and_degenerate_cases() {
        let b = Bootstrap::default();
        let v = values(50, 7);
        assert_eq!(mean_ci(&v, &b, "a"), mean_ci(&v, &b, "a"));
        assert_ne!(mean_ci(&v, &b, "a"), mean_ci(&v, &b, "b"));
        assert_eq!(mean_ci(&[], &b, "a"), None);
        let one = mean_ci(&[0.25], &b, "a").unwrap();
        assert_eq!((one.mean, one.lo, one.hi), (0.25, 0.25, 0.25));
        let constant = mean_ci(&[1.0; 9], &b, "a").unwrap();
        assert_eq!((constant.lo, constant.hi), (1.0, 1.0));
        let none = Bootstrap {
            resamples: 0,
            seed: 0,
        };
        let e = mean_ci(&[0.0, 1.0], &none, "a").unwrap();
        assert_eq!((e.mean, e.lo, e.hi), (0.5, 0.5, 0.5));
    }

    #[test]
    fn paired_difference_cancels_what_rows_share() {
        let b = Bootstrap::default();
        // Instances vary a lot, but row a is always 0.1 above row b: the paired interval is
        // exactly 0.1 while an unpaired comparison would be wide.
        let base = values(200, 3);
        let pairs: Vec<(f64, f64)> = base.iter().map(|&x| (x + 0.1, x)).collect();
        let d = paired_ci(&pairs, &b, "d").unwrap();
        assert!((d.mean - 0.1).abs() < 1e-12);
        assert!((d.hi - d.lo).abs() < 1e-9, "{d:?}");
        // A noisy difference: interval covers the mean and excludes 0 when the shift is clear.
        let noise = values(200, 4);
        let pairs: Vec<(f64, f64)> = base
            .iter()
            .zip(&noise)
            .map(|(&x, &e)| (x + 0.2 + 0.1 * (e - 0.5), x))
            .collect();
        let d = paired_ci(&pairs, &b, "d").unwrap();
        assert!(d.lo <= d.mean && d.mean <= d.hi && d.lo > 0.0, "{d:?}");
        assert_eq!(d.n, 200);
    }

    #[test]
    fn quantile_interpolates() {
        let s = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&s, 0.0), 0.0);
        assert_eq!(quantile(&s, 1.0), 4.0);
        assert!((quantile(&s, 0.375) - 1.5).abs() < 1e-12);
    }
}
