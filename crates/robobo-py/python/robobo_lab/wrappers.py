"""A reward machine on any Gymnasium environment."""

from __future__ import annotations

from typing import Any, Callable, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native

Signals = Callable[[Any, dict], Mapping[str, float]]


class RewardMachineWrapper(gym.Wrapper):
    """Replaces ``env``'s reward with a reward machine's.

    ``machine`` is a :class:`robobo_lab.RewardMachine` or a path (or built-in name) to load.
    ``signals(observation, info)`` returns the step's signals by name; ``info["env_reward"]`` holds the
    wrapped env's own reward, so a machine may read it. The machine is bound to the names of the first
    ``signals`` result (at the first ``reset``: a signal the machine reads that is missing is an error
    then), or to ``signal_names`` at construction when given. ``terminated`` is the env's or a machine's
    ``Terminated`` condition, ``truncated`` the env's or a ``Truncated`` one (never both), as in
    robobo-lab's own runs. With ``phase_observation=True`` the one-hot phase is appended to the
    observation (a ``Box`` observation space only). ``info`` gains ``phase``, ``terms`` (each term's reward)
    and ``env_reward``. ``gamma`` is the discount of potential-based shaping.
    """

    def __init__(
        self,
        env: gym.Env,
        machine,
        signals: Signals,
        phase_observation: bool = False,
        gamma: float = 0.99,
        signal_names: list[str] | None = None,
    ):
        super().__init__(env)
        self.machine = machine if isinstance(machine, _native.RewardMachine) else _native.RewardMachine.load(str(machine))
        self.signals = signals
        self.gamma = gamma
        self.phase_observation = phase_observation
        self._names = None
        if signal_names is not None:
            self._bind(list(signal_names))
        if phase_observation:
            space = env.observation_space
            if not isinstance(space, spaces.Box) or len(space.shape) != 1:
                raise TypeError("phase_observation needs a 1-D Box observation space")
            n = self.machine.num_phases
            self.observation_space = spaces.Box(
                np.concatenate([space.low, np.zeros(n, space.dtype)]),
                np.concatenate([space.high, np.ones(n, space.dtype)]),
                dtype=space.dtype,
            )

    def _bind(self, names: list[str]) -> None:
        self.machine.bind(names, self.gamma)
        self._names = names

    def _values(self, observation, info) -> dict:
        values = dict(self.signals(observation, info))
        if self._names is None:
            self._bind(list(values))
        return values

    def _observation(self, observation):
        if not self.phase_observation:
            return observation
        phase = np.asarray(self.machine.phase_one_hot(), dtype=self.observation_space.dtype)
        return np.concatenate([np.asarray(observation, dtype=self.observation_space.dtype), phase])

    def reset(self, *, seed=None, options=None):
        observation, info = self.env.reset(seed=seed, options=options)
        info = dict(info, env_reward=0.0)
        self.machine.reset(self._values(observation, info))
        info["phase"] = self.machine.phase
        return self._observation(observation), info

    def step(self, action):
        observation, env_reward, env_terminated, env_truncated, info = self.env.step(action)
        info = dict(info, env_reward=float(env_reward))
        step = self.machine.step(self._values(observation, info))
        terminated = bool(env_terminated) or step.terminated
        truncated = not terminated and (bool(env_truncated) or step.truncated)
        info["phase"] = step.next_phase
        info["terms"] = step.terms
        info["machine_step"] = step
        return self._observation(observation), step.reward, terminated, truncated, info
