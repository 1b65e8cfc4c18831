//! `robobo-lab export` end to end: the deploy-smoke grid's runs written as policy bundles, the manifest
//! checked against the run, the weights against the checkpoint, the IR tables against the sensor model.
//! That the bundle's Python runner acts as the native policy does is crates/robobo-py/tests/test_policy_bundle.py.

use std::io::Read;
use std::path::Path;

use serde_json::Value;

use crate::grid::{lab, succeed};

/// The `.npy` entries of an `.npz`: name -> (shape, float32 values).
fn read_npz(path: &Path) -> Vec<(String, Vec<usize>, Vec<f32>)> {
    let mut archive = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    let mut out = Vec::new();
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).unwrap();
        let name = entry.name().unwrap().trim_end_matches(".npy").to_string();
        let mut bytes = Vec::new();
        entry.read_to_end(&mut bytes).unwrap();
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00", "{name}");
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        assert!(
            header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': ("),
            "{header}"
        );
        let shape_text = &header[header.find("'shape': (").unwrap() + 10..header.find(')').unwrap()];
        let shape = shape_text
            .split(',')
            .filter_map(|d| d.trim().parse().ok())
            .collect();
        let values = bytes[10 + header_len..]
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        out.push((name, shape, values));
    }
    out
}

#[test]
fn export_writes_a_bundle_whose_manifest_and_weights_are_the_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("grid");
    succeed(
        lab()
            .args(["grid", "--preset", "deploy-smoke", "--out"])
            .arg(&grid),
    );
    let run = grid.join("runs/push_home__state_machine_with_phase__s0");
    let bundle = tmp.path().join("bundle");
    let output = succeed(lab().arg("export").arg(&run).arg("--out").arg(&bundle));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("the policy observes the machine's phase"),
        "{stdout}"
    );

    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(bundle.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["format"], "robobo-lab-policy");
    assert_eq!(manifest["format_version"], 1);
    assert_eq!(manifest["run"]["id"], "push_home__state_machine_with_phase__s0");
    // push_home observes IR (8), wheels (2), green thirds (3) and red bottom (1); the machine has 4 phases.
    assert_eq!(manifest["observation"]["length"], 18);
    assert_eq!(manifest["network"]["input"], 18);
    let kinds: Vec<&str> = manifest["observation"]["parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["ir", "wheels", "green_thirds", "red_bottom"]);
    let activations: Vec<&str> = manifest["network"]["layers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["activation"].as_str().unwrap())
        .collect();
    assert_eq!(activations, ["relu", "relu", "linear"]);
    let actions = manifest["actions"].as_array().unwrap();
    assert_eq!(actions.len(), 3);
    assert_eq!(
        (
            &actions[1]["name"],
            &actions[1]["left"],
            &actions[1]["right"],
            &actions[1]["millis"]
        ),
        (
            &Value::from("left"),
            &Value::from(10.0),
            &Value::from(40.0),
            &Value::from(300.0)
        )
    );
    let machine = &manifest["machine"];
    assert_eq!(
        machine["phases"],
        serde_json::json!(["centre", "approach", "carry", "deliver"])
    );
    let rules: Vec<&str> = machine["rules"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    for rule in [
        "centred",
        "in_pusher",
        "out_of_sight",
        "goal_seen",
        "object_lost",
        "goal_lost",
    ] {
        assert!(rules.contains(&rule), "{rule} missing from {rules:?}");
    }
    for signal in machine["signals"].as_array().unwrap() {
        let signal = signal.as_str().unwrap();
        assert!(
            robobo_sim::interface::INTERFACE_SIGNALS.contains(&signal),
            "{signal}"
        );
    }

    // The IR tables: with nothing near, level sensors see only the floor's far rays and the pitched ones
    // (FrontL, FrontR, BackC) more of it; a wall ahead raises FrontC the nearer it is and leaves BackC alone.
    let ir = &manifest["ir"];
    let nothing: Vec<f64> = serde_json::from_value(ir["nothing_near"].clone()).unwrap();
    assert!(
        nothing[4] > 1.0 && nothing[4] < 20.0 && nothing[6] > 2.0 * nothing[4],
        "{nothing:?}"
    );
    let front: Vec<[f64; 8]> = serde_json::from_value(ir["wall"]["front"].clone()).unwrap();
    let back: Vec<[f64; 8]> = serde_json::from_value(ir["wall"]["back"].clone()).unwrap();
    assert_eq!(front.len(), robobo_export::WALL_DISTANCES.len());
    assert!(
        front.windows(2).all(|w| w[0][4] > w[1][4]),
        "FrontC along the distances: {front:?}"
    );
    assert!(front[0][4] > 10.0 * nothing[4]);
    assert!(
        front.iter().all(|r| (r[6] - nothing[6]).abs() < 1e-9),
        "BackC with a wall ahead"
    );
    assert!(
        back.windows(2).all(|w| w[0][6] >= w[1][6]) && back[0][6] > 2.0 * nothing[6],
        "{back:?}"
    );

    // The weights are the checkpoint's online network, value for value.
    let checkpoint = std::fs::read(run.join("checkpoint/weights.safetensors")).unwrap();
    let tensors = safetensors::SafeTensors::deserialize(&checkpoint).unwrap();
    let arrays = read_npz(&bundle.join("policy.npz"));
    assert_eq!(arrays.len(), 6);
    for (name, shape, values) in &arrays {
        let online = tensors.tensor(&format!("online.{name}")).unwrap();
        assert_eq!(online.shape(), shape.as_slice(), "{name}");
        let expected: Vec<f32> = online
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(&expected, values, "{name}");
    }

    // reference.json: the run's two greedy episodes, an action and a phase per step.
    let reference: Value =
        serde_json::from_str(&std::fs::read_to_string(bundle.join("reference.json")).unwrap()).unwrap();
    let episodes = reference["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 2);
    for e in episodes {
        let (actions, phases) = (e["actions"].as_array().unwrap(), e["phases"].as_array().unwrap());
        assert!(!actions.is_empty() && actions.len() == phases.len());
        assert!(actions.iter().all(|a| a.as_u64().unwrap() < 3));
    }
    for file in [
        "robobo_policy.py",
        "calibrate_robobo.py",
        "task.ron",
        "machine.ron",
    ] {
        assert!(bundle.join(file).is_file(), "{file}");
    }
}

#[test]
fn export_refuses_a_run_trained_on_the_tasks_own_sensors() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("train");
    succeed(
        lab()
            .args([
                "train",
                "--task",
                "avoid",
                "--reward",
                "observation",
                "--episodes",
                "1",
                "--eval-episodes",
                "1",
            ])
            .arg("--out")
            .arg(&out),
    );
    let output = lab()
        .arg("export")
        .arg(out.join("runs/avoid__observation__s0"))
        .arg("--out")
        .arg(tmp.path().join("bundle"))
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains(
            "run avoid__observation__s0: cannot export: deployable: it was trained on the task's own IR"
        ),
        "{stderr}"
    );
    assert!(!tmp.path().join("bundle/manifest.json").exists());
}
