"""The policy bundle end to end: deployable policies trained and exported by the ``robobo-lab`` binary, acted
out by the bundle's own ``robobo_policy.py`` on ``robobo_lab.SimulationRobobo``, step for step as the native
greedy evaluation (``reference.json``) played them.

Needs the binary: ``ROBOBO_LAB_BIN`` names it (``.ci/run`` sets it to ``target/debug/robobo-lab``).
"""

import importlib.util
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import robobo_lab

BIN = os.environ.get("ROBOBO_LAB_BIN")
pytestmark = pytest.mark.skipif(not BIN, reason="ROBOBO_LAB_BIN (the robobo-lab binary) is not set")

RUNS = [
    f"{task}__{reward}__s0"
    for task in ["avoid", "explore", "collect", "push_home"]
    for reward in ["observation", "state_machine_with_phase"]
]


def robobo_lab_cli(*args):
    """Runs the binary; returns (exit code, stdout + stderr)."""
    done = subprocess.run([BIN, *args], capture_output=True, text=True)
    return done.returncode, done.stdout + done.stderr


@pytest.fixture(scope="module")
def bundles(tmp_path_factory):
    """The deploy-smoke grid, each run exported by the command line: {run id: bundle directory}."""
    root = tmp_path_factory.mktemp("deploy")
    code, out = robobo_lab_cli("grid", "--preset", "deploy-smoke", "--out", str(root / "grid"))
    assert code == 0, out
    exported = {}
    for run in RUNS:
        code, out = robobo_lab_cli("export", str(root / "grid" / "runs" / run), "--out", str(root / run))
        assert code == 0, out
        exported[run] = root / run
    return exported


def load_module(bundle, name):
    """The bundle's own copy of module ``name`` (imported from its file, not from this repository)."""
    spec = importlib.util.spec_from_file_location(f"{name}_{bundle.name}", bundle / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def load_runner(bundle):
    """The bundle's own robobo_policy module."""
    return load_module(bundle, "robobo_policy")


def act_out(bundle, episode):
    """Drives SimulationRobobo in the bundle's task from the episode's seed with the bundle's runner for as
    many steps as the native episode took: (actions, phases, final metrics)."""
    policy = load_runner(bundle).Policy.load(str(bundle))
    robobo = robobo_lab.SimulationRobobo(task=str(bundle / "task.ron"), seed=episode["seed"])
    robobo.play_simulation()
    policy.reset()
    actions, phases = [], []
    for _ in episode["actions"]:
        left, right, millis = policy.act(robobo.read_irs(), robobo.read_image_front())
        actions.append(policy.last_action)
        phases.append(policy.phase)
        robobo.move_blocking(left, right, millis)
    return actions, phases, robobo.metrics()


@pytest.mark.parametrize("run", RUNS)
def test_the_bundles_runner_takes_the_native_greedy_action_at_every_step(bundles, run):
    bundle = bundles[run]
    reference = json.loads((bundle / "reference.json").read_text())
    manifest = json.loads((bundle / "manifest.json").read_text())
    assert reference["run"] == run and len(reference["episodes"]) == 2
    observes_phase = run.endswith("_with_phase__s0")
    assert (manifest["machine"] is not None) == observes_phase
    for episode in reference["episodes"]:
        actions, phases, metrics = act_out(bundle, episode)
        assert actions == episode["actions"], f"{run} seed {episode['seed']}"
        if observes_phase:
            assert phases == episode["phases"], f"{run} seed {episode['seed']}"
        assert metrics["primary"] == pytest.approx(episode["metric"], abs=1e-9), f"{run} seed {episode['seed']}"


def test_the_exported_policies_act_and_track_phases_nontrivially(bundles):
    """The comparison above means something: the policies use several actions, and some episode of a
    phase-observing policy leaves the machine's initial phase."""
    references = {run: json.loads((bundles[run] / "reference.json").read_text()) for run in RUNS}
    for run, reference in references.items():
        used = {a for e in reference["episodes"] for a in e["actions"]}
        assert len(used) >= 2 or run.startswith("push_home__observation"), f"{run} uses only {used}"
    left_initial = [
        run for run, r in references.items() if any(p != 0 for e in r["episodes"] for p in e["phases"])
    ]
    assert any(run.endswith("_with_phase__s0") for run in left_initial), left_initial


def test_export_policy_from_python_writes_the_command_lines_bundle(bundles, tmp_path):
    run_dir = bundles["push_home__state_machine_with_phase__s0"].parent / "grid" / "runs"
    run_dir = run_dir / "push_home__state_machine_with_phase__s0"
    files = robobo_lab.export_policy(run_dir, tmp_path / "b")
    assert sorted(Path(f).name for f in files) == [
        "calibrate_robobo.py", "machine.ron", "manifest.json", "policy.npz", "robobo_policy.py", "task.ron",
    ]
    cli = bundles["push_home__state_machine_with_phase__s0"]
    ours = json.loads((tmp_path / "b" / "manifest.json").read_text())
    theirs = json.loads((cli / "manifest.json").read_text())
    assert ours.pop("code").startswith("robobo_lab ") and theirs.pop("code")
    assert ours == theirs
    a, b = np.load(tmp_path / "b" / "policy.npz"), np.load(cli / "policy.npz")
    assert sorted(a.files) == sorted(b.files) == [f"layer{l}.{p}" for l in range(3) for p in ("bias", "weight")]
    for name in a.files:
        assert a[name].dtype == np.float32 and np.array_equal(a[name], b[name])
    assert a["layer0.weight"].shape == (128, ours["network"]["input"]) and a["layer2.weight"].shape == (3, 128)


def test_export_refuses_a_policy_trained_on_the_tasks_own_sensors(tmp_path):
    code, out = robobo_lab_cli("train", "--task", "avoid", "--reward", "observation", "--episodes", "1",
                               "--eval-episodes", "1", "--out", str(tmp_path / "t"))
    assert code == 0, out
    run = tmp_path / "t" / "runs" / "avoid__observation__s0"
    code, out = robobo_lab_cli("export", str(run), "--out", str(tmp_path / "b"))
    assert code != 0
    assert "run avoid__observation__s0: cannot export: deployable: it was trained on the task's own IR" in out
    with pytest.raises(ValueError, match="cannot export: deployable: "):
        robobo_lab.export_policy(run, tmp_path / "b")
    assert not (tmp_path / "b" / "manifest.json").exists()


def test_export_refuses_a_phase_whose_rules_read_the_simulators_state(tmp_path):
    machine = tmp_path / "near.ron"
    machine.write_text(
        'Machine(name: "near", signals: {"block_distance": Number, "red_center": Number}, initial: "far",\n'
        '  phases: [Phase(name: "far", transitions: [Transition(name: "close", to: "near",\n'
        '                 when: "red_center > 10 && block_distance < 0.3")]),\n'
        '           Phase(name: "near", terms: [Term(name: "t", weight: 1.0, expr: "red_center")])])\n'
    )
    code, out = robobo_lab_cli("train", "--task", "push_home", "--reward", str(machine), "--phase-observation",
                               "--deployable", "--episodes", "1", "--eval-episodes", "1", "--out", str(tmp_path / "t"))
    assert code == 0, out
    run = next((tmp_path / "t" / "runs").iterdir())
    code, out = robobo_lab_cli("export", str(run), "--out", str(tmp_path / "b"))
    assert code != 0
    assert "cannot export: machine rule `close`: it reads `block_distance`, which needs the simulator's state" in out


def test_the_manifests_ir_tables_are_what_the_simulated_robot_reads_at_those_placements(bundles, tmp_path):
    from robobo_lab.robobo import Orientation, Position
    from test_policy_runner import wall_robot

    manifest = json.loads((bundles["push_home__state_machine_with_phase__s0"] / "manifest.json").read_text())
    sim, place, _ = wall_robot(tmp_path)
    sim.set_position(Position(0.0, 0.0, 0.0), Orientation(yaw=0.0))
    np.testing.assert_allclose(sim.read_irs(), manifest["ir"]["nothing_near"], rtol=1e-4)
    wall = manifest["ir"]["wall"]
    for side in ("front", "back"):
        for distance, expected in zip(wall["distances_m"], wall[side]):
            place(side, distance)
            np.testing.assert_allclose(sim.read_irs(), expected, rtol=1e-4, err_msg=f"{side} {distance} m")


def test_calibrated_on_a_distorted_robot_an_exported_policy_sees_and_does_what_it_did_natively(bundles, tmp_path):
    """The procedure end to end on exported bundles and a hardware-like robot (per-sensor gains 0.3..3 and
    offsets 0..50 over the simulator's readings, 1 % noise while recording): record at the manifest's
    placements, fit, and run with the calibration file."""
    from test_policy_runner import GAIN, OFFSET, Distorted, wall_robot

    bundle = bundles["collect__observation__s0"]
    runner, calibrate_robobo = load_runner(bundle), load_module(bundle, "calibrate_robobo")
    sim, place, _ = wall_robot(tmp_path)
    recording = Distorted(sim, GAIN, OFFSET, None, 0.0, 0.01, seed=7)
    fitted = calibrate_robobo.calibrate_ir(recording, runner.Policy.load(str(bundle)), place, samples=5)
    np.testing.assert_allclose(fitted.gain, GAIN, rtol=0.01)
    np.testing.assert_allclose(fitted.offset, OFFSET, atol=0.5)
    assert not any(fitted.dead)
    fitted.save(str(tmp_path / "fitted.json"))
    exact = runner.Calibration(gain=GAIN, offset=OFFSET, dead=[False] * 8, rms_residual=[0.0] * 8)
    exact.save(str(tmp_path / "exact.json"))

    for run in RUNS:
        bundle = bundles[run]
        reference = json.loads((bundle / "reference.json").read_text())
        for episode in reference["episodes"]:
            def robot():
                inner = robobo_lab.SimulationRobobo(task=str(bundle / "task.ron"), seed=episode["seed"])
                inner.play_simulation()
                return inner, Distorted(inner, GAIN, OFFSET, None, 0.0, 0.0, seed=0)

            # With the robot's true gains and offsets, the policy on the distorted readings is the native one.
            inner, distorted = robot()
            policy = runner.Policy.load(str(bundle), calibration=str(tmp_path / "exact.json"))
            assert policy.run(distorted, len(episode["actions"])) == episode["actions"], (run, episode["seed"])
            assert inner.metrics()["primary"] == pytest.approx(episode["metric"], abs=1e-9)
            # With the fitted ones, along the native episode every reading it sees is the simulator's
            # within 1.5 % (and 0.2 of a unit, for the readings near 0).
            inner, distorted = robot()
            policy = runner.Policy.load(str(bundle), calibration=str(tmp_path / "fitted.json"))
            for action in episode["actions"]:
                seen = policy.ir_values(distorted.read_irs())
                np.testing.assert_allclose(seen, inner.read_irs(), rtol=0.015, atol=0.2)
                left, right, millis = _command(policy, action)
                inner.move_blocking(left, right, millis)


def _command(policy, action):
    """The wheel command of action ``action`` of the bundle's table."""
    entry = policy.manifest["actions"][action]
    return entry["left"], entry["right"], entry["millis"]
