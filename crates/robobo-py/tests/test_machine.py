"""Reward machines on their own and on a Gymnasium env that is not Robobo (MountainCar-v0)."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest

import robobo_lab
from robobo_lab.wrappers import RewardMachineWrapper
from conftest import HERE

MOUNTAIN_CAR = str(HERE / "machines/mountain_car.ron")
TWO_PHASES = """Machine(
    signals: {"distance": Number, "touching": Bool},
    initial: "seek",
    phases: [
        Phase(
            name: "seek",
            terms: [Term(name: "progress", weight: 10.0, expr: "-delta(distance)")],
            transitions: [Transition(name: "arrived", to: "hold", when: "touching", bonus: 1.0)],
        ),
        Phase(name: "hold", terms: [Term(name: "holding", weight: 0.5, expr: "touching")]),
    ],
    terminals: [Terminal(name: "held", kind: Terminated, when: "steps_in_phase >= 2", reward: 5.0, phases: ["hold"])],
)"""


def test_load_bind_reset_step_with_arrays_and_dicts():
    # The numbers of reward-fsm's own doc example (crates/reward-fsm/src/lib.rs), through Python.
    m = robobo_lab.RewardMachine.from_str(TWO_PHASES, "two.ron").bind(["touching", "speed", "distance"], 0.99)
    m.reset(np.array([0.0, 0.0, 2.0]))
    step = m.step(np.array([0.0, 0.3, 1.5]))
    assert (step.reward, step.phase, step.terms) == (5.0, "seek", {"progress": 5.0, "holding": 0.0})
    step = m.step({"touching": 1.0, "speed": 0.3, "distance": 1.5})
    assert (step.reward, step.transition, step.next_phase) == (1.0, "arrived", "hold")
    assert m.step([1.0, 0.0, 1.5]).reward == 0.5
    step = m.step([1.0, 0.0, 1.5])
    assert (step.reward, step.terminated, step.truncated, step.termination) == (5.5, True, False, "held")
    with pytest.raises(robobo_lab.RewardMachineError, match="reset"):
        m.step([1.0, 0.0, 1.5])


def test_counterfactuals_give_every_phases_outcome():
    m = robobo_lab.RewardMachine.from_str(TWO_PHASES).bind(["distance", "touching"])
    m.reset([2.0, 0.0])
    outcomes = m.counterfactuals([1.0, 1.0])
    assert [o.phase for o in outcomes] == ["seek", "hold"]
    assert outcomes[0].transition == "arrived" and outcomes[0].reward == pytest.approx(10.0 + 1.0)
    assert outcomes[1].reward == 0.5 and outcomes[1].terms["holding"] == 0.5
    # Counterfactuals do not move the machine; the step then gives the current phase's outcome.
    assert m.phase == "seek" and m.step([1.0, 1.0]).reward == outcomes[0].reward


def test_errors_are_value_errors_with_file_line_column(tmp_path):
    bad = tmp_path / "bad.ron"
    bad.write_text(TWO_PHASES.replace('to: "hold"', 'to: "hodl"'))
    with pytest.raises(robobo_lab.RewardMachineError) as error:
        robobo_lab.RewardMachine.load(str(bad))
    assert isinstance(error.value, ValueError)
    # Line 8 holds the transition to the unknown phase.
    assert re.match(rf"{re.escape(str(bad))}:8:\d+: .*hodl", str(error.value)), str(error.value)
    m = robobo_lab.RewardMachine.from_str(TWO_PHASES).bind(["distance", "touching"])
    m.reset()
    for value in (math.nan, math.inf):
        with pytest.raises(robobo_lab.RewardMachineError, match="distance"):
            m.step([value, 0.0])
    with pytest.raises(robobo_lab.RewardMachineError, match="lidar"):
        robobo_lab.RewardMachine.from_str(TWO_PHASES.replace('"distance"', '"lidar"', 1)).bind(["distance", "touching"])
    with pytest.raises(ValueError, match="touching"):
        m.step({"distance": 1.0})
    with pytest.raises(TypeError, match="signal values"):
        m.step("1, 2")


def test_built_in_machines_load_by_name():
    m = robobo_lab.RewardMachine.load("state_machine")
    assert m.phase_names == ["centre", "approach", "carry", "deliver"]


def mountain_car_signals(obs, info):
    return {"position": float(obs[0]), "velocity": float(obs[1]), "at_flag": float(obs[0] >= 0.5)}


def test_the_wrapper_on_mountain_car_with_a_two_phase_machine():
    env = RewardMachineWrapper(
        gym.make("MountainCar-v0"), MOUNTAIN_CAR, signals=mountain_car_signals, phase_observation=True
    )
    assert env.observation_space.shape == (4,)
    obs, info = env.reset(seed=0)
    assert info["phase"] == "swing" and list(obs[2:]) == [1.0, 0.0]
    # A bang-bang controller that pushes along the velocity swings up and reaches the flag.
    phases, total, steps = [], 0.0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        action = 2 if obs[1] >= 0 else 0
        obs, reward, terminated, truncated, info = env.step(action)
        phases.append(info["phase"])
        total += reward
        steps += 1
        assert set(info["terms"]) == {"speed", "height"}
        assert obs in env.observation_space
        assert obs[2 + ["swing", "climb"].index(info["phase"])] == 1.0
    assert terminated and not truncated and steps < 200
    assert "climb" in phases and phases[0] == "swing"
    assert info["machine_step"].termination == "flag" and info["machine_step"].terminal_reward == 100.0
    assert info["env_reward"] == -1.0  # MountainCar's own reward, replaced by the machine's
    assert total > 100.0


def test_the_wrapper_refuses_a_machine_reading_a_signal_the_function_lacks():
    env = RewardMachineWrapper(gym.make("MountainCar-v0"), MOUNTAIN_CAR, signals=lambda obs, info: {"position": obs[0]})
    with pytest.raises(robobo_lab.RewardMachineError, match="velocity"):
        env.reset(seed=0)
    env = RewardMachineWrapper(
        gym.make("MountainCar-v0"), MOUNTAIN_CAR, signals=lambda obs, info: {**mountain_car_signals(obs, info), "velocity": math.nan}
    )
    with pytest.raises(robobo_lab.RewardMachineError, match="velocity"):
        env.reset(seed=0)
        env.step(0)
