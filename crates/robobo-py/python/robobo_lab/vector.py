"""N robobo-lab envs stepped together in Rust, as a Gymnasium vector env.

``robobo_lab._native.NativeVectorEnv`` steps them on a thread pool with the GIL released and writes
every observation into one ``(N, D)`` array that numpy then owns, so no per-env arrays are made. Follows
Gymnasium 1.x's next-step autoreset: the step after an env's episode ends resets it (its action is
ignored) and reports reward 0, neither terminated nor truncated.
"""

from __future__ import annotations

from typing import Any, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from . import _native

Observations = NDArray[np.float32]
"""The envs' observations: a float32 array of shape ``(N, D)``."""

Actions = Union["NDArray[np.integer[Any]]", Sequence[int]]
"""The envs' actions: N action indices, an integer array of shape ``(N,)`` or a sequence of ints."""

try:  # Gymnasium >= 1.1 names the autoreset modes.
    from gymnasium.vector import AutoresetMode

    _NEXT_STEP: object = AutoresetMode.NEXT_STEP
except ImportError:  # Gymnasium 1.0 has the next-step mode only.
    _NEXT_STEP = "NextStep"


class VectorEnv(gym.vector.VectorEnv[Observations, Actions, NDArray[Any]]):
    """``num_envs`` copies of a robobo-lab task with a reward machine, stepped together in Rust.

    ``gymnasium.make_vec("RoboboLab/Collect-v0", num_envs=8)`` builds one too. Each env is a
    ``robobo_lab.RoboboEnv`` of the same arguments, stepped on a thread pool with the GIL released;
    autoreset is Gymnasium's next-step mode. ``infos`` holds each env's phase index (``phase``) and the
    task's primary metric so far in its episode (``metric``), with Gymnasium's ``_phase`` and
    ``_metric`` masks.

    Args:
        task: An arena task name (see ``robobo_lab.task_names()``) or a path to a task ``.ron`` file.
        num_envs: The number of envs N, at least 1.
        reward: A reward machine name (see ``robobo_lab.reward_names()``) or a path to a ``.ron`` or
            reference-format ``.txt`` machine.
        phase_observation: Append the machine's one-hot phase to each observation.
        gamma: The learner's discount, used by the machine's potential-based shaping.
        threads: The threads that step the envs, the calling thread included; 0 takes
            ``RAYON_NUM_THREADS``, else one per core.
        render_mode: Must be None: the vector env does not render.
        **_ignored: Other keyword arguments of ``gymnasium.make_vec`` (ignored).

    Attributes:
        native: The Rust vector env, a ``robobo_lab._native.NativeVectorEnv``.
        phase_names: The machine's phase names, which ``infos["phase"]`` indexes.

    Raises:
        RewardMachineError: The machine does not load, or reads a signal the task does not give.
        ValueError: ``num_envs`` is 0, an unknown task or machine name (the message lists the valid
            ones), a task file that does not load, or a ``render_mode``.
    """

    metadata = {"autoreset_mode": _NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        task: str = "collect",
        num_envs: int = 1,
        reward: str = "ground_truth",
        phase_observation: bool = False,
        gamma: float = 0.99,
        threads: int = 0,
        render_mode: str | None = None,
        **_ignored: Any,
    ) -> None:
        """Builds ``num_envs`` envs of ``task`` with ``reward``; see the class's documentation."""
        if render_mode is not None:
            raise ValueError("the vector env does not render; render a single robobo_lab.RoboboEnv")
        self.native: _native.NativeVectorEnv = _native.NativeVectorEnv(
            task, reward, num_envs, phase_observation, gamma, threads
        )
        probe = _native.ShapedEnv(task, reward, phase_observation, gamma)
        low, high = probe.observation_bounds()
        self.num_envs = num_envs
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Discrete(probe.num_actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.phase_names = probe.phase_names
        self._mask = np.ones(num_envs, dtype=bool)

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observations, dict[str, Any]]:
        """Resets every env.

        Args:
            seed: An int ``s`` starts env ``i`` in episode ``s + i`` and seeds ``self.np_random``; a
                sequence gives each env's episode (N ints, 0..2**64-1) and seeds ``self.np_random`` with
                the first; None draws the episodes from ``self.np_random``. An env's later episodes draw
                their seeds from a stream seeded by its episode here.
            options: Unused.

        Returns:
            ``(observations, infos)``: the float32 observations of shape ``(N, D)`` and an empty dict.

        Raises:
            ValueError: A sequence of ``seed`` does not have N entries.
            OverflowError: A seed is negative or does not fit 64 bits.
        """
        if seed is None:
            seeds = [int(s) for s in self.np_random.integers(0, 2**63, size=self.num_envs)]
        elif isinstance(seed, int):
            self._np_random, _ = gym.utils.seeding.np_random(seed)
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
            self._np_random, _ = gym.utils.seeding.np_random(seeds[0])
        return self.native.reset(seeds), {}

    def step(
        self, actions: Actions
    ) -> tuple[Observations, NDArray[np.float32], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """Steps env ``i`` with ``actions[i]``, or resets it if its episode ended on the previous step.

        Args:
            actions: N action indices, each in ``0..single_action_space.n - 1``.

        Returns:
            ``(observations, rewards, terminated, truncated, infos)``: float32 ``(N, D)``, float32
            ``(N,)``, bool ``(N,)``, bool ``(N,)``, and ``infos`` with ``phase`` (int64 ``(N,)``: each
            machine's phase index after the step) and ``metric`` (float64 ``(N,)``: each task's primary
            metric so far in the episode), each with its all-true mask.

        Raises:
            TypeError: ``actions`` is not an integer array of shape ``(N,)``.
            ValueError: An action is negative or out of range.
            RewardMachineError: A machine's step fails (a signal is NaN or infinite).
        """
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise TypeError(
                f"actions must be an integer array of shape ({self.num_envs},), "
                f"not shape {actions.shape} and dtype {actions.dtype}"
            )
        observations, rewards, terminated, truncated, phases, metric = self.native.step(
            actions.astype(np.int64, copy=False)
        )
        infos = {"phase": phases, "_phase": self._mask, "metric": metric, "_metric": self._mask}
        return observations, rewards, terminated, truncated, infos
