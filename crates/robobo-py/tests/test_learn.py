"""robobo_lab.learn_machine: the smallest reward machine that explains labelled episodes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import robobo_lab
from robobo_lab.wrappers import RewardMachineWrapper

# "a, then b, pays 1 and ends the episode": the episodes of reward-inference's crate example
# (crates/reward-inference/src/lib.rs). Labels as lists, sets and tuples; ends as a third item.
A_THEN_B = [
    [(["a"], 0.0), (["b"], 1.0, True)],
    [({"b"}, 0.0), (("a",), 0.0), ([], 0.0, False), (["b"], 1, True)],
    [([], 0.0), (["a"], 0.0), ([], 0.0), (["b"], 1.0, True)],
    [(["a"], 0.0), (["a"], 0.0), (["b"], 1.0, True)],
    [(["b"], 0.0), (["b"], 0.0), ([], 0.0)],
    [([], 0.0), (["b"], 0.0)],
]


def replay(machine, episode):
    """(reward, terminated) of each step of ``episode`` through the bound ``machine``, values by name."""
    machine.reset()
    out = []
    for step in episode:
        labels = set(step[0])
        step = machine.step({name: float(name in labels) for name in machine.signal_names})
        out.append((step.reward, step.terminated))
    return out


def test_the_learned_machine_reproduces_every_reward_and_end():
    machine = robobo_lab.learn_machine(A_THEN_B)
    assert isinstance(machine, robobo_lab.RewardMachine)
    assert (machine.num_phases, machine.phase_names, machine.signal_names) == (2, ["u0", "u1"], ["a", "b"])
    machine.bind(machine.signal_names)
    for episode in A_THEN_B:
        expected = [(float(s[1]), len(s) == 3 and bool(s[2])) for s in episode]
        assert replay(machine, episode) == expected
    # An episode it was not given, stepped with a list of values in the bound order: after a, b pays 1.
    machine.reset()
    got = [machine.step(v) for v in ([0.0, 1.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0])]
    assert [(s.reward, s.terminated, s.next_phase) for s in got] == [
        (0.0, False, "u0"),
        (0.0, False, "u1"),
        (0.0, False, "u1"),
        (1.0, True, "u1"),
    ]
    assert got[3].termination == "u1_to_u2"


def test_rewards_within_the_tolerance_are_one_and_labels_keep_the_order_given():
    # A cost of 0.1 per step (one step's cost off by 1e-12), 1 for b after a; labels listed b first.
    episodes = [
        [(["a"], -0.1), (["b"], 1.0, True)],
        [(["b"], -0.1 + 1e-12), (["a"], -0.1), ([], -0.1), (["b"], 1.0, True)],
    ]
    machine = robobo_lab.learn_machine(episodes, ["b", "a"], max_states=2, time_limit=60.0)
    assert machine.signal_names == ["b", "a"] and machine.num_phases == 2
    machine.bind(["a", "b"])
    assert replay(machine, episodes[1]) == [(-0.1, False), (-0.1, False), (-0.1, False), (1.0, True)]
    # With no tolerance the two costs are two rewards, and the machine pays each exactly.
    exact = robobo_lab.learn_machine(episodes, tolerance=0.0).bind(["a", "b"])
    assert replay(exact, episodes[1])[0] == (-0.1 + 1e-12, False)


class Corridor(gym.Env):
    """Cells 0..4 from cell 2; action 0 goes left, 1 right; the env itself pays nothing and never ends."""

    observation_space = spaces.Box(0.0, 4.0, (1,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.cell = 2
        return np.array([self.cell], np.float32), {}

    def step(self, action):
        self.cell = min(4, max(0, self.cell + (1 if action == 1 else -1)))
        return np.array([self.cell], np.float32), 0.0, False, False, {}


def test_the_wrapper_uses_a_learned_machine():
    # a is the right end, b the left end: the learned "a, then b" pays for going right, then all the way left.
    machine = robobo_lab.learn_machine(A_THEN_B)
    env = RewardMachineWrapper(
        Corridor(), machine, signals=lambda obs, info: {"a": float(obs[0] == 4), "b": float(obs[0] == 0)}
    )
    env.reset(seed=0)
    rewards, ends = [], []
    for action in [0, 0, 1, 1, 1, 1, 0, 0, 0, 0]:  # b first pays nothing, then a, then b
        _, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        ends.append(terminated)
        assert not truncated
    assert rewards == [0.0] * 9 + [1.0]
    assert ends == [False] * 9 + [True] and info["phase"] == "u1"


def test_inference_errors_are_reward_machine_errors_with_the_librarys_message():
    cases = [
        (
            ([[(["a"], 0.0)], [(["a"], 1.0)]],),
            {},
            "episodes 0 and 1 see the same labels from the start to step 0 but disagree there: "
            "reward 0 in episode 0, 1 in episode 1",
        ),
        (
            ([[(["a"], 0.0), ([], 1.0, True)], [(["a"], 0.0), ([], 1.0)]],),
            {},
            "episodes 0 and 1 see the same labels from the start to step 1 but disagree there: "
            "episode 0 is terminated on it and episode 1 is not",
        ),
        (
            (A_THEN_B,),
            {"max_states": 1},
            "no machine of at most 1 state explains the episodes (1 state is unsatisfiable); raise the state bound",
        ),
        (
            (A_THEN_B,),
            {"time_limit": 0},
            "the time limit of 0 s ran out while trying 2 states (no machine of 1 state explains the episodes)",
        ),
        (
            (A_THEN_B, ["a"]),
            {},
            'episode 0, step 1: unknown label "b" (labels: "a")',
        ),
        (([],), {}, "no episodes given: nothing to infer a machine from"),
        (([[(["a"], float("nan"))]],), {}, "episode 0, step 0: the reward NaN is not a finite number"),
        ((A_THEN_B,), {"max_states": 0}, "invalid option: max_states is 0; a machine has at least 1 state"),
    ]
    for args, kwargs, message in cases:
        with pytest.raises(robobo_lab.RewardMachineError) as error:
            robobo_lab.learn_machine(*args, **kwargs)
        assert isinstance(error.value, ValueError)
        assert str(error.value) == message


def test_malformed_arguments_are_type_and_value_errors_naming_the_step():
    cases = [
        (TypeError, [["a", 0.0]], "episodes[0][0]: a step is a tuple (labels, reward) or (labels, reward, terminated), not str"),
        (ValueError, [[(["a"],)]], "episodes[0][0]: a step is a tuple (labels, reward) or (labels, reward, terminated), not 1 items"),
        (TypeError, [[(["a"], 0.0)], [("a", 0.0)]], 'episodes[1][0]: the labels are an iterable of the names of the labels that hold (e.g. ["a"] or set()), not str'),
        (TypeError, [[([1], 0.0)]], "episodes[0][0]: a label name is a str, not int"),
        (TypeError, [[([], "one")]], "episodes[0][0]: the reward is a float, not str"),
        (TypeError, [5], "episodes[0]: a list of episodes, each a list of (labels, reward[, terminated]) steps, not int"),
        (TypeError, 5, "episodes: a list of episodes, each a list of (labels, reward[, terminated]) steps, not int"),
    ]
    for kind, episodes, message in cases:
        with pytest.raises(kind) as error:
            robobo_lab.learn_machine(episodes)
        assert str(error.value) == message
    with pytest.raises(ValueError, match=r"^time_limit is a finite, non-negative number of seconds, not -1$"):
        robobo_lab.learn_machine(A_THEN_B, time_limit=-1.0)
    for tolerance in (-1.0, float("nan")):
        with pytest.raises(ValueError) as error:
            robobo_lab.learn_machine(A_THEN_B, tolerance=tolerance)
        assert not isinstance(error.value, robobo_lab.RewardMachineError)
        assert str(error.value) == f"tolerance is {'-1' if tolerance < 0 else 'NaN'}; it must be a finite number >= 0"
    with pytest.raises(TypeError):
        robobo_lab.learn_machine(A_THEN_B, "ab")  # the label names are a list, not a string
    with pytest.raises(TypeError):
        robobo_lab.learn_machine(A_THEN_B, None, 3)  # the options are keyword-only


def test_the_readme_example_prints_what_its_comments_say(capsys):
    from conftest import HERE

    text = (HERE.parent / "README.md").read_text()
    section = text.split("## A reward machine learned from episodes", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out == "2 ['u0', 'u1']\n1.0 True\n"
