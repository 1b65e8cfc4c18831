//! A trained robobo-lab run as a **policy bundle**: a directory that acts on a Robobo, real or simulated,
//! with Python and numpy alone. The bundle holds the greedy network's weights (`policy.npz`), a JSON
//! manifest with everything acting needs (the deployable observation, the camera's colour classes, the
//! action table, the machine whose phase the policy observes, the IR model and the readings calibration
//! fits to), and the pure-Python runner `robobo_policy.py` with its calibration script. `BUNDLE.md`
//! gives the format.
//!
//! Only runs trained on the deployable observation ([`robobo_sim::interface`]) export; [`export`]
//! refuses the others with an [`Error::NotDeployable`] naming the cause.
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let run = tempfile::tempdir()?;
//! std::fs::write(run.path().join("config.ron"), "(id: \"x\")")?;
//! // A run directory without its result or checkpoint names the file it misses.
//! let error = robobo_export::export(run.path(), &run.path().join("bundle"), "unknown").unwrap_err();
//! assert!(error.to_string().contains("config.ron"), "{error}");
//! # Ok(())
//! # }
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

mod error;
mod machine;
mod npz;
mod run;

use std::path::{Path, PathBuf};

use reward_fsm::Machine;
use robobo_sim::interface::{COURSE_IR, ColourClasses, HsvRange};
use robobo_sim::robobo::{BODY_BACK, BODY_FRONT};
use robobo_sim::{Env, IR_SENSORS, Normalise, ObservationPart, Task, TaskKind};
use serde_json::{Value, json};

pub use error::Error;
use run::RunFiles;

/// The bundle's runner (BUNDLE.md): `Policy.load(dir)`, `act(irs, image)`, `run(robobo, steps)`.
pub const POLICY_RUNNER: &str = include_str!("../python/robobo_policy.py");
/// The bundle's calibration script: one robot's IR sensors fitted to the simulator's model.
pub const CALIBRATION_SCRIPT: &str = include_str!("../python/calibrate_robobo.py");
/// The manifest's `format_version`.
pub const FORMAT_VERSION: u32 = 1;
/// The wall distances (m) of the manifest's IR tables, which calibration places the robot at.
pub const WALL_DISTANCES: [f64; 7] = [0.02, 0.04, 0.06, 0.08, 0.1, 0.15, 0.25];

/// What [`export`] wrote.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct Exported {
    /// The run's id.
    pub run: String,
    /// The bundle's directory.
    pub dir: PathBuf,
    /// The files written, in the bundle.
    pub files: Vec<PathBuf>,
    /// Whether the policy observes a machine's phase (the manifest then carries the machine).
    pub tracks_phase: bool,
}

/// Writes the bundle of the run in `run_dir` (its `config.ron`, `result.json` and `checkpoint/`) into
/// `out` (created if missing; files there of the same names are replaced). `code` is the code version
/// the manifest records (a commit, or `unknown`).
///
/// # Errors
/// A file of the run that is missing or does not parse; a run whose policy cannot act from the course
/// interface ([`Error::NotDeployable`]: not trained with `deployable: true`, an observation of pixels, a
/// convolutional or recurrent network, a machine rule on the simulator's state); a checkpoint that does
/// not match the run; a file of the bundle that cannot be written.
pub fn export(run_dir: &Path, out: &Path, code: &str) -> Result<Exported, Error> {
    let run = RunFiles::read(run_dir)?;
    let config = &run.config;
    let refuse = |field: &str, message: String| Error::NotDeployable {
        run: config.id.clone(),
        field: field.to_string(),
        message,
    };
    if !config.deployable {
        return Err(refuse(
            "deployable",
            "it was trained on the task's own IR sensors, not the course interface's; train it with a preset \
             that sets `deployable: true` (`robobo-lab grid --preset deploy`) or `robobo-lab train --deployable`"
                .into(),
        ));
    }
    if !config.agent.conv_layers.is_empty() || config.agent.lstm.is_some() {
        return Err(refuse(
            "agent",
            "its network has convolutions or an LSTM; the bundle's runner acts with a plain MLP".into(),
        ));
    }
    let config_path = run_dir.join("config.ron");
    let in_config = |field: &str, message: String| Error::File {
        path: config_path.clone(),
        line: 0,
        column: 0,
        message: format!("{field}: {message}"),
    };
    let mut task = Task::from_ron_str(&config.task_text, &config.task_file)
        .map_err(|e| in_config("task_text", e.to_string()))?;
    task.ir = COURSE_IR;
    if let Some(part) = task
        .observation
        .iter()
        .find(|p| matches!(p, ObservationPart::Pixels { .. }))
    {
        return Err(refuse(
            "observation",
            format!(
                "{part:?} is not part of the deployable observation (IR, wheels, the camera's colour features)"
            ),
        ));
    }
    let machine = Machine::from_source(&config.machine_text, &config.machine_file)
        .map_err(|e| in_config("machine_text", e.to_string()))?;
    let tracking = if config.phase_observation {
        let tracking = machine::tracking(&machine)
            .map_err(|u| refuse(&format!("machine rule `{}`", u.rule), u.message))?;
        Some(tracking)
    } else {
        None
    };
    let input = task.observation_len()
        + if config.phase_observation {
            machine.num_phases()
        } else {
            0
        };
    let layers = network(&run, input, task.actions.len())?;
    let ir = ir_model(&task).map_err(|e| in_config("task_text", e.to_string()))?;

    let layer_json: Vec<Value> = (0..layers.len())
        .map(|l| {
            let activation = if l + 1 == layers.len() { "linear" } else { "relu" };
            json!({ "weight": format!("layer{l}.weight"), "bias": format!("layer{l}.bias"), "activation": activation })
        })
        .collect();
    let millis = task.physics.action_duration * 1000.0;
    let manifest = json!({
        "format": "robobo-lab-policy",
        "format_version": FORMAT_VERSION,
        "robobo_lab_version": env!("CARGO_PKG_VERSION"),
        "code": code,
        "run": {
            "id": config.id, "task": config.task, "reward": config.reward, "seed": config.seed,
            "episodes": config.episodes, "phase_observation": config.phase_observation,
            "metric": run.result.metric, "final_metric": run.result.final_metric,
        },
        "network": { "file": "policy.npz", "input": input, "outputs": task.actions.len(), "layers": layer_json },
        "observation": {
            "length": input,
            "parts": task.observation.iter().map(part_json).collect::<Vec<_>>(),
            "phase_one_hot": config.phase_observation,
        },
        "camera": {
            "width": task.camera.width, "height": task.camera.height,
            "classes": classes_json(&ColourClasses::default()),
        },
        "actions": task.actions.iter().map(|a| json!({
            "name": a.name, "left": a.left, "right": a.right, "millis": millis,
        })).collect::<Vec<_>>(),
        "ir": ir,
        "machine": tracking,
    });

    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    let arrays: Vec<npz::Array<'_>> = layers
        .iter()
        .enumerate()
        .flat_map(|(l, layer)| {
            [
                npz::Array {
                    name: format!("layer{l}.weight"),
                    shape: vec![layer.outputs, layer.inputs],
                    values: &layer.weight,
                },
                npz::Array {
                    name: format!("layer{l}.bias"),
                    shape: vec![layer.outputs],
                    values: &layer.bias,
                },
            ]
        })
        .collect();
    let npz_path = out.join("policy.npz");
    let npz = npz::npz(&arrays).map_err(|e| Error::Io {
        path: npz_path.clone(),
        source: e.into(),
    })?;
    let manifest_text = serde_json::to_string_pretty(&manifest).map_err(|e| Error::Io {
        path: out.join("manifest.json"),
        source: e.into(),
    })?;
    let files: [(&str, &[u8]); 6] = [
        ("manifest.json", manifest_text.as_bytes()),
        ("policy.npz", &npz),
        ("robobo_policy.py", POLICY_RUNNER.as_bytes()),
        ("calibrate_robobo.py", CALIBRATION_SCRIPT.as_bytes()),
        ("task.ron", config.task_text.as_bytes()),
        ("machine.ron", config.machine_text.as_bytes()),
    ];
    let mut written = Vec::with_capacity(files.len());
    for (name, bytes) in files {
        let path = out.join(name);
        atomic_files::write(&path, bytes).map_err(|e| Error::Io {
            path: path.clone(),
            source: e.source,
        })?;
        written.push(path);
    }
    Ok(Exported {
        run: config.id.clone(),
        dir: out.to_path_buf(),
        files: written,
        tracks_phase: config.phase_observation,
    })
}

/// Writes `trace` (the run's native greedy evaluation: seeds, actions per step, metrics) into the bundle
/// `bundle` as `reference.json`, what the bundle's runner is checked against.
///
/// # Errors
/// The file cannot be written.
pub fn write_reference(bundle: &Path, trace: &impl serde::Serialize) -> Result<PathBuf, Error> {
    let path = bundle.join("reference.json");
    let text = serde_json::to_string_pretty(trace).map_err(|e| Error::Io {
        path: path.clone(),
        source: e.into(),
    })?;
    atomic_files::write(&path, text.as_bytes()).map_err(|e| Error::Io {
        path: path.clone(),
        source: e.source,
    })?;
    Ok(path)
}

/// One dense layer of the online network: `weight` `(outputs, inputs)` row-major, `bias` `(outputs,)`.
struct Layer {
    inputs: usize,
    outputs: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

/// The online network's dense layers from the checkpoint, checked against the run's shapes.
fn network(run: &RunFiles, input: usize, actions: usize) -> Result<Vec<Layer>, Error> {
    let path = run.dir.join("checkpoint").join("weights.safetensors");
    let wrong = |message: String| Error::Checkpoint {
        path: path.clone(),
        message,
    };
    if run.meta.observation_len != input || run.meta.num_actions != actions {
        return Err(wrong(format!(
            "it expects {} observations and {} actions, the run's task gives {input} and {actions}",
            run.meta.observation_len, run.meta.num_actions
        )));
    }
    let tensors = safetensors::SafeTensors::deserialize(&run.weights).map_err(|e| wrong(e.to_string()))?;
    let sizes: Vec<usize> = std::iter::once(input)
        .chain(run.config.agent.hidden_sizes.iter().copied())
        .chain(std::iter::once(actions))
        .collect();
    sizes
        .windows(2)
        .enumerate()
        .map(|(l, pair)| {
            let (inputs, outputs) = (pair[0], pair[1]);
            let read = |name: String, shape: &[usize]| -> Result<Vec<f32>, Error> {
                let view = tensors.tensor(&name).map_err(|e| wrong(format!("{name}: {e}")))?;
                if view.dtype() != safetensors::Dtype::F32 || view.shape() != shape {
                    return Err(wrong(format!(
                        "{name} is {:?} {:?}, expected F32 {shape:?}",
                        view.dtype(),
                        view.shape()
                    )));
                }
                Ok(view
                    .data()
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect())
            };
            Ok(Layer {
                inputs,
                outputs,
                weight: read(format!("online.layer{l}.weight"), &[outputs, inputs])?,
                bias: read(format!("online.layer{l}.bias"), &[outputs])?,
            })
        })
        .collect()
}

fn normalise_json(n: Normalise) -> Value {
    match n {
        Normalise::Linear(scale) => json!({ "kind": "linear", "scale": scale }),
        Normalise::Log1p(scale) => json!({ "kind": "log1p", "scale": scale }),
    }
}

fn part_json(part: &ObservationPart) -> Value {
    match *part {
        ObservationPart::Ir(n) => json!({ "kind": "ir", "normalise": normalise_json(n) }),
        ObservationPart::Wheels(n) => json!({ "kind": "wheels", "normalise": normalise_json(n) }),
        ObservationPart::GreenThirds(n) => json!({ "kind": "green_thirds", "normalise": normalise_json(n) }),
        ObservationPart::RedThirds(n) => json!({ "kind": "red_thirds", "normalise": normalise_json(n) }),
        ObservationPart::RedBottom => json!({ "kind": "red_bottom" }),
        // Refused before the manifest is built.
        ObservationPart::Pixels { frames } => json!({ "kind": "pixels", "frames": frames }),
    }
}

fn classes_json(classes: &ColourClasses) -> Value {
    let ranges = |ranges: &[HsvRange]| -> Vec<Value> {
        ranges
            .iter()
            .map(|r| json!({ "h": [r.h.0, r.h.1], "s": [r.s.0, r.s.1], "v": [r.v.0, r.v.1] }))
            .collect()
    };
    json!({ "green": ranges(&classes.green), "red": ranges(&classes.red) })
}

/// The manifest's `ir`: the sensor order, the model, and the simulator's readings with nothing near and
/// with a flat wall ahead of or behind the robot at [`WALL_DISTANCES`], in `task`'s arena emptied.
fn ir_model(task: &Task) -> Result<Value, robobo_sim::SimError> {
    let mut bare = task.clone();
    bare.kind = TaskKind::Avoid;
    (bare.obstacles, bare.food, bare.block, bare.target, bare.pusher) = (None, None, None, None, false);
    bare.walls.clear();
    bare.ir = COURSE_IR;
    let mut env = Env::new(&bare)?;
    let half = bare.arena_size / 2.0;
    let mut at = |x: f64, heading: f64| -> Result<[f64; 8], robobo_sim::SimError> {
        env.set_robot_pose(x, 0.0, heading)?;
        Ok(env.ir())
    };
    let nothing_near = at(0.0, 0.0)?;
    let front = WALL_DISTANCES
        .iter()
        .map(|d| at(half - d - BODY_FRONT, 0.0))
        .collect::<Result<Vec<_>, _>>()?;
    let back = WALL_DISTANCES
        .iter()
        .map(|d| at(half - d - BODY_BACK, std::f64::consts::PI))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(json!({
        "order": IR_SENSORS.iter().map(|s| s.name).collect::<Vec<_>>(),
        "model": "per sensor, the sum over its 16 rays (a 4 x 4 grid, robobo_sim::interface::COURSE_IR) of \
                  0.1288 * d^-1.7887, d the ray's length in m to the first surface (at least 0.01); a ray that \
                  meets nothing within 0.4 m adds 0",
        "nothing_near": nothing_near,
        "wall": { "distances_m": WALL_DISTANCES, "front": front, "back": back },
    }))
}
