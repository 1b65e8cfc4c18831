"""Fits one robot's IR sensors to the simulator's model and checks its camera's colours, for a policy bundle.

On the robot, from the course's environment (where ``robobo_interface`` imports)::

    python calibrate_robobo.py BUNDLE_DIR --out BUNDLE_DIR/calibration.json --samples 5

asks the operator to place the robot at each of the manifest's wall distances (its front, then its back,
facing a flat wall), records the IR sensors, fits per sensor ``raw = gain * expected + offset`` against the
simulator's readings of the same placements (``ir.wall`` in the manifest), then checks the camera's colour
classes on three views (a green object, a red one, neither) and writes ``calibration.json``, which
``robobo_policy.Policy.load`` reads. From Python, the same steps are ``record_walls``, ``fit_ir`` (or
``calibrate_ir`` for both) and ``check_camera``, with any robot object and any way of placing it.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
import robobo_policy  # noqa: E402  (the runner lives beside this file in a bundle)
from robobo_policy import Calibration, ColourRange, Policy  # noqa: E402

__all__ = ["CameraCheck", "calibrate_ir", "check_camera", "fit_ir", "main", "record_walls", "wall_table"]

SIDES = ("front", "back")
LABELS = ("green", "red", "none")


def wall_table(policy: Policy) -> Tuple[List[float], Dict[str, np.ndarray]]:
    """The simulator's readings with a flat wall at each distance, from the manifest's ``ir.wall``.

    Args:
        policy: The loaded bundle.

    Returns:
        ``(distances_m, {"front": array, "back": array})``, each array of shape ``(distances, 8)`` in
        ``ir.order``: ``front`` with the robot facing the wall that far from its body's front face,
        ``back`` with its back to the wall that far from its rear face.
    """
    wall = policy.manifest["ir"]["wall"]
    return [float(d) for d in wall["distances_m"]], {side: np.array(wall[side], dtype=np.float64) for side in SIDES}


def record_walls(
    robobo: Any,
    policy: Policy,
    place: Callable[[str, float], None],
    samples: int = 5,
    wait: Optional[Callable[[], None]] = None,
) -> Dict[str, np.ndarray]:
    """Records the robot's raw IR readings at the manifest's wall placements.

    For each side (``"front"``, then ``"back"``) and each of ``ir.wall.distances_m``, calls
    ``place(side, distance)`` (an operator pressing Enter, ``set_position`` in a simulator), then reads
    ``read_irs()`` ``samples`` times and averages each sensor's usable readings: a None or non-finite one
    is skipped, and so is a 0 before the sensor's first non-zero reading (a hardware sensor reads 0 until
    its value first changes).

    Args:
        robobo: Anything with the course's ``read_irs()``.
        policy: The loaded bundle (for the distances and the sensors' order).
        place: Puts the robot at ``distance`` m from a flat wall with its ``side`` towards it.
        samples: Readings averaged per placement (at least 1).
        wait: Called before each reading (e.g. ``lambda: time.sleep(0.1)`` on hardware, for the
            readings to refresh); None: no wait.

    Returns:
        ``{"front": array, "back": array}``, each of shape ``(distances, 8)``: the mean raw readings, NaN
        where a sensor gave no usable reading at that placement.

    Raises:
        ValueError: ``samples`` below 1, or ``read_irs()`` without 8 readings.
    """
    if samples < 1:
        raise ValueError(f"samples must be at least 1, not {samples}")
    distances, _ = wall_table(policy)
    live = [False] * 8
    recorded: Dict[str, np.ndarray] = {}
    for side in SIDES:
        table = np.full((len(distances), 8), np.nan)
        for k, distance in enumerate(distances):
            place(side, distance)
            sums, counts = [0.0] * 8, [0] * 8
            for _ in range(samples):
                if wait is not None:
                    wait()
                irs = robobo.read_irs()
                if irs is None:
                    continue
                irs = list(irs)
                if len(irs) != 8:
                    raise ValueError(f"read_irs() gave {len(irs)} readings, expected 8 ({', '.join(policy.ir_order)})")
                for i, x in enumerate(irs):
                    try:
                        f = float(x) if x is not None else math.nan
                    except (TypeError, ValueError):
                        f = math.nan
                    if not math.isfinite(f) or (f == 0.0 and not live[i]):
                        continue
                    live[i] = True
                    sums[i] += f
                    counts[i] += 1
            for i in range(8):
                if counts[i]:
                    table[k, i] = sums[i] / counts[i]
        recorded[side] = table
    return recorded


def fit_ir(
    expected: Dict[str, np.ndarray],
    recorded: Dict[str, np.ndarray],
    dead_spread: float = 0.1,
    camera_classes: Optional[Dict[str, List[ColourRange]]] = None,
) -> Calibration:
    """Fits each sensor's ``raw = gain * expected + offset`` over all its recorded points.

    Least squares on relative residuals: each point's residual is divided by its raw reading (at least
    1), as IR noise grows with the reading; plain least squares would let the noise of the nearest
    placements (readings in the thousands) swamp the offset. A sensor is marked ``dead`` when its raw
    readings barely vary (their range is at most ``dead_spread`` times their median magnitude, at least 1),
    when the fit's gain is not positive, or when it has fewer than two usable points at distinct expected
    values; a dead sensor gets gain 1 and offset 0 (unused: the runner reads ``nothing_near`` for it).

    Args:
        expected: The simulator's readings, ``{"front": (distances, 8), "back": ...}`` (``wall_table``).
        recorded: The robot's mean raw readings of the same placements (``record_walls``); NaN entries
            are left out.
        dead_spread: The relative spread below which a sensor is dead.
        camera_classes: Colour classes to store in the calibration, or None (the manifest's stay).

    Returns:
        The calibration; ``rms_residual`` is each fit's root-mean-square residual in raw units (for a
        dead sensor, the readings' spread about their mean).
    """
    e = np.vstack([np.asarray(expected[side], dtype=np.float64) for side in SIDES])
    y = np.vstack([np.asarray(recorded[side], dtype=np.float64) for side in SIDES])
    if e.shape != y.shape or e.ndim != 2 or e.shape[1] != 8:
        raise ValueError(f"expected and recorded tables of the same shape (placements, 8), found {e.shape} and {y.shape}")
    gain, offset, dead, rms = [], [], [], []
    for i in range(8):
        ok = np.isfinite(y[:, i]) & np.isfinite(e[:, i])
        x, raw = e[ok, i], y[ok, i]
        flat = raw.size == 0 or float(raw.max() - raw.min()) <= dead_spread * max(float(np.median(np.abs(raw))), 1.0)
        if raw.size < 2 or np.unique(x).size < 2 or flat:
            gain.append(1.0)
            offset.append(0.0)
            dead.append(True)
            rms.append(float(np.sqrt(np.mean((raw - raw.mean()) ** 2))) if raw.size else 0.0)
            continue
        w = 1.0 / np.maximum(np.abs(raw), 1.0)
        a = np.stack([x, np.ones_like(x)], axis=1)
        (g, o), *_ = np.linalg.lstsq(a * w[:, None], raw * w, rcond=None)
        residual = raw - (g * x + o)
        ok_gain = bool(np.isfinite(g) and g > 0)
        gain.append(float(g) if ok_gain else 1.0)
        offset.append(float(o) if ok_gain else 0.0)
        dead.append(not ok_gain)
        rms.append(float(np.sqrt(np.mean(residual ** 2))))
    return Calibration(gain, offset, dead, rms, camera_classes)


def calibrate_ir(
    robobo: Any,
    policy: Policy,
    place: Callable[[str, float], None],
    samples: int = 5,
    wait: Optional[Callable[[], None]] = None,
    dead_spread: float = 0.1,
) -> Calibration:
    """``record_walls`` then ``fit_ir`` against the manifest's ``ir.wall``; see both.

    Returns:
        The calibration (``save`` it as ``calibration.json``).
    """
    _, expected = wall_table(policy)
    recorded = record_walls(robobo, policy, place, samples, wait)
    return fit_ir(expected, recorded, dead_spread)


class CameraCheck:
    """The colour classes checked on labelled images.

    Attributes:
        rows: Per image: ``{"label", "green": [left, centre, right], "red": [...], "ok"}`` (percentages
            under the classes checked).
        mismatches: The indices of the images whose centre third disagrees with the label.
        suggested: Colour classes whose hue ranges are widened to the labelled images' pixels, or None
            when nothing needed widening.
        suggested_rows: ``rows`` under the suggested classes (None without a suggestion).
    """

    def __init__(self, rows: List[Dict[str, Any]], suggested: Optional[Dict[str, List[ColourRange]]],
                 suggested_rows: Optional[List[Dict[str, Any]]]) -> None:
        """Builds the report from its rows; see ``check_camera``."""
        self.rows = rows
        self.mismatches = [k for k, row in enumerate(rows) if not row["ok"]]
        self.suggested = suggested
        self.suggested_rows = suggested_rows

    def table(self) -> str:
        """The report as text: a line per image, then the suggestion."""
        lines = ["image  label  green % (left centre right)   red % (left centre right)   ok"]

        def fmt(rows: List[Dict[str, Any]]) -> None:
            for k, row in enumerate(rows):
                g = " ".join(f"{v:6.1f}" for v in row["green"])
                r = " ".join(f"{v:6.1f}" for v in row["red"])
                lines.append(f"{k:5d}  {row['label']:5s}  {g}          {r}        {'yes' if row['ok'] else 'NO'}")

        fmt(self.rows)
        if self.suggested is not None and self.suggested_rows is not None:
            lines.append("suggested classes: " + str(robobo_policy.classes_to_json(self.suggested)))
            fmt(self.suggested_rows)
        return "\n".join(lines)


def _rows(policy: Policy, images: Sequence[np.ndarray], labels: Sequence[str],
          classes: Dict[str, List[ColourRange]], min_percent: float) -> List[Dict[str, Any]]:
    saved = policy.classes
    policy.classes = classes
    try:
        rows = []
        for image, label in zip(images, labels):
            f = policy.camera_features(image)
            green = [f["green_left"], f["green_center"], f["green_right"]]
            red = [f["red_left"], f["red_center"], f["red_right"]]
            seen = {"green": green[1] >= min_percent, "red": red[1] >= min_percent}
            ok = all(seen[c] == (label == c) for c in seen)
            rows.append({"label": label, "green": green, "red": red, "ok": ok})
        return rows
    finally:
        policy.classes = saved


def _centre(policy: Policy, image: np.ndarray) -> np.ndarray:
    """The centre third's pixels of an image on the camera's grid, as (N, 3) BGR."""
    width, height = policy.camera_size
    img = np.asarray(image)
    if img.shape[:2] != (height, width):
        rows = robobo_policy._nearest(img.shape[0], height)
        cols = robobo_policy._nearest(img.shape[1], width)
        img = img.take(rows, axis=0).take(cols, axis=1)
    thirds = (3 * np.arange(width)) // width
    return img[:, thirds == 1].reshape(-1, 3)


def _widen(policy: Policy, images: Sequence[np.ndarray], labels: Sequence[str], margin: float) -> Dict[str, List[ColourRange]]:
    """Each class's hue ranges widened to the 1st..99th percentile of its labelled images' centre pixels
    that pass the range's s and v bounds and lie within ``margin`` of its hue bounds."""
    widened: Dict[str, List[ColourRange]] = {}
    for name in ("green", "red"):
        pixels = [_centre(policy, img) for img, label in zip(images, labels) if label == name]
        ranges = []
        for h0, h1, s0, s1, v0, v1 in policy.classes[name]:
            lo, hi = h0, h1
            if pixels:
                h, s, v = robobo_policy.bgr_to_hsv(np.concatenate(pixels)[None])
                near = (s >= s0) & (s <= s1) & (v >= v0) & (v <= v1) & (h >= h0 - margin) & (h <= h1 + margin)
                if near.any():
                    lo = min(h0, float(np.percentile(h[near], 1)))
                    hi = max(h1, float(np.percentile(h[near], 99)))
            ranges.append((max(math.floor(lo), 0.0), min(math.ceil(hi), 180.0), s0, s1, v0, v1))
        widened[name] = ranges
    return widened


def check_camera(
    policy: Policy,
    images: Sequence[np.ndarray],
    labels: Sequence[str],
    min_percent: float = 1.0,
    margin: float = 15.0,
) -> CameraCheck:
    """Checks the colour classes on labelled camera images.

    An image labelled ``"green"`` should have at least ``min_percent`` green pixels in its centre third and
    fewer red ones; ``"red"`` the reverse; ``"none"`` fewer than ``min_percent`` of both. When some image
    disagrees, a suggestion widens each class's hue ranges (whole numbers) to cover its labelled images'
    centre pixels near them (within ``margin``, passing the range's s and v bounds), and the images are
    checked again under it: a suggestion that still fails, or now fails a ``"none"`` image, says so in
    its rows.

    Args:
        policy: The loaded bundle (its classes, the calibration's when it has some, and camera size).
        images: BGR ``uint8`` images, as ``read_image_front()`` gives them.
        labels: Per image ``"green"``, ``"red"`` or ``"none"``: what its centre third shows.
        min_percent: The centre-third percentage that counts as seeing a colour.
        margin: How far (in h units, 0..180) outside a hue range the suggestion looks.

    Returns:
        The report.

    Raises:
        ValueError: As many labels as images are needed, each one of ``green``, ``red``, ``none``.
    """
    if len(images) != len(labels):
        raise ValueError(f"{len(images)} images but {len(labels)} labels")
    for label in labels:
        if label not in LABELS:
            raise ValueError(f"label {label!r}: expected one of {', '.join(LABELS)}")
    rows = _rows(policy, images, labels, policy.classes, min_percent)
    if all(row["ok"] for row in rows):
        return CameraCheck(rows, None, None)
    suggested = _widen(policy, images, labels, margin)
    if suggested == policy.classes:
        return CameraCheck(rows, None, None)
    return CameraCheck(rows, suggested, _rows(policy, images, labels, suggested, min_percent))


def _print_fit(policy: Policy, cal: Calibration) -> None:
    print("sensor    gain     offset   rms residual  dead")
    for i, name in enumerate(policy.ir_order):
        print(f"{name:8s} {cal.gain[i]:8.4f} {cal.offset[i]:9.3f} {cal.rms_residual[i]:12.3f}  {'DEAD' if cal.dead[i] else ''}")


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The command line: calibrates the robot of the course's ``robobo_interface``, prompting the operator.

    Args:
        argv: The arguments (default ``sys.argv[1:]``): ``BUNDLE_DIR --out FILE [--samples N]
            [--no-camera]``.

    Returns:
        The exit status: 0 when written, 2 when ``robobo_interface`` is not importable.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("bundle", help="the policy bundle's directory (manifest.json)")
    parser.add_argument("--out", required=True, help="the calibration file to write (e.g. BUNDLE_DIR/calibration.json)")
    parser.add_argument("--samples", type=int, default=5, help="IR readings averaged per placement (default 5)")
    parser.add_argument("--no-camera", action="store_true", help="skip the camera's colour check")
    args = parser.parse_args(argv)
    policy = Policy.load(args.bundle, calibration=False)
    try:
        from robobo_interface import HardwareRobobo  # type: ignore[import-not-found]
    except ImportError:
        print(
            "robobo_interface (the course's package) is not importable here. Run this script where the course's\n"
            "controllers run (inside its Docker image or ROS workspace, with the robot's ROS master reachable),\n"
            f"e.g.  python calibrate_robobo.py {args.bundle} --out {args.out}\n"
            "or, from Python with any robot object and any way to place it:\n"
            "  cal = calibrate_robobo.calibrate_ir(robot, robobo_policy.Policy.load(BUNDLE), place)\n"
            "  cal.save('calibration.json')",
            file=sys.stderr,
        )
        return 2
    rob = HardwareRobobo(camera=True)

    def place(side: str, distance: float) -> None:
        face = "front face" if side == "front" else "rear face"
        input(f"Put the robot square to a flat wall, its {face} {distance * 100:.0f} cm from it, nothing else "
              "within 40 cm; press Enter. ")

    cal = calibrate_ir(rob, policy, place, args.samples, wait=lambda: time.sleep(0.2))
    _print_fit(policy, cal)
    if not args.no_camera:
        images, labels = [], []
        for label, what in (("green", "a green object (the food's colour)"), ("red", "a red object (the block's colour)"),
                            ("none", "neither: only the floor and walls")):
            input(f"Put {what} in the middle third of the camera's view; press Enter. ")
            image = rob.read_image_front()
            if image is None:
                print("  no image from the camera; skipped")
                continue
            images.append(image)
            labels.append(label)
        report = check_camera(policy, images, labels)
        print(report.table())
        if report.suggested is not None and report.suggested_rows is not None and all(r["ok"] for r in report.suggested_rows):
            if input("Store the suggested colour classes in the calibration? [y/N] ").strip().lower() == "y":
                cal.camera_classes = report.suggested
    cal.save(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
