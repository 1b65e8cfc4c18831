//! `robobo-lab render`: play one episode of a task with a policy and save it as a GIF (with the
//! camera's view inset) or as a PNG of the last frame.

use std::path::{Path, PathBuf};

use std::ops::ControlFlow;

use agent::{Controller, UniformRandom, play_episode};
use robobo_sim::{Env, GifRecorder, Task};

use crate::error::{Error, Result};
use crate::load_trained;
use robobo_compose::ShapedTask;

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

/// The bare simulator as an [`agent::Environment`] (reward 0, no machine): what the random policy plays
/// (and `robobo-lab calibrate`'s controllers).
pub(crate) struct Unshaped(pub(crate) Env);

impl agent::Environment for Unshaped {
    type Error = robobo_sim::SimError;

    fn observation_len(&self) -> usize {
        self.0.observation_len()
    }

    fn num_actions(&self) -> usize {
        self.0.num_actions()
    }

    fn reset(&mut self, seed: u64) -> std::result::Result<(), Self::Error> {
        self.0.reset(seed);
        Ok(())
    }

    fn observation(&self) -> &[f32] {
        self.0.observation()
    }

    fn step(&mut self, action: usize) -> std::result::Result<agent::EnvStep, Self::Error> {
        let step = self.0.step(action)?;
        Ok(agent::EnvStep {
            reward: 0.0,
            terminated: step.terminated,
            truncated: step.truncated,
        })
    }
}

/// Plays the episode through the one episode loop, drawing a frame after the reset and after every step
/// into `recorder` (when given) and stopping after `max_steps`.
fn play<E: agent::Environment>(
    env: &mut E,
    controller: &mut dyn Controller,
    options: &RenderOptions,
    sim: impl Fn(&E) -> &Env,
    mut recorder: Option<&mut GifRecorder>,
) -> std::result::Result<agent::Played, agent::Error> {
    let mut steps = 0u32;
    play_episode(env, options.seed, controller, |env| {
        if let Some(recorder) = recorder.as_deref_mut() {
            recorder.record(sim(env));
        }
        steps += 1;
        if steps > options.max_steps {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
}

/// Plays the episode and writes the picture.
pub fn render_episode(options: &RenderOptions) -> Result<RenderSummary> {
    let task_of = |path: &Path| {
        Task::from_path(path).map_err(|cause| Error::Sim {
            context: path.display().to_string(),
            cause,
        })
    };
    let agent_error = |context: &str| {
        let context = context.to_string();
        move |cause| Error::Agent { context, cause }
    };
    let gif = is_gif(&options.out);
    // One frame per agent step (0.3 s by default), shown at that duration: the GIF plays in real time.
    let recorder_for = |task: &Task| {
        GifRecorder::new(
            options.size,
            (task.physics.action_duration * 1000.0).round() as u32,
        )
    };
    match &options.policy {
        Policy::Random => {
            let path = (options.task.as_ref())
                .ok_or_else(|| Error::Invalid("a random policy needs a task: give --task".to_string()))?;
            let task = task_of(path)?;
            let mut env = Unshaped(Env::new(&task).map_err(|cause| Error::Sim {
                context: path.display().to_string(),
                cause,
            })?);
            let mut recorder = recorder_for(&task);
            let mut random = UniformRandom::new(env.0.num_actions(), options.seed);
            let played = play(
                &mut env,
                &mut random,
                options,
                |e| &e.0,
                gif.then_some(&mut recorder),
            )
            .map_err(agent_error("render"))?;
            save(options, &task, &env.0, &recorder, &played)
        }
        Policy::Trained(dir) => {
            let mut run = load_trained(dir)?;
            if let Some(path) = &options.task {
                let given = task_of(path)?;
                if given.name != run.task.name {
                    return Err(Error::Invalid(format!(
                        "{} was trained on task {:?}, not {:?}: leave out --task to play its own",
                        dir.display(),
                        run.task.name,
                        given.name
                    )));
                }
            }
            let mut recorder = recorder_for(&run.task);
            let played = play(
                &mut run.env,
                &mut run.dqn.greedy(),
                options,
                ShapedTask::sim,
                gif.then_some(&mut recorder),
            )
            .map_err(agent_error(&run.config.id))?;
            save(options, &run.task, run.env.sim(), &recorder, &played)
        }
    }
}

/// Writes the GIF (or the last frame as a PNG) and says what was rendered.
fn save(
    options: &RenderOptions,
    task: &Task,
    last: &Env,
    recorder: &GifRecorder,
    played: &agent::Played,
) -> Result<RenderSummary> {
    let sim_error = |cause| Error::Sim {
        context: options.out.display().to_string(),
        cause,
    };
    let frames = if is_gif(&options.out) {
        recorder.save(&options.out).map_err(sim_error)?;
        recorder.frames().len()
    } else {
        robobo_sim::save_png(&robobo_sim::render_frame(last, options.size), &options.out)
            .map_err(sim_error)?;
        1
    };
    let (name, unit) = task.kind.primary_metric();
    Ok(RenderSummary {
        steps: u32::try_from(played.steps).unwrap_or(u32::MAX),
        frames,
        terminated: played.terminated,
        primary: (last.episode_metrics().primary, name, unit),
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
            task: Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tasks/push_home.ron")),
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
