//! The DQN for a composed task: the one place a [`ShapedTask`] meets the agent's network settings.

use agent::{Dqn, Environment};
use robobo_compose::ShapedTask;

use crate::error::Error;

/// Checks that `config`'s network fits `task`'s observation: convolutions (and the LSTM) need an
/// observation of stacked camera frames only (a task whose `observation` is just `Pixels`, without
/// the phase one-hot), and their kernels must fit the frames; returns that image shape, or `None`
/// for a network on the flat observation. The error is the agent's own
/// ([`agent::ErrorKind::InvalidConfig`], naming the field at fault): place it in the agent file with
/// [`agent::Error::at_value_in`].
pub fn check_agent(
    task: &ShapedTask,
    config: &agent::DqnConfig,
) -> Result<Option<(usize, usize, usize)>, agent::Error> {
    let actions = task.num_actions();
    if config.conv_layers.is_empty() && config.lstm.is_none() {
        return agent::check_size(task.observation_len(), None, actions, config).map(|()| None);
    }
    match task.image_shape() {
        Some(image) => {
            config.check_image(image)?;
            agent::check_size(task.observation_len(), Some(image), actions, config).map(|()| Some(image))
        }
        None => Err(agent::ErrorKind::InvalidConfig {
            field: if config.conv_layers.is_empty() {
                "lstm"
            } else {
                "conv_layers"
            }
            .to_string(),
            message: format!(
                "convolutions and an LSTM need a task whose observation is camera frames only \
                 (`observation: [Pixels(frames: 4)]`, no phase observation); task {} gives {} values",
                task.origin(),
                task.observation_len()
            ),
            location: None,
        }
        .into()),
    }
}

/// A fresh DQN for `task` from `config`, seeded `seed`: on the flat observation, or through the
/// config's convolutions on the stacked frames (see [`check_agent`]). `context` (the
/// run's name) prefixes the agent's errors.
pub fn new_agent(
    task: &ShapedTask,
    config: &agent::DqnConfig,
    seed: u64,
    context: &str,
) -> Result<Dqn, Error> {
    let wrap = |source| Error::Agent {
        context: context.to_string(),
        cause: source,
    };
    let actions = task.num_actions();
    match check_agent(task, config).map_err(wrap)? {
        Some(image) => Dqn::for_images(image, actions, config, seed).map_err(wrap),
        None => Dqn::new(task.observation_len(), actions, config, seed).map_err(wrap),
    }
}
