//! The tests seed 000 reports: whether two designs' mean learned pick-up times differ (Welch's t test,
//! two-sided) and whether their variances differ (the F test on the ratio of sample variances,
//! two-sided).

use statrs::distribution::{ContinuousCDF, FisherSnedecor, StudentsT};

/// The sample mean (NaN when empty).
pub fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// The unbiased sample variance (NaN with fewer than two values).
pub fn variance(xs: &[f64]) -> f64 {
    let m = mean(xs);
    xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (xs.len() as f64 - 1.0)
}

/// A two-sample test's statistic and two-sided p-value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestResult {
    /// t or F.
    pub statistic: f64,
    /// Degrees of freedom (Welch's for t; numerator's for F).
    pub df1: f64,
    /// Denominator's degrees of freedom for F; 0 for t.
    pub df2: f64,
    /// Two-sided p-value (NaN when undefined, e.g. both samples constant).
    pub p_value: f64,
}

impl TestResult {
    /// Whether the difference is significant at `confidence` (e.g. 0.99): `p < 1 - confidence`.
    pub fn significant(&self, confidence: f64) -> bool {
        self.p_value < 1.0 - confidence
    }

    /// `"significant"` or `"not significant"` at `confidence`, for a report's sentence.
    pub fn verdict(&self, confidence: f64) -> &'static str {
        if self.significant(confidence) {
            "significant"
        } else {
            "not significant"
        }
    }
}

/// Welch's two-sided t test of equal means.
pub fn welch_t(a: &[f64], b: &[f64]) -> TestResult {
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (va, vb) = (variance(a) / na, variance(b) / nb);
    let t = (mean(a) - mean(b)) / (va + vb).sqrt();
    let df = (va + vb).powi(2) / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    let p_value = match StudentsT::new(0.0, 1.0, df) {
        Ok(dist) if t.is_finite() => 2.0 * dist.cdf(-t.abs()),
        _ => f64::NAN,
    };
    TestResult {
        statistic: t,
        df1: df,
        df2: 0.0,
        p_value,
    }
}

/// The two-sided F test of equal variances, `F = var(a) / var(b)`.
pub fn f_test(a: &[f64], b: &[f64]) -> TestResult {
    let (d1, d2) = (a.len() as f64 - 1.0, b.len() as f64 - 1.0);
    let f = variance(a) / variance(b);
    let p_value = match FisherSnedecor::new(d1, d2) {
        Ok(dist) if f.is_finite() => {
            let lower = dist.cdf(f);
            (2.0 * lower.min(1.0 - lower)).min(1.0)
        }
        _ => f64::NAN,
    };
    TestResult {
        statistic: f,
        df1: d1,
        df2: d2,
        p_value,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_variance_by_hand() {
        let xs = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        assert_eq!(mean(&xs), 5.0);
        assert!((variance(&xs) - 32.0 / 7.0).abs() < 1e-12);
    }

    #[test]
    fn welch_and_f_against_reference_values() {
        // R: t.test(c(1,2,3,4,5), c(2,4,6,8,10)) gives t = -1.8974, df = 5.8824, p-value = 0.1075;
        // var.test(c(2,4,6,8,10), c(1,2,3,4,5)) gives F = 4, num df = 4, denom df = 4, p-value = 0.2080.
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [2.0, 4.0, 6.0, 8.0, 10.0];
        let t = welch_t(&a, &b);
        assert!((t.statistic + 1.897_366_6).abs() < 1e-6, "{t:?}");
        assert!((t.df1 - 5.882_352_9).abs() < 1e-6, "{t:?}");
        assert!((t.p_value - 0.1075).abs() < 1e-3, "{t:?}");
        let f = f_test(&b, &a);
        assert_eq!(f.statistic, 4.0);
        assert!((f.p_value - 0.2080).abs() < 1e-3, "{f:?}");
        assert!(!f.significant(0.98) && !t.significant(0.99));
    }
}
