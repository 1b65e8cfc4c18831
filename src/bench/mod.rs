//! `robobo-lab bench fsm|sim|agent`: one line per figure, `name value unit`, each a median of several runs.

use std::fmt;
use std::time::Instant;

pub mod agent;
pub mod fsm;
pub mod sim;

/// One measured figure, printed as `name value unit`.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// What was measured, e.g. `collect agent_steps_per_s` (a group and a name, separated by a space).
    pub name: String,
    /// The median over the runs.
    pub value: f64,
    /// The unit, e.g. `steps/s` or `ns/step`.
    pub unit: String,
}

impl Figure {
    /// A figure named `name`, of `value` in `unit`.
    pub fn new(name: impl Into<String>, value: f64, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            value,
            unit: unit.into(),
        }
    }
}

impl fmt::Display for Figure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Three significant digits at least, no exponent: a person reads these side by side.
        let value = if self.value.abs() >= 100.0 {
            format!("{:.0}", self.value)
        } else if self.value.abs() >= 1.0 {
            format!("{:.2}", self.value)
        } else {
            format!("{:.4}", self.value)
        };
        write!(f, "{} {} {}", self.name, value, self.unit)
    }
}

/// The median of `values` (the mean of the two middle values for an even count); NaN for none.
pub fn median(values: &[f64]) -> f64 {
    let mut sorted: Vec<f64> = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => sorted[n / 2],
        _ => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

/// Runs `measure` `runs` times and returns the median of what it returned.
pub fn median_of(runs: usize, mut measure: impl FnMut() -> f64) -> f64 {
    let values: Vec<f64> = (0..runs.max(1)).map(|_| measure()).collect();
    median(&values)
}

/// Seconds taken by `work`.
pub fn seconds(work: impl FnOnce()) -> f64 {
    let start = Instant::now();
    work();
    start.elapsed().as_secs_f64()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn figure_prints_name_value_unit() {
        assert_eq!(
            Figure::new("collect agent_steps_per_s", 12345.4, "steps/s").to_string(),
            "collect agent_steps_per_s 12345 steps/s"
        );
        assert_eq!(
            Figure::new("step", 42.123, "ns/step").to_string(),
            "step 42.12 ns/step"
        );
    }
}
