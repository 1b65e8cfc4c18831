"""robobo-lab from Python.

- ``gymnasium.make("RoboboLab/Collect-v0", reward="observation")``: every arena task of robobo-lab as a
  Gymnasium environment (registered when this package is imported), any reward machine by name or path.
- ``robobo_lab.VectorEnv(task, num_envs=N)`` (or ``gymnasium.make_vec``): N envs stepped in Rust on a
  thread pool with the GIL released, Gymnasium 1.x autoreset.
- ``robobo_lab.SimulationRobobo(task="collect", seed=0)``: the learning-machines course's Robobo interface
  (``move_blocking``, ``read_irs``, ``read_image_front``, ...) on robobo-sim, thousands of times faster
  than real time.
- ``robobo_lab.RewardMachine`` and ``robobo_lab.wrappers.RewardMachineWrapper``: reward machines
  (reward-fsm) for any Gymnasium env.
- ``robobo_lab.learn_machine(episodes)``: the reward machine with the fewest states that explains
  episodes of ``(labels, reward[, terminated])`` steps (reward-inference), as a ``RewardMachine``.
- ``robobo_lab.export_policy(run_dir, out)``: a trained deployable run as a policy bundle that acts on the
  real Robobo with numpy alone (robobo-export; ``crates/robobo-export/BUNDLE.md``).

The simulator, the reward machines, their inference and their composition are the Rust crates' own
(robobo-sim, reward-fsm, reward-inference, and robobo-compose's ``ShapedTask``); nothing of them is
re-implemented here.
"""

from ._native import (
    MachineStep,
    RewardMachine,
    RewardMachineError,
    ShapedEnv,
    export_policy,
    learn_machine,
    reward_names,
    task_names,
)
from .robobo import SimulationRobobo

__all__ = [
    "MachineStep",
    "RewardMachine",
    "RewardMachineError",
    "ShapedEnv",
    "SimulationRobobo",
    "export_policy",
    "learn_machine",
    "reward_names",
    "task_names",
    "env_id",
]


def env_id(task: str) -> str:
    """The Gymnasium id under which ``register_envs`` registers a task.

    Args:
        task: A task name, such as ``push_home``.

    Returns:
        The id, such as ``RoboboLab/PushHome-v0``.
    """
    return "RoboboLab/" + "".join(part.capitalize() for part in task.split("_")) + "-v0"


try:
    import gymnasium as _gymnasium  # noqa: F401
except ImportError:  # Gymnasium is optional: the reward machines work without it.
    _HAS_GYMNASIUM = False
else:
    _HAS_GYMNASIUM = True

if _HAS_GYMNASIUM:
    from .envs import RoboboEnv, register_envs
    from .vector import VectorEnv

    __all__ += ["RoboboEnv", "VectorEnv", "register_envs"]
    register_envs()
