"""Runs an exported robobo-lab policy on a Robobo: the runner of a policy bundle.

A bundle (``crates/robobo-export/BUNDLE.md`` describes it) is a directory with ``manifest.json`` and
``policy.npz``; this module needs only Python 3.8 and numpy 1.24::

    import robobo_policy
    policy = robobo_policy.Policy.load("bundle")     # and bundle/calibration.json when present
    actions = policy.run(robobo, steps=200)          # any object with the course's IRobobo methods

or, one step at a time, ``left, right, millis = policy.act(robobo.read_irs(), robobo.read_image_front())``.
The runner turns the readings into the observation the policy was trained on (IR in the simulator's
units, the camera's colour fractions, the previous action, the reward machine's phase when observed),
evaluates the network in double precision and returns the greedy action.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

__all__ = [
    "BundleError",
    "Calibration",
    "ColourRange",
    "Policy",
    "bgr_to_hsv",
    "class_mask",
    "classes_to_json",
    "colour_features",
    "IR_SIGNALS",
    "SIGNALS",
]

FORMAT = "robobo-lab-policy"
FORMAT_VERSION = 1
CALIBRATION_FORMAT = "robobo-lab-calibration"
CALIBRATION_VERSION = 1

#: The IR sensors' names (``ir.order``'s entries) and the signals they give.
IR_SIGNALS = {
    "BackL": "ir_back_l",
    "BackR": "ir_back_r",
    "FrontL": "ir_front_l",
    "FrontR": "ir_front_r",
    "FrontC": "ir_front_c",
    "FrontRR": "ir_front_rr",
    "BackC": "ir_back_c",
    "FrontLL": "ir_front_ll",
}

#: The signals the runner computes, in robobo-sim's order; a machine may read these and the counters.
SIGNALS = (
    "ir_back_l", "ir_back_r", "ir_front_l", "ir_front_r", "ir_front_c", "ir_front_rr", "ir_back_c",
    "ir_front_ll", "wheel_left", "wheel_right", "action", "green_left", "green_center", "green_right",
    "red_left", "red_center", "red_right", "red_bottom", "green_bottom", "step",
)
COUNTERS = ("episode_step", "steps_in_phase")

PART_SIZES = {"ir": 8, "wheels": 2, "green_thirds": 3, "red_thirds": 3, "red_bottom": 1}
ACTIVATIONS = ("relu", "linear")

# A range is (h_lo, h_hi, s_lo, s_hi, v_lo, v_hi), inclusive.
ColourRange = Tuple[float, float, float, float, float, float]


class BundleError(ValueError):
    """A bundle or calibration file that cannot be used: the file, the field and what is wrong.

    Attributes:
        file: The file's path.
        field: The field's path inside the file, such as ``network.layers[1].weight`` (empty for the
            whole file).
        problem: What is wrong with it.
    """

    def __init__(self, file: str, field: str, problem: str) -> None:
        """Builds the error; its message is ``FILE: FIELD: PROBLEM``."""
        self.file = file
        self.field = field
        self.problem = problem
        where = f"{file}: {field}" if field else file
        super().__init__(f"{where}: {problem}")


# --- Reading JSON with located errors ---------------------------------------------------------------------


class _Reader:
    """Typed access to a parsed JSON file, raising BundleError with the field's path."""

    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, field: str, problem: str) -> BundleError:
        return BundleError(self.file, field, problem)

    def get(self, obj: Any, key: str, field: str) -> Any:
        if not isinstance(obj, dict):
            raise self.fail(field, f"expected an object, found {_kind(obj)}")
        path = f"{field}.{key}" if field else key
        if key not in obj:
            raise self.fail(path, "missing")
        return obj[key]

    def number(self, value: Any, field: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(field, f"expected a number, found {_kind(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(field, f"expected a finite number, found {value}")
        return value

    def integer(self, value: Any, field: str, minimum: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(field, f"expected an integer, found {_kind(value)}")
        if value < minimum:
            raise self.fail(field, f"expected an integer of at least {minimum}, found {value}")
        return value

    def string(self, value: Any, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, f"expected a string, found {_kind(value)}")
        return value

    def boolean(self, value: Any, field: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(field, f"expected true or false, found {_kind(value)}")
        return value

    def array(self, value: Any, field: str, length: Optional[int] = None) -> List[Any]:
        if not isinstance(value, list):
            raise self.fail(field, f"expected a list, found {_kind(value)}")
        if length is not None and len(value) != length:
            raise self.fail(field, f"expected {length} entries, found {len(value)}")
        return value

    def numbers(self, value: Any, field: str, length: Optional[int] = None) -> List[float]:
        items = self.array(value, field, length)
        return [self.number(v, f"{field}[{i}]") for i, v in enumerate(items)]

    def header(self, doc: Any, fmt: str, version: int) -> None:
        found = self.get(doc, "format", "")
        if found != fmt:
            raise self.fail("format", f"expected {fmt!r}, found {found!r}")
        found = self.get(doc, "format_version", "")
        if found != version or isinstance(found, bool):
            raise self.fail("format_version", f"this runner reads version {version}, found {found!r}")


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"number {value!r}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def _read_json(path: str) -> Any:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise BundleError(path, "", "no such file") from None
    except json.JSONDecodeError as e:
        raise BundleError(path, "", f"not valid JSON: line {e.lineno} column {e.colno}: {e.msg}") from None


def _colour_classes(r: _Reader, value: Any, field: str) -> Dict[str, List[ColourRange]]:
    if not isinstance(value, dict):
        raise r.fail(field, f"expected an object, found {_kind(value)}")
    classes: Dict[str, List[ColourRange]] = {}
    for name in ("green", "red"):
        ranges = r.array(r.get(value, name, field), f"{field}.{name}")
        if not ranges:
            raise r.fail(f"{field}.{name}", "expected at least one range")
        parsed = []
        for k, item in enumerate(ranges):
            where = f"{field}.{name}[{k}]"
            bounds: List[float] = []
            for channel in ("h", "s", "v"):
                lo, hi = r.numbers(r.get(item, channel, where), f"{where}.{channel}", 2)
                if lo > hi:
                    raise r.fail(f"{where}.{channel}", f"the lower bound {lo} exceeds the upper {hi}")
                bounds += [lo, hi]
            parsed.append((bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]))
        classes[name] = parsed
    return classes


def classes_to_json(classes: Dict[str, List[ColourRange]]) -> Dict[str, Any]:
    """Colour classes in the manifest's JSON shape.

    Args:
        classes: Per class name, its ranges as ``(h_lo, h_hi, s_lo, s_hi, v_lo, v_hi)``.

    Returns:
        ``{name: [{"h": [lo, hi], "s": [lo, hi], "v": [lo, hi]}, ...]}``.
    """
    return {
        name: [{"h": [r[0], r[1]], "s": [r[2], r[3]], "v": [r[4], r[5]]} for r in ranges]
        for name, ranges in classes.items()
    }


# --- The camera -------------------------------------------------------------------------------------------


def bgr_to_hsv(image: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The HSV of every pixel of a BGR image, in OpenCV's 8-bit ranges but not rounded.

    As BUNDLE.md defines it: ``v = max(r, g, b)``, ``s = 255 * (v - min) / v`` (0 when ``v`` is 0), the
    hue in degrees from the channel that is largest (red first, then green), ``h`` half of it.

    Args:
        image: Shape ``(H, W, 3)``, blue first, values 0..255.

    Returns:
        ``(h, s, v)``: float64 arrays of shape ``(H, W)``; ``h`` in 0..180, ``s`` and ``v`` in 0..255.
    """
    pixels = np.asarray(image, dtype=np.float64)
    b, g, r = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    v = np.maximum(np.maximum(r, g), b)
    d = v - np.minimum(np.minimum(r, g), b)
    s = np.where(v > 0, 255.0 * d / np.where(v > 0, v, 1.0), 0.0)
    dd = np.where(d > 0, d, 1.0)
    hue = np.where(
        v == r,
        np.mod(60.0 * (g - b) / dd, 360.0),
        np.where(v == g, 60.0 * (b - r) / dd + 120.0, 60.0 * (r - g) / dd + 240.0),
    )
    hue = np.where(d > 0, hue, 0.0)
    return hue / 2.0, s, v


def class_mask(hsv: Tuple[np.ndarray, np.ndarray, np.ndarray], ranges: Sequence[ColourRange]) -> np.ndarray:
    """Which pixels one of a class's ranges holds (bounds inclusive).

    Args:
        hsv: ``(h, s, v)`` as ``bgr_to_hsv`` gives them.
        ranges: The class's ranges, each ``(h_lo, h_hi, s_lo, s_hi, v_lo, v_hi)``.

    Returns:
        A boolean array of the pixels' shape.
    """
    h, s, v = hsv
    mask = np.zeros(h.shape, dtype=bool)
    for h0, h1, s0, s1, v0, v1 in ranges:
        mask |= (h >= h0) & (h <= h1) & (s >= s0) & (s <= s1) & (v >= v0) & (v <= v1)
    return mask


def _percent(count: float, of: int) -> float:
    return 100.0 * count / of if of else 0.0


def colour_features(image: np.ndarray, classes: Dict[str, List[ColourRange]]) -> Dict[str, float]:
    """The camera signals of one image already at the camera's size (no resizing here).

    Args:
        image: BGR, shape ``(h, w, 3)``.
        classes: ``green`` and ``red`` ranges, as the manifest's ``camera.classes``.

    Returns:
        ``green_left``, ``green_center``, ``green_right``, ``red_left``, ``red_center``, ``red_right``
        (percentages 0..100 of each third's pixels), ``green_bottom`` (percentage of the bottom third's
        pixels) and ``red_bottom`` (1.0 if any bottom-third pixel is red, else 0.0).
    """
    hsv = bgr_to_hsv(image)
    h, w = hsv[0].shape
    thirds = (3 * np.arange(w)) // w
    columns = np.bincount(thirds, minlength=3)
    bottom = (2 * h + 2) // 3  # ceil(2 h / 3)
    out: Dict[str, float] = {}
    for name in ("green", "red"):
        mask = class_mask(hsv, classes[name])
        per_third = np.bincount(thirds, weights=mask.sum(axis=0), minlength=3)
        for k, side in enumerate(("left", "center", "right")):
            out[f"{name}_{side}"] = _percent(float(per_third[k]), int(columns[k]) * h)
        low = int(mask[bottom:].sum())
        if name == "green":
            out["green_bottom"] = _percent(low, (h - bottom) * w)
        else:
            out["red_bottom"] = 1.0 if low > 0 else 0.0
    return out


def _nearest(size: int, grid: int) -> np.ndarray:
    """Image indices of the grid's cells: ``floor((i + 0.5) * size / grid)``, exactly (integers)."""
    return ((2 * np.arange(grid) + 1) * size) // (2 * grid)


# --- Calibration ------------------------------------------------------------------------------------------


class Calibration:
    """One robot's IR calibration (and, optionally, its camera's colour classes): ``calibration.json``.

    A live sensor's reading in the simulator's units is ``max((raw - offset) / gain, 0)``; a dead one reads
    the manifest's ``ir.nothing_near``.

    Attributes:
        gain: Per sensor, in ``ir.order``.
        offset: Per sensor, in the robot's raw units.
        dead: Per sensor, whether it is ignored.
        rms_residual: Per sensor, the fit's root-mean-square residual in raw units (informative).
        camera_classes: Colour classes replacing the manifest's, or None.
        path: The file it was read from, or None.
    """

    def __init__(
        self,
        gain: Sequence[float],
        offset: Sequence[float],
        dead: Sequence[bool],
        rms_residual: Optional[Sequence[float]] = None,
        camera_classes: Optional[Dict[str, List[ColourRange]]] = None,
        path: Optional[str] = None,
    ) -> None:
        """Builds a calibration from its per-sensor lists (8 entries each, in ``ir.order``).

        Raises:
            ValueError: A list without 8 entries, or a live sensor's gain that is 0 or not finite.
        """
        where = path or "calibration"
        self.gain = [float(g) for g in gain]
        self.offset = [float(o) for o in offset]
        self.dead = [bool(d) for d in dead]
        self.rms_residual = [0.0] * 8 if rms_residual is None else [float(x) for x in rms_residual]
        for name, values in (("gain", self.gain), ("offset", self.offset), ("dead", self.dead),
                             ("rms_residual", self.rms_residual)):
            if len(values) != 8:
                raise BundleError(where, f"ir.{name}", f"expected 8 entries, found {len(values)}")
        for i, (g, o, d) in enumerate(zip(self.gain, self.offset, self.dead)):
            if not d and not (math.isfinite(g) and g != 0.0 and math.isfinite(o)):
                raise BundleError(where, f"ir.gain[{i}]", f"a live sensor needs a finite non-zero gain and "
                                  f"a finite offset, found gain {g} offset {o} (mark it dead instead)")
        self.camera_classes = camera_classes
        self.path = path

    @classmethod
    def load(cls, path: Union[str, "os.PathLike[str]"]) -> "Calibration":
        """Reads ``calibration.json``.

        Args:
            path: The file.

        Returns:
            The calibration.

        Raises:
            BundleError: (a ValueError) the file is missing, not JSON, of another format or version, or a
                field is missing or malformed; the message names the file and the field.
        """
        path = os.fspath(path)
        r = _Reader(path)
        doc = _read_json(path)
        r.header(doc, CALIBRATION_FORMAT, CALIBRATION_VERSION)
        ir = r.get(doc, "ir", "")
        gain = r.numbers(r.get(ir, "gain", "ir"), "ir.gain", 8)
        offset = r.numbers(r.get(ir, "offset", "ir"), "ir.offset", 8)
        dead_items = r.array(r.get(ir, "dead", "ir"), "ir.dead", 8)
        dead = [r.boolean(v, f"ir.dead[{i}]") for i, v in enumerate(dead_items)]
        rms = r.numbers(ir["rms_residual"], "ir.rms_residual", 8) if "rms_residual" in ir else None
        classes = None
        camera = doc.get("camera")
        if camera is not None:
            classes = _colour_classes(r, r.get(camera, "classes", "camera"), "camera.classes")
        return cls(gain, offset, dead, rms, classes, path)

    def to_json(self) -> Dict[str, Any]:
        """The calibration as ``calibration.json``'s object."""
        doc: Dict[str, Any] = {
            "format": CALIBRATION_FORMAT,
            "format_version": CALIBRATION_VERSION,
            "ir": {"gain": self.gain, "offset": self.offset, "dead": self.dead, "rms_residual": self.rms_residual},
        }
        if self.camera_classes is not None:
            doc["camera"] = {"classes": classes_to_json(self.camera_classes)}
        return doc

    def save(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Writes ``calibration.json`` to ``path``."""
        with open(os.fspath(path), "w", encoding="utf-8") as f:
            json.dump(self.to_json(), f, indent=1)
            f.write("\n")


# --- The reward machine -----------------------------------------------------------------------------------

Env = Dict[str, float]
Expr = Callable[[Env, List[float]], float]

_BINARY: Dict[str, Callable[[float, float], float]] = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
    "/": lambda a, b: 0.0 if b == 0.0 else a / b,
    "<": lambda a, b: 1.0 if a < b else 0.0,
    "<=": lambda a, b: 1.0 if a <= b else 0.0,
    ">": lambda a, b: 1.0 if a > b else 0.0,
    ">=": lambda a, b: 1.0 if a >= b else 0.0,
    "==": lambda a, b: 1.0 if a == b else 0.0,
    "!=": lambda a, b: 1.0 if a != b else 0.0,
    "&&": lambda a, b: 1.0 if (a != 0.0 and b != 0.0) else 0.0,
    "||": lambda a, b: 1.0 if (a != 0.0 or b != 0.0) else 0.0,
}


def _fmin(a: float, b: float) -> float:
    """IEEE fmin (Rust's f64::min): a NaN operand gives the other."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a <= b else b


def _fmax(a: float, b: float) -> float:
    """IEEE fmax (Rust's f64::max): a NaN operand gives the other."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a >= b else b


_BINARY["min"] = _fmin
_BINARY["max"] = _fmax
_UNARY: Dict[str, Callable[[float], float]] = {
    "neg": lambda a: -a,
    "!": lambda a: 1.0 if a == 0.0 else 0.0,
    "abs": abs,
}
_TERNARY: Dict[str, Callable[[float, float, float], float]] = {
    "clamp": lambda x, lo, hi: _fmin(_fmax(x, lo), hi),
    "band": lambda x, lo, hi: 1.0 if (lo <= x and x <= hi) else 0.0,
    "if": lambda c, a, b: a if c != 0.0 else b,
}


def _compile(r: _Reader, tree: Any, field: str, names: Sequence[str], slots: int) -> Expr:
    """An expression tree as a function of (signals and counters, this step's slot values)."""
    if not isinstance(tree, dict) or len(tree) == 0:
        raise r.fail(field, f"expected an expression object, found {_kind(tree)}")
    if "num" in tree:
        value = tree["num"]
        if isinstance(value, bool):
            c = 1.0 if value else 0.0
        else:
            c = r.number(value, f"{field}.num")
        return lambda env, vals: c
    if "signal" in tree:
        name = r.string(tree["signal"], f"{field}.signal")
        if name not in names:
            raise r.fail(f"{field}.signal", f"unknown signal {name!r} (the runner computes: {', '.join(names)})")
        return lambda env, vals: env[name]
    if "slot" in tree:
        k = r.integer(tree["slot"], f"{field}.slot")
        if k >= slots:
            raise r.fail(f"{field}.slot", f"slot {k} is not available here ({slots} slot(s) before it)")
        return lambda env, vals: vals[k]
    if "op" in tree:
        op = r.string(tree["op"], f"{field}.op")
        args = r.array(r.get(tree, "args", field), f"{field}.args")
        arity = 2 if op in _BINARY else 1 if op in _UNARY else 3 if op in _TERNARY else None
        if arity is None:
            known = ", ".join(list(_BINARY) + list(_UNARY) + list(_TERNARY))
            raise r.fail(f"{field}.op", f"unknown operation {op!r} (known: {known})")
        if len(args) != arity:
            raise r.fail(f"{field}.args", f"{op!r} takes {arity} operand(s), found {len(args)}")
        a = [_compile(r, x, f"{field}.args[{i}]", names, slots) for i, x in enumerate(args)]
        if arity == 1:
            f1, x0 = _UNARY[op], a[0]
            return lambda env, vals: f1(x0(env, vals))
        if arity == 2:
            f2, x0, x1 = _BINARY[op], a[0], a[1]
            return lambda env, vals: f2(x0(env, vals), x1(env, vals))
        f3, x0, x1, x2 = _TERNARY[op], a[0], a[1], a[2]
        return lambda env, vals: f3(x0(env, vals), x1(env, vals), x2(env, vals))
    raise r.fail(field, f"expected one of num, signal, slot, op; found keys {sorted(tree)}")


class _Machine:
    """The phase tracker: reward-fsm's BoundMachine::step without terms and terminals."""

    def __init__(self, r: _Reader, doc: Any) -> None:
        f = "machine"
        if not isinstance(doc, dict):
            raise r.fail(f, f"expected null or an object, found {_kind(doc)}")
        self.name = r.string(doc.get("name", "machine"), f"{f}.name")
        self.phases = [r.string(p, f"{f}.phases[{i}]") for i, p in enumerate(r.array(r.get(doc, "phases", f), f"{f}.phases"))]
        if not self.phases:
            raise r.fail(f"{f}.phases", "expected at least one phase")
        n = len(self.phases)
        self.initial = r.integer(r.get(doc, "initial", f), f"{f}.initial")
        if self.initial >= n:
            raise r.fail(f"{f}.initial", f"phase {self.initial} does not exist ({n} phases)")
        for i, s in enumerate(r.array(r.get(doc, "signals", f), f"{f}.signals")):
            s = r.string(s, f"{f}.signals[{i}]")
            if s not in SIGNALS:
                raise r.fail(f"{f}.signals[{i}]", f"the runner does not compute signal {s!r} (it computes: "
                             f"{', '.join(SIGNALS)})")
        names = list(SIGNALS) + list(COUNTERS)
        self.slot_kinds: List[str] = []
        self.slot_alpha: List[float] = []
        self.slot_args: List[Expr] = []
        for k, slot in enumerate(r.array(doc.get("slots", []), f"{f}.slots")):
            where = f"{f}.slots[{k}]"
            kind = r.string(r.get(slot, "kind", where), f"{where}.kind")
            if kind not in ("prev", "delta", "ema"):
                raise r.fail(f"{where}.kind", f"unknown slot kind {kind!r} (known: prev, delta, ema)")
            alpha = r.number(r.get(slot, "alpha", where), f"{where}.alpha") if kind == "ema" else 0.0
            self.slot_kinds.append(kind)
            self.slot_alpha.append(alpha)
            self.slot_args.append(_compile(r, r.get(slot, "arg", where), f"{where}.arg", names, k))
        slots = len(self.slot_kinds)
        self.rule_names: List[str] = []
        self.rule_to: List[int] = []
        self.rule_dwell: List[int] = []
        self.rule_guard: List[Expr] = []
        for k, rule in enumerate(r.array(r.get(doc, "rules", f), f"{f}.rules")):
            where = f"{f}.rules[{k}]"
            to = r.integer(r.get(rule, "to", where), f"{where}.to")
            if to >= n:
                raise r.fail(f"{where}.to", f"phase {to} does not exist ({n} phases)")
            self.rule_names.append(r.string(rule.get("name", f"rule {k}"), f"{where}.name"))
            self.rule_to.append(to)
            self.rule_dwell.append(r.integer(r.get(rule, "dwell", where), f"{where}.dwell"))
            self.rule_guard.append(_compile(r, r.get(rule, "tree", where), f"{where}.tree", names, slots))
        phase_rules = r.array(r.get(doc, "phase_rules", f), f"{f}.phase_rules", n)
        self.phase_rules: List[List[int]] = []
        for p, rules in enumerate(phase_rules):
            where = f"{f}.phase_rules[{p}]"
            listed = [r.integer(x, f"{where}[{i}]") for i, x in enumerate(r.array(rules, where))]
            for i, x in enumerate(listed):
                if x >= len(self.rule_to):
                    raise r.fail(f"{where}[{i}]", f"rule {x} does not exist ({len(self.rule_to)} rules)")
            self.phase_rules.append(listed)
        self.reset()

    def reset(self) -> None:
        self.phase = self.initial
        self.counts = [0] * len(self.rule_to)
        self.episode_step = 0
        self.steps_in_phase = 0
        self.primed = False
        self.slot_values = [0.0] * len(self.slot_kinds)
        self.slot_prev = [0.0] * len(self.slot_kinds)
        self.slot_ema = [0.0] * len(self.slot_kinds)

    def prime(self, env: Env) -> None:
        """The episode's start: slots primed from the first readings' signals."""
        env["episode_step"] = 0.0
        env["steps_in_phase"] = 0.0
        vals = self.slot_values
        for i, kind in enumerate(self.slot_kinds):
            e = self.slot_args[i](env, vals)
            self.slot_prev[i] = e
            self.slot_ema[i] = e
            vals[i] = 0.0 if kind == "delta" else e
        self.primed = True

    def step(self, env: Env) -> Optional[int]:
        """One step after an action's readings; returns the rule that fired, if any."""
        env["episode_step"] = float(self.episode_step + 1)
        env["steps_in_phase"] = float(self.steps_in_phase + 1)
        vals = self.slot_values
        for i, kind in enumerate(self.slot_kinds):
            e = self.slot_args[i](env, vals)
            if kind == "prev":
                vals[i] = self.slot_prev[i]
            elif kind == "delta":
                vals[i] = e - self.slot_prev[i]
            else:
                m = self.slot_ema[i]
                vals[i] = m + self.slot_alpha[i] * (e - m)
                self.slot_ema[i] = vals[i]
            self.slot_prev[i] = e
        fired = None
        counts = self.counts
        for rule in self.phase_rules[self.phase]:
            counts[rule] = counts[rule] + 1 if self.rule_guard[rule](env, vals) != 0.0 else 0
            if counts[rule] >= self.rule_dwell[rule]:
                fired = rule
                break
        self.episode_step += 1
        self.steps_in_phase += 1
        if fired is not None:
            for k in range(len(counts)):
                counts[k] = 0
            self.phase = self.rule_to[fired]
            self.steps_in_phase = 0
        return fired


# --- The policy -------------------------------------------------------------------------------------------


class Policy:
    """An exported policy: the observation it was trained on, its network and its greedy action.

    Build it with ``Policy.load``. ``act`` is one step; ``run`` drives a robot. The episode state (the
    previous action, the machine's phase, its slots and counters) restarts with ``reset``; the sensors'
    history (each IR sensor's last usable reading and whether it has changed from 0 yet, the last image's
    colour features) describes the robot and survives ``reset`` unless asked.

    Attributes:
        directory: The bundle's directory.
        manifest: ``manifest.json`` as parsed.
        actions: Per action index, ``(name, left, right, millis)`` as the manifest lists it.
        ir_order: The IR sensors' names, in the order ``read_irs`` gives them.
        nothing_near: Per sensor, its reading with nothing near (simulator units).
        camera_size: ``(width, height)`` of the grid the colour features are computed on.
        classes: The colour classes in use (the calibration's when it has some).
        calibration: The Calibration in use, or None.
        phases: The machine's phase names (empty without a machine).
        last_action: The index of the action the last ``act`` chose (None before one).
        last_observation: The float32 observation of the last ``act`` (None before one).
        last_q_values: Its Q-values, float64 (None before one).
        last_signals: The signals of the last ``act``, by name (None before one).
        step: The actions chosen so far this episode.
    """

    def __init__(self, directory: str, manifest: Dict[str, Any], parsed: "_Parsed",
                 calibration: Optional[Calibration]) -> None:
        """Use ``Policy.load``; this takes an already validated manifest."""
        self.directory = directory
        self.manifest = manifest
        self._layers = parsed.layers
        obs = manifest["observation"]
        self._parts = [(p["kind"], p.get("normalise")) for p in obs["parts"]]
        self._phase_one_hot = bool(obs["phase_one_hot"])
        self.actions = [(a["name"], float(a["left"]), float(a["right"]), float(a["millis"])) for a in manifest["actions"]]
        self._commands = [(int(round(a[1])), int(round(a[2])), int(round(a[3]))) for a in self.actions]
        ir = manifest["ir"]
        self.ir_order = list(ir["order"])
        self._ir_signals = [IR_SIGNALS[name] for name in self.ir_order]
        self.nothing_near = [float(x) for x in ir["nothing_near"]]
        camera = manifest["camera"]
        self.camera_size = (int(camera["width"]), int(camera["height"]))
        self.calibration = calibration
        if calibration is not None and calibration.camera_classes is not None:
            self.classes = calibration.camera_classes
        else:
            self.classes = parsed.classes
        self._machine: Optional[_Machine] = parsed.machine
        self.phases = list(self._machine.phases) if self._machine is not None else []
        self._resize: Dict[Tuple[int, int], Tuple[np.ndarray, np.ndarray]] = {}
        self._last_raw: List[Optional[float]] = [None] * 8
        self._live = [False] * 8
        self._no_colour = {k: 0.0 for k in ("green_left", "green_center", "green_right", "red_left", "red_center",
                                            "red_right", "red_bottom", "green_bottom")}
        self.reset(sensors=True)

    @classmethod
    def load(cls, directory: Union[str, "os.PathLike[str]"],
             calibration: Union[None, bool, str, "os.PathLike[str]", Calibration] = None) -> "Policy":
        """Reads a bundle.

        Args:
            directory: The bundle's directory (``manifest.json``, and the network's ``.npz`` file).
            calibration: ``None``: ``directory/calibration.json`` when it exists, else none; a path: that
                file; a ``Calibration``; ``False``: none even when the bundle has one.

        Returns:
            The policy, at an episode's start.

        Raises:
            BundleError: (a ValueError) a file is missing or not valid, a field is missing or malformed,
                the format or its version is not this runner's, the weights' shapes disagree with the
                manifest; the message names the file and the field.
        """
        directory = os.fspath(directory)
        path = os.path.join(directory, "manifest.json")
        r = _Reader(path)
        manifest = _read_json(path)
        r.header(manifest, FORMAT, FORMAT_VERSION)
        parsed = _validate(r, manifest, directory)
        if calibration is None:
            default = os.path.join(directory, "calibration.json")
            calibration = Calibration.load(default) if os.path.exists(default) else None
        elif calibration is False:
            calibration = None
        elif calibration is True:
            raise TypeError("calibration must be None, False, a path or a Calibration, not True")
        elif not isinstance(calibration, Calibration):
            calibration = Calibration.load(calibration)
        return cls(directory, manifest, parsed, calibration)

    # Episode state.
    def reset(self, sensors: bool = False) -> None:
        """Starts an episode: no previous action, the machine's initial phase, its slots primed by the next
        ``act``.

        Args:
            sensors: Also forget the sensors' history (the IR sensors' last usable readings and which
                have changed from 0, the last image's colour features), as for another robot or a new
                connection.
        """
        self.last_action: Optional[int] = None
        self.last_observation: Optional[np.ndarray] = None
        self.last_q_values: Optional[np.ndarray] = None
        self.last_signals: Optional[Dict[str, float]] = None
        self.step = 0
        self._wheels = (0.0, 0.0)
        if self._machine is not None:
            self._machine.reset()
        if sensors:
            self._last_raw = [None] * 8
            self._live = [False] * 8
            self._colour = dict(self._no_colour)

    @property
    def phase(self) -> Optional[int]:
        """The machine's current phase index (None without a machine)."""
        return self._machine.phase if self._machine is not None else None

    @property
    def phase_name(self) -> Optional[str]:
        """The machine's current phase name (None without a machine)."""
        return self._machine.phases[self._machine.phase] if self._machine is not None else None

    @property
    def machine_state(self) -> Optional[Dict[str, Any]]:
        """The phase tracker's state, for inspection (None without a machine).

        Returns:
            ``phase`` (index), ``phase_name``, ``counts`` (per rule, its guard's consecutive steps),
            ``episode_step`` and ``steps_in_phase`` (steps counted so far), ``slots`` (each slot's value
            at the last step).
        """
        m = self._machine
        if m is None:
            return None
        return {"phase": m.phase, "phase_name": m.phases[m.phase], "counts": list(m.counts),
                "episode_step": m.episode_step, "steps_in_phase": m.steps_in_phase, "slots": list(m.slot_values)}

    @property
    def action_names(self) -> List[str]:
        """The actions' names, in index order."""
        return [a[0] for a in self.actions]

    # Sensing.
    def ir_values(self, irs: Optional[Sequence[Optional[float]]]) -> List[float]:
        """Turns one ``read_irs()`` result into the simulator's units, updating the sensors' history.

        Per BUNDLE.md: a None or non-finite reading (or ``irs`` None) is the sensor's last usable reading,
        ``nothing_near`` before one; a sensor that has read only 0 so far reads ``nothing_near``; with a
        calibration, ``max((raw - offset) / gain, 0)`` and ``nothing_near`` for a dead sensor; without
        one, ``max(raw, 0)``. ``act`` calls this; a call of your own updates the history too.

        Args:
            irs: 8 readings in ``ir_order``, or None.

        Returns:
            The 8 values, in ``ir_order``.

        Raises:
            ValueError: ``irs`` does not hold 8 entries.
        """
        if irs is None:
            irs = [None] * 8
        else:
            irs = list(irs)
            if len(irs) != 8:
                raise ValueError(f"read_irs() gave {len(irs)} readings; the bundle's ir.order has 8 "
                                 f"({', '.join(self.ir_order)})")
        cal = self.calibration
        out = []
        for i, x in enumerate(irs):
            if x is not None:
                try:
                    f = float(x)
                except (TypeError, ValueError):
                    f = math.nan
                if math.isfinite(f) and (self._live[i] or f != 0.0):
                    self._live[i] = True
                    self._last_raw[i] = f
            raw = self._last_raw[i]
            if raw is None or (cal is not None and cal.dead[i]):
                out.append(self.nothing_near[i])
            elif cal is not None:
                out.append(max((raw - cal.offset[i]) / cal.gain[i], 0.0))
            else:
                out.append(max(raw, 0.0))
        return out

    def camera_features(self, image: Optional[np.ndarray]) -> Dict[str, float]:
        """The camera signals of one ``read_image_front()`` image.

        An image whose size differs from ``camera_size`` is sampled at the nearest pixel (BUNDLE.md).

        Args:
            image: BGR ``uint8``, shape ``(H, W, 3)``.

        Returns:
            As ``colour_features``: the six thirds' percentages, ``green_bottom`` and ``red_bottom``.

        Raises:
            ValueError: ``image`` is not of shape ``(H, W, 3)``.
        """
        img = np.asarray(image)
        if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] == 0 or img.shape[1] == 0:
            raise ValueError(f"read_image_front() gave an array of shape {img.shape}; expected (H, W, 3), BGR")
        width, height = self.camera_size
        size = (img.shape[0], img.shape[1])
        if size != (height, width):
            if size not in self._resize:
                self._resize[size] = (_nearest(size[0], height), _nearest(size[1], width))
            rows, cols = self._resize[size]
            img = img.take(rows, axis=0).take(cols, axis=1)
        return colour_features(img, self.classes)

    def q_values(self, observation: Sequence[float]) -> np.ndarray:
        """The network's output for an observation, in double precision from the float32 weights.

        Args:
            observation: The observation (``observation.length`` values).

        Returns:
            One Q-value per action, float64.

        Raises:
            ValueError: The observation's length is not the network's input.
        """
        x = np.asarray(observation, dtype=np.float32).astype(np.float64)
        if x.shape != (self._layers[0][0].shape[1],):
            raise ValueError(f"an observation of shape {x.shape}; the network takes ({self._layers[0][0].shape[1]},)")
        for weight, bias, relu in self._layers:
            x = weight @ x + bias
            if relu:
                x = np.maximum(x, 0.0)
        return x

    def observation(self, ir: Sequence[float], colour: Dict[str, float]) -> np.ndarray:
        """The observation from sensed values and the current episode state (no state changes).

        Args:
            ir: The 8 IR values in the simulator's units (``ir_values``' result), in ``ir_order``.
            colour: The camera signals (``camera_features``' result).

        Returns:
            float32, ``observation.length`` values: the parts in order, then the phase's one-hot when
            the policy observes it.
        """
        values: List[float] = []
        for kind, norm in self._parts:
            if kind == "ir":
                raw = list(ir)
            elif kind == "wheels":
                raw = list(self._wheels)
            elif kind == "green_thirds":
                raw = [colour["green_left"], colour["green_center"], colour["green_right"]]
            elif kind == "red_thirds":
                raw = [colour["red_left"], colour["red_center"], colour["red_right"]]
            else:
                values.append(colour["red_bottom"])
                continue
            scale = norm["scale"]
            if norm["kind"] == "log1p":
                values.extend(math.log1p(v) * scale for v in raw)
            else:
                values.extend(v * scale for v in raw)
        if self._phase_one_hot and self._machine is not None:
            one_hot = [0.0] * len(self._machine.phases)
            one_hot[self._machine.phase] = 1.0
            values.extend(one_hot)
        return np.array(values, dtype=np.float32)

    # Acting.
    def act(self, irs: Optional[Sequence[Optional[float]]], image: Optional[np.ndarray]) -> Tuple[int, int, int]:
        """One step: the greedy action for the robot's current readings.

        The readings are those after the previous action (or the episode's first). The machine's phase
        is updated from them first (at the episode's first ``act`` its slots are primed instead), then the
        observation is formed and the network evaluated; the chosen action becomes the previous action
        of the next step.

        Args:
            irs: ``read_irs()``'s result: 8 readings in ``ir_order``; None entries (or None) allowed.
            image: ``read_image_front()``'s result, BGR ``uint8`` ``(H, W, 3)``; None keeps the last
                image's colour features (all 0 before one).

        Returns:
            ``(left, right, millis)`` for ``move_blocking``, rounded to whole numbers (the course's robot
            sends them as integers); the action's index is ``last_action``.

        Raises:
            ValueError: ``irs`` without 8 entries, or an image not of shape ``(H, W, 3)``.
        """
        ir = self.ir_values(irs)
        if image is not None:
            self._colour = self.camera_features(image)
        colour = self._colour
        env = dict(colour)
        for name, v in zip(self._ir_signals, ir):
            env[name] = v
        env["wheel_left"], env["wheel_right"] = self._wheels
        env["action"] = -1.0 if self.last_action is None else float(self.last_action)
        env["step"] = float(self.step)
        if self._machine is not None:
            if self._machine.primed:
                self._machine.step(env)
            else:
                self._machine.prime(env)
        self.last_signals = env
        obs = self.observation(ir, colour)
        q = self.q_values(obs)
        a = int(np.argmax(q))
        self.last_observation = obs
        self.last_q_values = q
        self.last_action = a
        self._wheels = (self.actions[a][1], self.actions[a][2])
        self.step += 1
        return self._commands[a]

    def run(self, robobo: Any, steps: int, reset: bool = True) -> List[int]:
        """Drives a robot: ``steps`` times read the IR and the camera, act, ``move_blocking``.

        Works with any object that has the course's ``IRobobo`` methods ``read_irs()``,
        ``read_image_front()`` and ``move_blocking(left, right, millis)``: the course's ``HardwareRobobo``
        or ``SimulationRobobo``, or ``robobo_lab.SimulationRobobo``. Starting a simulation
        (``play_simulation``) is the caller's part.

        Args:
            robobo: The robot.
            steps: How many actions to take.
            reset: Start a new episode first (``reset()``).

        Returns:
            The index of each action taken, in order.
        """
        if reset:
            self.reset()
        taken = []
        for _ in range(steps):
            left, right, millis = self.act(robobo.read_irs(), robobo.read_image_front())
            robobo.move_blocking(left, right, millis)
            taken.append(self.last_action)
        return taken


class _Parsed:
    """What validating a manifest yields besides the JSON: the weights, the colour classes, the machine."""

    def __init__(self, layers: List[Tuple[np.ndarray, np.ndarray, bool]], classes: Dict[str, List[ColourRange]],
                 machine: Optional[_Machine]) -> None:
        self.layers = layers
        self.classes = classes
        self.machine = machine


def _validate(r: _Reader, m: Dict[str, Any], directory: str) -> _Parsed:
    """Checks the manifest and loads the weights, the colour classes and the machine."""
    # Actions.
    actions = r.array(r.get(m, "actions", ""), "actions")
    if not actions:
        raise r.fail("actions", "expected at least one action")
    for i, a in enumerate(actions):
        r.string(r.get(a, "name", f"actions[{i}]"), f"actions[{i}].name")
        for key in ("left", "right", "millis"):
            r.number(r.get(a, key, f"actions[{i}]"), f"actions[{i}].{key}")

    # IR.
    ir = r.get(m, "ir", "")
    order = [r.string(x, f"ir.order[{i}]") for i, x in enumerate(r.array(r.get(ir, "order", "ir"), "ir.order", 8))]
    if sorted(order) != sorted(IR_SIGNALS):
        raise r.fail("ir.order", f"expected the 8 sensors {', '.join(IR_SIGNALS)} in some order, found {order}")
    r.numbers(r.get(ir, "nothing_near", "ir"), "ir.nothing_near", 8)
    wall = r.get(ir, "wall", "ir")
    distances = r.numbers(r.get(wall, "distances_m", "ir.wall"), "ir.wall.distances_m")
    for side in ("front", "back"):
        rows = r.array(r.get(wall, side, "ir.wall"), f"ir.wall.{side}", len(distances))
        for k, row in enumerate(rows):
            r.numbers(row, f"ir.wall.{side}[{k}]", 8)

    # Camera.
    camera = r.get(m, "camera", "")
    r.integer(r.get(camera, "width", "camera"), "camera.width", 1)
    r.integer(r.get(camera, "height", "camera"), "camera.height", 1)
    classes = _colour_classes(r, r.get(camera, "classes", "camera"), "camera.classes")

    # Machine.
    machine = r.get(m, "machine", "")
    tracker = None if machine is None else _Machine(r, machine)

    # Observation.
    obs = r.get(m, "observation", "")
    parts = r.array(r.get(obs, "parts", "observation"), "observation.parts")
    length = 0
    for i, part in enumerate(parts):
        where = f"observation.parts[{i}]"
        kind = r.string(r.get(part, "kind", where), f"{where}.kind")
        if kind not in PART_SIZES:
            raise r.fail(f"{where}.kind", f"unknown kind {kind!r} (known: {', '.join(PART_SIZES)})")
        length += PART_SIZES[kind]
        if kind != "red_bottom":
            norm = r.get(part, "normalise", where)
            nkind = r.string(r.get(norm, "kind", f"{where}.normalise"), f"{where}.normalise.kind")
            if nkind not in ("linear", "log1p"):
                raise r.fail(f"{where}.normalise.kind", f"unknown normalisation {nkind!r} (known: linear, log1p)")
            r.number(r.get(norm, "scale", f"{where}.normalise"), f"{where}.normalise.scale")
    if r.boolean(r.get(obs, "phase_one_hot", "observation"), "observation.phase_one_hot"):
        if tracker is None:
            raise r.fail("observation.phase_one_hot", "true, but the manifest has no machine")
        length += len(tracker.phases)
    declared = r.integer(r.get(obs, "length", "observation"), "observation.length", 1)
    if declared != length:
        raise r.fail("observation.length", f"{declared}, but the parts (and phase one-hot) make {length}")

    # Network.
    net = r.get(m, "network", "")
    file = r.string(r.get(net, "file", "network"), "network.file")
    n_in = r.integer(r.get(net, "input", "network"), "network.input", 1)
    n_out = r.integer(r.get(net, "outputs", "network"), "network.outputs", 1)
    if n_in != length:
        raise r.fail("network.input", f"{n_in}, but observation.length is {length}")
    if n_out != len(actions):
        raise r.fail("network.outputs", f"{n_out}, but the manifest lists {len(actions)} actions")
    specs = r.array(r.get(net, "layers", "network"), "network.layers")
    if not specs:
        raise r.fail("network.layers", "expected at least one layer")
    npz_path = os.path.join(directory, file)
    try:
        with np.load(npz_path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except FileNotFoundError:
        raise r.fail("network.file", f"{npz_path} does not exist") from None
    except (ValueError, OSError) as e:
        raise BundleError(npz_path, "", f"not a readable .npz file ({e})") from None
    layers = []
    width = n_in
    for k, spec in enumerate(specs):
        where = f"network.layers[{k}]"
        names = {}
        for key in ("weight", "bias"):
            names[key] = r.string(r.get(spec, key, where), f"{where}.{key}")
            if names[key] not in arrays:
                raise r.fail(f"{where}.{key}", f"{npz_path} has no array {names[key]!r} (it has: {', '.join(sorted(arrays))})")
        activation = r.string(r.get(spec, "activation", where), f"{where}.activation")
        if activation not in ACTIVATIONS:
            raise r.fail(f"{where}.activation", f"unknown activation {activation!r} (known: {', '.join(ACTIVATIONS)})")
        if k == len(specs) - 1 and activation != "linear":
            raise r.fail(f"{where}.activation", f"the last layer gives the Q-values and must be linear, found {activation!r}")
        weight, bias = arrays[names["weight"]], arrays[names["bias"]]
        for key, array in (("weight", weight), ("bias", bias)):
            if not np.issubdtype(array.dtype, np.floating):
                raise r.fail(f"{where}.{key}", f"{npz_path}[{names[key]!r}] has dtype {array.dtype}; expected float32")
        if weight.ndim != 2 or weight.shape[1] != width:
            raise r.fail(f"{where}.weight", f"{npz_path}[{names['weight']!r}] has shape {weight.shape}; expected "
                         f"(out, {width}) (PyTorch's layout: out, in)")
        if bias.shape != (weight.shape[0],):
            raise r.fail(f"{where}.bias", f"{npz_path}[{names['bias']!r}] has shape {bias.shape}; expected ({weight.shape[0]},)")
        width = weight.shape[0]
        layers.append((weight.astype(np.float64), bias.astype(np.float64), activation == "relu"))
    if width != n_out:
        raise r.fail(f"network.layers[{len(specs) - 1}].weight", f"the last layer gives {width} values; network.outputs is {n_out}")
    return _Parsed(layers, classes, tracker)
