"""N robobo-lab envs stepped together in Rust (robobo_lab._native.NativeVectorEnv): a thread pool steps
them with the GIL released and writes every observation into one ``(N, D)`` array that numpy then owns,
so no per-env arrays are made. Follows Gymnasium 1.x's next-step autoreset: the step after an env's
episode ends resets it (its action is ignored) and reports reward 0, neither terminated nor truncated."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from . import _native

try:  # Gymnasium >= 1.1 names the autoreset modes.
    from gymnasium.vector import AutoresetMode

    _NEXT_STEP = AutoresetMode.NEXT_STEP
except ImportError:  # Gymnasium 1.0 has the next-step mode only.
    _NEXT_STEP = "NextStep"


class VectorEnv(gym.vector.VectorEnv):
    """``num_envs`` copies of ``task`` with reward machine ``reward`` (names or paths; see
    :class:`robobo_lab.RoboboEnv`), stepped on ``threads`` threads (0: ``RAYON_NUM_THREADS``, else one per
    core). ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (a list gives each env's seed); an env's
    later episodes draw their seeds from a stream seeded by its last seed. ``infos`` holds the phase index
    (``phase``) and the task's primary metric so far (``metric``) per env."""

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
        **_ignored,
    ):
        if render_mode is not None:
            raise ValueError("the vector env does not render; render a single robobo_lab.RoboboEnv")
        self.native = _native.NativeVectorEnv(task, reward, num_envs, phase_observation, gamma, threads)
        probe = _native.ShapedEnv(task, reward, phase_observation, gamma)
        low, high = probe.observation_bounds()
        self.num_envs = num_envs
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Discrete(probe.num_actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.phase_names = probe.phase_names
        self._mask = np.ones(num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seeds = [int(s) for s in self.np_random.integers(0, 2**63, size=self.num_envs)]
        elif isinstance(seed, int):
            self._np_random, _ = gym.utils.seeding.np_random(seed)
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
            self._np_random, _ = gym.utils.seeding.np_random(seeds[0])
        return self.native.reset(seeds), {}

    def step(self, actions):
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
