//! Unit tests on hand-computed values, the fused step against candle, learning, checkpoints.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::architecture::Architecture;
use crate::config::{Decay, DqnConfig, EpsilonSchedule, TargetUpdate};
use crate::dqn::Dqn;
use crate::error::ErrorKind;
use crate::learner::{clip_grad_norm, huber, td_targets};
use crate::network::{Activations, forward, forward_one};
use crate::reference::CandleReference;
use crate::replay::{Batch, ReplayBuffer, Transition};
use rl_env::{Counterfactuals, EnvStep, Environment};

pub(crate) fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn huber_loss_and_gradient_by_hand() {
    // Inside the quadratic zone: 0.5 * 0.5^2 = 0.125, gradient 0.5.
    assert_eq!(huber(0.5, 1.0), (0.125, 0.5));
    // At the threshold both branches agree: 0.5 and gradient 1.
    assert_eq!(huber(1.0, 1.0), (0.5, 1.0));
    // Linear zone: 1 * (3 - 0.5) = 2.5, gradient +1; (2 - 0.5) = 1.5, gradient -1.
    assert_eq!(huber(3.0, 1.0), (2.5, 1.0));
    assert_eq!(huber(-2.0, 1.0), (1.5, -1.0));
    // delta 2: |3| > 2 -> 2 * (3 - 1) = 4, gradient 2.
    assert_eq!(huber(3.0, 2.0), (4.0, 2.0));
}

#[test]
fn huber_matches_candle_and_pytorch_smooth_l1() {
    use candle_core::{Device, Tensor};
    // torch.nn.functional.smooth_l1_loss(torch.tensor([0.5, 3.0, -2.0, 0.0]), torch.zeros(4)) = 1.03125
    // = (0.125 + 2.5 + 1.5 + 0) / 4.
    let diffs = [0.5f32, 3.0, -2.0, 0.0];
    let ours: f32 = diffs.iter().map(|&d| huber(d, 1.0).0).sum::<f32>() / 4.0;
    assert_eq!(ours, 1.03125);
    let inp = Tensor::from_slice(&diffs, 4, &Device::Cpu).unwrap();
    let zero = Tensor::zeros(4, candle_core::DType::F32, &Device::Cpu).unwrap();
    let candle = candle_nn::loss::huber(&inp, &zero, 1.0)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    assert_eq!(candle, 1.03125);
}

#[test]
fn td_target_with_and_without_termination() {
    // Two actions, gamma 0.5. Row 0: r = 1, Q_target(s') = [1, 3] -> 1 + 0.5 * 3 = 2.5.
    // Row 1: terminated, r = 2 -> 2 whatever Q_target(s') = [5, 4].
    // Row 2: r = -1, Q_target(s') = [-4, -2] -> -1 + 0.5 * -2 = -2.
    let rewards = [1.0, 2.0, -1.0];
    let terminated = [false, true, false];
    let next_q = [1.0, 3.0, 5.0, 4.0, -4.0, -2.0];
    let mut out = [0.0; 3];
    td_targets(&rewards, &terminated, &next_q, None, 2, 0.5, &mut out);
    assert_eq!(out, [2.5, 2.0, -2.0]);
}

#[test]
fn double_dqn_picks_with_online_and_values_with_target() {
    // Online argmax of s' is action 0 in row 0 and action 0 in row 2, so the target values used are
    // Q_target(s', 0): 1 and -4 (plain DQN would take the max, 3 and -2).
    let rewards = [1.0, 2.0, -1.0];
    let terminated = [false, true, false];
    let next_q_target = [1.0, 3.0, 5.0, 4.0, -4.0, -2.0];
    let next_q_online = [9.0, 0.0, 0.0, 9.0, 7.0, 7.0]; // row 2: a tie goes to the first action
    let mut out = [0.0; 3];
    td_targets(
        &rewards,
        &terminated,
        &next_q_target,
        Some(&next_q_online),
        2,
        0.5,
        &mut out,
    );
    assert_eq!(out, [1.5, 2.0, -3.0]);
}

#[test]
fn gradient_clip_scales_to_the_max_norm() {
    // |(3, 4)| = 5; clipping to 1 scales by 1 / (5 + 1e-6).
    let mut g = [3.0f32, 4.0];
    let norm = clip_grad_norm(&mut g, 1.0);
    assert_eq!(norm, 5.0);
    assert!(close(g[0], 0.6, 1e-6) && close(g[1], 0.8, 1e-6));
    // Below the limit nothing changes.
    let mut g = [3.0f32, 4.0];
    clip_grad_norm(&mut g, 10.0);
    assert_eq!(g, [3.0, 4.0]);
}

#[test]
fn replay_buffer_wraps_around_and_samples_uniformly() {
    let mut buffer = ReplayBuffer::new(1, 3);
    for i in 0..5 {
        let x = i as f32;
        buffer.push(&[x], i, 10.0 * x, &[x + 0.5], i == 4).unwrap();
    }
    assert_eq!(buffer.len(), 3);
    // Slots 0 and 1 were overwritten by transitions 3 and 4; slot 2 still holds transition 2.
    let t = |x: &'static [f32], action, reward, next: &'static [f32], terminated| Transition {
        observation: x,
        action,
        reward,
        next_observation: next,
        terminated,
    };
    assert_eq!(buffer.slot(0), Some(t(&[3.0], 3, 30.0, &[3.5], false)));
    assert_eq!(buffer.slot(1), Some(t(&[4.0], 4, 40.0, &[4.5], true)));
    assert_eq!(buffer.slot(2), Some(t(&[2.0], 2, 20.0, &[2.5], false)));
    assert_eq!(buffer.slot(3), None);

    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut batch = Batch::default();
    let mut counts = [0usize; 5];
    for _ in 0..1000 {
        buffer.sample(3, &mut rng, &mut batch);
        for k in 0..batch.len() {
            // Each row is a consistent transition.
            let a = batch.actions[k] as usize;
            assert_eq!(batch.observations[k], a as f32);
            assert_eq!(batch.rewards[k], 10.0 * a as f32);
            assert_eq!(batch.next_observations[k], a as f32 + 0.5);
            counts[a] += 1;
        }
    }
    // Only transitions 2, 3, 4 remain, each drawn about 1000 of 3000 times.
    assert_eq!(counts[0] + counts[1], 0);
    for &c in &counts[2..] {
        assert!((900..1100).contains(&c), "counts {counts:?}");
    }
    // The same seed gives the same samples.
    let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(9), ChaCha8Rng::seed_from_u64(9));
    let (mut b1, mut b2) = (Batch::default(), Batch::default());
    buffer.sample(8, &mut r1, &mut b1);
    buffer.sample(8, &mut r2, &mut b2);
    assert_eq!(b1.actions, b2.actions);
}

#[test]
fn epsilon_schedule_explores_then_decays() {
    let linear = EpsilonSchedule {
        exploration_episodes: 2,
        start: 1.0,
        end: 0.1,
        decay: Decay::Linear { steps: 100 },
    };
    assert_eq!(linear.value(0, 0), 1.0);
    assert_eq!(linear.value(1, 0), 1.0);
    assert_eq!(linear.value(2, 0), 1.0);
    assert!((linear.value(2, 50) - 0.55).abs() < 1e-12);
    assert!((linear.value(5, 100) - 0.1).abs() < 1e-12);
    assert!((linear.value(5, 10_000) - 0.1).abs() < 1e-12);
    let exponential = EpsilonSchedule {
        decay: Decay::Exponential { steps: 100 },
        ..linear
    };
    // 0.1 + 0.9 * e^-1 = 0.1 + 0.9 * 0.367879441 = 0.431091497
    assert!((exponential.value(2, 100) - 0.431_091_497_06).abs() < 1e-9);
    assert!((exponential.value(2, 0) - 1.0).abs() < 1e-12);
}

fn small_config() -> DqnConfig {
    DqnConfig {
        batch_size: 16,
        ..Default::default()
    }
}

pub(crate) fn random_batch(rng: &mut ChaCha8Rng, rows: usize, obs_len: usize, actions: u32) -> Batch {
    use rand::Rng;
    Batch {
        observations: (0..rows * obs_len).map(|_| rng.random_range(-2.0..2.0)).collect(),
        next_observations: (0..rows * obs_len).map(|_| rng.random_range(-2.0..2.0)).collect(),
        actions: (0..rows).map(|_| rng.random_range(0..actions)).collect(),
        rewards: (0..rows).map(|_| rng.random_range(-3.0..3.0)).collect(),
        terminated: (0..rows).map(|_| rng.random_bool(0.3)).collect(),
    }
}

pub(crate) fn assert_params_close(ours: &[f32], theirs: &[f32], tol: f32) {
    assert_eq!(ours.len(), theirs.len());
    let worst = ours
        .iter()
        .zip(theirs)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= tol, "largest parameter difference {worst}");
}

fn fused_matches_candle(config: DqnConfig) {
    fused_matches_candle_with(config.clone(), false);
    fused_matches_candle_with(config, true);
}

fn fused_matches_candle_with(config: DqnConfig, host_adam: bool) {
    assert_fused_step_matches_candle(Dqn::new(7, 4, &config, 3).unwrap(), host_adam);
}

/// Five fused steps of `dqn` against candle's straightforward update from the same weights (with Adam
/// as a host loop when `host_adam`): the losses, every parameter after each step, then the Q-values.
pub(crate) fn assert_fused_step_matches_candle(mut dqn: Dqn, host_adam: bool) {
    let (obs_len, n_act) = (dqn.observation_len(), dqn.num_actions());
    let batch_size = dqn.config().batch_size;
    // A distinct target network, so that a mix-up of online and target shows.
    dqn.learner.target.iter_mut().for_each(|p| *p *= 0.5);
    let mut reference = CandleReference::from_dqn(&dqn).unwrap();
    if host_adam {
        reference = reference.with_host_adam();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for step in 0..5 {
        let batch = random_batch(&mut rng, batch_size, obs_len, n_act as u32);
        let ours = dqn.train_on_batch(&batch).unwrap();
        let theirs = reference.update(&batch).unwrap();
        assert!(
            close(ours, theirs, 1e-5),
            "step {step}: loss {ours} vs candle {theirs}"
        );
        assert_params_close(dqn.parameters(), &reference.parameters().unwrap(), 1e-5);
    }
    // And the forward passes agree, single and batched.
    let batch = random_batch(&mut rng, 5, obs_len, n_act as u32);
    let candle_q = reference.q_values(&batch.observations, 5).unwrap();
    for row in 0..5 {
        let ours = dqn
            .q_values(&batch.observations[row * obs_len..(row + 1) * obs_len])
            .unwrap()
            .to_vec();
        for (a, b) in ours.iter().zip(&candle_q[row * n_act..(row + 1) * n_act]) {
            assert!(close(*a, *b, 1e-5), "{a} vs {b}");
        }
    }
}

#[test]
fn fused_step_matches_candle_reference() {
    fused_matches_candle(small_config());
}

#[test]
fn fused_step_matches_candle_with_double_dqn_and_active_clipping() {
    // A tight clip (0.05) is active on every step here. (Adam moves a parameter whose gradient is
    // float noise by up to a full learning rate, so parameters are compared at the default rate.)
    fused_matches_candle(DqnConfig {
        double_dqn: true,
        max_grad_norm: Some(0.05),
        ..small_config()
    });
}

#[test]
fn fused_step_matches_candle_without_clipping() {
    fused_matches_candle(DqnConfig {
        max_grad_norm: None,
        hidden_sizes: vec![128, 128],
        batch_size: 64,
        ..Default::default()
    });
}

#[test]
fn batched_greedy_actions_equal_single_ones() {
    let (obs_len, n_act) = (5, 3);
    let mut dqn = Dqn::new(obs_len, n_act, &DqnConfig::default(), 4).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let batch = random_batch(&mut rng, 32, obs_len, 1);
    let mut batched = vec![0usize; 32];
    dqn.act_greedy_batch(&batch.observations, &mut batched).unwrap();
    for (row, &a) in batched.iter().enumerate() {
        let single = dqn
            .act_greedy(&batch.observations[row * obs_len..(row + 1) * obs_len])
            .unwrap();
        assert_eq!(single, a, "row {row}");
    }
    // Fast single forward vs the kernel forward: equal to 1e-5.
    let arch = Architecture::new(obs_len, &[128, 128], n_act);
    let mut acts = Activations::new(&arch, 32);
    acts.input_mut().copy_from_slice(&batch.observations);
    forward(&arch, dqn.parameters(), &mut acts).unwrap();
    let mut scratch = [vec![0.0; 128], vec![0.0; 128]];
    for row in 0..32 {
        let q = forward_one(
            &arch,
            dqn.parameters(),
            &batch.observations[row * obs_len..(row + 1) * obs_len],
            &mut scratch,
        );
        for (a, b) in q.iter().zip(&acts.output()[row * n_act..(row + 1) * n_act]) {
            assert!(close(*a, *b, 1e-5));
        }
    }
}

/// A corridor of `len` cells, observed one-hot; action 1 moves right, 0 moves left (walls hold).
/// Reaching the last cell gives +1 and terminates; every episode is truncated after 20 steps.
/// Greedy optimum: `len - 1` steps, return 1.
struct Chain {
    len: usize,
    pos: usize,
    steps: u32,
    obs: Vec<f32>,
}

impl Chain {
    fn new(len: usize) -> Self {
        Self {
            len,
            pos: 0,
            steps: 0,
            obs: vec![0.0; len],
        }
    }
    fn observe(&mut self) {
        self.obs.fill(0.0);
        self.obs[self.pos] = 1.0;
    }
}

impl Environment for Chain {
    type Error = std::convert::Infallible;
    fn observation_len(&self) -> usize {
        self.len
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn reset(&mut self, _seed: u64) -> Result<(), Self::Error> {
        self.pos = 0;
        self.steps = 0;
        self.observe();
        Ok(())
    }
    fn observation(&self) -> &[f32] {
        &self.obs
    }
    fn step(&mut self, action: usize) -> Result<EnvStep, Self::Error> {
        self.steps += 1;
        self.pos = if action == 1 {
            (self.pos + 1).min(self.len - 1)
        } else {
            self.pos.saturating_sub(1)
        };
        self.observe();
        let goal = self.pos == self.len - 1;
        Ok(EnvStep {
            reward: if goal { 1.0 } else { 0.0 },
            terminated: goal,
            truncated: !goal && self.steps >= 20,
        })
    }
}

fn chain_config() -> DqnConfig {
    DqnConfig {
        learning_rate: 1e-3,
        batch_size: 32,
        buffer_size: 5_000,
        learning_starts: 200,
        train_frequency: 1,
        target_update: TargetUpdate::Hard { every_steps: 100 },
        epsilon: EpsilonSchedule {
            exploration_episodes: 10,
            start: 1.0,
            end: 0.05,
            decay: Decay::Linear { steps: 1_000 },
        },
        ..Default::default()
    }
}

#[test]
fn learns_the_chain_within_3000_steps() {
    let mut env = Chain::new(6);
    let mut dqn = Dqn::new(6, 2, &chain_config(), 5).unwrap();
    let mut episode = 0;
    while dqn.total_steps() < 3_000 {
        dqn.run_episode(&mut env, episode).unwrap();
        episode += 1;
    }
    // Greedy: straight to the goal, 5 steps, return 1.
    let reports = dqn.evaluate(&mut env, &[0, 1, 2]).unwrap();
    for report in &reports {
        assert!(report.terminated, "{report:?}");
        assert_eq!(report.steps, 5);
        assert_eq!(report.episode_return, 1.0);
    }
}

#[test]
fn training_is_deterministic_from_the_seed() {
    let run = |seed| {
        let mut env = Chain::new(6);
        let mut dqn = Dqn::new(6, 2, &chain_config(), seed).unwrap();
        let reports: Vec<_> = (0..30)
            .map(|e| {
                let r = dqn.run_episode(&mut env, e).unwrap();
                (r.steps, r.episode_return, r.epsilon, r.mean_loss, r.updates)
            })
            .collect();
        (reports, dqn.parameters().to_vec())
    };
    let (a, pa) = run(8);
    let (b, pb) = run(8);
    assert_eq!(a, b);
    assert_eq!(pa, pb);
    let (c, _) = run(9);
    assert_ne!(a, c);
}

#[test]
fn pure_exploration_episodes_use_epsilon_one_and_truncation_bootstraps() {
    let mut env = Chain::new(30); // too long to reach in 20 steps: every episode truncates
    let mut dqn = Dqn::new(30, 2, &chain_config(), 1).unwrap();
    for e in 0..10 {
        let report = dqn.run_episode(&mut env, e).unwrap();
        assert_eq!(report.epsilon, 1.0);
        assert!(report.truncated && !report.terminated);
    }
    // Truncated transitions are stored as not terminated, so their target bootstraps.
    let buffer = dqn.replay_buffer();
    assert_eq!(buffer.len(), 200);
    assert!((0..200).all(|i| !buffer.slot(i).unwrap().terminated));
    // The decay starts after the tenth episode.
    assert_eq!(dqn.epsilon(), 1.0);
    dqn.run_episode(&mut env, 10).unwrap();
    assert!((dqn.epsilon() - (1.0 - 0.95 * 20.0 / 1000.0)).abs() < 1e-12);
}

#[test]
fn checkpoint_round_trip_chooses_the_same_actions() {
    let mut env = Chain::new(6);
    let mut dqn = Dqn::new(6, 2, &chain_config(), 5).unwrap();
    for e in 0..40 {
        dqn.run_episode(&mut env, e).unwrap();
    }
    let dir = std::env::temp_dir().join(format!("agent-checkpoint-{}", std::process::id()));
    dqn.save(&dir).unwrap();
    let mut loaded = Dqn::load(&dir, 123).unwrap();
    assert_eq!(loaded.parameters(), dqn.parameters());
    assert_eq!(loaded.target_parameters(), dqn.target_parameters());
    assert_eq!(loaded.config(), dqn.config());
    assert_eq!(loaded.total_steps(), dqn.total_steps());
    assert_eq!(loaded.epsilon(), dqn.epsilon());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let probe = random_batch(&mut rng, 50, 6, 1);
    for row in probe.observations.chunks_exact(6) {
        assert_eq!(loaded.act_greedy(row).unwrap(), dqn.act_greedy(row).unwrap());
        assert_eq!(loaded.q_values(row).unwrap(), dqn.q_values(row).unwrap());
    }
    std::fs::remove_dir_all(&dir).unwrap();
    // A missing checkpoint is an I/O error naming the file.
    let err = Dqn::load(&dir, 0).unwrap_err();
    assert!(matches!(err.kind(), ErrorKind::Io { .. }));
    assert!(err.to_string().contains("agent.ron"), "{err}");
}

#[test]
fn config_errors_name_file_line_column_and_field() {
    let err = DqnConfig::from_ron_str("(\n  gamma: 0.9,\n  gama: 0.5,\n)", "agents/x.ron").unwrap_err();
    let text = err.to_string();
    assert!(text.starts_with("agents/x.ron:3:"), "{text}");
    assert!(text.contains("gama"), "{text}");
    // A value error is placed at the value itself, through comments and nesting.
    let err = DqnConfig::from_ron_str(
        "(\n  // end: 0.1\n  epsilon: (start: 1.0, end:  1.5),\n)",
        "agents/y.ron",
    )
    .unwrap_err();
    assert!(matches!(
        err.kind(),
        ErrorKind::InvalidConfig { field, location: Some(at), .. }
            if field == "epsilon.end" && (at.line, at.column) == (3, 31)
    ));
    assert_eq!(
        err.to_string(),
        "agents/y.ron:3:31: agent config field `epsilon.end`: must be in [0, 1], got 1.5"
    );
    let err = DqnConfig::from_ron_str("(buffer_size: 10, batch_size: 64)", "z.ron").unwrap_err();
    assert_eq!(
        err.to_string(),
        "z.ron:1:15: agent config field `buffer_size`: must hold at least one batch (64), got 10"
    );
    let err = DqnConfig::from_ron_str(
        "(\n  conv_layers: [\n    (channels: 4, kernel: 8, stride: 4),\n    (channels: 8, kernel: 3, stride: 0),\n  ],\n)",
        "c.ron",
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "c.ron:4:38: agent config field `conv_layers[1].stride`: must be at least 1, got 0"
    );
    // A config built in code has no place; one whose kernel does not fit the image is placed by the
    // caller that has the file.
    let cnn = "(conv_layers: [(channels: 4, kernel: 8, stride: 4), (channels: 8, kernel: 16, stride: 2)])";
    let config = DqnConfig::from_ron_str(cnn, "cnn.ron").unwrap();
    let err = config.check_image((4, 64, 64)).unwrap_err();
    assert_eq!(
        err.to_string(),
        "agent config field `conv_layers[1].kernel`: a 16x16 kernel does not fit a 4x15x15 input"
    );
    assert_eq!(
        err.at_value_in("cnn.ron", cnn).to_string(),
        "cnn.ron:1:75: agent config field `conv_layers[1].kernel`: a 16x16 kernel does not fit a 4x15x15 input"
    );
    assert!(config.check_image((4, 96, 96)).is_ok());
    // A file that is not UTF-8 is refused at its first invalid byte.
    let dir = std::env::temp_dir().join(format!("agent-latin1-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("latin1.ron");
    std::fs::write(&path, b"(\n  // caf\xe9\n  gamma: 0.9,\n)").unwrap();
    let err = DqnConfig::from_path(&path).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "{}:2:9: agent config: not UTF-8 text (save the file as UTF-8)",
            path.display()
        )
    );
    std::fs::remove_dir_all(&dir).unwrap();
    // A partial file takes the defaults for the rest.
    let config = DqnConfig::from_ron_str(
        "(double_dqn: true, target_update: Polyak(tau: 0.01, every_steps: 1))",
        "p.ron",
    )
    .unwrap();
    assert!(config.double_dqn);
    assert_eq!(
        config.target_update,
        TargetUpdate::Polyak {
            tau: 0.01,
            every_steps: 1
        }
    );
    assert_eq!(config.batch_size, 128);
}

#[test]
fn shipped_agent_configs_load() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/agents");
    let default = DqnConfig::from_path(dir.join("default.ron")).unwrap();
    assert_eq!(default, DqnConfig::default());
    let quick = DqnConfig::from_path(dir.join("quick.ron")).unwrap();
    assert!(quick.epsilon.exploration_episodes < default.epsilon.exploration_episodes);
}

#[test]
fn wrong_observation_length_is_an_error() {
    let mut dqn = Dqn::new(4, 2, &DqnConfig::default(), 0).unwrap();
    let err = dqn.act_greedy(&[0.0; 3]).unwrap_err();
    assert!(
        matches!(
            err.kind(),
            ErrorKind::Shape {
                expected: 4,
                found: 3,
                ..
            }
        ),
        "{err}"
    );
    let mut env = Chain::new(6);
    assert!(dqn.run_episode(&mut env, 0).is_err());
}

#[test]
fn simd_single_forward_matches_the_kernel_forward_for_odd_sizes() {
    // Widths that exercise every branch of the SIMD layer: no full vector (5), an odd number of
    // vectors plus a tail (14 = 8 + 6, 27 = 3 * 8 + 3), an even number with a tail (20), row counts
    // that are and are not multiples of four (3, 5, 6, 128).
    for (obs_len, hidden, n_act) in [(5, [6, 9]), (14, [128, 128]), (20, [27, 16]), (27, [13, 8])]
        .into_iter()
        .zip([3, 5, 6, 4])
        .map(|((o, h), a)| (o, h, a))
    {
        let arch = Architecture::new(obs_len, &hidden, n_act);
        let params = arch.init_params(&mut ChaCha8Rng::seed_from_u64(obs_len as u64));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let batch = random_batch(&mut rng, 8, obs_len, 1);
        let mut acts = Activations::new(&arch, 8);
        acts.input_mut().copy_from_slice(&batch.observations);
        forward(&arch, &params, &mut acts).unwrap();
        let widest = obs_len.max(hidden[0]).max(hidden[1]).max(n_act);
        let mut scratch = [vec![0.0; widest], vec![0.0; widest]];
        for row in 0..8 {
            let obs = &batch.observations[row * obs_len..(row + 1) * obs_len];
            let q = forward_one(&arch, &params, obs, &mut scratch).to_vec();
            assert_eq!(q.len(), n_act);
            for (a, b) in q.iter().zip(&acts.output()[row * n_act..(row + 1) * n_act]) {
                assert!(
                    close(*a, *b, 1e-5),
                    "sizes {obs_len} {hidden:?} {n_act}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn training_on_parallel_threads_gives_the_sequential_numbers() {
    // No global state and no thread pool: four agents trained at once on four threads end with the
    // same weights as the same agents trained one after the other.
    let train = |seed: u64| {
        let mut env = Chain::new(6);
        let mut dqn = Dqn::new(6, 2, &chain_config(), seed).unwrap();
        for e in 0..25 {
            dqn.run_episode(&mut env, e).unwrap();
        }
        dqn.parameters().to_vec()
    };
    assert_parallel_training_is_sequential(train);
}

/// `train(seed)` for seeds 0..4 on four threads at once gives what it gives one seed after another.
pub(crate) fn assert_parallel_training_is_sequential(train: impl Fn(u64) -> Vec<f32> + Sync) {
    let train = &train;
    let sequential: Vec<Vec<f32>> = (0..4).map(train).collect();
    let parallel: Vec<Vec<f32>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4).map(|seed| scope.spawn(move || train(seed))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(sequential, parallel);
}

#[test]
fn updates_and_target_copies_follow_the_schedule() {
    // Every episode of a 30-cell chain truncates after 20 steps. learning_starts 200, an update every
    // 4 steps of 2 gradient steps: steps 204, 208, ..., 300 -> 25 updates -> 50 gradient steps after
    // 300 steps. The target is copied at steps divisible by 100 after step 200: only at step 300.
    let config = DqnConfig {
        learning_starts: 200,
        train_frequency: 4,
        gradient_steps: 2,
        target_update: TargetUpdate::Hard { every_steps: 100 },
        ..chain_config()
    };
    let mut env = Chain::new(30);
    let mut dqn = Dqn::new(30, 2, &config, 2).unwrap();
    for e in 0..14 {
        dqn.run_episode(&mut env, e).unwrap();
    }
    assert_eq!(dqn.total_steps(), 280);
    assert_eq!(dqn.updates(), 2 * 20); // steps 204, 208, ..., 280: 20 updates
    assert_ne!(dqn.parameters(), dqn.target_parameters());
    let report = dqn.run_episode(&mut env, 14).unwrap();
    assert_eq!(report.updates, 2 * 5); // steps 284, 288, ..., 300: 5 updates
    assert_eq!(dqn.updates(), 50);
    assert_eq!(dqn.parameters(), dqn.target_parameters());
    assert!(report.mean_loss.is_some_and(|l| l.is_finite() && l >= 0.0));
}

#[test]
fn polyak_update_mixes_by_tau() {
    let config = DqnConfig {
        target_update: TargetUpdate::Polyak {
            tau: 0.25,
            every_steps: 1,
        },
        ..small_config()
    };
    let mut dqn = Dqn::new(3, 2, &config, 0).unwrap();
    dqn.learner.online.iter_mut().for_each(|p| *p = 2.0);
    dqn.learner.target.iter_mut().for_each(|p| *p = -2.0);
    dqn.update_target();
    // 0.25 * 2 + 0.75 * -2 = -1.
    assert!(dqn.target_parameters().iter().all(|&t| t == -1.0));
}

#[test]
fn a_checkpoint_that_disagrees_with_its_weights_is_refused() {
    let dqn = Dqn::new(6, 2, &chain_config(), 5).unwrap();
    let dir = std::env::temp_dir().join(format!("agent-bad-checkpoint-{}", std::process::id()));
    dqn.save(&dir).unwrap();
    let meta = dir.join(crate::checkpoint::META_FILE);
    let text = std::fs::read_to_string(&meta).unwrap();
    std::fs::write(&meta, text.replace("observation_len: 6", "observation_len: 7")).unwrap();
    let err = Dqn::load(&dir, 0).unwrap_err();
    assert!(matches!(err.kind(), ErrorKind::Checkpoint { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("weights.safetensors") && text.contains("online.layer0.weight"),
        "{text}"
    );
    assert!(text.contains("[128, 6]") && text.contains("[128, 7]"), "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_batch_with_short_or_missing_columns_is_refused_and_changes_nothing() {
    let mut dqn = Dqn::new(7, 4, &small_config(), 3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let good = random_batch(&mut rng, 16, 7, 4);
    let before = dqn.parameters().to_vec();
    let mut short_rewards = good.clone();
    short_rewards.rewards.pop();
    let mut short_flags = good.clone();
    short_flags.terminated.truncate(3);
    let mut short_next = good.clone();
    short_next.next_observations.truncate(7 * 15);
    let empty = random_batch(&mut rng, 0, 7, 4);
    for (batch, message) in [
        (&short_rewards, "batch rewards: expected length 16, found 15"),
        (
            &short_flags,
            "batch terminated flags: expected length 16, found 3",
        ),
        (
            &short_next,
            "batch next observations: expected length 112, found 105",
        ),
        (
            &empty,
            "batch transitions (at least one): expected length 1, found 0",
        ),
    ] {
        let error = dqn.train_on_batch(batch).unwrap_err();
        assert_eq!(error.to_string(), message);
    }
    assert_eq!(
        dqn.parameters(),
        &before[..],
        "a refused batch must not move the weights"
    );
    // The same batch, whole, trains.
    dqn.train_on_batch(&good).unwrap();
    assert_ne!(dqn.parameters(), &before[..]);
}

#[test]
fn an_agent_too_large_to_allocate_is_refused_before_anything_is_built() {
    let huge_buffer = DqnConfig {
        buffer_size: 1 << 40,
        ..Default::default()
    };
    let error = Dqn::new(14, 5, &huge_buffer, 0).unwrap_err().to_string();
    assert!(
        error.contains("buffer_size") && error.contains("more than the limit"),
        "{error}"
    );
    let wide = DqnConfig {
        hidden_sizes: vec![1 << 20, 1 << 20],
        ..Default::default()
    };
    let error = Dqn::new(14, 5, &wide, 0).unwrap_err().to_string();
    assert!(error.contains("hidden_sizes"), "{error}");
    // Sizes whose products overflow usize are refused, not wrapped or panicked on.
    let error = Dqn::new(usize::MAX / 2, 5, &DqnConfig::default(), 0)
        .unwrap_err()
        .to_string();
    assert!(error.contains("more than the limit"), "{error}");
    let error = Dqn::for_images((usize::MAX, 2, 2), 5, &DqnConfig::default(), 0)
        .unwrap_err()
        .to_string();
    assert!(error.contains("image size"), "{error}");
    let big_batch = DqnConfig {
        batch_size: 1 << 26,
        buffer_size: 1 << 26,
        ..Default::default()
    };
    let error = Dqn::new(14, 5, &big_batch, 0).unwrap_err().to_string();
    assert!(
        error.contains("buffer_size") || error.contains("batch_size"),
        "{error}"
    );
    // The shipped sizes stay well inside: the default MLP, and the seed's pixel CNN on 4 x 64 x 64.
    assert!(Dqn::new(14, 5, &DqnConfig::default(), 0).is_ok());
    let cnn = DqnConfig::from_path(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/agents/seed001/cnn.ron"
    ))
    .unwrap();
    assert!(Dqn::for_images((4, 64, 64), 5, &cnn, 0).is_ok());
}

#[test]
fn update_flops_counts_the_products_of_a_small_network_by_hand() {
    // 3 -> 4 -> 2, batch 5. Per row and pass: 3*4 + 4*2 = 20 multiply-adds.
    // Forward (target on s', online on s): 2 * 20 = 40; backward: weight gradients 20, input
    // gradient of the hidden layer only 4*2 = 8; 68 multiply-adds per row, 2 FLOP each, 5 rows.
    assert_eq!(crate::dqn::update_flops(&[3, 4, 2], 5, false), 680.0);
    // Double DQN adds the online network's forward pass on s': 20 more per row.
    assert_eq!(crate::dqn::update_flops(&[3, 4, 2], 5, true), 880.0);
    // The benchmark's network: 14 -> 128 -> 128 -> 5, batch 64.
    let dqn = Dqn::new(14, 5, &DqnConfig::default(), 0).unwrap();
    assert_eq!(dqn.update_flops(64), 9_404_416.0);
}

/// The chain, offering as counterfactual experience the real step and the same step mirrored (the
/// observation reversed, the reward negated).
struct MirroredChain {
    chain: Chain,
    before: Vec<f32>,
    experiences: Counterfactuals,
}

impl Environment for MirroredChain {
    type Error = std::convert::Infallible;
    fn observation_len(&self) -> usize {
        self.chain.len
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64) -> Result<(), Self::Error> {
        self.chain.reset(seed)
    }
    fn observation(&self) -> &[f32] {
        self.chain.observation()
    }
    fn step(&mut self, action: usize) -> Result<EnvStep, Self::Error> {
        self.before.clear();
        self.before.extend_from_slice(self.chain.observation());
        let step = self.chain.step(action)?;
        let after = self.chain.observation().to_vec();
        let mirror = |v: &[f32]| v.iter().rev().copied().collect::<Vec<f32>>();
        self.experiences.clear();
        self.experiences
            .push(&self.before, step.reward, &after, step.terminated)
            .unwrap();
        self.experiences
            .push(&mirror(&self.before), -step.reward, &mirror(&after), false)
            .unwrap();
        Ok(step)
    }
    fn counterfactuals(&self) -> Option<&Counterfactuals> {
        Some(&self.experiences)
    }
}

#[test]
fn counterfactual_experience_stores_every_offered_transition_per_step() {
    let mirrored = || MirroredChain {
        chain: Chain::new(6),
        before: Vec::new(),
        experiences: Counterfactuals::new(6),
    };
    let crm = DqnConfig {
        counterfactual: true,
        ..chain_config()
    };
    let mut env = mirrored();
    let mut dqn = Dqn::new(6, 2, &crm, 5).unwrap();
    let report = dqn.run_episode(&mut env, 0).unwrap();
    // Two transitions stored per environment step; the schedule counts environment steps.
    assert_eq!(dqn.total_steps(), report.steps);
    assert_eq!(dqn.replay_len() as u64, 2 * report.steps);
    assert_eq!(env.experiences.len(), 2);
    let (o, r, next, t) = env.experiences.get(1).unwrap();
    assert_eq!((o.len(), next.len(), t), (6, 6, false));
    assert!(r <= 0.0);
    assert!(env.experiences.get(2).is_none());
    // Without the option the same environment stores only the real step.
    let mut plain = Dqn::new(6, 2, &chain_config(), 5).unwrap();
    let report = plain.run_episode(&mut mirrored(), 0).unwrap();
    assert_eq!(plain.replay_len() as u64, report.steps);
    // With the option, an environment that offers nothing is refused on the first step.
    let mut refused = Dqn::new(6, 2, &crm, 5).unwrap();
    let error = refused.run_episode(&mut Chain::new(6), 0).unwrap_err();
    assert!(
        matches!(error.kind(), ErrorKind::InvalidConfig { field, .. } if field == "counterfactual"),
        "{error}"
    );
    // A wrong observation length is refused by the buffer of experiences itself.
    assert!(
        Counterfactuals::new(3)
            .push(&[0.0; 2], 0.0, &[0.0; 3], false)
            .is_err()
    );
}

/// The mean `|TD target|` of a step, by hand: on terminated rows the target is the reward itself, so a
/// batch of terminated rows with rewards 1, -2, 3, -4 has mean |target| 2.5; and an episode's report
/// averages its steps' means.
#[test]
fn td_target_scale_by_hand() {
    let mut dqn = Dqn::new(2, 2, &small_config(), 4).unwrap();
    assert_eq!(dqn.last_td_target(), 0.0);
    let batch = Batch {
        observations: vec![0.5; 8],
        next_observations: vec![-0.5; 8],
        actions: vec![0, 1, 0, 1],
        rewards: vec![1.0, -2.0, 3.0, -4.0],
        terminated: vec![true; 4],
    };
    dqn.train_on_batch(&batch).unwrap();
    assert_eq!(dqn.last_td_target(), 2.5);
    // Bootstrapped rows add gamma * max_a' Q_target(s', a'), computed here from the target's own forward.
    let mut bootstrapped = batch.clone();
    bootstrapped.terminated = vec![false; 4];
    let next_max = {
        let mut scratch = [vec![0.0; 128], vec![0.0; 128]];
        let q = forward_one(
            &dqn.learner.arch,
            dqn.target_parameters(),
            &[-0.5, -0.5],
            &mut scratch,
        );
        q.iter().copied().fold(f32::NEG_INFINITY, f32::max)
    };
    dqn.train_on_batch(&bootstrapped).unwrap();
    let gamma = dqn.config().gamma as f32;
    let by_hand = [1.0f32, -2.0, 3.0, -4.0]
        .iter()
        .map(|r| (r + gamma * next_max).abs())
        .sum::<f32>()
        / 4.0;
    assert!(
        close(dqn.last_td_target() as f32, by_hand, 1e-6),
        "{} vs {by_hand}",
        dqn.last_td_target()
    );
}

/// `q_scale` is the mean over the probe of the largest Q-value, as the single-observation path computes
/// it row by row, for the online and the target network; it draws nothing and changes nothing, so a
/// run that probes after every episode trains to the same parameters as one that does not.
#[test]
fn q_scale_is_the_mean_max_q_and_changes_no_trajectory() {
    let probe: Vec<f32> = (0..6 * 6).map(|i| f32::from(u8::from(i % 7 == 0))).collect();
    let run = |probing: bool| {
        let mut env = Chain::new(6);
        let mut dqn = Dqn::new(6, 2, &chain_config(), 3).unwrap();
        let mut scales = Vec::new();
        for e in 0..40 {
            let report = dqn.run_episode(&mut env, e).unwrap();
            if probing {
                scales.push(dqn.q_scale(&probe).unwrap());
            }
            if report.updates > 0 {
                let td = report.mean_td_target.unwrap();
                assert!(td.is_finite() && td >= 0.0, "{report:?}");
            } else {
                assert_eq!(report.mean_td_target, None);
            }
        }
        (dqn, scales)
    };
    let (mut probed, scales) = run(true);
    let (plain, _) = run(false);
    assert_eq!(probed.parameters(), plain.parameters());
    assert_eq!(probed.total_steps(), plain.total_steps());
    let last = *scales.last().unwrap();
    let by_rows = |params: &[f32]| {
        let mut scratch = [vec![0.0; 128], vec![0.0; 128]];
        probe
            .chunks_exact(6)
            .map(|obs| {
                let q = forward_one(&probed.learner.arch, params, obs, &mut scratch);
                f64::from(q.iter().copied().fold(f32::NEG_INFINITY, f32::max))
            })
            .sum::<f64>()
            / 6.0
    };
    let (online, target) = (by_rows(probed.parameters()), by_rows(probed.target_parameters()));
    assert!((last.online - online).abs() < 1e-5, "{last:?} vs {online}");
    assert!((last.target - target).abs() < 1e-5, "{last:?} vs {target}");
    // The chain pays 1 once, at the goal: a learned greedy Q-value is at most about 1 (the one-hot
    // states 0..5 of the probe are 1, gamma, ..., gamma^4 steps from it; the goal itself is never acted in).
    assert!(last.online > 0.5 && last.online < 1.2, "{last:?}");
    let wrong = probed.q_scale(&probe[..7]).unwrap_err();
    assert!(wrong.to_string().contains("probe observations"), "{wrong}");
    assert!(probed.q_scale(&[]).is_err());
}

/// The fused kernel (AVX-512, else AVX2) and the generic (candle gemm) kernel report the same Q-scale and the same
/// TD-target scale, to their rounding, over the same training on the paper's network shape.
#[test]
fn q_scale_and_td_targets_agree_between_kernels() {
    use crate::network::Kernel;
    use rand::Rng;
    let config = DqnConfig {
        hidden_sizes: vec![128, 128],
        batch_size: 64,
        ..Default::default()
    };
    let mut generic = Dqn::new(14, 7, &config, 21).unwrap();
    generic.set_kernel(Kernel::Generic).unwrap();
    let mut fused = generic.clone();
    if fused.set_kernel(Kernel::FusedAvx512).is_err() && fused.set_kernel(Kernel::FusedAvx2).is_err() {
        // Nothing to compare on this CPU: every network runs the generic kernel.
        assert_eq!(fused.kernel(), Kernel::Generic);
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let probe: Vec<f32> = (0..256 * 14).map(|_| rng.random_range(0.0..1.2)).collect();
    for step in 0..30 {
        let batch = random_batch(&mut rng, 64, 14, 7);
        generic.train_on_batch(&batch).unwrap();
        fused.train_on_batch(&batch).unwrap();
        let (g, f) = (generic.last_td_target() as f32, fused.last_td_target() as f32);
        assert!(
            close(g, f, 1e-4),
            "step {step}: TD target scale {g} (generic) vs {f} (fused)"
        );
        if step % 10 == 4 {
            generic.update_target();
            fused.update_target();
        }
        let (g, f) = (generic.q_scale(&probe).unwrap(), fused.q_scale(&probe).unwrap());
        assert!(
            close(g.online as f32, f.online as f32, 1e-4),
            "step {step}: {g:?} vs {f:?}"
        );
        assert!(
            close(g.target as f32, f.target as f32, 1e-4),
            "step {step}: {g:?} vs {f:?}"
        );
    }
    // The target was last copied 5 steps ago: the two networks differ.
    let last = generic.q_scale(&probe).unwrap();
    assert_ne!(last.online, last.target);
}
