//! Tabular Q-learning over a [`FiniteMdp`], with optional counterfactual experience (CRM, Toro Icarte et
//! al., JAIR 2022).
//!
//! - [`QLearningConfig`]: the learning rate, exploration, discount, initial value and episode limit; the
//!   defaults are the reference implementation's settings for its grid worlds.
//! - [`QLearner`]: the Q-table, epsilon-greedy action choice (ties broken uniformly at random) and the
//!   one-step update `Q(s, a) += lr * (r + gamma * max_b Q(s', b) - Q(s, a))` (`r - Q(s, a)` when the
//!   step ended the episode).
//! - [`CounterfactualMdp`]: a finite MDP that can say what its last step would have been from other
//!   states: for a world under a reward machine, from every phase of the machine. With
//!   [`QLearner::train_counterfactual`] every environment step updates once per [`Experience`] it hands
//!   over instead of once for the step taken. This crate knows nothing of reward machines: the caller
//!   composes the experiences (robobo-repro's office world does it with reward-fsm's counterfactual outcomes).
//!
//! The loop is written here rather than through [`crate::play_episode`] because a finite MDP's states
//! are indices and its rewards `f64`, not `f32` observations; it is the tabular counterpart of
//! [`crate::explore`], the other loop over a [`FiniteMdp`].

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::tabular::{FiniteMdp, TabularError, TabularErrorKind, TabularModel};

/// The settings of [`QLearner`]. Defaults: the reference implementation's tabular Q-learning on its grid
/// worlds (`qlearning/defaults.py` and the run scripts: learning rate 0.5, epsilon 0.1, q-init 2, discount
/// 0.9; gym's 1,000-step time limit of the office world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QLearningConfig {
    /// Step size of the update, in `(0, 1]`. Default 0.5.
    pub learning_rate: f64,
    /// Probability of a uniformly random action, in `[0, 1]`. Default 0.1.
    pub epsilon: f64,
    /// Discount factor, in `[0, 1)`. Default 0.9.
    pub gamma: f64,
    /// The value every entry of the table starts with (optimistic when above every return). Default 2.
    pub q_init: f64,
    /// Steps after which an episode is cut (a time limit); `0` for none. Default 1,000.
    pub max_episode_steps: u64,
    /// Whether the step that hits the time limit bootstraps (Gymnasium's `truncated`). Default `false`:
    /// the reference runs on gym 0.x, whose `TimeLimit` reports a plain `done`, so its Q-learning treats
    /// the cut step as terminal. Counterfactual experiences are used as the environment hands them over
    /// (the reference's carry the machine's end only, so they bootstrap on the cut step).
    pub truncation_bootstraps: bool,
}

impl Default for QLearningConfig {
    fn default() -> Self {
        Self {
            learning_rate: 0.5,
            epsilon: 0.1,
            gamma: 0.9,
            q_init: 2.0,
            max_episode_steps: 1000,
            truncation_bootstraps: false,
        }
    }
}

/// One experience for the Q-update, in a [`FiniteMdp`]'s state indices; the action is the step's own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experience {
    /// The state the step (would have) started from.
    pub state: usize,
    /// Its reward.
    pub reward: f64,
    /// The state after it (ignored when `done`).
    pub next_state: usize,
    /// It ended the episode: the update does not bootstrap.
    pub done: bool,
}

/// A finite MDP whose last step can be seen from other starting states (counterfactual experience).
pub trait CounterfactualMdp: FiniteMdp {
    /// The experiences of the last [`FiniteMdp::step`], one per state it could have started from, the
    /// step actually taken included (with its own reward, next state and end). Empty before any step.
    fn counterfactuals(&self) -> &[Experience];
}

/// One finished episode of [`QLearner::train`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRecord {
    /// Its index, from 0.
    pub episode: u64,
    /// Steps taken.
    pub steps: u64,
    /// The sum of the rewards the learner saw.
    pub reward: f64,
    /// The environment ended it (not the time limit).
    pub done: bool,
}

/// What [`QLearner::train`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Training {
    /// Environment steps taken (the last episode runs to its end, so this may pass the budget).
    pub steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Q-updates made (one per step, or one per counterfactual experience).
    pub updates: u64,
}

/// A tabular Q-learner: a table of `num_states x num_actions` values and its own ChaCha8 stream for
/// exploration and tie-breaking.
#[derive(Debug, Clone)]
pub struct QLearner {
    config: QLearningConfig,
    num_states: usize,
    num_actions: usize,
    /// `s * num_actions + a`.
    q: Vec<f64>,
    rng: ChaCha8Rng,
    episode_seeds: ChaCha8Rng,
    /// The maximal actions of the last greedy choice (reused, so acting never allocates).
    best: Vec<usize>,
}

impl QLearner {
    /// A learner of `num_states` states and `num_actions` actions, every value `config.q_init`, its
    /// streams seeded from `seed`.
    ///
    /// # Errors
    /// [`TabularErrorKind::ModelSize`] when either count is zero or the table would exceed
    /// [`TabularModel::MAX_TRANSITION_ENTRIES`] entries; [`TabularErrorKind::InvalidGamma`] or
    /// [`TabularErrorKind::InvalidSetting`] for a setting out of its range.
    pub fn new(
        num_states: usize,
        num_actions: usize,
        config: QLearningConfig,
        seed: u64,
    ) -> Result<QLearner, TabularError> {
        let entries = num_states
            .checked_mul(num_actions)
            .filter(|&n| n > 0 && n <= TabularModel::MAX_TRANSITION_ENTRIES)
            .ok_or(TabularErrorKind::ModelSize {
                num_states,
                num_actions,
            })?;
        if !(0.0..1.0).contains(&config.gamma) {
            return Err(TabularErrorKind::InvalidGamma(config.gamma).into());
        }
        let invalid = |name, value| Err(TabularErrorKind::InvalidSetting { name, value }.into());
        if !(config.learning_rate > 0.0 && config.learning_rate <= 1.0) {
            return invalid("learning_rate (in (0, 1])", config.learning_rate);
        }
        if !(0.0..=1.0).contains(&config.epsilon) {
            return invalid("epsilon (in [0, 1])", config.epsilon);
        }
        if !config.q_init.is_finite() {
            return invalid("q_init (finite)", config.q_init);
        }
        Ok(QLearner {
            config,
            num_states,
            num_actions,
            q: vec![config.q_init; entries],
            rng: ChaCha8Rng::seed_from_u64(seed),
            episode_seeds: ChaCha8Rng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15),
            best: Vec::with_capacity(num_actions),
        })
    }

    /// The settings.
    pub fn config(&self) -> &QLearningConfig {
        &self.config
    }

    /// The number of states.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// `Q(state, action)`, `None` outside the table.
    pub fn q(&self, state: usize, action: usize) -> Option<f64> {
        (action < self.num_actions)
            .then(|| self.q.get(state * self.num_actions + action).copied())
            .flatten()
    }

    /// Sets `Q(state, action)`, e.g. to carry values over from another learner whose states correspond.
    ///
    /// # Errors
    /// [`TabularErrorKind::StateOutOfRange`] or [`TabularErrorKind::Shape`] outside the table,
    /// [`TabularErrorKind::InvalidSetting`] for a value that is not finite.
    pub fn set_q(&mut self, state: usize, action: usize, value: f64) -> Result<(), TabularError> {
        self.check_state(state)?;
        self.check_action(action)?;
        if !value.is_finite() {
            return Err(TabularErrorKind::InvalidSetting {
                name: "Q-value (finite)",
                value,
            }
            .into());
        }
        self.q[state * self.num_actions + action] = value;
        Ok(())
    }

    fn check_state(&self, state: usize) -> Result<(), TabularError> {
        if state < self.num_states {
            Ok(())
        } else {
            Err(TabularErrorKind::StateOutOfRange {
                state,
                num_states: self.num_states,
            }
            .into())
        }
    }

    fn check_action(&self, action: usize) -> Result<(), TabularError> {
        if action < self.num_actions {
            Ok(())
        } else {
            Err(TabularErrorKind::Shape {
                what: "action",
                expected: self.num_actions,
                found: action,
            }
            .into())
        }
    }

    fn row(&self, state: usize) -> &[f64] {
        &self.q[state * self.num_actions..(state + 1) * self.num_actions]
    }

    /// A greedy action in `state`: uniformly at random among the actions of maximal value (exact
    /// equality, as the reference's `get_best_action` does).
    pub fn greedy(&mut self, state: usize) -> Result<usize, TabularError> {
        self.check_state(state)?;
        let row = &self.q[state * self.num_actions..(state + 1) * self.num_actions];
        let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        self.best.clear();
        self.best
            .extend(row.iter().enumerate().filter(|&(_, &q)| q == max).map(|(a, _)| a));
        Ok(match self.best.len() {
            1 => self.best[0],
            n => self.best[self.rng.random_range(0..n)],
        })
    }

    /// An epsilon-greedy action in `state`: with probability epsilon uniformly random, else [`Self::greedy`].
    pub fn act(&mut self, state: usize) -> Result<usize, TabularError> {
        self.check_state(state)?;
        if self.rng.random::<f64>() < self.config.epsilon {
            Ok(self.rng.random_range(0..self.num_actions))
        } else {
            self.greedy(state)
        }
    }

    /// One Q-update for taking `action` in `experience.state`.
    pub fn update(&mut self, action: usize, experience: &Experience) -> Result<(), TabularError> {
        self.check_state(experience.state)?;
        self.check_action(action)?;
        if !experience.reward.is_finite() {
            return Err(TabularErrorKind::NonFinite {
                what: "reward",
                value: experience.reward,
            }
            .into());
        }
        let target = if experience.done {
            experience.reward
        } else {
            self.check_state(experience.next_state)?;
            let next_max = self
                .row(experience.next_state)
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            experience.reward + self.config.gamma * next_max
        };
        let q = &mut self.q[experience.state * self.num_actions + action];
        *q += self.config.learning_rate * (target - *q);
        Ok(())
    }

    /// Trains on `env` with one update per step until `total_steps` steps have been taken (the episode
    /// under way then runs to its end, as the reference's loop does). `on_episode` sees the environment
    /// and the record of every finished episode (the caller's own metrics, e.g. an unshaped return).
    pub fn train<E: FiniteMdp>(
        &mut self,
        env: &mut E,
        total_steps: u64,
        on_episode: impl FnMut(&E, &EpisodeRecord),
    ) -> Result<Training, TabularError> {
        self.run(env, total_steps, None, on_episode)
    }

    /// As [`Self::train`], but every step updates once per experience of
    /// [`CounterfactualMdp::counterfactuals`] (CRM) instead of once for the step taken.
    pub fn train_counterfactual<E: CounterfactualMdp>(
        &mut self,
        env: &mut E,
        total_steps: u64,
        on_episode: impl FnMut(&E, &EpisodeRecord),
    ) -> Result<Training, TabularError> {
        self.run(env, total_steps, Some(E::counterfactuals), on_episode)
    }

    fn run<E: FiniteMdp>(
        &mut self,
        env: &mut E,
        total_steps: u64,
        counterfactuals: Option<fn(&E) -> &[Experience]>,
        mut on_episode: impl FnMut(&E, &EpisodeRecord),
    ) -> Result<Training, TabularError> {
        let env_error = |phase| {
            move |e: E::Error| {
                TabularError::from(TabularErrorKind::Environment {
                    phase,
                    source: Box::new(e),
                })
            }
        };
        if (env.num_states(), env.num_actions()) != (self.num_states, self.num_actions) {
            return Err(TabularErrorKind::Shape {
                what: "environment states x actions",
                expected: self.num_states * self.num_actions,
                found: env.num_states() * env.num_actions(),
            }
            .into());
        }
        let mut training = Training {
            steps: 0,
            episodes: 0,
            updates: 0,
        };
        while training.steps < total_steps {
            let mut state = env
                .reset(self.episode_seeds.next_u64())
                .map_err(env_error("reset"))?;
            let mut record = EpisodeRecord {
                episode: training.episodes,
                steps: 0,
                reward: 0.0,
                done: false,
            };
            loop {
                let action = self.act(state)?;
                let step = env.step(action).map_err(env_error("step"))?;
                record.steps += 1;
                record.reward += step.reward;
                training.steps += 1;
                let cut = self.config.max_episode_steps > 0 && record.steps >= self.config.max_episode_steps;
                match counterfactuals {
                    Some(experiences) => {
                        for experience in experiences(env) {
                            self.update(action, experience)?;
                            training.updates += 1;
                        }
                    }
                    None => {
                        let done = step.done || (cut && !self.config.truncation_bootstraps);
                        let experience = Experience {
                            state,
                            reward: step.reward,
                            next_state: step.state,
                            done,
                        };
                        self.update(action, &experience)?;
                        training.updates += 1;
                    }
                }
                if step.done || cut {
                    record.done = step.done;
                    break;
                }
                self.check_state(step.state)?;
                state = step.state;
            }
            training.episodes += 1;
            on_episode(env, &record);
        }
        Ok(training)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tabular::MdpStep;

    /// States 0 -> 1 -> goal: the last action moves right (the move out of 1 ends the episode paying
    /// 1), any other action stays (reward 0). A second copy of the chain (states 2, 3) pays 2 at its goal;
    /// the environment hands over the same move from the other copy as a counterfactual.
    struct Chain {
        at: usize,
        actions: usize,
        last: Vec<Experience>,
    }

    impl Chain {
        fn new(actions: usize) -> Chain {
            Chain {
                at: 0,
                actions,
                last: Vec::new(),
            }
        }

        fn transition(&self, s: usize, action: usize) -> (usize, f64, bool) {
            let pays = if s >= 2 { 2.0 } else { 1.0 };
            match (s % 2, action + 1 == self.actions) {
                (_, false) => (s, 0.0, false),
                (0, true) => (s + 1, 0.0, false),
                _ => (s, pays, true),
            }
        }
    }

    impl FiniteMdp for Chain {
        type Error = std::convert::Infallible;
        fn num_states(&self) -> usize {
            4
        }
        fn num_actions(&self) -> usize {
            self.actions
        }
        fn reset(&mut self, _seed: u64) -> Result<usize, Self::Error> {
            self.at = 0;
            Ok(0)
        }
        fn step(&mut self, action: usize) -> Result<MdpStep, Self::Error> {
            let from = self.at;
            let (next, reward, done) = self.transition(from, action);
            let twin = from ^ 2;
            let (twin_next, twin_reward, twin_done) = self.transition(twin, action);
            self.last = vec![
                Experience {
                    state: from,
                    reward,
                    next_state: next,
                    done,
                },
                Experience {
                    state: twin,
                    reward: twin_reward,
                    next_state: twin_next,
                    done: twin_done,
                },
            ];
            self.at = next;
            Ok(MdpStep {
                state: next,
                reward,
                done,
                cost: 0.0,
            })
        }
    }

    impl CounterfactualMdp for Chain {
        fn counterfactuals(&self) -> &[Experience] {
            &self.last
        }
    }

    fn config() -> QLearningConfig {
        QLearningConfig {
            learning_rate: 0.5,
            epsilon: 0.0,
            gamma: 0.9,
            q_init: 2.0,
            max_episode_steps: 0,
            truncation_bootstraps: false,
        }
    }

    #[test]
    fn one_update_by_hand() {
        let mut learner = QLearner::new(4, 2, config(), 0).unwrap();
        // Bootstrapping: Q(0,1) = 2 + 0.5 * (0 + 0.9 * max(2, 2) - 2) = 1.9.
        let step = Experience {
            state: 0,
            reward: 0.0,
            next_state: 1,
            done: false,
        };
        learner.update(1, &step).unwrap();
        assert_eq!(learner.q(0, 1), Some(1.9));
        // Terminal: Q(1,1) = 2 + 0.5 * (1 - 2) = 1.5; no bootstrap from the next state.
        let end = Experience {
            state: 1,
            reward: 1.0,
            next_state: 0,
            done: true,
        };
        learner.update(1, &end).unwrap();
        assert_eq!(learner.q(1, 1), Some(1.5));
        // Q(0,0): target 0 + 0.9 * max(Q(0,0)=2, Q(0,1)=1.9) = 1.8: 2 + 0.5 * (1.8 - 2) = 1.9.
        let stay = Experience {
            state: 0,
            reward: 0.0,
            next_state: 0,
            done: false,
        };
        learner.update(0, &stay).unwrap();
        assert!((learner.q(0, 0).unwrap() - 1.9).abs() < 1e-15);
        assert_eq!(learner.greedy(1).unwrap(), 0); // (2, 1.5)
        assert!(matches!(
            learner.update(2, &stay).unwrap_err().kind(),
            TabularErrorKind::Shape { what: "action", .. }
        ));
        assert!(matches!(
            learner.act(4).unwrap_err().kind(),
            TabularErrorKind::StateOutOfRange {
                state: 4,
                num_states: 4
            }
        ));
    }

    #[test]
    fn counterfactual_training_updates_the_twin_states_by_hand() {
        // One action (move right), so no exploration or tie-breaking: two episodes of two steps each.
        let mut env = Chain::new(1);
        let mut plain = QLearner::new(4, 1, config(), 1).unwrap();
        let mut episodes = Vec::new();
        let training = plain
            .train(&mut env, 3, |_, record| episodes.push(*record))
            .unwrap();
        // The budget of 3 steps lets the second episode run to its end.
        assert_eq!((training.steps, training.episodes, training.updates), (4, 2, 4));
        assert!(episodes.iter().all(|e| e.done && e.steps == 2 && e.reward == 1.0));
        // Episode 1: Q(0) = 2 + 0.5 (0 + 0.9 * 2 - 2) = 1.9; Q(1) = 2 + 0.5 (1 - 2) = 1.5.
        // Episode 2: Q(0) = 1.9 + 0.5 (0.9 * 1.5 - 1.9) = 1.625; Q(1) = 1.5 + 0.5 (1 - 1.5) = 1.25.
        let q = |l: &QLearner| (0..4).map(|s| l.q(s, 0).unwrap()).collect::<Vec<_>>();
        let close = |got: Vec<f64>, want: [f64; 4]| {
            assert!(
                got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-14),
                "{got:?} vs {want:?}"
            )
        };
        close(q(&plain), [1.625, 1.25, 2.0, 2.0]);

        let mut crm = QLearner::new(4, 1, config(), 1).unwrap();
        let training = crm.train_counterfactual(&mut env, 3, |_, _| {}).unwrap();
        assert_eq!((training.steps, training.updates), (4, 8));
        // The twin learns from the same moves: Q(2) = 1.9, then 1.9 + 0.5 (0.9 * 2 - 1.9) = 1.85;
        // Q(3) = 2 + 0.5 (2 - 2) = 2 twice. The real states move exactly as without CRM.
        close(q(&crm), [1.625, 1.25, 1.85, 2.0]);
    }

    #[test]
    fn ties_are_broken_at_random_and_epsilon_explores() {
        let mut learner = QLearner::new(4, 2, config(), 3).unwrap();
        let ones = (0..1000).filter(|_| learner.greedy(0).unwrap() == 1).count();
        assert!((430..570).contains(&ones), "{ones}");
        let mut env = Chain::new(2);
        // Greedy on a tie at every start, then learning breaks it: trained, it moves right.
        let mut learner = QLearner::new(
            4,
            2,
            QLearningConfig {
                epsilon: 0.2,
                max_episode_steps: 50,
                ..config()
            },
            3,
        )
        .unwrap();
        learner.train(&mut env, 3000, |_, _| {}).unwrap();
        assert_eq!(learner.greedy(0).unwrap(), 1);
        assert_eq!(learner.greedy(1).unwrap(), 1);
        // epsilon = 1: uniformly random whatever the values.
        let mut random = QLearner::new(
            4,
            2,
            QLearningConfig {
                epsilon: 1.0,
                ..config()
            },
            4,
        )
        .unwrap();
        random
            .update(
                0,
                &Experience {
                    state: 0,
                    reward: -5.0,
                    next_state: 0,
                    done: true,
                },
            )
            .unwrap();
        let zeros = (0..1000).filter(|_| random.act(0).unwrap() == 0).count();
        assert!((430..570).contains(&zeros), "{zeros}");
    }

    #[test]
    fn the_time_limit_is_terminal_unless_asked_to_bootstrap() {
        // Action 0 forever from an agent that prefers it: Q(0,1) starts low.
        let mut env = Chain::new(2);
        let config = QLearningConfig {
            max_episode_steps: 1,
            ..config()
        };
        let mut learner = QLearner::new(4, 2, config, 0).unwrap();
        learner
            .update(
                1,
                &Experience {
                    state: 0,
                    reward: -10.0,
                    next_state: 0,
                    done: true,
                },
            )
            .unwrap(); // Q(0,1) = 2 + 0.5 (-10 - 2) = -4
        learner.train(&mut env, 1, |_, _| {}).unwrap();
        // One step of action 0 (reward 0) cut by the limit: treated as terminal, 2 + 0.5 (0 - 2) = 1.
        assert_eq!(learner.q(0, 0), Some(1.0));
        let mut bootstrapping = QLearner::new(
            4,
            2,
            QLearningConfig {
                truncation_bootstraps: true,
                ..config
            },
            0,
        )
        .unwrap();
        bootstrapping
            .update(
                1,
                &Experience {
                    state: 0,
                    reward: -10.0,
                    next_state: 0,
                    done: true,
                },
            )
            .unwrap();
        bootstrapping.train(&mut env, 1, |_, _| {}).unwrap();
        // Bootstrapped: 2 + 0.5 (0 + 0.9 * 2 - 2) = 1.9.
        assert!((bootstrapping.q(0, 0).unwrap() - 1.9).abs() < 1e-15);
    }

    #[test]
    fn training_is_reproducible_from_the_seed_and_learns_the_chain() {
        let run = |seed| {
            let mut env = Chain::new(2);
            let config = QLearningConfig {
                epsilon: 0.3,
                max_episode_steps: 20,
                ..config()
            };
            let mut learner = QLearner::new(4, 2, config, seed).unwrap();
            let mut lengths = Vec::new();
            learner
                .train(&mut env, 2000, |_, r| lengths.push(r.steps))
                .unwrap();
            (learner.q.clone(), lengths)
        };
        let (q, lengths) = run(5);
        assert_eq!(run(5), (q.clone(), lengths.clone()));
        assert_ne!(run(6).1, lengths);
        // Converged near the optimal values: Q(1,1) = 1, Q(0,1) = 0.9, Q(0,0) = 0.81, Q(1,0) = 0.9.
        for (got, want) in [(q[3], 1.0), (q[1], 0.9), (q[0], 0.81), (q[2], 0.9)] {
            assert!((got - want).abs() < 0.02, "{q:?}");
        }
    }

    #[test]
    fn set_q_writes_one_entry_and_refuses_what_is_outside() {
        let mut learner = QLearner::new(3, 2, config(), 0).unwrap();
        learner.set_q(2, 1, -4.5).unwrap();
        assert_eq!(learner.q(2, 1), Some(-4.5));
        assert_eq!(learner.q(2, 0), Some(config().q_init));
        assert!(learner.set_q(3, 0, 1.0).is_err());
        assert!(learner.set_q(0, 2, 1.0).is_err());
        assert!(learner.set_q(0, 0, f64::NAN).is_err());
    }

    #[test]
    fn bad_settings_are_refused() {
        for (config, what) in [
            (
                QLearningConfig {
                    learning_rate: 0.0,
                    ..config()
                },
                "learning_rate",
            ),
            (
                QLearningConfig {
                    epsilon: 1.5,
                    ..config()
                },
                "epsilon",
            ),
            (
                QLearningConfig {
                    q_init: f64::NAN,
                    ..config()
                },
                "q_init",
            ),
        ] {
            let error = QLearner::new(4, 2, config, 0).unwrap_err();
            assert!(
                matches!(error.kind(), TabularErrorKind::InvalidSetting { name, .. } if name.starts_with(what)),
                "{error}"
            );
        }
        assert!(matches!(
            QLearner::new(
                4,
                2,
                QLearningConfig {
                    gamma: 1.0,
                    ..config()
                },
                0
            )
            .unwrap_err()
            .kind(),
            TabularErrorKind::InvalidGamma(_)
        ));
        assert!(matches!(
            QLearner::new(0, 2, config(), 0).unwrap_err().kind(),
            TabularErrorKind::ModelSize { .. }
        ));
    }
}
