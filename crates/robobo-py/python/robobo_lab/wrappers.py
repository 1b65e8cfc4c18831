"""A reward machine on any Gymnasium environment."""

from __future__ import annotations

import os
from typing import Any, Callable, Mapping, Sequence, TypeVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native

Signals = Callable[[Any, "dict[str, Any]"], Mapping[str, float]]
"""``signals(observation, info)``: a step's signal values by name."""

ObsType = TypeVar("ObsType")
ActType = TypeVar("ActType")


class RewardMachineWrapper(gym.Wrapper[Any, ActType, ObsType, ActType]):
    """Replaces a Gymnasium env's reward with a reward machine's.

    The machine is bound to the names of the first ``signals`` result (at the first ``reset``: a signal
    the machine reads that is missing is an error then), or to ``signal_names`` at construction when
    given. ``terminated`` is the env's or a machine's ``Terminated`` condition, ``truncated`` the env's
    or a ``Truncated`` one (never both), as in robobo-lab's own runs. ``info`` gains ``env_reward`` (the
    wrapped env's own reward, which ``signals`` sees too, so a machine may read it), ``phase`` (the
    phase after the step), and on steps ``terms`` (each term's reward) and ``machine_step`` (the
    ``robobo_lab.MachineStep``).

    Args:
        env: The env to wrap.
        machine: A ``robobo_lab.RewardMachine`` (the wrapper binds it), or a path or built-in name to load.
        signals: ``signals(observation, info)`` returns the step's signal values by name (a mapping of
            floats); it is called after every reset and step.
        phase_observation: Append the machine's one-hot phase to the observation (a 1-D ``Box``
            observation space only).
        gamma: The learner's discount, used by the machine's potential-based shaping.
        signal_names: Bind the machine to these names now, rather than to the first ``signals``
            result's.

    Attributes:
        machine: The ``robobo_lab.RewardMachine``.

    Raises:
        RewardMachineError: The machine does not load, or does not bind to ``signal_names``.
        ValueError: An unknown machine name (the message lists the valid ones).
        TypeError: ``phase_observation`` with an observation space that is not a 1-D ``Box``.
    """

    def __init__(
        self,
        env: gym.Env[ObsType, ActType],
        machine: _native.RewardMachine | str | os.PathLike[str],
        signals: Signals,
        phase_observation: bool = False,
        gamma: float = 0.99,
        signal_names: Sequence[str] | None = None,
    ) -> None:
        """Wraps ``env`` with ``machine``; see the class's documentation."""
        super().__init__(env)
        self.machine = machine if isinstance(machine, _native.RewardMachine) else _native.RewardMachine.load(str(machine))
        self.signals = signals
        self.gamma = gamma
        self.phase_observation = phase_observation
        self._names: list[str] | None = None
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

    def _values(self, observation: ObsType, info: dict[str, Any]) -> dict[str, float]:
        values = dict(self.signals(observation, info))
        if self._names is None:
            self._bind(list(values))
        return values

    def _observation(self, observation: ObsType) -> Any:
        if not self.phase_observation:
            return observation
        phase = np.asarray(self.machine.phase_one_hot(), dtype=self.observation_space.dtype)
        return np.concatenate([np.asarray(observation, dtype=self.observation_space.dtype), phase])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Resets the env and starts the machine's episode on the reset's signals.

        Args:
            seed: Passed to the env's ``reset``.
            options: Passed to the env's ``reset``.

        Returns:
            ``(observation, info)``: the env's, the observation with the one-hot phase appended when
            asked, ``info`` with ``env_reward`` 0.0 and ``phase``.

        Raises:
            RewardMachineError: The first ``signals`` result lacks a signal the machine reads, or a value
                is NaN or infinite.
            ValueError: The ``signals`` result lacks a name the machine is bound to.
        """
        observation, info = self.env.reset(seed=seed, options=options)
        info = dict(info, env_reward=0.0)
        self.machine.reset(self._values(observation, info))
        info["phase"] = self.machine.phase
        return self._observation(observation), info

    def step(self, action: ActType) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Steps the env, then the machine on the step's signals.

        Args:
            action: Passed to the env's ``step``.

        Returns:
            ``(observation, reward, terminated, truncated, info)``: the observation (with the one-hot
            phase appended when asked), the machine's reward, whether the env or the machine terminated
            or truncated the episode (never both), and the env's ``info`` with ``env_reward``, ``phase``,
            ``terms`` and ``machine_step``.

        Raises:
            RewardMachineError: A value is NaN or infinite, or the machine's episode has ended.
            ValueError: The ``signals`` result lacks a name the machine is bound to.
        """
        observation, env_reward, env_terminated, env_truncated, info = self.env.step(action)
        info = dict(info, env_reward=float(env_reward))
        step = self.machine.step(self._values(observation, info))
        terminated = bool(env_terminated) or step.terminated
        truncated = not terminated and (bool(env_truncated) or step.truncated)
        info["phase"] = step.next_phase
        info["terms"] = step.terms
        info["machine_step"] = step
        return self._observation(observation), step.reward, terminated, truncated, info
