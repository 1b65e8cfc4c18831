"""The policy bundle's pure-Python side (crates/robobo-export/python): robobo_policy's observation (IR
handling, camera colour classes, nearest-pixel resizing), its network, its machine phase tracking and its
errors, on a bundle written here with numpy (no exporter needed); then calibrate_robobo end to end on
robobo_lab.SimulationRobobo behind a distorting robot.

``python test_policy_runner.py OUT_DIR [--machine]`` writes the fixture bundle to OUT_DIR (for
.ci/policy-py38.sh)."""

import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent.parent
RUNNER = REPO / "crates/robobo-export/python"
sys.path.insert(0, str(RUNNER))

import calibrate_robobo  # noqa: E402
import robobo_policy  # noqa: E402
from robobo_policy import BundleError, Calibration, Policy  # noqa: E402

f32 = np.float32

# --- The fixture bundle ----------------------------------------------------------------------------------

ORDER = ["BackL", "BackR", "FrontL", "FrontR", "FrontC", "FrontRR", "BackC", "FrontLL"]
# SimulationRobobo's readings in the empty 3 m arena (explore without walls or obstacles) with nothing near,
# and with a flat wall at each distance (rounded to 0.01); test_calibration_* recomputes them exactly.
NOTHING_NEAR = [5.52, 5.52, 57.22, 57.22, 5.77, 5.46, 61.27, 5.46]
DISTANCES = [0.02, 0.04, 0.07, 0.1, 0.15, 0.25]
WALL_FRONT = [
    [5.52, 5.52, 1106.75, 1083.02, 2337.8, 385.82, 61.27, 406.44],
    [5.52, 5.52, 409.47, 400.69, 655.23, 178.41, 61.27, 187.95],
    [5.52, 5.52, 169.08, 165.45, 237.55, 83.83, 61.27, 88.31],
    [5.52, 5.52, 103.7, 102.17, 124.84, 49.37, 61.27, 52.01],
    [5.52, 5.52, 74.29, 73.78, 60.19, 26.42, 61.27, 27.73],
    [5.52, 5.52, 62.3, 62.2, 24.06, 10.65, 61.27, 12.21],
]
WALL_BACK = [
    [652.85, 672.97, 57.22, 57.22, 5.77, 5.46, 2264.72, 5.46],
    [284.83, 293.61, 57.22, 57.22, 5.77, 5.46, 634.75, 5.46],
    [129.08, 133.06, 57.22, 57.22, 5.77, 5.46, 230.13, 5.46],
    [74.71, 77.01, 57.22, 57.22, 5.77, 5.46, 126.7, 5.46],
    [38.96, 40.17, 57.22, 57.22, 5.77, 5.46, 83.55, 5.46],
    [17.99, 18.38, 57.22, 57.22, 5.77, 5.46, 67.33, 5.46],
]
ACTIONS = [
    {"name": "forward", "left": 50.0, "right": 50.0, "millis": 300.0},
    {"name": "turn_left", "left": -30.0, "right": 30.0, "millis": 300.0},
    {"name": "turn_right", "left": 30.0, "right": -30.0, "millis": 300.0},
    {"name": "backwards", "left": -40.0, "right": -40.0, "millis": 300.0},
    {"name": "forward_left", "left": 45.0, "right": 60.0, "millis": 300.0},
]
CLASSES = {
    "green": [{"h": [35, 85], "s": [80, 255], "v": [20, 255]}],
    "red": [{"h": [0, 10], "s": [100, 255], "v": [20, 255]}, {"h": [170, 180], "s": [100, 255], "v": [20, 255]}],
}
PARTS = [
    {"kind": "ir", "normalise": {"kind": "log1p", "scale": 0.15}},
    {"kind": "wheels", "normalise": {"kind": "linear", "scale": 0.01}},
    {"kind": "green_thirds", "normalise": {"kind": "log1p", "scale": 0.25}},
    {"kind": "red_bottom"},
    {"kind": "red_thirds", "normalise": {"kind": "linear", "scale": 0.01}},
]

# A three-phase machine: "seen" (search -> approach) when the previous step's green_center exceeded 20,
# "closing" (approach -> close) when FrontC's reading rose by more than 10 in a step, and the fallback
# "lost" (approach, close -> search, checked first) when green_center is below 5; dwell 2 each. Slots:
# prev(green_center), delta(ir_front_c) and ema(alpha 0.5) of that delta (an earlier slot).
MACHINE = {
    "name": "fixture", "phases": ["search", "approach", "close"], "initial": 0,
    "signals": ["green_center", "ir_front_c"],
    "rules": [
        {"name": "lost", "to": 0, "dwell": 2, "guard": "green_center < 5",
         "tree": {"op": "<", "args": [{"signal": "green_center"}, {"num": 5}]}},
        {"name": "seen", "to": 1, "dwell": 2, "guard": "prev(green_center) > 20",
         "tree": {"op": ">", "args": [{"slot": 0}, {"num": 20}]}},
        {"name": "closing", "to": 2, "dwell": 2, "guard": "delta(ir_front_c) > 10",
         "tree": {"op": ">", "args": [{"slot": 1}, {"num": 10}]}},
    ],
    "phase_rules": [[1], [0, 2], [0]],
    "slots": [
        {"kind": "prev", "arg": {"signal": "green_center"}},
        {"kind": "delta", "arg": {"signal": "ir_front_c"}},
        {"kind": "ema", "alpha": 0.5, "arg": {"slot": 1}},
    ],
}


def network(phases=0):
    """A hand-written wall avoider (every weight exact in float32). Inputs: 0-7 IR (BackL, BackR, FrontL,
    FrontR, FrontC, FrontRR, BackC, FrontLL), 8-9 wheels, 10-12 green thirds, 13 red_bottom, 14-16 red
    thirds, then the phase one-hot. BackC (6) has no weight. Hidden units:
    h0 = relu(FrontC - 0.5625) a wall ahead (FrontC above 40.5, about 18 cm); h1 = relu(FrontLL - 0.4375),
    h2 = relu(FrontRR - 0.4375) something front-left / front-right; h3 = relu(FrontL + FrontR - 1.4375) the
    pitched pair near (about 8 cm); h4 = relu(wheel_left - wheel_right) turning right before; h5 =
    relu(FrontC - 0.875) very near (about 4.5 cm); h6 = green centre; h7 = red centre + red_bottom; h8 =
    the second phase.
    Q: forward 1 - 6 h0 - 4 h1 - 4 h2 - 4 h3 - 8 h5 + 2 h6 + 0.25 h8; turn_left 0.5 + 5 h0 - 3 h1 + 6 h2 +
    2 h3; turn_right 0.4375 + 5 h0 + 6 h1 - 3 h2 + 2 h3 + 0.5 h4; backwards 0.25 + 40 h5; forward_left
    0.875 - 6 h0 - 4 h1 - 4 h2 - 4 h3 - 8 h5 + h7."""
    n_in = 17 + phases
    w0 = np.zeros((9, n_in))
    b0 = np.zeros(9)
    w0[0, 4], b0[0] = 1, -0.5625
    w0[1, 7], b0[1] = 1, -0.4375
    w0[2, 5], b0[2] = 1, -0.4375
    w0[3, 2], w0[3, 3], b0[3] = 1, 1, -1.4375
    w0[4, 8], w0[4, 9] = 1, -1
    w0[5, 4], b0[5] = 1, -0.875
    w0[6, 11] = 1
    w0[7, 15], w0[7, 13] = 1, 1
    if phases:
        w0[8, 17 + 1] = 1
    w1 = np.array([
        [-6, -4, -4, -4, 0, -8, 2, 0, 0.25],
        [5, -3, 6, 2, 0, 0, 0, 0, 0],
        [5, 6, -3, 2, 0.5, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 40, 0, 0, 0],
        [-6, -4, -4, -4, 0, -8, 0, 1, 0],
    ])
    b1 = np.array([1, 0.5, 0.4375, 0.25, 0.875])
    return {"layer0.weight": w0, "layer0.bias": b0, "layer1.weight": w1, "layer1.bias": b1}


def write_bundle(directory, machine=False, camera=(64, 48), nothing_near=NOTHING_NEAR, front=WALL_FRONT, back=WALL_BACK):
    """The fixture bundle in ``directory``: manifest.json, policy.npz (float32) and the two scripts."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    phases = len(MACHINE["phases"]) if machine else 0
    weights = network(phases)
    np.savez(directory / "policy.npz", **{k: v.astype(np.float32) for k, v in weights.items()})
    manifest = {
        "format": "robobo-lab-policy", "format_version": 1, "robobo_lab_version": "0.1.0", "code": "unknown",
        "run": {"id": "fixture", "task": "explore", "reward": "hand-written", "seed": 0, "episodes": 0,
                "phase_observation": machine, "final_metric": 0.0, "metric": "none"},
        "network": {"file": "policy.npz", "input": 17 + phases, "outputs": len(ACTIONS),
                    "layers": [{"weight": "layer0.weight", "bias": "layer0.bias", "activation": "relu"},
                               {"weight": "layer1.weight", "bias": "layer1.bias", "activation": "linear"}]},
        "observation": {"length": 17 + phases, "parts": PARTS, "phase_one_hot": machine},
        "camera": {"width": camera[0], "height": camera[1], "classes": CLASSES},
        "actions": ACTIONS,
        "ir": {"order": ORDER, "model": "sum over 16 rays of 0.1288 * d^-1.7887", "nothing_near": list(nothing_near),
               "wall": {"distances_m": DISTANCES, "front": [list(r) for r in front], "back": [list(r) for r in back]}},
        "machine": MACHINE if machine else None,
    }
    (directory / "manifest.json").write_text(json.dumps(manifest, indent=1))
    for name in ("robobo_policy.py", "calibrate_robobo.py"):
        shutil.copy(RUNNER / name, directory / name)
    return directory


@pytest.fixture
def bundle(tmp_path):
    return write_bundle(tmp_path / "bundle")


@pytest.fixture
def machine_bundle(tmp_path):
    return write_bundle(tmp_path / "machine_bundle", machine=True)


def edit_manifest(directory, edit):
    path = Path(directory) / "manifest.json"
    manifest = json.loads(path.read_text())
    edit(manifest)
    path.write_text(json.dumps(manifest))


def bgr(rgb):
    return [rgb[2], rgb[1], rgb[0]]


def image(fill=(0, 0, 0), size=(48, 64)):
    """A BGR image of ``size`` (rows, columns) filled with RGB ``fill``."""
    img = np.zeros(size + (3,), dtype=np.uint8)
    img[:, :] = bgr(fill)
    return img


FLOOR, FOOD, BLOCK = (185, 185, 180), (30, 200, 40), (210, 40, 30)
IRS = [6.0, 6.0, 57.0, 57.0, 6.0, 5.5, 61.0, 5.5]


# --- The observation ---------------------------------------------------------------------------------------

def test_ir_none_zero_before_first_change_and_the_observation(bundle):
    policy = Policy.load(bundle)
    assert policy.calibration is None and policy.phase is None
    # Floor everywhere, a green patch of 12 rows x 11 columns at the top left (the left third is the 22
    # columns c with floor(3 c / 64) = 0), 3 red pixels on row 40 (the bottom third starts at row
    # ceil(2 * 48 / 3) = 32) in the right third (columns 43..63, 21 of them).
    img = image(FLOOR)
    img[0:12, 0:11] = bgr(FOOD)
    img[40, 50:53] = bgr(BLOCK)
    # BackL 0 (never changed: nothing_near), BackR None (nothing_near), FrontC NaN (nothing_near), BackC 0.
    first = [0, None, 10.0, 100.0, float("nan"), 5.0, 0, 2.0]
    # Nothing near the front, red in the bottom third (h7 = 1.003): forward_left, 0.875 + 1.003 > forward's 1.
    assert policy.act(first, img) == (45, 60, 300)
    values = [5.52, 5.52, 10.0, 100.0, 5.77, 5.0, 61.27, 2.0]
    assert policy.last_signals["ir_back_l"] == 5.52 and policy.last_signals["ir_front_c"] == 5.77
    green_left = 100 * 132 / (22 * 48)  # 12.5
    red_right = 100 * 3 / (21 * 48)  # 0.2976...
    expected = [math.log1p(v) * 0.15 for v in values] + [0.0, 0.0]
    expected += [math.log1p(green_left) * 0.25, 0.0, 0.0, 1.0, 0.0, 0.0, red_right * 0.01]
    np.testing.assert_array_equal(policy.last_observation, np.array(expected, dtype=np.float32))
    assert policy.last_observation.dtype == np.float32
    assert policy.last_observation[0] == f32(0.28123116)  # ln(6.52) = 1.87487, times 0.15
    assert policy.last_observation[10] == f32(0.65067244)  # ln(13.5) = 2.60269, times 0.25
    s = policy.last_signals
    assert (s["green_left"], s["green_center"], s["red_right"], s["red_bottom"]) == (12.5, 0.0, red_right, 1.0)
    assert (s["green_bottom"], s["wheel_left"], s["action"], s["step"]) == (0.0, 0.0, -1.0, 0.0)

    # BackL changes to 3; BackR reads 7; FrontL None (its last usable 10); FrontR 0 after changing (a real 0);
    # FrontC now 4; FrontRR a string (unusable: its last 5); BackC still 0 (nothing_near); the whole image None
    # (the last image's features stay).
    second = [3.0, 7.0, None, 0.0, 4.0, "x", 0, 2.0]
    policy.act(second, None)
    values = [3.0, 7.0, 10.0, 0.0, 4.0, 5.0, 61.27, 2.0]
    np.testing.assert_array_equal(policy.last_observation[:8], np.array([math.log1p(v) * 0.15 for v in values], dtype=np.float32))
    assert policy.last_observation[8] == f32(0.45) and policy.last_observation[9] == f32(0.6)  # forward_left's 45, 60
    assert policy.last_observation[10] == f32(math.log1p(12.5) * 0.25)
    # The whole list None: every sensor's last usable reading.
    policy.act(None, img)
    np.testing.assert_array_equal(policy.last_observation[:8], np.array([math.log1p(v) * 0.15 for v in values], dtype=np.float32))
    assert policy.step == 3 and policy.last_signals["step"] == 2.0
    # reset() keeps the sensors' history (BackL has changed: its 0 is a 0 now), reset(sensors=True) forgets it.
    policy.reset()
    policy.act([0.0] * 8, img)
    assert policy.last_signals["ir_back_l"] == 0.0 and policy.last_signals["ir_back_c"] == 61.27
    policy.reset(sensors=True)
    policy.act([0.0] * 8, img)
    assert [policy.last_signals[robobo_policy.IR_SIGNALS[n]] for n in ORDER] == NOTHING_NEAR
    # So does the last image's colour features, which a None image keeps.
    policy.reset()
    policy.act(IRS, None)
    assert policy.last_signals["green_left"] == 12.5
    policy.reset(sensors=True)
    policy.act(IRS, None)
    assert policy.last_signals["green_left"] == 0.0
    with pytest.raises(ValueError, match="gave 7 readings"):
        policy.act([1.0] * 7, img)
    with pytest.raises(ValueError, match=r"shape \(48, 64\)"):
        policy.act(IRS, np.zeros((48, 64), dtype=np.uint8))


# The simulator's colours (RGB): green classes hold food and target, red holds the block, the rest neither.
SIM_COLOURS = {
    "food": ((30, 200, 40), "green"), "target": ((60, 170, 70), "green"), "block": ((210, 40, 30), "red"),
    "floor": ((185, 185, 180), None), "wall": ((120, 110, 100), None), "obstacle": ((70, 80, 150), None),
    "sky": ((40, 44, 52), None),
}


def test_hsv_classes_on_the_simulators_colours_and_their_shades(bundle):
    policy = Policy.load(bundle)
    # By hand: food v = 200, s = 255 * 170 / 200 = 216.75, hue 60 * (40 - 30) / 170 + 120 = 123.53 deg -> h 61.76;
    # the block: hue 60 * (40 - 30) / 180 = 3.33 deg -> h 1.667; the obstacle: blue largest,
    # 60 * (70 - 80) / 80 + 240 = 232.5 deg -> h 116.25; the floor's s = 255 * 5 / 185 = 6.89.
    h, s, v = robobo_policy.bgr_to_hsv(np.array([[bgr(FOOD), bgr(BLOCK), bgr((70, 80, 150)), bgr(FLOOR)]], dtype=np.uint8))
    np.testing.assert_allclose(h[0], [(60 * 10 / 170 + 120) / 2, 10 / 6, 116.25, (60 * 5 / 5 % 360) / 2])
    np.testing.assert_allclose(s[0], [216.75, 255 * 180 / 210, 255 * 80 / 150, 255 * 5 / 185])
    np.testing.assert_array_equal(v[0], [200, 210, 150, 185])
    # Pure red with g < b wraps: hue 60 * (0 - 10) / 200 mod 360 = 357 deg -> h 178.5; grey has hue 0.
    h, s, v = robobo_policy.bgr_to_hsv(np.array([[bgr((200, 0, 10)), bgr((90, 90, 90)), bgr((0, 0, 0))]], dtype=np.uint8))
    np.testing.assert_allclose(h[0], [178.5, 0, 0])
    np.testing.assert_allclose(s[0], [255, 0, 0])
    for name, (rgb, cls) in SIM_COLOURS.items():
        for factor in np.linspace(0.5, 1.0, 11):
            shade = tuple(int(c * factor) for c in rgb)
            f = policy.camera_features(image(shade))
            for c in ("green", "red"):
                want = 100.0 if cls == c else 0.0
                assert (f[f"{c}_left"], f[f"{c}_center"], f[f"{c}_right"]) == (want, want, want), (name, shade, c)
            assert f["green_bottom"] == (100.0 if cls == "green" else 0.0)
            assert f["red_bottom"] == (1.0 if cls == "red" else 0.0)


def test_nearest_sampling_resize(bundle):
    policy = Policy.load(bundle)
    # 50 x 70 to 48 x 64: grid column j is image column floor((j + 0.5) * 70 / 64): image column 23 is grid
    # column 21 (21.5 * 1.09375 = 23.52; the left third), 24 is grid column 22 (24.61; the centre third), and
    # image column 22 is grid column 20 (22.42).
    img = image(FLOOR, (50, 70))
    img[:, 23] = bgr(FOOD)
    img[:, 24] = bgr(FOOD)
    f = policy.camera_features(img)
    assert (f["green_left"], f["green_center"], f["green_right"]) == (100 * 48 / (22 * 48), 100 * 48 / (21 * 48), 0.0)
    # Grid row i is image row floor((i + 0.5) * 50 / 48): rows 24 and 25 of the image are grid rows 23 and 24
    # (23.5 * 50 / 48 = 24.48, 24.5 * 50 / 48 = 25.52), so a red image row 25 is one grid row of 64 pixels,
    # above the bottom third (rows 32..47); row 49 is grid row 47 (47.5 * 50 / 48 = 49.48), in it.
    img = image(FLOOR, (50, 70))
    img[25] = bgr(BLOCK)
    f = policy.camera_features(img)
    assert (f["red_left"], f["red_center"], f["red_bottom"]) == (100 / 48, 100 / 48, 0.0)
    img[49] = bgr(BLOCK)
    assert policy.camera_features(img)["red_bottom"] == 1.0
    # Twice the size: grid pixel (i, j) is image pixel (2 i + 1, 2 j + 1); the even rows and columns are unseen.
    small = image(FLOOR)
    small[0:12, 0:11] = bgr(FOOD)
    big = np.repeat(np.repeat(small, 2, axis=0), 2, axis=1)
    big[0::2, :] = bgr(BLOCK)
    big[:, 0::2] = bgr(BLOCK)
    assert policy.camera_features(big) == policy.camera_features(small)
    assert policy.camera_features(big)["green_left"] == 12.5
    # A 1 x 1 image is every grid pixel.
    assert policy.camera_features(image(FOOD, (1, 1)))["green_center"] == 100.0


def test_the_network_in_double_precision(bundle):
    policy = Policy.load(bundle)
    x = np.zeros(17, dtype=np.float32)
    x[4] = 0.75  # FrontC: h0 = 0.1875
    x[7] = 0.5  # FrontLL: h1 = 0.0625
    x[8], x[9] = 0.3, -0.3  # turning right before: h4 = 0.6 (in float32: 0.3f - -0.3f)
    h4 = float(f32(0.3)) * 2
    q = policy.q_values(x)
    expected = [1 - 6 * 0.1875 - 4 * 0.0625, 0.5 + 5 * 0.1875 - 3 * 0.0625, 0.4375 + 5 * 0.1875 + 6 * 0.0625 + 0.5 * h4,
                0.25, 0.875 - 6 * 0.1875 - 4 * 0.0625]
    assert q.dtype == np.float64
    np.testing.assert_allclose(q, expected, rtol=1e-15)
    with pytest.raises(ValueError, match=r"takes \(17,\)"):
        policy.q_values(np.zeros(14))
    # A wall ahead on the right (FrontC 150, FrontRR 60): turn left; very near (FrontC 500, h5 = 0.057):
    # backwards (0.25 + 40 h5 = 2.53 against turn_left's 0.5 + 5 h0 = 2.35).
    assert policy.act([6, 6, 57, 57, 150, 60, 61, 5.5], image(FLOOR)) == (-30, 30, 300)
    assert policy.last_action == 1 and policy.action_names[1] == "turn_left"
    assert policy.act([6, 6, 57, 57, 500, 5.5, 61, 5.5], image(FLOOR)) == (-40, -40, 300)
    # The previous action's wheels are in the next observation: backwards' -40, -40.
    policy.act(IRS, image(FLOOR))
    assert list(policy.last_observation[8:10]) == [f32(-0.4), f32(-0.4)]

    class Robot:
        """Only IRobobo's three methods: a wall ahead on the right for the first two reads."""

        def __init__(self):
            self.moves, self.reads = [], 0

        def read_irs(self):
            self.reads += 1
            return [6, 6, 57, 57, 150, 60, 61, 5.5] if self.reads <= 2 else IRS

        def read_image_front(self):
            return image(FLOOR, (480, 640))

        def move_blocking(self, left_speed, right_speed, millis):
            self.moves.append((left_speed, right_speed, millis))

    robot = Robot()
    assert policy.run(robot, 4) == [1, 1, 0, 0]  # run() starts an episode: no previous action
    assert robot.moves == [(-30, 30, 300)] * 2 + [(50, 50, 300)] * 2
    assert all(type(v) is int for move in robot.moves for v in move)


def test_calibration_applied(bundle):
    cal = Calibration([2.0] * 8, [10.0] * 8, [False, False, False, True, False, False, False, False], path=None)
    cal.save(bundle / "calibration.json")
    policy = Policy.load(bundle)  # dir/calibration.json by default
    assert policy.calibration is not None and policy.calibration.dead[3]
    policy.act([50.0, 4.0, 110.0, 500.0, 10.0, 30.0, 0.0, 12.0], image(FLOOR))
    # (raw - 10) / 2, at least 0; FrontR dead: nothing_near; BackC never changed from 0: nothing_near.
    s = policy.last_signals
    assert [s[robobo_policy.IR_SIGNALS[n]] for n in ORDER] == [20.0, 0.0, 50.0, 57.22, 0.0, 10.0, 61.27, 1.0]
    assert Policy.load(bundle, calibration=False).calibration is None
    # Colour classes in the calibration replace the manifest's: green narrowed to h 0..1 sees no food.
    doc = cal.to_json()
    doc["camera"] = {"classes": {"green": [{"h": [0, 1], "s": [0, 255], "v": [0, 255]}], "red": CLASSES["red"]}}
    (bundle / "other.json").write_text(json.dumps(doc))
    policy = Policy.load(bundle, calibration=bundle / "other.json")
    assert policy.camera_features(image(FOOD))["green_center"] == 0.0
    assert Policy.load(bundle).camera_features(image(FOOD))["green_center"] == 100.0


# --- The machine -------------------------------------------------------------------------------------------

def green_image(percent_of_centre):
    """Floor, with the centre third (21 columns) green over 0, 24 or 48 of its 48 rows: 0, 50 or 100 %."""
    img = image(FLOOR)
    rows = {0: 0, 50: 24, 100: 48}[percent_of_centre]
    img[:rows, 22:43] = bgr(FOOD)
    return img


# Per act: (green_center, FrontC's reading) in, then by hand the phase after the step, each rule's count
# (lost, seen, closing), steps_in_phase and the slots (prev green_center, delta FrontC, ema 0.5 of that delta).
# The first act primes: prev = 100, delta 0, ema of the delta 0. Then each step: the slots, then the phase's
# rules in order, the first to reach its dwell of 2 fires and every count restarts.
MACHINE_STEPS = [
    (100, 10, 0, [0, 0, 0], 0, [100, 0, 0]),       # primed; episode_step 0
    (100, 10, 0, [0, 1, 0], 1, [100, 0, 0]),       # search: seen (prev 100 > 20) 1
    (0, 10, 1, [0, 0, 0], 0, [100, 0, 0]),         # seen 2: fires -> approach (prev is still 100)
    (0, 30, 1, [1, 0, 1], 1, [0, 20, 10]),         # approach: lost 1 (0 < 5), closing 1 (delta 20)
    (0, 60, 0, [0, 0, 0], 0, [0, 30, 20]),         # lost 2 fires first (fallback) although closing reaches 2
    (100, 60, 0, [0, 0, 0], 1, [0, 0, 10]),        # search: prev green 0: seen 0
    (100, 60, 0, [0, 1, 0], 2, [100, 0, 5]),       # seen 1
    (100, 60, 1, [0, 0, 0], 0, [100, 0, 2.5]),     # seen 2 -> approach
    (50, 80, 1, [0, 0, 1], 1, [100, 20, 11.25]),   # lost 0 (50), closing 1
    (50, 100, 2, [0, 0, 0], 0, [50, 20, 15.625]),  # closing 2 -> close
    (0, 100, 2, [1, 0, 0], 1, [50, 0, 7.8125]),    # close: lost 1
    (50, 100, 2, [0, 0, 0], 2, [0, 0, 3.90625]),   # lost back to 0
    (0, 100, 2, [1, 0, 0], 3, [50, 0, 1.953125]),  # lost 1
    (0, 100, 0, [0, 0, 0], 0, [0, 0, 0.9765625]),  # lost 2 -> search
]


def test_phase_tracking_step_by_step(machine_bundle):
    policy = Policy.load(machine_bundle)
    assert policy.phases == ["search", "approach", "close"] and policy.phase == 0
    for t, (green, front_c, phase, counts, in_phase, slots) in enumerate(MACHINE_STEPS):
        irs = list(IRS)
        irs[4] = float(front_c)
        policy.act(irs, green_image(green))
        state = policy.machine_state
        assert policy.last_signals["green_center"] == green
        assert (state["phase"], state["counts"], state["steps_in_phase"], state["slots"]) == (phase, counts, in_phase, slots), t
        assert state["episode_step"] == t
        # The observation ends with the phase after the step, one-hot.
        assert list(policy.last_observation[17:]) == [1.0 if p == phase else 0.0 for p in range(3)], t
    assert policy.phase_name == "search"
    # reset(): the initial phase, counts 0, primed again by the next act.
    policy.act(IRS, green_image(100))
    policy.act(IRS, green_image(100))
    assert policy.machine_state["counts"] == [0, 1, 0]
    policy.reset()
    assert policy.machine_state["counts"] == [0, 0, 0] and policy.machine_state["episode_step"] == 0
    policy.act(IRS, green_image(100))
    assert policy.machine_state["counts"] == [0, 0, 0] and policy.machine_state["slots"] == [100, 0, 0]


def test_expression_operations(tmp_path):
    """Every operation of the expression trees, through a machine whose only rule's guard is the tree."""
    def guard_value(tree, signals=None):
        directory = tmp_path / "ops"
        write_bundle(directory, machine=True)
        machine = dict(MACHINE)
        machine["rules"] = [{"name": "r", "to": 1, "dwell": 1, "guard": "", "tree": tree}]
        machine["phase_rules"] = [[0], [], []]
        edit_manifest(directory, lambda m: m.update(machine=machine))
        policy = Policy.load(directory)
        policy.act(IRS, green_image(50))
        policy.act(IRS, green_image(50))
        return policy.phase == 1

    num = lambda x: {"num": x}  # noqa: E731
    op = lambda o, *a: {"op": o, "args": list(a)}  # noqa: E731
    truths = [
        op("==", op("/", num(1), num(0)), num(0)),          # / by 0 gives 0
        op("==", op("+", num(2), op("*", num(3), num(4))), num(14)),
        op("==", op("-", num(2), num(5)), op("neg", num(3))),
        op("&&", op("<=", num(2), num(2)), op(">=", num(2), num(2))),
        op("||", num(False), op("!=", num(1), num(2))),
        op("!", num(0)),
        op("==", op("abs", num(-2.5)), num(2.5)),
        op("==", op("min", num(1), num(2)), num(1)),
        op("==", op("max", num(1), num(2)), num(2)),
        op("==", op("clamp", num(5), num(0), num(3)), num(3)),
        op("band", {"signal": "green_center"}, num(50), num(50)),   # inclusive bounds
        op("==", op("if", num(0), num(1), num(7)), num(7)),
        op("==", {"signal": "episode_step"}, num(1)),
        op("==", {"signal": "steps_in_phase"}, num(1)),
        op("==", {"slot": 2}, num(0)),
        num(True),
    ]
    for tree in truths:
        assert guard_value(tree), tree
    for tree in [num(False), op("!", num(3)), op("&&", num(1), num(0)), op("band", num(51), num(0), num(50))]:
        assert not guard_value(tree), tree


# --- Errors ------------------------------------------------------------------------------------------------

def expect_error(directory, edit, match):
    edit_manifest(directory, edit)
    with pytest.raises(BundleError, match=match) as info:
        Policy.load(directory)
    assert str(directory / "manifest.json") in str(info.value) or "policy.npz" in str(info.value)
    return info.value


def test_bad_bundles_raise_errors_naming_the_file_and_the_field(tmp_path):
    def fresh(name, machine=False):
        return write_bundle(tmp_path / name, machine=machine)

    e = expect_error(fresh("v"), lambda m: m.update(format_version=2), r"manifest.json: format_version: this runner reads version 1, found 2")
    assert isinstance(e, ValueError) and e.field == "format_version"
    expect_error(fresh("f"), lambda m: m.update(format="something"), r"format: expected 'robobo-lab-policy'")
    expect_error(fresh("b"), lambda m: m["network"]["layers"][1].pop("bias"), r"network.layers\[1\].bias: missing")
    expect_error(fresh("n"), lambda m: m["network"].update(input=14), r"network.input: 14, but observation.length is 17")
    expect_error(fresh("l"), lambda m: m["observation"].update(length=14), r"observation.length: 14, but the parts .* make 17")
    expect_error(fresh("k"), lambda m: m["observation"]["parts"][0].update(kind="lidar"), r"parts\[0\].kind: unknown kind 'lidar'")
    expect_error(fresh("o"), lambda m: m["ir"].update(order=ORDER[:7] + ["Top"]), r"ir.order: expected the 8 sensors")
    expect_error(fresh("nn"), lambda m: m["ir"].update(nothing_near=[1.0] * 7), r"ir.nothing_near: expected 8 entries, found 7")
    expect_error(fresh("a"), lambda m: m["actions"].pop(), r"network.outputs: 5, but the manifest lists 4 actions")
    expect_error(fresh("s"), lambda m: m["actions"][0].update(left="fast"), r"actions\[0\].left: expected a number, found string 'fast'")
    expect_error(fresh("c"), lambda m: m["camera"]["classes"]["red"][0].update(h=[10, 0]), r"camera.classes.red\[0\].h: the lower bound")
    expect_error(fresh("ph"), lambda m: m["observation"].update(phase_one_hot=True, length=20), r"phase_one_hot: true, but the manifest has no machine")
    expect_error(fresh("sig", True), lambda m: m["machine"]["signals"].append("block_distance"),
                 r"machine.signals\[2\]: the runner does not compute signal 'block_distance'")
    expect_error(fresh("op", True), lambda m: m["machine"]["rules"][0]["tree"].update(op="xor"),
                 r"machine.rules\[0\].tree.op: unknown operation 'xor'")
    expect_error(fresh("ar", True), lambda m: m["machine"]["rules"][2]["tree"]["args"].append({"num": 1}),
                 r"machine.rules\[2\].tree.args: '>' takes 2 operand\(s\), found 3")
    expect_error(fresh("sl", True), lambda m: m["machine"]["slots"][0].update(arg={"slot": 1}),
                 r"machine.slots\[0\].arg.slot: slot 1 is not available here")
    expect_error(fresh("to", True), lambda m: m["machine"]["rules"][0].update(to=3), r"machine.rules\[0\].to: phase 3 does not exist")
    # The weights: a shape that disagrees, a missing array.
    d = fresh("w")
    weights = network()
    weights["layer1.weight"] = weights["layer1.weight"][:, :8]
    np.savez(d / "policy.npz", **{k: v.astype(np.float32) for k, v in weights.items()})
    with pytest.raises(BundleError, match=r"network.layers\[1\].weight: .*policy.npz\['layer1.weight'\] has shape \(5, 8\); expected \(out, 9\)"):
        Policy.load(d)
    d = fresh("m")
    np.savez(d / "policy.npz", **{k: v.astype(np.float32) for k, v in network().items() if k != "layer0.bias"})
    with pytest.raises(BundleError, match=r"network.layers\[0\].bias: .* has no array 'layer0.bias'"):
        Policy.load(d)
    # Not JSON; no manifest; a bad calibration file.
    d = fresh("j")
    (d / "manifest.json").write_text('{"format": "robobo-lab-policy",')
    with pytest.raises(BundleError, match=r"manifest.json: not valid JSON: line 1"):
        Policy.load(d)
    with pytest.raises(BundleError, match=r"manifest.json: no such file"):
        Policy.load(tmp_path / "nowhere")
    d = fresh("cal")
    (d / "calibration.json").write_text(json.dumps({"format": "robobo-lab-calibration", "format_version": 1,
                                                    "ir": {"gain": [1.0] * 8, "offset": [0.0] * 8, "dead": [False] * 8}}))
    assert Policy.load(d).calibration.gain == [1.0] * 8
    (d / "calibration.json").write_text(json.dumps({"format": "robobo-lab-calibration", "format_version": 1,
                                                    "ir": {"gain": [0.0] * 8, "offset": [0.0] * 8, "dead": [False] * 8}}))
    with pytest.raises(BundleError, match=r"calibration.json: ir.gain\[0\]: a live sensor needs a finite non-zero gain"):
        Policy.load(d)
    (d / "calibration.json").write_text(json.dumps({"format": "robobo-lab-calibration", "format_version": 1,
                                                    "ir": {"gain": [1.0] * 8, "offset": [0.0] * 8, "dead": [0] * 8}}))
    with pytest.raises(BundleError, match=r"calibration.json: ir.dead\[0\]: expected true or false"):
        Policy.load(d)


# --- calibrate_robobo without a simulator ------------------------------------------------------------------

def test_fit_recovers_an_exact_line_and_flags_flat_sensors():
    expected = {"front": np.array(WALL_FRONT), "back": np.array(WALL_BACK)}
    gain = np.array([0.5, 1, 2, 3, 0.3, 1.5, 1, 1])
    offset = np.array([10, 0, 5, 50, 20, 1, 0, 0])
    recorded = {side: expected[side] * gain + offset for side in expected}
    recorded["front"][:, 6] = 42.0  # BackC stuck
    recorded["back"][:, 6] = 42.0
    recorded["front"][2, 1] = np.nan  # a placement without a usable reading
    recorded["front"][:, 7] = np.linspace(1, 100, 6)  # reads less as the wall nears: a negative gain
    cal = calibrate_robobo.fit_ir(expected, recorded)
    assert cal.dead == [False] * 6 + [True, True]
    np.testing.assert_allclose(cal.gain[:6], gain[:6], rtol=1e-9)
    np.testing.assert_allclose(cal.offset[:6], offset[:6], atol=1e-7)
    np.testing.assert_allclose(cal.rms_residual[:6], 0, atol=1e-7)
    assert (cal.gain[6], cal.offset[6], cal.rms_residual[6]) == (1.0, 0.0, 0.0)


def test_camera_check_flags_mismatches_and_suggests_wider_hues(bundle):
    policy = Policy.load(bundle)
    # A camera that sees the food more yellow: RGB (120, 200, 40), hue 60 * (40 - 120) / 160 + 120 = 90 deg
    # -> h 45 (in range); a yellower one, (170, 200, 40): 60 * (40 - 170) / 160 + 120 = 71.25 deg -> h 35.6
    # (in); (190, 200, 40): 63.75 deg -> h 31.9, outside 35..85.
    yellowish = image(FLOOR)
    yellowish[:, 22:43] = bgr((190, 200, 40))
    red = image(FLOOR)
    red[:, 22:43] = bgr(BLOCK)
    none = image(FLOOR)
    none[:, :10] = bgr((70, 80, 150))  # an obstacle on the left only
    report = calibrate_robobo.check_camera(policy, [yellowish, red, none], ["green", "red", "none"])
    assert report.mismatches == [0]
    assert report.rows[1]["red"] == [0.0, 100.0, 0.0] and report.rows[2]["green"] == [0.0, 0.0, 0.0]
    # The suggestion widens green down to floor(31.875) = 31 and then sees all three right.
    assert report.suggested["green"] == [(31.0, 85.0, 80.0, 255.0, 20.0, 255.0)]
    assert report.suggested["red"] == [(0.0, 10.0, 100.0, 255.0, 20.0, 255.0), (170.0, 180.0, 100.0, 255.0, 20.0, 255.0)]
    assert [row["ok"] for row in report.suggested_rows] == [True, True, True]
    assert "NO" in report.table()
    ok = calibrate_robobo.check_camera(policy, [green_image(100), red], ["green", "red"])
    assert ok.mismatches == [] and ok.suggested is None
    with pytest.raises(ValueError, match="label 'blue'"):
        calibrate_robobo.check_camera(policy, [red], ["blue"])


def test_main_without_robobo_interface_says_how_to_run(bundle, capsys):
    assert calibrate_robobo.main([str(bundle), "--out", str(bundle / "c.json")]) == 2
    assert "robobo_interface" in capsys.readouterr().err
    assert not (bundle / "c.json").exists()


# --- Calibration end to end on the simulator ---------------------------------------------------------------

BODY_FRONT, BODY_BACK = 0.053, 0.146


def empty_arena(tmp_path):
    """explore.ron without obstacles and without its interior walls (the east arm would stand where the
    front placements put the robot), as a path; it loads."""
    robobo_lab = pytest.importorskip("robobo_lab")
    text = (REPO / "scenarios/tasks/explore.ron").read_text()
    start, end = text.index("    walls: ["), text.index("    ],\n", text.index("    walls: [")) + len("    ],\n")
    text = text[:start] + "    walls: [],\n" + text[end:]
    old = "obstacles: Some((count: 8, min_size: 0.08, max_size: 0.14, height: 0.15, clear_radius: 0.35)),"
    assert old in text
    text = text.replace(old, "obstacles: None,").replace('name: "explore"', 'name: "explore_empty"')
    path = tmp_path / "explore_empty.ron"
    path.write_text(text)
    robobo_lab.SimulationRobobo(task=str(path), seed=0)
    return str(path), 3.0 / 2


def place_pose(half_arena, side, distance):
    """As BUNDLE.md defines the wall tables: facing the +x wall ``distance`` from the body's front face, or
    the back to it ``distance`` from the rear face."""
    if side == "front":
        return half_arena - distance - BODY_FRONT, 0.0, 0.0
    return half_arena - distance - BODY_BACK, 0.0, math.pi


def wall_robot(tmp_path):
    """A running SimulationRobobo in the empty arena and ``place(side, distance)``, which puts it at one of
    the wall placements (``place_pose``)."""
    robobo_lab = pytest.importorskip("robobo_lab")
    from robobo_lab.robobo import Orientation, Position

    task, half = empty_arena(tmp_path)
    sim = robobo_lab.SimulationRobobo(task=task, seed=0)
    sim.play_simulation()

    def place(side, distance):
        x, y, yaw = place_pose(half, side, distance)
        sim.set_position(Position(x, y, 0.0), Orientation(yaw=yaw))

    return sim, place, task


class Distorted:
    """A hardware-like robot around a simulated one, with only IRobobo's methods: each IR reading
    ``(gain * sim + offset) * (1 + noise)``, sensor ``dead`` (unless None) reading a constant, the camera and wheels as they are."""

    def __init__(self, inner, gain, offset, dead, dead_value, noise, seed):
        self.inner, self.gain, self.offset = inner, np.asarray(gain), np.asarray(offset)
        self.dead, self.dead_value, self.noise = dead, dead_value, noise
        self.rng = np.random.default_rng(seed)

    def read_irs(self):
        sim = np.asarray(self.inner.read_irs())
        raw = (self.gain * sim + self.offset) * (1 + self.noise * self.rng.standard_normal(8))
        if self.dead is not None:
            raw[self.dead] = self.dead_value
        return [float(v) for v in raw]

    def read_image_front(self):
        return self.inner.read_image_front()

    def move_blocking(self, left_speed, right_speed, millis):
        self.inner.move_blocking(left_speed, right_speed, millis)


GAIN = [0.3, 2.5, 1.2, 0.7, 3.0, 1.8, 0.5, 0.9]
OFFSET = [12.0, 3.0, 40.0, 25.0, 50.0, 0.0, 8.0, 33.0]
DEAD = 6  # BackC, reading 42 always; the fixture policy gives it no weight
NOISE = 0.01


def test_calibration_end_to_end_on_the_simulator(tmp_path):
    robobo_lab = pytest.importorskip("robobo_lab")
    from robobo_lab.robobo import Orientation, Position

    sim, place, task = wall_robot(tmp_path)

    # The wall tables and nothing_near as the exporter computes them, from the undistorted simulator.
    sim.set_position(Position(0.0, 0.0, 0.0), Orientation(yaw=0.3))
    nothing_near = sim.read_irs()
    tables = {}
    for side in ("front", "back"):
        tables[side] = []
        for d in DISTANCES:
            place(side, d)
            tables[side].append(sim.read_irs())
    np.testing.assert_allclose(tables["front"], WALL_FRONT, atol=0.006)  # the fixture's rounded copy
    np.testing.assert_allclose(tables["back"], WALL_BACK, atol=0.006)
    np.testing.assert_allclose(nothing_near, NOTHING_NEAR, atol=0.006)
    directory = write_bundle(tmp_path / "bundle", nothing_near=nothing_near, front=tables["front"], back=tables["back"])
    policy = Policy.load(directory)

    robot = Distorted(sim, GAIN, OFFSET, DEAD, 42.0, NOISE, seed=1)
    cal = calibrate_robobo.calibrate_ir(robot, policy, place, samples=5)
    cal.save(directory / "robot.json")
    lines = ["sensor  gain (true, fitted)   offset (true, fitted)   rms residual"]
    for i, name in enumerate(ORDER):
        lines.append(f"{name:8s} {GAIN[i]:5.2f} {cal.gain[i]:8.4f}   {OFFSET[i]:6.1f} {cal.offset[i]:8.3f}   "
                     f"{cal.rms_residual[i]:8.3f}{'  dead' if cal.dead[i] else ''}")
    print("\n".join(lines))
    assert cal.dead == [i == DEAD for i in range(8)]
    # With 1 % noise averaged over 5 readings: gains within 1 %, offsets within 0.5 (raw units).
    live = [i for i in range(8) if i != DEAD]
    np.testing.assert_allclose([cal.gain[i] for i in live], [GAIN[i] for i in live], rtol=0.01)
    np.testing.assert_allclose([cal.offset[i] for i in live], [OFFSET[i] for i in live], atol=0.5)

    # The calibration file on the distorted robot (its gains, offsets and dead sensor, without run-time
    # noise) gives the same actions as the undistorted robot, over whole episodes; without it they differ.
    def episode(seed, distort, calibration, noise=0.0, steps=300):
        inner = robobo_lab.SimulationRobobo(task=task, seed=seed)
        inner.play_simulation()
        robot = Distorted(inner, GAIN, OFFSET, DEAD, 42.0, noise, seed) if distort else inner
        return Policy.load(directory, calibration=calibration).run(robot, steps)

    names = policy.action_names
    for seed in range(5):
        plain = episode(seed, False, False)
        counts = {names[a]: plain.count(a) for a in sorted(set(plain))}
        print(f"seed {seed}: actions of 300 (undistorted): {counts}")
        assert len(counts) >= 2 and counts["forward"] < 290, counts  # it drives and turns at walls
        assert episode(seed, True, directory / "robot.json") == plain, seed
        assert episode(seed, True, False) != plain, seed

    # With 1 % noise at run time too, a reading within about 1 % of one of the policy's thresholds can flip
    # an action, after which the episodes part. So in lockstep: the calibrated policy drives the distorted
    # robot, and the undistorted policy, given the same state's true readings, would act the same at almost
    # every step; without the calibration, at almost none.
    agree, agree_uncalibrated, steps = 0, 0, 0
    for seed in range(5):
        inner = robobo_lab.SimulationRobobo(task=task, seed=seed)
        inner.play_simulation()
        robot = Distorted(inner, GAIN, OFFSET, DEAD, 42.0, NOISE, seed)
        calibrated = Policy.load(directory, calibration=directory / "robot.json")
        plain, uncalibrated = Policy.load(directory, calibration=False), Policy.load(directory, calibration=False)
        for _ in range(300):
            true, irs, img = inner.read_irs(), robot.read_irs(), robot.read_image_front()
            action = calibrated.act(irs, img)
            agree += action == plain.act(true, img)
            agree_uncalibrated += uncalibrated.act(irs, img) == plain.last_action
            robot.move_blocking(*action)
            steps += 1
    print(f"lockstep with 1 % noise: the same action at {agree} of {steps} steps (uncalibrated: {agree_uncalibrated})")
    assert agree >= 0.99 * steps and agree_uncalibrated <= 0.5 * steps


def test_the_command_line_with_a_stand_in_robobo_interface(tmp_path, monkeypatch, capsys):
    """main() as on the robot: a stand-in ``robobo_interface.HardwareRobobo`` (the distorted simulator) and an
    operator who places the robot where each prompt says and shows the camera what it asks for."""
    robobo_lab = pytest.importorskip("robobo_lab")
    import re
    import types

    from robobo_lab.robobo import Orientation, Position

    task, half = empty_arena(tmp_path)
    sim = robobo_lab.SimulationRobobo(task=task, seed=0)
    sim.play_simulation()
    shown = {"what": None}

    class HardwareRobobo(Distorted):
        def __init__(self, camera=False):
            assert camera
            super().__init__(sim, GAIN, OFFSET, DEAD, 42.0, NOISE, seed=1)

        def read_image_front(self):
            img = image(FLOOR)
            if shown["what"] in ("green", "red"):
                img[:, 22:43] = bgr(FOOD if shown["what"] == "green" else BLOCK)
            return img

    def operator(prompt):
        placed = re.search(r"its (front|rear) face (\d+) cm", prompt)
        if placed:
            x, y, yaw = place_pose(half, "front" if placed.group(1) == "front" else "back", int(placed.group(2)) / 100)
            sim.set_position(Position(x, y, 0.0), Orientation(yaw=yaw))
        else:
            shown["what"] = next(w for w in ("green", "red", "neither") if w in prompt).replace("neither", "none")
        return ""

    monkeypatch.setitem(sys.modules, "robobo_interface", types.SimpleNamespace(HardwareRobobo=HardwareRobobo))
    monkeypatch.setattr("builtins.input", operator)
    monkeypatch.setattr(calibrate_robobo.time, "sleep", lambda seconds: None)
    directory = write_bundle(tmp_path / "bundle")
    out = directory / "calibration.json"
    assert calibrate_robobo.main([str(directory), "--out", str(out), "--samples", "3"]) == 0
    printed = capsys.readouterr().out
    assert "BackC" in printed and "DEAD" in printed and "NO" not in printed
    policy = Policy.load(directory)  # reads the file just written
    assert policy.calibration.dead == [i == DEAD for i in range(8)] and policy.calibration.camera_classes is None
    live = [i for i in range(8) if i != DEAD]
    np.testing.assert_allclose([policy.calibration.gain[i] for i in live], [GAIN[i] for i in live], rtol=0.01)


if __name__ == "__main__":
    out = write_bundle(sys.argv[1], machine="--machine" in sys.argv[2:])
    print(f"wrote the fixture bundle to {out}")
