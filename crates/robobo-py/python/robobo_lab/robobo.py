"""The learning-machines course's Robobo interface, simulated by robobo-sim thousands of times faster than
real time.

``SimulationRobobo(task="collect", seed=0)`` offers the methods of the course's ``IRobobo`` /
``SimulationRobobo`` (``robobo_interface`` in ci-group/learning_machines_robobo) with the same names,
argument order, units and return types, so that a controller written against the course's interface runs
here unchanged: ``move_blocking(left_speed, right_speed, millis)`` advances *simulated* time by ``millis``
and returns at once. The state and every computation live in Rust (``robobo_lab._native.NativeRobobo``
on robobo-sim's continuous drive); this module only converts to and from the course's data types.

Where it differs from the course's CoppeliaSim simulation is listed in ``crates/robobo-py/README.md``.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from enum import Enum
from typing import Any, Callable, Dict, List, Optional, cast

import numpy as np
from numpy.typing import NDArray

from . import _native

__all__ = [
    "Acceleration",
    "Emotion",
    "LedColor",
    "LedId",
    "Orientation",
    "Position",
    "SimulationRobobo",
    "SoundEmotion",
    "WheelPosition",
]


class Emotion(Enum):
    """The emotions the robot's screen shows (accepted; the simulator has no screen)."""

    HAPPY = "happy"
    LAUCHING = "laughing"
    SAD = "sad"
    ANGRY = "angry"
    SURPRISED = "surprised"
    NORMAL = "normal"


class SoundEmotion(Enum):
    """The emotion sounds the robot plays (accepted; the simulator is silent)."""

    MOAN = "moan"
    PURR = "purr"
    ANGRY = "angry"
    APPROVE = "approve"
    DISAPPROVE = "disapprove"
    DISCOMFORT = "discomfort"
    DOUBTFUL = "doubtful"
    LAUGH = "laugh"
    LIKES = "likes"
    MUMBLE = "mumble"
    OUCH = "ouch"
    THINKING = "thinking"


class LedId(Enum):
    """The robot's LEDs (accepted; the simulator draws none)."""

    FRONTCENTER = "Front-C"
    FRONTRIGHT = "Front-R"
    FRONTRIGHTRIGHT = "Front-RR"
    FRONTLEFT = "Front-L"
    FRONTLEFTLEFT = "Front-LL"
    BACKRIGHT = "Back-R"
    BACKLEFT = "Back-L"


class LedColor(Enum):
    """The LED colours (accepted; the simulator draws none)."""

    WHITE = "white"
    RED = "red"
    BLUE = "blue"
    CYAN = "cyan"
    MAGENTA = "magenta"
    YELLOW = "yellow"
    GREEN = "green"
    ORANGE = "orange"
    OFF = "off"


@dataclass
class Position:
    """A position in the world.

    Attributes:
        x: m.
        y: m.
        z: m; 0 for the simulator's positions (it is planar).
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@dataclass
class Orientation:
    """An orientation as yaw, pitch and roll.

    The unit depends on the call: ``SimulationRobobo.get_orientation`` gives rad,
    ``SimulationRobobo.read_orientation`` degrees.

    Attributes:
        yaw: The heading (+ = turned left).
        pitch: Up from level.
        roll: 0 in the simulator (its floor is flat).
    """

    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0


@dataclass
class Acceleration:
    """The phone's acceleration, as ``SimulationRobobo.read_accel`` computes it.

    Attributes:
        x: m per call squared.
        y: m per call squared.
        z: 0 in the simulator (it is planar).
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@dataclass
class WheelPosition:
    """The wheel encoders, as ``SimulationRobobo.read_wheels`` gives them.

    Attributes:
        wheel_pos_r: The right wheel's rotation since ``reset_wheels``, in whole degrees.
        wheel_pos_l: The left wheel's rotation since ``reset_wheels``, in whole degrees.
        wheel_speed_r: The right wheel's speed command of a move in progress (-100..100).
        wheel_speed_l: The left wheel's speed command of a move in progress (-100..100).
    """

    wheel_pos_r: float = 0.0
    wheel_pos_l: float = 0.0
    wheel_speed_r: float = 0.0
    wheel_speed_l: float = 0.0


def _number(name: str, value: object) -> float:
    """``value`` as a float, or a ``TypeError`` naming the argument (a bool is not a speed)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, not {type(value).__name__} {value!r}")
    return float(value)


class SimulationRobobo:
    """The learning-machines course's simulated Robobo, on robobo-sim.

    The methods of the course's ``IRobobo`` and ``SimulationRobobo`` with the same names, argument
    order, units and return types. Time is simulated: ``move_blocking(50, 50, 1000)`` advances the
    simulation by 1 s and returns at once. As in CoppeliaSim the simulation starts stopped: call
    ``play_simulation()`` first; moves and sleeps while it is not running raise the course's
    ``RuntimeError``. ``stop_simulation()`` restores the scene (the same seed's episode, from time 0), as
    CoppeliaSim does. Non-blocking calls (``move``, ``set_phone_pan``, ``set_phone_tilt``) complete at
    once and return a block id that is never blocked. ``talk``, ``set_emotion``, ``play_emotion_sound``
    and ``set_led`` are accepted and do nothing.

    Args:
        task: An arena task name such as ``collect``, ``avoid`` or ``push_home`` (see
            ``robobo_lab.task_names()``) or a path to a task ``.ron`` file.
        seed: The episode (0..2**64-1): the arena's layout and the robot's start.
        identifier: Accepted for the course constructor's sake; unused.
        api_port: Accepted for the course constructor's sake; unused.
        ip_adress: Accepted for the course constructor's sake; unused.
        logger: Accepted for the course constructor's sake; unused.
        timeout_dur: Accepted for the course constructor's sake; unused.

    Raises:
        TypeError: ``seed`` is not an integer.
        ValueError: ``seed`` is out of range, an unknown task name (the message lists the valid ones), or
            a task file that does not load.
    """

    def __init__(
        self,
        task: str = "collect",
        seed: int = 0,
        identifier: int = 0,
        api_port: Optional[int] = None,
        ip_adress: Optional[str] = None,
        logger: Callable[[str], None] = print,
        timeout_dur: int = 10,
    ) -> None:
        """Builds the robot in ``task``'s episode ``seed``, stopped; see the class's documentation."""
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
            raise TypeError(f"seed must be an integer, not {type(seed).__name__} {seed!r}")
        if not 0 <= seed < 2**64:
            raise ValueError(f"seed must lie in 0..2**64 - 1 (got {seed})")
        self._native: _native.NativeRobobo = _native.NativeRobobo(task, int(seed))
        self._id = identifier

    # Simulation control.
    def play_simulation(self) -> None:
        """Start the simulation, or resume it when paused."""
        self._native.play_simulation()

    def pause_simulation(self) -> None:
        """Pause a running simulation (no effect when stopped)."""
        self._native.pause_simulation()

    def stop_simulation(self) -> None:
        """Stop the simulation and restore the scene: the next play starts the seed's episode again."""
        self._native.stop_simulation()

    def is_running(self) -> bool:
        """Whether the simulation runs (between play and pause or stop)."""
        return self._native.is_running()

    def is_stopped(self) -> bool:
        """Whether the simulation is stopped (at the start and after ``stop_simulation``)."""
        return self._native.is_stopped()

    def is_paused(self) -> bool:
        """Whether the simulation is paused."""
        return self._native.is_paused()

    def get_sim_time(self) -> float:
        """The simulated time since the episode started, in s."""
        return self._native.get_sim_time()

    def sleep(self, seconds: float) -> None:
        """Hold the wheels still for a time.

        Args:
            seconds: Simulated time, 0..3,600 s; the call returns at once in wall time.

        Raises:
            RuntimeError: The simulation is not running.
            TypeError: ``seconds`` is not a number.
            ValueError: ``seconds`` is not finite or out of range.
        """
        self._native.sleep(_number("seconds", seconds))

    # Wheels.
    def move(self, left_speed: int, right_speed: int, millis: int, blockid: Optional[int] = None) -> int:
        """Move the wheels for a time, as ``move_blocking`` (which completes before this returns).

        Args:
            left_speed: The left wheel's speed, -100..100.
            right_speed: The right wheel's speed, -100..100.
            millis: The duration, in ms of simulated time.
            blockid: The block id to return.

        Returns:
            ``blockid``, or 1 without one; ``is_blocked`` is False for it.

        Raises:
            RuntimeError: The simulation is not running.
            TypeError: An argument is not a number.
            ValueError: An argument is not finite, or ``millis`` is out of range.
        """
        self.move_blocking(left_speed, right_speed, millis)
        return 1 if blockid is None else blockid

    def move_blocking(self, left_speed: int, right_speed: int, millis: int) -> None:
        """Hold the wheel speeds for a time, then stop the wheels.

        Simulated time advances by ``millis``, rounded up to whole 50 ms physics steps; the call returns
        at once in wall time.

        Args:
            left_speed: The left wheel's speed, -100..100 (clamped; 100 is 0.40 m/s at the rim, negative
                is backward).
            right_speed: The right wheel's speed, as ``left_speed``.
            millis: The duration, 0..3,600,000 ms of simulated time.

        Raises:
            RuntimeError: The simulation is not running.
            TypeError: An argument is not a number.
            ValueError: An argument is not finite, or ``millis`` is out of range.
        """
        self._native.move_blocking(
            _number("left_speed", left_speed), _number("right_speed", right_speed), _number("millis", millis)
        )

    def reset_wheels(self) -> None:
        """Make the current wheel encoder positions the new zero of ``read_wheels``.
        Raises:
            RuntimeError: The simulation is not running.
        """
        self._native.reset_wheels()

    def read_wheels(self) -> WheelPosition:
        """The wheel encoders.

        Returns:
            The rotation of each wheel since ``reset_wheels`` in whole degrees (the commanded rotation: a
            blocked robot's wheels slip), and the speeds of a move in progress, always 0 (every move
            has ended when its call returns).
        """
        return WheelPosition(*self._native.read_wheels())

    # Sensors.
    def read_irs(self) -> List[Optional[float]]:
        """The 8 IR sensors' readings, on the course simulator's scale.

        Returns:
            ``[BackL, BackR, FrontL, FrontR, FrontC, FrontRR, BackC, FrontLL]``, each the sum over the
            sensor's 16 rays of ``0.1288 * d ** -1.7887`` (``d`` in m); larger is closer. The floor
            alone reads about 6 on the level sensors and 55 on FrontL, FrontR and BackC, which point
            down.
        """
        return cast(List[Optional[float]], self._native.read_irs())

    def read_image_front(self) -> NDArray[np.uint8]:
        """The front camera's image.

        Returns:
            A uint8 array of shape ``(H, W, 3)`` (the task's camera resolution) in OpenCV's BGR order,
            top row first.
        """
        return self._native.read_image_front()

    def read_orientation(self) -> Orientation:
        """The phone's orientation.

        Returns:
            Degrees: yaw the robot's heading plus the pan (-180..180), pitch the camera's tilt from
            level (+ = up), roll 0.
        """
        return Orientation(*self._native.read_orientation())

    def read_accel(self) -> Acceleration:
        """The phone's acceleration, as the course's script computes it.

        Returns:
            The second difference of the robot's position over this call and the two before (m per
            call squared), z 0.
        """
        return Acceleration(*self._native.read_accel())

    # Phone holder.
    def set_phone_pan(self, pan_position: int, pan_speed: int, blockid: Optional[int] = None) -> int:
        """Pan the phone, as ``set_phone_pan_blocking`` (which completes before this returns).

        Args:
            pan_position: The target pan in degrees (180 looks ahead).
            pan_speed: 0..100.
            blockid: The block id to return.

        Returns:
            ``blockid``, or 1 without one; ``is_blocked`` is False for it.

        Raises:
            RuntimeError: The simulation is not running.
            TypeError: An argument is not a number.
            ValueError: An argument is not finite.
        """
        self.set_phone_pan_blocking(pan_position, pan_speed)
        return 1 if blockid is None else blockid

    def set_phone_pan_blocking(self, pan_position: int, pan_speed: int) -> None:
        """Pan the phone to a position; the wheels stand still while it turns.

        Args:
            pan_position: The target pan in degrees, 11..343 on the robot (180 looks ahead); clamped to
                20..340 as the course simulator's script does.
            pan_speed: 0..100 (clamped); 0 does nothing. The turn takes the course script's fitted
                duration in simulated time.

        Raises:
            RuntimeError: The simulation is not running.
            TypeError: An argument is not a number.
            ValueError: An argument is not finite.
        """
        self._native.set_phone_pan_blocking(_number("pan_position", pan_position), _number("pan_speed", pan_speed))

    def read_phone_pan(self) -> int:
        """The phone's pan in whole degrees (180 looks ahead)."""
        return self._native.read_phone_pan()

    def set_phone_tilt(self, tilt_position: int, tilt_speed: int, blockid: Optional[int] = None) -> int:
        """Tilt the phone, as ``set_phone_tilt_blocking`` (which completes before this returns).

        Args:
            tilt_position: The target tilt in degrees (90 looks level).
            tilt_speed: 0..100.
            blockid: The block id to return.

        Returns:
            ``blockid``, or 1 without one; ``is_blocked`` is False for it.

        Raises:
            RuntimeError: The simulation is not running.
            TypeError: An argument is not a number.
            ValueError: An argument is not finite.
        """
        self.set_phone_tilt_blocking(tilt_position, tilt_speed)
        return 1 if blockid is None else blockid

    def set_phone_tilt_blocking(self, tilt_position: int, tilt_speed: int) -> None:
        """Tilt the phone to a position; the wheels stand still while it turns.

        Args:
            tilt_position: The target tilt in degrees, 26..109 on the robot (90 looks level); clamped to
                5..105 as the course simulator's script does.
            tilt_speed: 0..100 (clamped); 0 does nothing. The turn takes the course script's fitted
                duration in simulated time.

        Raises:
            RuntimeError: The simulation is not running.
            TypeError: An argument is not a number.
            ValueError: An argument is not finite.
        """
        self._native.set_phone_tilt_blocking(
            _number("tilt_position", tilt_position), _number("tilt_speed", tilt_speed)
        )

    def read_phone_tilt(self) -> int:
        """The phone's tilt in whole degrees (90 looks level)."""
        return self._native.read_phone_tilt()

    # Blocking: every call here completes before it returns.
    def is_blocked(self, blockid: int) -> bool:
        """Whether action ``blockid`` is still running: always False, as every call completes first."""
        return False

    def block(self) -> None:
        """Wait for every running action: returns at once, as none runs."""

    def perform_blocking(self, f: Callable[[], int]) -> None:
        """Call ``f`` and wait for the action it started.

        Args:
            f: A non-blocking call returning a block id, such as ``lambda: rob.move(50, 50, 500)``.
        """
        f()

    # Simulation-only ground truth.
    def get_position(self) -> Position:
        """The robot's position in the world, in m (z is 0)."""
        return Position(*self._native.get_position())

    def get_orientation(self) -> Orientation:
        """The robot's orientation in the world, in rad.

        Returns:
            Yaw the heading (0 along +x, + = turned left), pitch and roll 0.
        """
        return Orientation(*self._native.get_orientation())

    def set_position(self, position: Position, orientation: Orientation) -> None:
        """Teleport the robot, at rest.

        Args:
            position: The new position; its x and y, in m (z is ignored).
            orientation: The new heading as its ``yaw``, in rad (pitch and roll are ignored).

        Raises:
            TypeError: A coordinate is not a number.
            ValueError: A coordinate is not finite, or the point lies outside the arena.
        """
        self._native.set_position(
            _number("position.x", position.x), _number("position.y", position.y), _number("orientation.yaw", orientation.yaw)
        )

    def get_nr_food_collected(self) -> int:
        """The food blocks collected so far (touched with the robot's front).

        Raises:
            AttributeError: The task has no food, as the course's scenes without it raise.
        """
        return self._native.get_nr_food_collected()

    def get_base_position(self) -> Position:
        """The base's position: the task's target area, in m.

        Raises:
            AttributeError: The task has no target area, as the course's scenes without a base raise.
        """
        return Position(*self._native.get_base_position())

    def base_detects_food(self) -> bool:
        """Whether the food (the task's block) lies on the base.

        Raises:
            AttributeError: The task has no target area or no block.
        """
        return self._native.base_detects_food()

    def metrics(self) -> Dict[str, Any]:
        """robobo-lab's task metrics so far in the episode (not part of the course interface).

        Returns:
            ``moves`` (every move, sleep and blocking turn counts as one), ``collisions`` (moves that
            touched a wall or obstacle), ``distance_travelled`` and ``distance_without_collision`` (m),
            ``food_collected``, ``delivered``, ``cells_visited`` (the 10 cm cells entered while touching
            nothing) and ``primary`` (the task's own metric, as a grid's ``final_metric`` averages it).
        """
        return cast(Dict[str, Any], self._native.metrics())

    # Hardware-only: accepted, do nothing.
    def talk(self, message: str) -> None:
        """Say ``message`` aloud on the robot; accepted, and the simulator is silent."""

    def set_emotion(self, emotion: Emotion) -> None:
        """Show ``emotion`` on the robot's screen; accepted, and the simulator has no screen."""

    def play_emotion_sound(self, emotion: SoundEmotion) -> None:
        """Play ``emotion``'s sound on the robot; accepted, and the simulator is silent."""

    def set_led(self, selector: LedId, color: LedColor) -> None:
        """Set LED ``selector`` to ``color``; accepted, and the simulator draws no LEDs."""
