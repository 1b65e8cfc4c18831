//! Statistics over seeds: mean, interquartile mean, percentile bootstrap confidence intervals, quantiles
//! and moving averages. Pure functions on slices; empty input gives `None`, never a panic.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A two-sided confidence interval `[low, high]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceInterval {
    /// The lower bound.
    pub low: f64,
    /// The upper bound.
    pub high: f64,
}

impl ConfidenceInterval {
    /// Whether the two intervals share at least one point (touching bounds count as overlap).
    pub fn overlaps(&self, other: &ConfidenceInterval) -> bool {
        self.low <= other.high && other.low <= self.high
    }
}

/// The arithmetic mean, `None` for an empty slice.
pub fn mean(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    Some(values.iter().sum::<f64>() / values.len() as f64)
}

/// The interquartile mean (IQM) of Agarwal et al. 2021 ("Deep RL at the edge of the statistical
/// precipice", the rliable library): the mean of the middle 50% of the sorted values. Every value holds
/// a probability mass of `1/n`; the IQM is the mean over the mass between the 25th and 75th percentile,
/// so a value that straddles a quartile counts with the fraction of its mass inside. With `n` divisible
/// by 4 this is the mean of the middle `n/2` values (scipy's `trim_mean(x, 0.25)`); for small `n` it
/// uses every value that the quartiles touch instead of rounding the cut.
///
/// ```
/// use robobo_report::interquartile_mean;
/// assert_eq!(interquartile_mean(&[8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0]), Some(4.5)); // mean of 3, 4, 5, 6
/// // n = 5: weights 0.15, 0.2, 0.15 on the 2nd, 3rd and 4th values, so the outlier 100 is ignored.
/// assert_eq!(interquartile_mean(&[1.0, 2.0, 3.0, 4.0, 100.0]), Some(3.0));
/// ```
pub fn interquartile_mean(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    let weighted: f64 = sorted
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let (lo, hi) = (i as f64 / n, (i + 1) as f64 / n);
            let inside = (hi.min(0.75) - lo.max(0.25)).max(0.0);
            inside * x
        })
        .sum();
    Some(weighted / 0.5)
}

/// The `q`-quantile (`0 <= q <= 1`) of already sorted values by linear interpolation between the two
/// nearest ranks (numpy's default, `method="linear"`): rank `q * (n - 1)`.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let rank = q.clamp(0.0, 1.0) * last as f64;
    let below = rank.floor() as usize;
    let above = (below + 1).min(last);
    let frac = rank - below as f64;
    Some(sorted[below] + frac * (sorted[above] - sorted[below]))
}

/// The median, `None` for an empty slice.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    quantile_sorted(&sorted, 0.5)
}

/// A percentile bootstrap confidence interval for the mean of `values`: draws `resamples` samples of
/// `values.len()` values with replacement, takes each sample's mean, and returns the `(1 - confidence)
/// / 2` and `(1 + confidence) / 2` quantiles of those means. The resampling is driven by a ChaCha8
/// stream seeded with `seed`, so the interval is a pure function of `(values, confidence, resamples,
/// seed)` on every platform. `None` when `values` is empty, `resamples` is zero or `confidence` is not
/// strictly between 0 and 1.
///
/// ```
/// use robobo_report::bootstrap_mean_ci;
/// let ci = bootstrap_mean_ci(&[0.0, 0.0, 0.0, 1.0], 0.95, 10_000, 7).unwrap();
/// // A resample's mean is k/4 with k ~ Binomial(4, 1/4): P(k = 0) = 0.32 > 2.5%, P(k = 4) = 0.4% < 2.5%.
/// assert_eq!((ci.low, ci.high), (0.0, 0.75));
/// ```
pub fn bootstrap_mean_ci(
    values: &[f64],
    confidence: f64,
    resamples: usize,
    seed: u64,
) -> Option<ConfidenceInterval> {
    let n = values.len();
    if n == 0 || resamples == 0 || !(confidence > 0.0 && confidence < 1.0) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| {
            let sum: f64 = (0..n).map(|_| values[uniform_index(&mut rng, n)]).sum();
            sum / n as f64
        })
        .collect();
    percentile_interval(&mut means, confidence)
}

/// The percentile interval of bootstrap statistics: their `(1 - confidence) / 2` and `(1 + confidence) / 2`
/// quantiles (sorts `statistics`). `None` for none.
fn percentile_interval(statistics: &mut [f64], confidence: f64) -> Option<ConfidenceInterval> {
    statistics.sort_by(f64::total_cmp);
    let alpha = 1.0 - confidence;
    Some(ConfidenceInterval {
        low: quantile_sorted(statistics, alpha / 2.0)?,
        high: quantile_sorted(statistics, 1.0 - alpha / 2.0)?,
    })
}

/// The probability of improvement `P(X > Y)` of Agarwal et al. 2021 (rliable's
/// `probability_of_improvement` on one task): over every pair `(x, y)` of a run of X and a run of Y, the
/// fraction with `x > y`, a tie counting one half: the Mann-Whitney U statistic divided by `n m`. 0.5 means
/// neither tends to score higher. `None` when either side is empty.
///
/// ```
/// use robobo_report::probability_of_improvement;
/// // (3 > 2) twice, (2 = 2) twice at one half, (1 > 2) never: 3 of 6 pairs.
/// assert_eq!(probability_of_improvement(&[1.0, 2.0, 3.0], &[2.0, 2.0]), Some(0.5));
/// assert_eq!(probability_of_improvement(&[3.0, 4.0], &[1.0, 2.0]), Some(1.0));
/// ```
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let wins: f64 = (x.iter())
        .map(|a| {
            (y.iter())
                .map(|b| match a.total_cmp(b) {
                    std::cmp::Ordering::Greater => 1.0,
                    std::cmp::Ordering::Equal => 0.5,
                    std::cmp::Ordering::Less => 0.0,
                })
                .sum::<f64>()
        })
        .sum();
    Some(wins / (x.len() * y.len()) as f64)
}

/// The percentile bootstrap `confidence` interval of [`probability_of_improvement`]`(x, y)` by the
/// stratified bootstrap (rliable's): each resample draws `x`'s runs from `x` and `y`'s from `y`, with
/// replacement, never mixing the two. `None` for empty input, no resamples or a confidence outside (0, 1).
pub fn bootstrap_poi_ci(
    x: &[f64],
    y: &[f64],
    confidence: f64,
    resamples: usize,
    seed: u64,
) -> Option<ConfidenceInterval> {
    if x.is_empty() || y.is_empty() || resamples == 0 || !(confidence > 0.0 && confidence < 1.0) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut xs, mut ys) = (vec![0.0; x.len()], vec![0.0; y.len()]);
    let mut values: Vec<f64> = (0..resamples)
        .map(|_| {
            xs.iter_mut()
                .for_each(|v| *v = x[uniform_index(&mut rng, x.len())]);
            ys.iter_mut()
                .for_each(|v| *v = y[uniform_index(&mut rng, y.len())]);
            probability_of_improvement(&xs, &ys).unwrap_or(0.5)
        })
        .collect();
    percentile_interval(&mut values, confidence)
}

/// The fraction of `scores` strictly above `tau`: one point of a performance profile (Agarwal et al.
/// 2021, the run-score distribution), `None` for no scores.
pub fn fraction_above(scores: &[f64], tau: f64) -> Option<f64> {
    if scores.is_empty() {
        return None;
    }
    Some(scores.iter().filter(|&&s| s > tau).count() as f64 / scores.len() as f64)
}

/// A uniform index in `0..n` by Lemire's multiply-shift: one `u64` per draw, no rejection, so the
/// stream is simple to reproduce. The bias, at most `n / 2^64`, is far below anything measurable here.
fn uniform_index(rng: &mut ChaCha8Rng, n: usize) -> usize {
    ((u128::from(rng.next_u64()) * n as u128) >> 64) as usize
}

/// The trailing moving average: element `i` is the mean of `values[i + 1 - window ..= i]`, or of all
/// values so far while fewer than `window` exist. Same length as `values`; a window of 0 counts as 1.
pub(crate) fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    let mut sum = 0.0;
    values
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            sum += x;
            if i >= window {
                sum -= values[i - window];
            }
            sum / (i + 1).min(window) as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn iqm_of_one_to_eight_is_the_mean_of_three_to_six() {
        let v: Vec<f64> = (1..=8).map(f64::from).collect();
        assert!(close(interquartile_mean(&v).unwrap(), 4.5));
    }

    #[test]
    fn iqm_uses_fractional_weights_for_small_n() {
        // n = 1 and 2: the middle half of the mass is the value itself, the mean.
        assert_eq!(interquartile_mean(&[3.0]), Some(3.0));
        assert!(close(interquartile_mean(&[1.0, 4.0]).unwrap(), 2.5));
        // n = 3: masses 1/12, 1/3, 1/12 of 1/2 -> x1/6 + 2 x2/3 + x3/6 = 1/6 + 8/6 + 4/6 = 13/6.
        assert!(close(interquartile_mean(&[4.0, 1.0, 2.0]).unwrap(), 13.0 / 6.0));
        // n = 5: 0.15, 0.2, 0.15 on x2, x3, x4: (0.3 + 0.6 + 0.6) / 0.5 = 3.0, the outlier has no weight.
        assert!(close(
            interquartile_mean(&[100.0, 4.0, 3.0, 2.0, 1.0]).unwrap(),
            3.0
        ));
        // n = 6: x2 and x5 count half (1/12 of mass each), x3 and x4 fully (1/6 each):
        // (2/12 + 3/6 + 4/6 + 5/12) / 0.5 = (2 + 6 + 8 + 5) / 6 = 3.5.
        assert!(close(
            interquartile_mean(&[1.0, 2.0, 3.0, 4.0, 5.0, 60.0]).unwrap(),
            3.5
        ));
        assert_eq!(interquartile_mean(&[]), None);
    }

    #[test]
    fn quantiles_interpolate_linearly_between_ranks() {
        let s = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&s, 0.5), Some(2.5));
        assert_eq!(quantile_sorted(&s, 0.25), Some(1.75));
        assert_eq!(quantile_sorted(&s, 0.0), Some(1.0));
        assert_eq!(quantile_sorted(&s, 1.0), Some(4.0));
        assert_eq!(quantile_sorted(&[], 0.5), None);
        assert_eq!(median(&[5.0, 1.0, 3.0]), Some(3.0));
    }

    #[test]
    fn bootstrap_ci_of_two_values_spans_both() {
        // Resample means of [0, 1] are 0, 0.5, 1 with probability 1/4, 1/2, 1/4: both 2.5% tails sit in
        // the outer atoms.
        let ci = bootstrap_mean_ci(&[0.0, 1.0], 0.95, 10_000, 1).unwrap();
        assert_eq!((ci.low, ci.high), (0.0, 1.0));
        // A 40% interval leaves 30% in each tail: both quantiles fall inside the middle atom (25%..75%).
        let ci = bootstrap_mean_ci(&[0.0, 1.0], 0.4, 10_000, 1).unwrap();
        assert_eq!((ci.low, ci.high), (0.5, 0.5));
    }

    #[test]
    fn bootstrap_ci_of_a_skewed_sample_matches_the_binomial_tails() {
        // k ~ Bin(4, 1/4) ones in a resample of [0, 0, 0, 1]: P(k=0) = 81/256, P(k<=2) = 243/256 = 0.949,
        // P(k<=3) = 255/256 = 0.996. So the 2.5% quantile is 0/4 and the 97.5% quantile is 3/4.
        let ci = bootstrap_mean_ci(&[0.0, 0.0, 0.0, 1.0], 0.95, 10_000, 42).unwrap();
        assert_eq!((ci.low, ci.high), (0.0, 0.75));
    }

    #[test]
    fn bootstrap_ci_is_a_function_of_its_seed() {
        let v = [3.1, 0.4, 2.7, 5.9, 1.3, 4.4, 0.8, 2.2, 3.6, 1.9];
        let a = bootstrap_mean_ci(&v, 0.95, 2_000, 9).unwrap();
        let b = bootstrap_mean_ci(&v, 0.95, 2_000, 9).unwrap();
        assert_eq!(
            (a.low.to_bits(), a.high.to_bits()),
            (b.low.to_bits(), b.high.to_bits())
        );
        let c = bootstrap_mean_ci(&v, 0.95, 2_000, 10).unwrap();
        assert_ne!((a.low, a.high), (c.low, c.high));
        let m = mean(&v).unwrap();
        assert!(a.low < m && m < a.high, "{a:?} should contain the mean {m}");
    }

    #[test]
    fn bootstrap_ci_of_constant_or_single_values_is_a_point() {
        let ci = bootstrap_mean_ci(&[2.5], 0.95, 100, 0).unwrap();
        assert_eq!((ci.low, ci.high), (2.5, 2.5));
        let ci = bootstrap_mean_ci(&[7.0; 5], 0.95, 100, 0).unwrap();
        assert_eq!((ci.low, ci.high), (7.0, 7.0));
    }

    #[test]
    fn bootstrap_rejects_empty_input_and_bad_levels() {
        assert_eq!(bootstrap_mean_ci(&[], 0.95, 100, 0), None);
        assert_eq!(bootstrap_mean_ci(&[1.0], 0.95, 0, 0), None);
        assert_eq!(bootstrap_mean_ci(&[1.0], 1.0, 100, 0), None);
        assert_eq!(bootstrap_mean_ci(&[1.0], f64::NAN, 100, 0), None);
    }

    #[test]
    fn intervals_overlap_when_they_share_a_point() {
        let a = ConfidenceInterval { low: 0.0, high: 1.0 };
        assert!(a.overlaps(&ConfidenceInterval { low: 1.0, high: 2.0 }));
        assert!(a.overlaps(&ConfidenceInterval { low: 0.2, high: 0.3 }));
        assert!(!a.overlaps(&ConfidenceInterval { low: 1.01, high: 2.0 }));
        assert!(!a.overlaps(&ConfidenceInterval {
            low: -2.0,
            high: -0.5
        }));
    }

    #[test]
    fn moving_average_is_trailing_and_keeps_the_length() {
        assert_eq!(moving_average(&[1.0, 2.0, 3.0, 4.0], 2), vec![1.0, 1.5, 2.5, 3.5]);
        assert_eq!(moving_average(&[3.0, 6.0, 9.0, 0.0], 3), vec![3.0, 4.5, 6.0, 5.0]);
        assert_eq!(moving_average(&[1.0, 2.0], 1), vec![1.0, 2.0]);
        assert_eq!(moving_average(&[1.0, 2.0], 0), vec![1.0, 2.0]);
        assert!(moving_average(&[], 5).is_empty());
    }

    /// The Mann-Whitney U by ranks (midranks for ties): `U = R_x - n (n + 1) / 2`, the reference formula
    /// the pairwise count must equal.
    fn u_by_ranks(x: &[f64], y: &[f64]) -> f64 {
        let mut all: Vec<(f64, bool)> = x
            .iter()
            .map(|&v| (v, true))
            .chain(y.iter().map(|&v| (v, false)))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut rank_sum = 0.0;
        let mut i = 0;
        while i < all.len() {
            let j = i + all[i..].iter().take_while(|v| v.0 == all[i].0).count();
            let midrank = (i + 1 + j) as f64 / 2.0;
            rank_sum += midrank * all[i..j].iter().filter(|v| v.1).count() as f64;
            i = j;
        }
        let n = x.len() as f64;
        rank_sum - n * (n + 1.0) / 2.0
    }

    #[test]
    fn probability_of_improvement_is_the_normalised_mann_whitney_u() {
        assert_eq!(
            probability_of_improvement(&[1.0, 2.0, 3.0], &[2.0, 2.0]),
            Some(0.5)
        );
        assert_eq!(probability_of_improvement(&[0.0], &[1.0]), Some(0.0));
        assert_eq!(probability_of_improvement(&[5.0, 5.0], &[5.0]), Some(0.5));
        // x = [1, 4, 6], y = [2, 3, 5, 7]: wins 0 + 2 + 3 = 5 of 12.
        assert_eq!(
            probability_of_improvement(&[1.0, 4.0, 6.0], &[2.0, 3.0, 5.0, 7.0]),
            Some(5.0 / 12.0)
        );
        assert_eq!(probability_of_improvement(&[], &[1.0]), None);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..50 {
            let (n, m) = (1 + uniform_index(&mut rng, 9), 1 + uniform_index(&mut rng, 9));
            // Small integers, so that ties happen.
            let x: Vec<f64> = (0..n).map(|_| uniform_index(&mut rng, 5) as f64).collect();
            let y: Vec<f64> = (0..m).map(|_| uniform_index(&mut rng, 5) as f64).collect();
            let poi = probability_of_improvement(&x, &y).unwrap();
            assert!(
                (poi - u_by_ranks(&x, &y) / (n * m) as f64).abs() < 1e-12,
                "{x:?} {y:?}"
            );
            let reverse = probability_of_improvement(&y, &x).unwrap();
            assert!((poi + reverse - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn the_stratified_bootstrap_of_the_probability_of_improvement() {
        // Every x above every y: every resample says 1.
        let ci = bootstrap_poi_ci(&[5.0, 6.0, 7.0], &[1.0, 2.0], 0.95, 2000, 1).unwrap();
        assert_eq!((ci.low, ci.high), (1.0, 1.0));
        // x = [0, 1] against y = [0.5]: a resample of x is {0, 0} (P 1/4, PoI 0), mixed (1/2, PoI 0.5) or
        // {1, 1} (1/4, PoI 1), so the 2.5% and 97.5% quantiles are 0 and 1, and the 30% quantile 0.5.
        let ci = bootstrap_poi_ci(&[0.0, 1.0], &[0.5], 0.95, 4000, 2).unwrap();
        assert_eq!((ci.low, ci.high), (0.0, 1.0));
        let narrow = bootstrap_poi_ci(&[0.0, 1.0], &[0.5], 0.4, 4000, 2).unwrap();
        assert_eq!((narrow.low, narrow.high), (0.5, 0.5));
        // The same values on both sides: 0.5 is inside.
        let same = [1.0, 2.0, 3.0, 4.0, 5.0];
        let ci = bootstrap_poi_ci(&same, &same, 0.95, 2000, 3).unwrap();
        assert!(ci.low < 0.5 && ci.high > 0.5, "{ci:?}");
        assert_eq!(bootstrap_poi_ci(&same, &same, 0.95, 2000, 3), Some(ci), "seeded");
        assert_eq!(bootstrap_poi_ci(&[], &same, 0.95, 10, 3), None);
        assert_eq!(bootstrap_poi_ci(&same, &same, 1.0, 10, 3), None);
    }

    #[test]
    fn a_performance_profile_point_is_the_fraction_strictly_above() {
        let scores = [0.0, 1.0, 1.0, 3.0];
        assert_eq!(fraction_above(&scores, -1.0), Some(1.0));
        assert_eq!(fraction_above(&scores, 0.0), Some(0.75));
        assert_eq!(fraction_above(&scores, 1.0), Some(0.25));
        assert_eq!(fraction_above(&scores, 3.0), Some(0.0));
        assert_eq!(fraction_above(&[], 0.0), None);
    }
}
