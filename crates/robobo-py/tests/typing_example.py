"""Typed use of robobo_lab, checked by ``python -m mypy --strict`` against the installed package's stubs.

Not a pytest module (its name does not start with ``test_``): .ci/python-typing.sh type-checks it and
then runs it (``python typing_example.py``, a few seconds). Every annotation below is a claim about a
type that the stubs or the package's inline hints must satisfy; ``wrong_calls`` holds calls the stubs
must refuse (``--strict`` reports a ``type: ignore`` that is not needed, so a stub grown too loose
fails here).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import robobo_lab
from robobo_lab import _native
from robobo_lab.robobo import Orientation, Position, WheelPosition
from robobo_lab.wrappers import RewardMachineWrapper


def gymnasium_env() -> float:
    env = robobo_lab.RoboboEnv("collect", reward="observation", render_mode="rgb_array")
    observation, info = env.reset(seed=0)
    first: NDArray[np.float32] = observation
    total = 0.0
    for action in (0, np.int64(1)):
        observation, reward, terminated, truncated, info = env.step(action)
        total += reward
        assert not (terminated and truncated)
    frame: NDArray[np.uint8] | None = env.render()
    signals: NDArray[np.float64] = env.signals()
    names: list[str] = env.native.signal_names
    assert frame is not None and len(signals) == len(names) and first.dtype == np.float32
    metrics: dict[str, Any] = info["metrics"]
    return total + float(metrics["primary"])


def vector_env() -> int:
    envs = robobo_lab.VectorEnv("collect", num_envs=2, threads=1)
    observations, _ = envs.reset(seed=0)
    shape: tuple[int, ...] = observations.shape
    actions: NDArray[np.int64] = np.zeros(2, dtype=np.int64)
    observations, rewards, terminated, truncated, infos = envs.step(actions)
    envs.step([1, 2])
    phases: NDArray[np.int64] = infos["phase"]
    assert rewards.dtype == np.float32 and terminated.shape == truncated.shape == (2,)
    return shape[0] + int(phases.sum())


def native_env() -> str:
    env = _native.ShapedEnv("collect", "ground_truth", phase_observation=True)
    env.reset(0)
    _, reward, _, _, info = env.step(0)
    food: int = info["metrics"]["food_collected"]
    delivered_at: int | None = info["metrics"]["steps_to_deliver"]
    terms: dict[str, float] = info["terms"]
    low, high = env.observation_bounds()
    assert float(reward) == reward and low.shape == high.shape and food >= 0 and delivered_at is None
    assert set(terms) == set(env.term_names)
    return info["phase"] + info["end"]


def reward_machine() -> float:
    machine = robobo_lab.RewardMachine.load("state_machine").bind(
        robobo_lab.RewardMachine.load("state_machine").signal_names
    )
    values = np.zeros(len(machine.signal_names))
    machine.reset(values)
    step: robobo_lab.MachineStep = machine.step(values)
    transition: str | None = step.transition
    terms: dict[str, float] = step.terms
    from_every_phase: list[robobo_lab.MachineStep] = machine.counterfactuals(list(values))
    one_hot: list[float] = machine.phase_one_hot()
    assert len(from_every_phase) == machine.num_phases == len(one_hot) and transition is None
    return step.reward + sum(terms.values())


def learned_machine() -> int:
    episodes = [
        [(["a"], 0.0), (["b"], 1.0, True)],
        [(["b"], 0.0), (["a"], 0.0), ([], 0.0), (["b"], 1.0, True)],
    ]
    machine = robobo_lab.learn_machine(episodes, max_states=4, time_limit=10.0)
    machine.bind(machine.signal_names)
    machine.reset()
    step = machine.step({"a": 1.0, "b": 0.0})
    try:
        robobo_lab.RewardMachine.from_str("(", origin="inline")
    except robobo_lab.RewardMachineError as error:
        assert isinstance(error, ValueError)
    return machine.num_phases + step.next_phase_index


def wrapped_gymnasium_env() -> float:
    machine = robobo_lab.RewardMachine.from_str(
        """Machine(
            name: "upright",
            signals: {"angle": Number},
            initial: "balance",
            phases: [Phase(name: "balance", terms: [Term(name: "level", weight: 1.0, expr: "0.2 - abs(angle)")])],
        )""",
        origin="typing_example",
    )

    def signals(observation: NDArray[np.float32], info: dict[str, Any]) -> dict[str, float]:
        return {"angle": float(observation[2])}

    env = RewardMachineWrapper(gym.make("CartPole-v1"), machine, signals)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(0)
    return float(reward) + float(info["env_reward"])


def course_robobo() -> float:
    rob = robobo_lab.SimulationRobobo(task="collect", seed=0)
    rob.play_simulation()
    rob.move_blocking(50, 50, 300)
    irs: list[float | None] = rob.read_irs()
    image: NDArray[np.uint8] = rob.read_image_front()
    wheels: WheelPosition = rob.read_wheels()
    position: Position = rob.get_position()
    rob.set_position(position, Orientation(yaw=0.5))
    layout = _native.course_ir_layout()
    poses: list[tuple[str, float, float, float]] = _native.ir_sensor_poses()
    assert image.ndim == 3 and len(irs) == len(poses) == len(layout["height"])
    return rob.get_sim_time() + wheels.wheel_pos_l + rob.get_nr_food_collected()


def wrong_calls() -> None:
    """Calls the stubs must refuse; never run."""
    env = _native.ShapedEnv("collect", "ground_truth")
    env.step("forward")  # type: ignore[arg-type]
    env.render(size="big")  # type: ignore[arg-type]
    machine = robobo_lab.RewardMachine.load("observation")
    machine.step(3.0)  # type: ignore[arg-type]
    machine.bind(["a"], gamma="high")  # type: ignore[arg-type]
    name: int = machine.name  # type: ignore[assignment]
    envs = _native.NativeVectorEnv("collect", "ground_truth", 2)
    envs.step([0, 1])  # type: ignore[arg-type]
    robobo_lab.learn_machine([[(["a"], 1.0)]], max_state=3)  # type: ignore[call-arg]
    rob = robobo_lab.SimulationRobobo()
    rob.move_blocking(50, 50)  # type: ignore[call-arg]
    del name


def main() -> None:
    gymnasium_env()
    vector_env()
    native_env()
    reward_machine()
    learned_machine()
    wrapped_gymnasium_env()
    course_robobo()
    print("typing_example: ran")


if __name__ == "__main__":
    main()
