"""The Gymnasium environment of a robobo-lab task composed with a reward machine."""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native


def check_action(action: Any, num_actions: int) -> int:
    """``action`` as an int in ``0..num_actions``, or a ``TypeError``/``ValueError`` saying what is wrong."""
    if isinstance(action, np.ndarray):
        if action.shape != () or not np.issubdtype(action.dtype, np.integer):
            raise TypeError(
                f"action must be an integer in 0..{num_actions - 1}, "
                f"not an array of shape {action.shape} and dtype {action.dtype}"
            )
        action = action.item()
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, numbers.Integral):
        raise TypeError(f"action must be an integer in 0..{num_actions - 1}, not {type(action).__name__} {action!r}")
    action = int(action)
    if not 0 <= action < num_actions:
        raise ValueError(f"action {action} is out of range: the task has actions 0..{num_actions - 1}")
    return action


class RoboboEnv(gym.Env):
    """A robobo-lab task (``task``: a name such as ``collect`` or a path to a task ``.ron``) whose reward
    comes from a reward machine (``reward``: a name such as ``observation`` or a path to a ``.ron`` or
    reference ``.txt`` machine).

    Observations are ``Box(float32)`` with the simulator's bounds (with ``phase_observation=True`` the
    machine's one-hot phase is appended); actions are ``Discrete``. ``terminated`` is the task's end or a
    machine's ``Terminated`` condition, ``truncated`` the time limit or a machine's ``Truncated``
    condition, exactly as in robobo-lab's own runs. ``info`` holds the task metrics (``metrics``), the
    phase (``phase``, ``phase_index``), each term's reward of the step (``terms``) and how the episode
    ended (``end``). ``reset(seed=s)`` starts the simulator's episode ``s``, the same episode robobo-lab's
    Rust side plays for seed ``s``; ``reset()`` without a seed draws the next episode seed from
    ``self.np_random``. ``gamma`` is the discount of potential-based shaping (the learner's).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "collect",
        reward: str = "ground_truth",
        phase_observation: bool = False,
        gamma: float = 0.99,
        render_mode: str | None = None,
        render_size: int = 256,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not supported (supported: rgb_array)")
        self.native = _native.ShapedEnv(task, reward, phase_observation, gamma)
        low, high = self.native.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(self.native.num_actions)
        self.render_mode = render_mode
        self.render_size = render_size
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self.native.action_duration, 3))
        self._num_actions = self.native.num_actions

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63))
        observation = self.native.reset(episode_seed)
        return observation, self.native.info()

    def step(self, action):
        return self.native.step(check_action(action, self._num_actions))

    def render(self):
        if self.render_mode == "rgb_array":
            return self.native.render(self.render_size)
        return None

    def signals(self) -> np.ndarray:
        """The simulator's signal table after the last step (float64; names: ``self.native.signal_names``)."""
        return self.native.signals()


def register_envs() -> list[str]:
    """Registers ``RoboboLab/<Task>-v0`` for every arena task robobo-lab knows (built in or under
    ``./scenarios/tasks``), with a vector entry point for ``gymnasium.make_vec``. Returns the ids."""
    from . import env_id

    ids = []
    for task in _native.task_names():
        id_ = env_id(task)
        if id_ not in gym.registry:
            gym.register(
                id=id_,
                entry_point="robobo_lab.envs:RoboboEnv",
                vector_entry_point="robobo_lab.vector:VectorEnv",
                kwargs={"task": task},
            )
        ids.append(id_)
    return ids
