//! The agent with convolutions: the seed-sized network's shape, the fused step against candle's
//! `Conv2d` autograd, learning from pixels, checkpoints.

use rand::Rng;

use crate::config::{Decay, DqnConfig, EpsilonSchedule, TargetUpdate};
use crate::conv::ConvLayer;
use crate::dqn::{Dqn, stream};
use crate::tests::{assert_fused_step_matches_candle, assert_parallel_training_is_sequential};
use rl_env::{EnvStep, Environment};

fn layer(channels: usize, kernel: usize, stride: usize) -> ConvLayer {
    ConvLayer {
        channels,
        kernel,
        stride,
    }
}

fn config(conv_layers: Vec<ConvLayer>, hidden: Vec<usize>) -> DqnConfig {
    DqnConfig {
        conv_layers,
        hidden_sizes: hidden,
        learning_rate: 3e-3,
        batch_size: 32,
        buffer_size: 2_000,
        learning_starts: 100,
        train_frequency: 1,
        target_update: TargetUpdate::Hard { every_steps: 50 },
        epsilon: EpsilonSchedule {
            exploration_episodes: 0,
            start: 1.0,
            end: 0.05,
            decay: Decay::Linear { steps: 300 },
        },
        ..DqnConfig::default()
    }
}

#[test]
fn the_seed_sized_network_has_the_hand_counted_parameters() {
    // 4 x 64 x 64 -> 16 x 30 x 30 -> 32 x 13 x 13 -> 32 x 5 x 5 = 800 -> 5 Q-values.
    // conv1 16*4*25 + 16 = 1616, conv2 32*16*25 + 32 = 12832, conv3 32*32*25 + 32 = 25632,
    // head 800*5 + 5 = 4005: 44085.
    let c = config(vec![layer(16, 5, 2), layer(32, 5, 2), layer(32, 5, 2)], vec![]);
    let mut agent = Dqn::for_images((4, 64, 64), 5, &c, 0).unwrap();
    assert_eq!(agent.num_params(), 44_085);
    assert_eq!(agent.image_shape(), Some((4, 64, 64)));
    assert_eq!(agent.observation_len(), 4 * 64 * 64);
    assert_eq!(agent.q_values(&vec![0.5; 4 * 64 * 64]).unwrap().len(), 5);
    assert!(
        agent.q_values(&[0.0; 10]).is_err(),
        "a wrong-sized observation is an error"
    );
    // A kernel larger than its input, and convolutions without an image shape, are errors.
    let too_big = config(vec![layer(4, 9, 1)], vec![]);
    assert!(Dqn::for_images((1, 8, 8), 2, &too_big, 0).is_err());
    let err = Dqn::new(64, 2, &c, 0).unwrap_err().to_string();
    assert!(err.contains("conv_layers"), "{err}");
}

#[test]
fn the_same_seed_gives_the_same_network_and_another_seed_another() {
    let c = config(vec![layer(4, 3, 1)], vec![8]);
    let obs: Vec<f32> = (0..64).map(|i| i as f32 / 64.0).collect();
    let q = |seed| {
        Dqn::for_images((1, 8, 8), 2, &c, seed)
            .unwrap()
            .q_values(&obs)
            .unwrap()
            .to_vec()
    };
    assert_eq!(q(7), q(7));
    assert_ne!(q(7), q(8));
}

/// The fused convolution step against candle's `Conv2d` + autograd + `AdamW` on the same weights, for
/// five steps: losses, every parameter after each step, and the Q-values.
fn fused_conv_matches_candle(config: DqnConfig, image: (usize, usize, usize), n_act: usize) {
    assert_fused_step_matches_candle(Dqn::for_images(image, n_act, &config, 3).unwrap(), false);
}

#[test]
fn fused_conv_step_matches_candle_on_two_strided_convolutions_and_a_hidden_layer() {
    // Stride 2 then 1, odd sizes (3 x 11 x 9 -> 4 x 5 x 4 -> 6 x 3 x 2), a hidden layer of 16.
    fused_conv_matches_candle(
        DqnConfig {
            batch_size: 8,
            ..config(vec![layer(4, 3, 2), layer(6, 3, 1)], vec![16])
        },
        (3, 11, 9),
        3,
    );
}

#[test]
fn fused_conv_step_matches_candle_on_the_seed_layout_with_double_dqn_and_clipping() {
    // Three 5 x 5 stride-2 convolutions straight to the Q-values, as scenarios/agents/seed001/cnn.ron,
    // on 2 x 40 x 40 frames; a tight clip so that it is active.
    fused_conv_matches_candle(
        DqnConfig {
            batch_size: 4,
            double_dqn: true,
            max_grad_norm: Some(0.05),
            learning_rate: 2.5e-4,
            ..config(vec![layer(8, 5, 2), layer(8, 5, 2), layer(8, 5, 2)], vec![])
        },
        (2, 40, 40),
        5,
    );
}

/// One-step episodes: an 8 x 8 image with one bright pixel in the left or the right half; action 0
/// is right for the left half, action 1 for the right. Reward 1 when right, 0 otherwise.
struct Halves {
    obs: Vec<f32>,
    left: bool,
}

impl Environment for Halves {
    type Error = std::convert::Infallible;
    fn observation_len(&self) -> usize {
        64
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64) -> Result<(), Self::Error> {
        let mut rng = stream(seed, 9);
        let row = rng.random_range(0..8);
        let col = rng.random_range(0..4);
        self.left = rng.random::<bool>();
        self.obs.fill(0.0);
        self.obs[row * 8 + if self.left { col } else { 4 + col }] = 1.0;
        Ok(())
    }
    fn observation(&self) -> &[f32] {
        &self.obs
    }
    fn step(&mut self, action: usize) -> Result<EnvStep, Self::Error> {
        let right = (action == 0) == self.left;
        Ok(EnvStep {
            reward: f32::from(u8::from(right)),
            terminated: true,
            truncated: false,
        })
    }
}

#[test]
fn it_learns_which_half_of_the_image_is_lit_and_a_checkpoint_keeps_it() {
    let c = config(vec![layer(4, 3, 1)], vec![16]);
    let mut agent = Dqn::for_images((1, 8, 8), 2, &c, 3).unwrap();
    let mut env = Halves {
        obs: vec![0.0; 64],
        left: true,
    };
    for episode in 0..600 {
        agent.run_episode(&mut env, episode).unwrap();
    }
    assert!(agent.updates() > 400);
    let greedy = agent
        .evaluate(&mut env, &(10_000..10_100).collect::<Vec<_>>())
        .unwrap();
    let correct = greedy.iter().filter(|r| r.episode_return == 1.0).count();
    assert!(correct >= 95, "{correct}/100 greedy choices right");

    let dir = std::env::temp_dir().join(format!("agent-conv-checkpoint-{}", std::process::id()));
    agent.save(&dir).unwrap();
    let mut loaded = Dqn::load(&dir, 0).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(loaded.image_shape(), Some((1, 8, 8)));
    assert_eq!(loaded.parameters(), agent.parameters());
    assert_eq!(loaded.target_parameters(), agent.target_parameters());
    for seed in 0..20 {
        env.reset(seed).unwrap();
        let obs = env.observation().to_vec();
        assert_eq!(loaded.q_values(&obs).unwrap(), agent.q_values(&obs).unwrap());
    }
}

#[test]
fn conv_training_is_deterministic_from_the_seed() {
    let c = config(vec![layer(3, 3, 2)], vec![8]);
    let run = |seed| {
        let mut agent = Dqn::for_images((1, 8, 8), 2, &c, seed).unwrap();
        let mut env = Halves {
            obs: vec![0.0; 64],
            left: true,
        };
        for episode in 0..200 {
            agent.run_episode(&mut env, episode).unwrap();
        }
        agent.parameters().to_vec()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

#[test]
fn conv_and_lstm_training_on_parallel_threads_gives_the_sequential_numbers() {
    // The convolutions and the LSTM use the single-threaded kernel too: agents trained at once on
    // four threads end with the weights of the same agents trained one after the other.
    let train = |seed: u64| {
        let lstm = (seed % 2 == 1).then_some(4);
        let c = DqnConfig {
            lstm,
            ..config(vec![layer(3, 3, 1)], vec![8])
        };
        let mut agent = Dqn::for_images((1, 8, 8), 2, &c, seed).unwrap();
        let mut env = Halves {
            obs: vec![0.0; 64],
            left: true,
        };
        for episode in 0..150 {
            agent.run_episode(&mut env, episode).unwrap();
        }
        agent.parameters().to_vec()
    };
    assert_parallel_training_is_sequential(train);
}

#[test]
fn the_shipped_cnn_settings_load_and_build_the_seed_sized_network() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/agents/seed001/cnn.ron"
    );
    let config = DqnConfig::from_path(path).unwrap();
    assert_eq!(config.conv_layers.len(), 3);
    assert_eq!(
        Dqn::for_images((4, 64, 64), 5, &config, 0).unwrap().num_params(),
        44_085
    );
    // cnn_lstm.ron is cnn.ron with the LSTM of 256 (the count of the seed-sized LSTM test).
    let lstm_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/agents/seed001/cnn_lstm.ron"
    );
    let lstm = DqnConfig::from_path(lstm_path).unwrap();
    assert_eq!(lstm.lstm, Some(256));
    assert_eq!(
        DqnConfig {
            lstm: None,
            ..lstm.clone()
        },
        config
    );
    assert_eq!(
        Dqn::for_images((4, 64, 64), 5, &lstm, 0).unwrap().num_params(),
        1_123_557
    );
    let bad = "(conv_layers: [(channels: 0, kernel: 3, stride: 1)])";
    let err = DqnConfig::from_ron_str(bad, "bad.ron").unwrap_err().to_string();
    assert!(err.contains("conv_layers") && err.contains("bad.ron"), "{err}");
}

#[test]
fn the_seed_sized_lstm_network_has_the_hand_counted_parameters() {
    // Each 1 x 64 x 64 frame: conv1 16*1*25 + 16 = 416, conv2 12832, conv3 25632 (800 features);
    // LSTM of 256: W_ih 1024*800 + W_hh 1024*256 + two biases 2*1024 = 1,083,392; head 256*5 + 5 = 1285.
    let c = DqnConfig {
        lstm: Some(256),
        ..config(vec![layer(16, 5, 2), layer(32, 5, 2), layer(32, 5, 2)], vec![])
    };
    let mut agent = Dqn::for_images((4, 64, 64), 5, &c, 0).unwrap();
    assert_eq!(agent.num_params(), 416 + 12_832 + 25_632 + 1_083_392 + 1_285);
    assert_eq!(agent.q_values(&vec![0.5; 4 * 64 * 64]).unwrap().len(), 5);
    let err = Dqn::new(64, 2, &c, 0).unwrap_err().to_string();
    assert!(err.contains("lstm"), "{err}");
    let zero = DqnConfig {
        lstm: Some(0),
        ..c.clone()
    };
    assert!(zero.validate().is_err());
}

#[test]
fn fused_lstm_step_matches_candle_after_convolutions() {
    // 3 frames of 9 x 7, each through a stride-2 convolution (4 x 4 x 3 = 48 features), an LSTM of 6
    // over the frames, a hidden layer of 5. (The sizes leave no remainder to the stride: candle's
    // convolution backward returns a wrong-sized input gradient when they do.)
    fused_conv_matches_candle(
        DqnConfig {
            batch_size: 6,
            lstm: Some(6),
            ..config(vec![layer(4, 3, 2)], vec![5])
        },
        (3, 9, 7),
        3,
    );
}

#[test]
fn fused_lstm_step_matches_candle_on_raw_frames_with_double_dqn_and_clipping() {
    // No convolutions: the LSTM of 7 reads 4 frames of 5 x 3 pixels, straight to the Q-values.
    fused_conv_matches_candle(
        DqnConfig {
            batch_size: 5,
            lstm: Some(7),
            double_dqn: true,
            max_grad_norm: Some(0.05),
            learning_rate: 2.5e-4,
            ..config(vec![], vec![])
        },
        (4, 5, 3),
        4,
    );
}

/// Two-frame episodes in one step: a bright pixel moves left or right between the frames; action 0 is
/// right when it moved left. Only the order of the frames tells, so the LSTM must read them in order.
struct Motion {
    obs: Vec<f32>,
    moved_left: bool,
}

impl Environment for Motion {
    type Error = std::convert::Infallible;
    fn observation_len(&self) -> usize {
        2 * 6
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64) -> Result<(), Self::Error> {
        let mut rng = stream(seed, 4);
        let start = rng.random_range(1..5);
        self.moved_left = rng.random::<bool>();
        let end = if self.moved_left { start - 1 } else { start + 1 };
        self.obs.fill(0.0);
        self.obs[start] = 1.0;
        self.obs[6 + end] = 1.0;
        Ok(())
    }
    fn observation(&self) -> &[f32] {
        &self.obs
    }
    fn step(&mut self, action: usize) -> Result<EnvStep, Self::Error> {
        Ok(EnvStep {
            reward: f32::from(u8::from((action == 0) == self.moved_left)),
            terminated: true,
            truncated: false,
        })
    }
}

#[test]
fn an_lstm_over_the_frames_learns_the_direction_of_motion_and_a_checkpoint_keeps_it() {
    let c = DqnConfig {
        lstm: Some(8),
        ..config(vec![], vec![])
    };
    let mut agent = Dqn::for_images((2, 1, 6), 2, &c, 1).unwrap();
    let mut env = Motion {
        obs: vec![0.0; 12],
        moved_left: false,
    };
    for episode in 0..800 {
        agent.run_episode(&mut env, episode).unwrap();
    }
    let greedy = agent
        .evaluate(&mut env, &(20_000..20_100).collect::<Vec<_>>())
        .unwrap();
    let correct = greedy.iter().filter(|r| r.episode_return == 1.0).count();
    assert!(correct >= 95, "{correct}/100 greedy choices right");

    let dir = std::env::temp_dir().join(format!("agent-lstm-checkpoint-{}", std::process::id()));
    agent.save(&dir).unwrap();
    let mut loaded = Dqn::load(&dir, 0).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(loaded.parameters(), agent.parameters());
    for seed in 0..20 {
        env.reset(seed).unwrap();
        let obs = env.observation().to_vec();
        assert_eq!(loaded.q_values(&obs).unwrap(), agent.q_values(&obs).unwrap());
    }
}
