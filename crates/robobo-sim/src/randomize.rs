//! Domain randomization: a task's `randomize` ranges, the deviations each episode draws from them, and
//! how those deviations change the robot's readings and motion. Off unless a task sets `randomize`; then
//! each episode's deviations come from its own stream of the episode's seed (and the per-step noise from
//! another), so the same seed gives the same robot, the same readings and the same motion.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A closed range `(min, max)` a value is drawn from uniformly each episode; `(x, x)` fixes it.
pub type Range = (f64, f64);

/// How each episode's robot and world deviate from the nominal ones (a task file's `randomize`, see
/// FORMAT.md). Every field is optional in a file; the defaults change nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Randomization {
    /// Each IR sensor's gain, drawn per sensor: its reading is multiplied by it.
    pub ir_gain: Range,
    /// Each IR sensor's offset (reading units), drawn per sensor and added after the gain.
    pub ir_offset: Range,
    /// The standard deviation of Gaussian noise added to every reading at every step (reading units).
    pub ir_noise: f64,
    /// The standard deviation of Gaussian noise on every reading's factor `1 + std * N(0, 1)`.
    pub ir_noise_relative: f64,
    /// The probability that one sensor (drawn uniformly) is dead for the episode: it reads its first
    /// reading of the episode throughout, as a stuck hardware sensor reads a constant.
    pub dead_sensor: f64,
    /// The probability, per sensor and step, that a reading is dropped: the sensor repeats its previous
    /// reading (the robot's readings update only when a new message arrives).
    pub ir_dropout: f64,
    /// A different IR response: the simulated reading mapped through this piecewise-linear table of
    /// `(simulated, reading)` points (increasing in both; extended flat beyond its ends), before the gain.
    pub ir_curve: Option<Vec<(f64, f64)>>,
    /// The right motor's speed relative to the left's: the left wheel turns at `1 / sqrt(r)` and the right
    /// at `sqrt(r)` of its command.
    pub motor_ratio: Range,
    /// How many control steps an action waits before it drives the wheels (a whole number; the robot holds
    /// still for the first ones of an episode). The observation's wheel commands are the commanded ones.
    pub latency: (u32, u32),
    /// The fraction of both wheels' commanded speed lost to slip.
    pub wheel_slip: Range,
    /// A factor on the block's friction.
    pub friction: Range,
    /// A factor on the block's mass.
    pub mass: Range,
    /// The amplitude of a colour shift drawn per channel (-j..j, in 0..255 units) and added to every pixel.
    pub colour_jitter: f64,
    /// A factor on every pixel's colour (the light's brightness).
    pub brightness: Range,
}

impl Default for Randomization {
    fn default() -> Self {
        Randomization {
            ir_gain: (1.0, 1.0),
            ir_offset: (0.0, 0.0),
            ir_noise: 0.0,
            ir_noise_relative: 0.0,
            dead_sensor: 0.0,
            ir_dropout: 0.0,
            ir_curve: None,
            motor_ratio: (1.0, 1.0),
            latency: (0, 0),
            wheel_slip: (0.0, 0.0),
            friction: (1.0, 1.0),
            mass: (1.0, 1.0),
            colour_jitter: 0.0,
            brightness: (1.0, 1.0),
        }
    }
}

/// The most control steps of latency a task may ask for.
pub const MAX_LATENCY: u32 = 10;

impl Randomization {
    /// Checks every range and value against its bounds (FORMAT.md); `bad(field, message)` makes the error,
    /// `field` named relative to `randomize` (e.g. `ir_gain`). A task's own are checked with the task; a
    /// grid preset checks the one it gives every task with this.
    ///
    /// # Errors
    /// The first field out of bounds, or a range with its minimum above its maximum.
    pub fn check<E>(&self, bad: &dyn Fn(&str, String) -> E) -> Result<(), E> {
        let range = |field: &str, (lo, hi): Range, min: f64, max: f64| {
            if !(lo.is_finite() && hi.is_finite()) || lo > hi || lo < min || hi > max {
                Err(bad(
                    field,
                    format!(
                        "must be a range (min, max) with {min} <= min <= max <= {max} (got ({lo}, {hi}))"
                    ),
                ))
            } else {
                Ok(())
            }
        };
        let value = |field: &str, x: f64, max: f64| range(field, (x, x), 0.0, max);
        range("ir_gain", self.ir_gain, 0.01, 100.0)?;
        range("ir_offset", self.ir_offset, -1000.0, 1000.0)?;
        value("ir_noise", self.ir_noise, 1000.0)?;
        value("ir_noise_relative", self.ir_noise_relative, 1.0)?;
        value("dead_sensor", self.dead_sensor, 1.0)?;
        value("ir_dropout", self.ir_dropout, 1.0)?;
        if let Some(curve) = &self.ir_curve {
            let finite = curve
                .iter()
                .all(|(s, r)| s.is_finite() && r.is_finite() && *s >= 0.0 && *r >= 0.0);
            let increasing = curve.windows(2).all(|w| w[1].0 > w[0].0 && w[1].1 >= w[0].1);
            if curve.len() < 2 || curve.len() > 256 || !finite || !increasing {
                return Err(bad(
                    "ir_curve",
                    "must list 2..=256 points (simulated, reading), finite and non-negative, the simulated \
                     values strictly increasing and the readings not decreasing"
                        .into(),
                ));
            }
        }
        range("motor_ratio", self.motor_ratio, 0.1, 10.0)?;
        let (lo, hi) = self.latency;
        if lo > hi || hi > MAX_LATENCY {
            return Err(bad(
                "latency",
                format!(
                    "must be a range (min, max) of control steps with min <= max <= {MAX_LATENCY} (got ({lo}, {hi}))"
                ),
            ));
        }
        range("wheel_slip", self.wheel_slip, 0.0, 0.9)?;
        range("friction", self.friction, 0.01, 100.0)?;
        range("mass", self.mass, 0.01, 100.0)?;
        value("colour_jitter", self.colour_jitter, 255.0)?;
        range("brightness", self.brightness, 0.01, 4.0)
    }

    /// The deviations of the episode of `seed` (its own stream: the layout, start and IR noise streams
    /// are untouched).
    pub fn draw(&self, seed: u64) -> Deviations {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(3);
        let mut uniform = |(lo, hi): Range| if lo == hi { lo } else { rng.random_range(lo..=hi) };
        let ir_gain = std::array::from_fn(|_| uniform(self.ir_gain));
        let ir_offset = std::array::from_fn(|_| uniform(self.ir_offset));
        let motor_ratio = uniform(self.motor_ratio);
        let wheel_slip = uniform(self.wheel_slip);
        let friction = uniform(self.friction);
        let mass = uniform(self.mass);
        let brightness = uniform(self.brightness);
        let j = self.colour_jitter;
        let colour_shift = std::array::from_fn(|_| uniform((-j, j)));
        let dead = (self.dead_sensor > 0.0 && rng.random::<f64>() < self.dead_sensor)
            .then(|| rng.random_range(0..8));
        let (lo, hi) = self.latency;
        let latency = if lo == hi { lo } else { rng.random_range(lo..=hi) };
        Deviations {
            ir_gain,
            ir_offset,
            dead_sensor: dead,
            motor_gains: (1.0 / motor_ratio.sqrt(), motor_ratio.sqrt()),
            wheel_slip,
            latency,
            friction,
            mass,
            colour_shift,
            brightness,
        }
    }
}

/// One episode's robot and world, drawn from a [`Randomization`] ([`crate::Env::deviations`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Deviations {
    /// Per IR sensor (Robobo's order), the gain.
    pub ir_gain: [f64; 8],
    /// Per IR sensor, the offset.
    pub ir_offset: [f64; 8],
    /// The dead sensor, if any.
    pub dead_sensor: Option<usize>,
    /// The factors on the left and the right wheel's speed.
    pub motor_gains: (f64, f64),
    /// The fraction of speed lost to slip.
    pub wheel_slip: f64,
    /// Control steps of latency.
    pub latency: u32,
    /// The factor on the block's friction.
    pub friction: f64,
    /// The factor on the block's mass.
    pub mass: f64,
    /// The colour shift per channel (red, green, blue).
    pub colour_shift: [f64; 3],
    /// The factor on every pixel's colour.
    pub brightness: f64,
}

impl Deviations {
    /// The wheel speeds the motors give for commands `left`, `right`.
    pub fn wheels(&self, left: f64, right: f64) -> (f64, f64) {
        let keep = 1.0 - self.wheel_slip;
        (
            left * self.motor_gains.0 * keep,
            right * self.motor_gains.1 * keep,
        )
    }

    /// Whether the camera's colours change (then its features are counted from the changed image).
    pub fn changes_colours(&self) -> bool {
        self.brightness != 1.0 || self.colour_shift.iter().any(|&c| c != 0.0)
    }

    /// A pixel's colour as this episode's camera shows it.
    pub fn colour(&self, rgb: [u8; 3]) -> [u8; 3] {
        std::array::from_fn(|c| {
            (f64::from(rgb[c]) * self.brightness + self.colour_shift[c])
                .round()
                .clamp(0.0, 255.0) as u8
        })
    }
}

/// `x` mapped through the piecewise-linear `curve` (flat beyond its ends).
pub(crate) fn through_curve(curve: &[(f64, f64)], x: f64) -> f64 {
    match curve {
        [] => x,
        [(s0, r0), ..] if x <= *s0 => *r0,
        [.., (sn, rn)] if x >= *sn => *rn,
        _ => {
            let k = curve.partition_point(|(s, _)| *s <= x).max(1);
            let ((s0, r0), (s1, r1)) = (curve[k - 1], curve[k]);
            r0 + (r1 - r0) * (x - s0) / (s1 - s0)
        }
    }
}

/// The per-step part of the IR randomization: noise and dropouts from the episode's step stream, the
/// dead sensor's frozen reading.
#[derive(Debug, Clone)]
pub(crate) struct IrDeviation {
    steps: ChaCha8Rng,
    previous: Option<[f64; 8]>,
}

impl IrDeviation {
    pub(crate) fn new(seed: u64) -> Self {
        let mut steps = ChaCha8Rng::seed_from_u64(seed);
        steps.set_stream(4);
        IrDeviation {
            steps,
            previous: None,
        }
    }

    /// Turns the nominal readings into this episode's robot's.
    pub(crate) fn apply(&mut self, spec: &Randomization, d: &Deviations, readings: &mut [f64; 8]) {
        for (i, r) in readings.iter_mut().enumerate() {
            let mut x = spec.ir_curve.as_deref().map_or(*r, |c| through_curve(c, *r));
            x = x * d.ir_gain[i] + d.ir_offset[i];
            if spec.ir_noise_relative > 0.0 {
                x *= (1.0 + spec.ir_noise_relative * gauss(&mut self.steps)).max(0.0);
            }
            if spec.ir_noise > 0.0 {
                x += spec.ir_noise * gauss(&mut self.steps);
            }
            *r = x.max(0.0);
        }
        if let Some(previous) = &self.previous {
            for (i, r) in readings.iter_mut().enumerate() {
                let dropped = spec.ir_dropout > 0.0 && self.steps.random::<f64>() < spec.ir_dropout;
                if dropped || d.dead_sensor == Some(i) {
                    *r = previous[i];
                }
            }
        }
        self.previous = Some(*readings);
    }
}

/// A standard normal draw (Box-Muller).
fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curve_interpolates_and_is_flat_beyond_its_ends() {
        let curve = [(1.0, 10.0), (3.0, 30.0), (5.0, 30.0)];
        assert_eq!(through_curve(&curve, 0.0), 10.0);
        assert_eq!(through_curve(&curve, 2.0), 20.0);
        assert_eq!(through_curve(&curve, 3.0), 30.0);
        assert_eq!(through_curve(&curve, 4.0), 30.0);
        assert_eq!(through_curve(&curve, 9.0), 30.0);
    }

    #[test]
    fn draws_lie_in_their_ranges_and_repeat_for_a_seed() {
        let spec = Randomization {
            ir_gain: (0.5, 2.0),
            ir_offset: (0.0, 5.0),
            dead_sensor: 0.5,
            motor_ratio: (0.8, 1.25),
            latency: (0, 2),
            wheel_slip: (0.0, 0.2),
            friction: (0.5, 1.5),
            mass: (0.5, 2.0),
            colour_jitter: 20.0,
            brightness: (0.7, 1.3),
            ..Randomization::default()
        };
        let (mut dead, mut latencies) = (0, [0; 3]);
        for seed in 0..400 {
            let d = spec.draw(seed);
            assert_eq!(d, spec.draw(seed));
            assert!(d.ir_gain.iter().all(|g| (0.5..=2.0).contains(g)));
            assert!(d.ir_offset.iter().all(|o| (0.0..=5.0).contains(o)));
            let ratio = d.motor_gains.1 / d.motor_gains.0;
            assert!((0.8 - 1e-12..=1.25 + 1e-12).contains(&ratio), "{ratio}");
            assert!((0.0..=0.2).contains(&d.wheel_slip) && (0.5..=1.5).contains(&d.friction));
            assert!((0.5..=2.0).contains(&d.mass) && (0.7..=1.3).contains(&d.brightness));
            assert!(d.colour_shift.iter().all(|c| c.abs() <= 20.0));
            dead += usize::from(d.dead_sensor.is_some());
            latencies[d.latency as usize] += 1;
        }
        // A dead sensor in about half the episodes, every latency drawn.
        assert!((150..250).contains(&dead), "{dead}");
        assert!(latencies.iter().all(|&n| n > 80), "{latencies:?}");
    }

    #[test]
    fn bad_ranges_are_refused_by_field() {
        let check = |spec: Randomization| {
            spec.check(&|field, message| format!("{field}: {message}"))
                .unwrap_err()
        };
        let spec = Randomization {
            ir_gain: (2.0, 0.5),
            ..Randomization::default()
        };
        assert_eq!(
            check(spec),
            "ir_gain: must be a range (min, max) with 0.01 <= min <= max <= 100 (got (2, 0.5))"
        );
        let spec = Randomization {
            ir_noise: -1.0,
            ..Randomization::default()
        };
        assert!(check(spec).starts_with("ir_noise: must be a range"));
        let spec = Randomization {
            latency: (0, 11),
            ..Randomization::default()
        };
        assert!(check(spec).starts_with("latency: must be a range (min, max) of control steps"));
        let spec = Randomization {
            ir_curve: Some(vec![(1.0, 2.0), (1.0, 3.0)]),
            ..Randomization::default()
        };
        assert!(check(spec).starts_with("ir_curve: must list 2..=256 points"));
        assert!(
            Randomization::default()
                .check(&|f, m| format!("{f}: {m}"))
                .is_ok()
        );
    }
}
