//! Checkpoints: a directory with `weights.safetensors` (online and target networks, tensors named
//! `online.layer{l}.weight` `(out, in)` and `online.layer{l}.bias`, convolutions
//! `online.conv{l}.weight` `(out, in, k, k)` and `online.conv{l}.bias`, the LSTM's
//! `online.lstm.weight_ih` / `weight_hh` / `bias_ih` / `bias_hh` as PyTorch names them, likewise
//! `target.*`) and
//! `agent.ron` (the config, the shapes and the step counters). Adam's moments and the replay buffer
//! are not saved: a loaded agent acts exactly like the saved one and can be evaluated or trained on.
//! Each file is written atomically, the weights first: a reader sees the old file or the whole new one.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::architecture::Architecture;
use crate::config::DqnConfig;
use crate::dqn::Dqn;
use crate::error::{Error, ErrorKind};

/// File name of the weights inside a checkpoint directory.
pub const WEIGHTS_FILE: &str = "weights.safetensors";
/// File name of the metadata inside a checkpoint directory.
pub const META_FILE: &str = "agent.ron";

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Meta {
    observation_len: usize,
    /// `(channels, height, width)` for an agent on images ([`Dqn::for_images`]).
    #[serde(default)]
    image: Option<(usize, usize, usize)>,
    num_actions: usize,
    total_steps: u64,
    episodes: u64,
    decay_steps: u64,
    config: DqnConfig,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| {
        ErrorKind::Io {
            path: path.to_path_buf(),
            source,
        }
        .into()
    }
}

/// Writes `contents` to `path` atomically (the workspace's `atomic-files`: a temporary file, fsync,
/// rename, fsync of the directory; removed again on failure), so a checkpoint file is either the old one
/// or the whole new one, never torn.
fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), Error> {
    atomic_files::write(path, contents).map_err(|e| io_error(path)(e.source))
}

fn checkpoint_error(path: &Path, message: impl Into<String>) -> Error {
    ErrorKind::Checkpoint {
        path: path.to_path_buf(),
        message: message.into(),
    }
    .into()
}

impl Dqn {
    /// Writes a checkpoint into directory `dir` (created if missing).
    pub fn save(&self, dir: impl AsRef<Path>) -> Result<(), Error> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let arch = &self.learner.arch;
        let mut tensors = HashMap::new();
        for (prefix, params) in [("online", &self.learner.online), ("target", &self.learner.target)] {
            for (name, range, dims) in tensor_layout(arch, prefix) {
                tensors.insert(name, Tensor::from_slice(&params[range], dims, &Device::Cpu)?);
            }
        }
        let weights = dir.join(WEIGHTS_FILE);
        let bytes =
            safetensors::serialize(&tensors, None).map_err(|e| checkpoint_error(&weights, e.to_string()))?;
        write_atomic(&weights, &bytes)?;
        let meta = Meta {
            observation_len: self.observation_len(),
            image: arch.image(),
            num_actions: self.num_actions(),
            total_steps: self.total_steps,
            episodes: self.episodes,
            decay_steps: self.decay_steps,
            config: self.config().clone(),
        };
        let text = ron::ser::to_string_pretty(&meta, ron::ser::PrettyConfig::default())
            .map_err(|e| checkpoint_error(&dir.join(META_FILE), e.to_string()))?;
        let meta_path = dir.join(META_FILE);
        write_atomic(&meta_path, text.as_bytes())?;
        Ok(())
    }

    /// Loads a checkpoint written by [`Dqn::save`]. Exploration and replay sampling restart from `seed`.
    pub fn load(dir: impl AsRef<Path>, seed: u64) -> Result<Self, Error> {
        let dir = dir.as_ref();
        let meta_path = dir.join(META_FILE);
        let text = std::fs::read_to_string(&meta_path).map_err(io_error(&meta_path))?;
        let meta: Meta = ron::from_str(&text).map_err(|e| {
            Error::from(ErrorKind::ConfigSyntax {
                origin: meta_path.display().to_string(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })
        })?;
        meta.config.validate()?;
        crate::dqn::check_checkpoint_size(
            &meta_path,
            meta.observation_len,
            meta.image,
            meta.num_actions,
            &meta.config,
        )?;
        let arch = match meta.image {
            Some(image) => Architecture::for_images(
                image,
                &meta.config.conv_layers,
                meta.config.lstm,
                &meta.config.hidden_sizes,
                meta.num_actions,
            )?,
            None => Architecture::new(meta.observation_len, &meta.config.hidden_sizes, meta.num_actions),
        };
        if arch.input_len() != meta.observation_len {
            return Err(checkpoint_error(
                &meta_path,
                format!(
                    "observation_len {} does not match the image {:?}",
                    meta.observation_len, meta.image
                ),
            ));
        }
        let weights_path: PathBuf = dir.join(WEIGHTS_FILE);
        let tensors = candle_core::safetensors::load(&weights_path, &Device::Cpu)?;
        let read = |prefix: &str| -> Result<Vec<f32>, Error> {
            let mut params = vec![0.0f32; arch.num_params()];
            for (name, range, dims) in tensor_layout(&arch, prefix) {
                let tensor = tensors
                    .get(&name)
                    .ok_or_else(|| checkpoint_error(&weights_path, format!("missing tensor `{name}`")))?;
                if tensor.dims() != dims.as_slice() {
                    return Err(checkpoint_error(
                        &weights_path,
                        format!("tensor `{name}` has shape {:?}, expected {dims:?}", tensor.dims()),
                    ));
                }
                let values = tensor
                    .flatten_all()?
                    .to_dtype(candle_core::DType::F32)?
                    .to_vec1::<f32>()?;
                params[range].copy_from_slice(&values);
            }
            Ok(params)
        };
        let online = read("online")?;
        let target = read("target")?;
        let mut agent = Dqn::from_parts(meta.config, arch, online, seed);
        agent.learner.target = target;
        agent.total_steps = meta.total_steps;
        agent.episodes = meta.episodes;
        agent.decay_steps = meta.decay_steps;
        Ok(agent)
    }
}

/// Every tensor of one network (`prefix` is `online` or `target`): its name, where it lives in the flat
/// parameters, and its shape.
fn tensor_layout(arch: &Architecture, prefix: &str) -> Vec<(String, std::ops::Range<usize>, Vec<usize>)> {
    let mut out = Vec::new();
    for (l, g) in arch.convs().iter().enumerate() {
        out.push((
            format!("{prefix}.conv{l}.weight"),
            arch.conv_weight_range(l),
            vec![g.out_channels, g.in_channels, g.kernel, g.kernel],
        ));
        out.push((
            format!("{prefix}.conv{l}.bias"),
            arch.conv_bias_range(l),
            vec![g.out_channels],
        ));
    }
    if let Some(g) = arch.lstm() {
        // PyTorch's `nn.LSTM` names and shapes.
        let start = arch.lstm_range().start;
        let shapes = [
            ("weight_ih", vec![4 * g.hidden, g.input]),
            ("weight_hh", vec![4 * g.hidden, g.hidden]),
            ("bias_ih", vec![4 * g.hidden]),
            ("bias_hh", vec![4 * g.hidden]),
        ];
        for ((name, dims), range) in shapes.into_iter().zip(g.offsets()) {
            out.push((
                format!("{prefix}.lstm.{name}"),
                start + range.start..start + range.end,
                dims,
            ));
        }
    }
    for l in 0..arch.num_layers() {
        let (n_in, n_out) = arch.layer_dims(l);
        out.push((
            format!("{prefix}.layer{l}.weight"),
            arch.weight_range(l),
            vec![n_out, n_in],
        ));
        out.push((format!("{prefix}.layer{l}.bias"), arch.bias_range(l), vec![n_out]));
    }
    out
}
