"""The Gymnasium environment of a robobo-lab task composed with a reward machine."""

from __future__ import annotations

import numbers
from typing import Any, Union, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from . import _native

Observation = NDArray[np.float32]
"""An observation: a float32 array of shape ``(D,)``."""

Action = Union[int, "np.integer[Any]"]
"""An action: its index in ``0..num_actions``, a Python or numpy integer."""


def check_action(action: object, num_actions: int) -> int:
    """Checks an action and returns it as a Python int.

    Args:
        action: An integer (Python or numpy, or a 0-d integer array).
        num_actions: The number of actions.

    Returns:
        ``action`` as an ``int``.

    Raises:
        TypeError: ``action`` is not an integer (a ``bool`` is not one).
        ValueError: ``action`` is not in ``0..num_actions - 1``.
    """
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


class RoboboEnv(gym.Env[Observation, Action]):
    """A robobo-lab arena task whose reward comes from a reward machine, as a Gymnasium env.

    ``gymnasium.make("RoboboLab/Collect-v0", reward="observation")`` builds one (see
    ``register_envs``). Observations are ``Box(float32)`` with the simulator's bounds (with
    ``phase_observation=True`` the machine's one-hot phase is appended); actions are ``Discrete``, each
    holding wheel speeds for ``native.action_duration`` seconds of simulated time. ``terminated`` is
    the task's end or a machine's ``Terminated`` condition, ``truncated`` the time limit or a machine's
    ``Truncated`` condition (never both), exactly as in robobo-lab's own runs. ``info`` holds the task
    metrics (``metrics``), the phase (``phase``, ``phase_index``), each term's reward of the step
    (``terms``) and how the episode ended (``end``); see ``robobo_lab.ShapedEnv.info``.

    Args:
        task: An arena task name such as ``collect`` (see ``robobo_lab.task_names()``) or a path to a
            task ``.ron`` file.
        reward: A reward machine name such as ``observation`` (see ``robobo_lab.reward_names()``) or a
            path to a ``.ron`` or reference-format ``.txt`` machine.
        phase_observation: Append the machine's one-hot phase to the observation.
        gamma: The learner's discount, used by the machine's potential-based shaping.
        render_mode: ``"rgb_array"`` or None.
        render_size: The width and height of ``render()``'s picture, in pixels.

    Attributes:
        native: The Rust env, a ``robobo_lab.ShapedEnv`` (its names, limits and ``signals()``).

    Raises:
        RewardMachineError: The machine does not load, or reads a signal the task does not give.
        ValueError: An unknown task or machine name (the message lists the valid ones), a task file that
            does not load, or an unsupported ``render_mode``.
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
    ) -> None:
        """Composes ``task`` with ``reward``; see the class's documentation."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not supported (supported: rgb_array)")
        self.native: _native.ShapedEnv = _native.ShapedEnv(task, reward, phase_observation, gamma)
        low, high = self.native.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(self.native.num_actions)
        self.render_mode = render_mode
        self.render_size = render_size
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self.native.action_duration, 3))
        self._num_actions = self.native.num_actions

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Starts an episode.

        Args:
            seed: The simulator's episode (0..2**64-1), the same episode robobo-lab's command line
                plays for this seed; it also seeds ``self.np_random``. None draws the episode from
                ``self.np_random``.
            options: Unused.

        Returns:
            ``(observation, info)``: the first observation, float32 of shape ``(D,)``, and ``info`` as
            ``step`` gives it.
        """
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63))
        observation = self.native.reset(episode_seed)
        return observation, cast("dict[str, Any]", self.native.info())

    def step(self, action: Action) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        """One step of the task and the machine.

        Args:
            action: The action's index, in ``0..action_space.n - 1``.

        Returns:
            ``(observation, reward, terminated, truncated, info)``: the float32 observation of shape
            ``(D,)``, the machine's shaped reward, the task's end or a ``Terminated`` condition, the time
            limit or a ``Truncated`` condition, and ``info`` (``metrics``, ``phase``, ``phase_index``,
            ``terms``, ``end``).

        Raises:
            TypeError: ``action`` is not an integer.
            ValueError: ``action`` is out of range, or the episode has ended (``reset`` first).
            RewardMachineError: The machine's step fails (a signal is NaN or infinite).
        """
        step = self.native.step(check_action(action, self._num_actions))
        return cast("tuple[Observation, float, bool, bool, dict[str, Any]]", step)

    def render(self) -> NDArray[np.uint8] | None:
        """Draws the arena from above, with the camera's image inset.

        Returns:
            With ``render_mode="rgb_array"``, a uint8 RGB array of shape
            ``(render_size, render_size, 3)``; else None.
        """
        if self.render_mode == "rgb_array":
            return self.native.render(self.render_size)
        return None

    def signals(self) -> NDArray[np.float64]:
        """The simulator's signal values after the last step or reset.

        Returns:
            A float64 array in the order of ``self.native.signal_names``.
        """
        return self.native.signals()


def register_envs() -> list[str]:
    """Registers a Gymnasium id for every arena task robobo-lab knows.

    Importing ``robobo_lab`` with Gymnasium installed calls it. Each id, ``RoboboLab/<Task>-v0`` (see
    ``robobo_lab.env_id``), has ``RoboboEnv`` as its entry point and ``robobo_lab.VectorEnv`` as its
    vector entry point (``gymnasium.make_vec``); an id already registered is kept.

    Returns:
        The ids, one per task of ``robobo_lab.task_names()`` (built in or under ``./scenarios/tasks``).
    """
    from . import env_id

    ids: list[str] = []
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
