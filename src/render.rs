//! `robobo-lab render`: play one episode of a task with a policy and save it as a GIF (with the
//! camera's view inset) or as a PNG of the last frame.

use std::path::{Path, PathBuf};

use agent::Environment;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robobo_sim::{Env, GifRecorder, Task};

use crate::error::{Error, Result};
use crate::grid::{TrainedRun, load_trained};

/// Who chooses the actions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Policy {
    /// Uniformly random actions from a ChaCha8 stream seeded with the episode seed.
    Random,
    /// The greedy policy of a trained run: the run's directory (with `config.ron` and `checkpoint/`). The
    /// episode is played in the task (and with the reward machine) the run was trained on.
    Trained(PathBuf),
}

/// What to render.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// The task file; required for [`Policy::Random`]. For [`Policy::Trained`] the run's own task is
    /// played, and a task given here must be that one.
    pub task: Option<PathBuf>,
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

/// The one who acts, and the world it acts in.
enum Actor {
    Random { env: Box<Env>, rng: Box<ChaCha8Rng> },
    Trained(Box<TrainedRun>),
}

impl Actor {
    fn new(options: &RenderOptions) -> Result<(Actor, Task)> {
        match &options.policy {
            Policy::Random => {
                let path = options
                    .task
                    .as_ref()
                    .ok_or_else(|| Error::Invalid("a random policy needs a task: give --task".to_string()))?;
                let sim = |cause| Error::Sim {
                    context: path.display().to_string(),
                    cause,
                };
                let task = Task::from_path(path).map_err(sim)?;
                let mut env = Env::new(&task).map_err(sim)?;
                env.reset(options.seed);
                let rng = Box::new(ChaCha8Rng::seed_from_u64(options.seed));
                Ok((
                    Actor::Random {
                        env: Box::new(env),
                        rng,
                    },
                    task,
                ))
            }
            Policy::Trained(dir) => {
                let mut run = load_trained(dir)?;
                if let Some(path) = &options.task {
                    let given = Task::from_path(path).map_err(|cause| Error::Sim {
                        context: path.display().to_string(),
                        cause,
                    })?;
                    if given.name != run.task.name {
                        return Err(Error::Invalid(format!(
                            "{} was trained on task {:?}, not {:?}: leave out --task to play its own",
                            dir.display(),
                            run.task.name,
                            given.name
                        )));
                    }
                }
                run.env
                    .reset(options.seed)
                    .map_err(|e| Error::Invalid(format!("{}: {e}", dir.display())))?;
                let task = run.task.clone();
                Ok((Actor::Trained(Box::new(run)), task))
            }
        }
    }

    fn sim(&self) -> &Env {
        match self {
            Actor::Random { env, .. } => env,
            Actor::Trained(run) => run.env.sim(),
        }
    }

    /// One step; returns (terminated, done).
    fn step(&mut self) -> Result<(bool, bool)> {
        match self {
            Actor::Random { env, rng } => {
                let action = rng.random_range(0..env.num_actions());
                let result = env.step(action).map_err(|cause| Error::Sim {
                    context: "render".into(),
                    cause,
                })?;
                Ok((result.terminated, result.done()))
            }
            Actor::Trained(run) => {
                let action = run
                    .dqn
                    .act_greedy(run.env.observation())
                    .map_err(|cause| Error::Agent {
                        context: run.config.id.clone(),
                        cause,
                    })?;
                let step = run
                    .env
                    .step(action)
                    .map_err(|e| Error::Invalid(format!("{}: {e}", run.config.id)))?;
                Ok((step.terminated, step.terminated || step.truncated))
            }
        }
    }
}

/// Plays the episode and writes the picture.
pub fn render_episode(options: &RenderOptions) -> Result<RenderSummary> {
    let (mut actor, task) = Actor::new(options)?;
    let sim = |cause| Error::Sim {
        context: options.out.display().to_string(),
        cause,
    };
    let gif = is_gif(&options.out);
    // One frame per agent step (0.3 s by default), shown at that duration: the GIF plays in real time.
    let frame_ms = (task.physics.action_duration * 1000.0).round() as u32;
    let mut recorder = GifRecorder::new(options.size, frame_ms);
    if gif {
        recorder.record(actor.sim());
    }
    let mut steps = 0;
    let mut terminated = false;
    while steps < options.max_steps {
        let (ended_by_task, done) = actor.step()?;
        steps += 1;
        if gif {
            recorder.record(actor.sim());
        }
        if done {
            terminated = ended_by_task;
            break;
        }
    }
    let frames = if gif {
        recorder.save(&options.out).map_err(sim)?;
        recorder.frames().len()
    } else {
        robobo_sim::save_png(&robobo_sim::render_frame(actor.sim(), options.size), &options.out)
            .map_err(sim)?;
        1
    };
    let (name, unit) = task.kind.primary_metric();
    Ok(RenderSummary {
        steps,
        frames,
        terminated,
        primary: (actor.sim().episode_metrics().primary, name, unit),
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
            task: Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/tasks/push_home.ron")),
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
