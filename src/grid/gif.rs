//! The GIF of a cell's final greedy policy.

use std::path::Path;

use agent::{Dqn, Environment};
use robobo_sim::GifRecorder;

use crate::error::{Error, Result};
use crate::shaped_task::ShapedTask;

/// Frame size of the GIFs (pixels, square: the top-down view with the camera inset).
pub const GIF_SIZE: u32 = 320;
/// How long each frame shows: one agent step of 0.3 s, played at about twice real time.
pub const GIF_FRAME_MS: u32 = 150;

/// Plays one greedy episode of `dqn` in `env` from `seed`, recording the start and every step, and writes
/// the GIF to `path` (via a temporary file and a rename, so that a GIF is whole or absent).
pub fn record_greedy(dqn: &mut Dqn, env: &mut ShapedTask, seed: u64, path: &Path) -> Result<()> {
    let context = || format!("recording {}", path.display());
    env.reset(seed)
        .map_err(|e| Error::Invalid(format!("{}: {e}", context())))?;
    let mut recorder = GifRecorder::new(GIF_SIZE, GIF_FRAME_MS);
    recorder.record(env.sim());
    loop {
        let action = dqn.act_greedy(env.observation()).map_err(|source| Error::Agent {
            context: context(),
            cause: source,
        })?;
        let step = env
            .step(action)
            .map_err(|e| Error::Invalid(format!("{}: {e}", context())))?;
        recorder.record(env.sim());
        if step.terminated || step.truncated {
            break;
        }
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    // `save` writes atomically (temporary file, fsync, rename, directory fsync).
    recorder.save(path).map_err(|source| Error::Sim {
        context: context(),
        cause: source,
    })
}
