//! `check_env`: like Gymnasium's environment checker, for a task.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::Env;
use crate::error::{ErrorKind, SimError};
use crate::task::Task;

/// What [`check_env`] ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CheckReport {
    /// Agent steps run in each of the two twin environments.
    pub steps: usize,
    /// Episodes finished (terminated or truncated).
    pub episodes: usize,
}

/// Runs two environments of `task` side by side for `steps` random actions from `seed`, resetting
/// finished episodes, and checks that: they agree bit for bit (observations, signals, flags); every
/// observation value is finite and within [`Env::observation_bounds`]; every signal is finite; the
/// observation and signal lengths match the declared ones; `terminated` and `truncated` are never both
/// set; an episode is truncated exactly at the time limit; the camera features match a recount of
/// the image's pixels; and a step with an out-of-range action is an
/// error, not a panic.
pub fn check_env(task: &Task, seed: u64, steps: usize) -> Result<CheckReport, SimError> {
    let fail = |message: String| {
        SimError::new(ErrorKind::Check {
            task: task.name.clone(),
            message,
        })
    };
    let mut a = Env::new(task)?;
    let mut b = Env::new(task)?;
    let bounds = a.observation_bounds();
    if bounds.len() != a.observation_len() || a.signals().len() != a.signal_names().len() {
        return Err(fail("declared lengths disagree with the values".into()));
    }
    if a.step(a.num_actions()).is_ok() {
        return Err(fail("an out-of-range action was accepted".into()));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut episode_seed = seed;
    let mut episodes = 0;
    a.reset(episode_seed);
    b.reset(episode_seed);
    let mut steps_in_episode = 0u32;
    for step in 0..steps {
        let action = rng.random_range(0..a.num_actions());
        let ra = a.step(action)?;
        let rb = b.step(action)?;
        steps_in_episode += 1;
        let same_obs = a
            .observation()
            .iter()
            .zip(b.observation())
            .all(|(x, y)| x.to_bits() == y.to_bits());
        let same_sig = a
            .signals()
            .iter()
            .zip(b.signals())
            .all(|(x, y)| x.to_bits() == y.to_bits());
        if ra != rb || !same_obs || !same_sig {
            return Err(fail(format!(
                "twin environments diverged at step {step} (seed {episode_seed})"
            )));
        }
        for (i, (&v, &(lo, hi))) in a.observation().iter().zip(&bounds).enumerate() {
            if !v.is_finite() || v < lo || v > hi {
                return Err(fail(format!(
                    "observation[{i}] = {v} outside [{lo}, {hi}] at step {step} (seed {episode_seed})"
                )));
            }
        }
        if let Some((i, v)) = a.signals().iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(fail(format!(
                "signal {} = {v} at step {step}",
                a.signal_names()[i]
            )));
        }
        if a.camera_features() != a.camera_image().features() {
            return Err(fail(format!(
                "camera features disagree with the image at step {step}"
            )));
        }
        if ra.terminated && ra.truncated {
            return Err(fail("terminated and truncated both set".into()));
        }
        if ra.truncated != (!ra.terminated && steps_in_episode == task.time_limit) {
            return Err(fail(format!(
                "truncated = {} at episode step {steps_in_episode}",
                ra.truncated
            )));
        }
        if ra.done() {
            episodes += 1;
            if a.step(0).is_ok() {
                return Err(fail("a step after the episode ended was accepted".into()));
            }
            episode_seed = episode_seed.wrapping_add(1);
            a.reset(episode_seed);
            b.reset(episode_seed);
            steps_in_episode = 0;
        }
    }
    Ok(CheckReport { steps, episodes })
}
