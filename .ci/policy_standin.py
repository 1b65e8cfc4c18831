"""Drives a policy bundle's runner with a stand-in robot, on nothing but the standard library and numpy:
    python .ci/policy_standin.py BUNDLE_DIR [STEPS]
The stand-in has only the course IRobobo's methods read_irs, read_image_front and move_blocking. Its IR
readings look like a robot's (a slow random walk about each sensor's nothing_near reading, rising near a
"wall" now and then, with None readings and leading zeros); its camera gives BGR frames of twice the
camera's size with a green patch that drifts across. Checks every action is one of the manifest's table
(rounded as move_blocking takes it) and prints the median time of one act() call and the versions."""

import math
import os
import platform
import sys
import time

import numpy as np

bundle = sys.argv[1]
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 500
sys.path.insert(0, bundle)  # the bundle's own copy of robobo_policy.py
import robobo_policy  # noqa: E402


class StandIn:
    """A robot with only IRobobo's read_irs, read_image_front and move_blocking."""

    def __init__(self, nothing_near, size, seed=0):
        self.rng = np.random.default_rng(seed)
        self.base = np.asarray(nothing_near, dtype=np.float64)
        self.width, self.height = size
        self.t = 0
        self.moves = []

    def read_irs(self):
        t = self.t
        if t < 3:  # the hardware's sensors read 0 until their value first changes
            return [0.0 if (i + t) % 2 == 0 else float(v) for i, v in enumerate(self.base)]
        if t % 97 == 0:
            return None
        wall = 40.0 * max(0.0, math.sin(t / 15.0)) ** 4
        readings = self.base * (1 + 0.05 * self.rng.standard_normal(8)) + wall * (self.rng.random(8) < 0.5)
        out = [float(v) for v in readings]
        if t % 13 == 0:
            out[t % 8] = None
        return out

    def read_image_front(self):
        img = np.empty((2 * self.height, 2 * self.width, 3), dtype=np.uint8)
        img[:] = (180, 185, 185)  # the floor, BGR
        x = int((self.t * 3) % (2 * self.width))
        img[self.height // 2:, x:x + self.width // 3] = (40, 200, 30)  # food green, BGR
        return img

    def move_blocking(self, left_speed, right_speed, millis):
        self.moves.append((left_speed, right_speed, millis))
        self.t += 1


policy = robobo_policy.Policy.load(bundle)
robot = StandIn(policy.nothing_near, policy.camera_size)
table = {(int(round(a[1])), int(round(a[2])), int(round(a[3]))) for a in policy.actions}
times = []
phases = set()
policy.reset(sensors=True)
for _ in range(steps):
    irs, image = robot.read_irs(), robot.read_image_front()
    start = time.perf_counter()
    command = policy.act(irs, image)
    times.append(time.perf_counter() - start)
    phases.add(policy.phase_name)
    robot.move_blocking(*command)
bad = [m for m in robot.moves if m not in table or not all(isinstance(v, int) for v in m)]
assert not bad, f"actions outside the manifest's table: {bad[:5]}"
assert len(robot.moves) == steps
used = sorted({policy.action_names[policy.actions.index(a)] for a in policy.actions
               if (int(round(a[1])), int(round(a[2])), int(round(a[3]))) in set(robot.moves)})
print(f"bundle {os.path.abspath(bundle)}: {steps} steps, actions used: {', '.join(used)}"
      + (f"; phases visited: {', '.join(p for p in policy.phases if p in phases)}" if policy.phases else ""))
print(f"act_time_median_us {float(np.median(times)) * 1e6:.1f}")
print(f"python {platform.python_version()} numpy {np.__version__}")
