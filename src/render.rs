//! `robobo-lab render`: play one episode of a task with a policy and save it as a GIF (with the
//! camera's view inset) or as a PNG of the last frame.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robobo_sim::{Env, GifRecorder, Task};

use crate::error::{Error, Result};

/// Who chooses the actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// Uniformly random actions from a ChaCha8 stream seeded with the episode seed.
    Random,
}

/// What to render.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// The task file.
    pub task: PathBuf,
    /// The policy.
    pub policy: Policy,
    /// The episode seed (layout, start, noise and the random policy).
    pub seed: u64,
    /// Where to write: `.gif` for the whole episode, `.png` for the last frame.
    pub out: PathBuf,
    /// Frame size in pixels (square).
    pub size: u32,
    /// At most this many agent steps (the task's time limit ends it earlier).
    pub max_steps: u32,
}

/// What was rendered.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    /// Agent steps played.
    pub steps: u32,
    /// Frames written (1 for a PNG).
    pub frames: usize,
    /// Whether the task itself ended the episode.
    pub terminated: bool,
    /// The task's primary metric at the end, with its name and unit.
    pub primary: (f64, &'static str, &'static str),
}

/// Plays the episode and writes the picture.
pub fn render_episode(options: &RenderOptions) -> Result<RenderSummary> {
    let context = || options.task.display().to_string();
    let sim = |cause| Error::Sim {
        context: context(),
        cause,
    };
    let task = Task::from_path(&options.task).map_err(sim)?;
    let mut env = Env::new(&task).map_err(sim)?;
    env.reset(options.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let gif = is_gif(&options.out);
    // One frame per agent step (0.3 s by default), shown at that duration: the GIF plays in real time.
    let frame_ms = (task.physics.action_duration * 1000.0).round() as u32;
    let mut recorder = GifRecorder::new(options.size, frame_ms);
    if gif {
        recorder.record(&env);
    }
    let mut steps = 0;
    let mut terminated = false;
    while steps < options.max_steps {
        let action = match options.policy {
            Policy::Random => rng.random_range(0..env.num_actions()),
        };
        let result = env.step(action).map_err(sim)?;
        steps += 1;
        if gif {
            recorder.record(&env);
        }
        if result.done() {
            terminated = result.terminated;
            break;
        }
    }
    let frames = if gif {
        recorder.save(&options.out).map_err(sim)?;
        recorder.frames().len()
    } else {
        robobo_sim::save_png(&robobo_sim::render_frame(&env, options.size), &options.out).map_err(sim)?;
        1
    };
    let (name, unit) = task.kind.primary_metric();
    Ok(RenderSummary {
        steps,
        frames,
        terminated,
        primary: (env.episode_metrics().primary, name, unit),
    })
}

fn is_gif(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("gif"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(out: PathBuf) -> RenderOptions {
        RenderOptions {
            task: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/tasks/push_home.ron"),
            policy: Policy::Random,
            seed: 3,
            out,
            size: 120,
            max_steps: 12,
        }
    }

    #[test]
    fn renders_an_episode_gif_and_a_last_frame_png() {
        let dir = std::env::temp_dir().join(format!("robobo-lab-render-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let gif = render_episode(&options(dir.join("ep.gif"))).unwrap();
        // The start and one frame per step; 12 random steps do not deliver the block at seed 3.
        assert_eq!((gif.steps, gif.frames, gif.terminated), (12, 13, false));
        assert_eq!(gif.primary, (0.0, "delivered", "0/1"));
        assert_eq!(&std::fs::read(dir.join("ep.gif")).unwrap()[..6], b"GIF89a");
        let png = render_episode(&options(dir.join("ep.png"))).unwrap();
        assert_eq!((png.steps, png.frames), (12, 1));
        let image = image::open(dir.join("ep.png")).unwrap();
        assert_eq!((image.width(), image.height()), (120, 120));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
