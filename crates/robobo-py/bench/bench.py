"""Speed of robobo-lab from Python: one `name value unit` line per figure.

    python crates/robobo-py/bench/bench.py [--task collect] [--reward observation] [--steps 4096] [--runs 15]

Figures (env steps per second): the composed env stepped in Rust alone (no Python in the loop, uniformly
random actions like every loop here), one Gymnasium env (gymnasium.make, with its wrappers) stepped from
Python, the vector env at 1, 8 and 64 envs (total steps/s, and per stepping thread), and Gymnasium's
CartPole-v1 for scale, all with random actions.

Every ratio is the median over --runs rounds of the ratio within one round, where a round measures the
candidate and its baseline one right after the other, --steps steps each (about a third of a second). A
virtual machine's speed can drift by 1.5x within minutes; a drift slower than a round cancels in its ratio,
where separate medians of the two would not.

- `python_single_vs_native`: one Gymnasium env against the Rust env alone (target >= 0.5).
- `vector64_one_thread_vs_native`: the vector env at 64 envs stepped on one thread against the Rust env
  alone on one core: what the binding costs per env (target >= 0.8).
- `vector64_per_core_vs_native_all_cores_busy`: the vector env at 64 envs on `T` threads (--threads; 0:
  RAYON_NUM_THREADS or one per core), its rate per thread, against the Rust env alone run on `T` threads
  at once (`T` independent loops, each timed on its own): the per-core rate once every core works
  (target >= 0.8).
- `vector64_per_core_vs_native`: the same per-thread rate against the Rust env alone on one core, which
  also counts what the machine itself loses when all its cores run (`native_all_cores_busy_vs_alone`:
  shared caches, memory bandwidth, clock, a host's other guests).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import itertools
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import robobo_lab
from robobo_lab import _native

_episode_seeds = itertools.count(1)


def native(task, reward, steps):
    """The Rust env alone on the calling thread, a fresh episode seed each call."""
    return _native.native_steps_per_second(task, reward, steps, next(_episode_seeds))


def native_at_once(task, reward, steps, pool, threads):
    """The Rust env alone on ``threads`` threads at once (each its own env and seed; the native loop releases
    the GIL): the mean of the threads' own rates."""
    seeds = [next(_episode_seeds) for _ in range(threads)]
    return statistics.mean(pool.map(lambda s: _native.native_steps_per_second(task, reward, steps, s), seeds))


class Single:
    """One Gymnasium env stepped from Python, kept between rounds."""

    def __init__(self, env_id, **kwargs):
        self.env = gym.make(env_id, **kwargs)
        self.env.reset(seed=0)
        self.rng = np.random.default_rng(0)

    def rate(self, steps):
        actions = self.rng.integers(self.env.action_space.n, size=steps).tolist()
        step, reset = self.env.step, self.env.reset
        start = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = step(a)
            if terminated or truncated:
                reset()
        return steps / (time.perf_counter() - start)


class Vector:
    """A vector env kept between rounds; `rate` gives its steps/s per stepping thread."""

    def __init__(self, task, reward, num_envs, threads):
        self.vec = robobo_lab.VectorEnv(task, num_envs=num_envs, reward=reward, threads=threads)
        self.vec.reset(seed=0)
        self.num_envs = num_envs
        # One env is stepped on the calling thread, without the pool.
        self.threads = 1 if num_envs == 1 else self.vec.native.threads
        self.rng = np.random.default_rng(0)

    def rate(self, steps):
        calls = max(1, steps // self.num_envs)
        actions = self.rng.integers(self.vec.single_action_space.n, size=(calls, self.num_envs))
        step = self.vec.step
        start = time.perf_counter()
        for a in actions:
            step(a)
        return calls * self.num_envs / (time.perf_counter() - start) / self.threads


def rounds(runs, *measures):
    """``runs`` rounds, each calling every measure once in turn (the order alternating between rounds):
    a list per measure of its rates."""
    rates = [[] for _ in measures]
    for r in range(runs):
        order = range(len(measures)) if r % 2 == 0 else reversed(range(len(measures)))
        for i in order:
            rates[i].append(measures[i]())
    return rates


def paired(candidate, baseline):
    """The median of the round-by-round ratios."""
    return statistics.median(c / b for c, b in zip(candidate, baseline))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="collect")
    parser.add_argument("--reward", default="observation")
    parser.add_argument("--steps", type=int, default=4096, help="env steps per measurement")
    parser.add_argument("--runs", type=int, default=15, help="rounds (medians over them)")
    parser.add_argument("--threads", type=int, default=0, help="vector env pool size (0: RAYON_NUM_THREADS or cores)")
    args = parser.parse_args()
    task, reward, steps, runs = args.task, args.reward, args.steps, args.runs
    alone = lambda: native(task, reward, steps)  # noqa: E731

    single = Single(robobo_lab.env_id(task), reward=reward)
    nat, py = rounds(runs, alone, lambda: single.rate(steps))
    print(f"{task}_rust_env_alone {statistics.median(nat):.0f} steps/s")
    print(f"{task}_gymnasium_single_env {statistics.median(py):.0f} steps/s")
    print(f"python_single_vs_native {paired(py, nat):.3f} ratio")

    vectors = {n: Vector(task, reward, n, args.threads) for n in (1, 8, 64)}
    threads = vectors[64].threads
    # With a pool of one thread the 64-env vector is already the one-thread one.
    one_thread = vectors[64] if threads == 1 else Vector(task, reward, 64, 1)
    with concurrent.futures.ThreadPoolExecutor(max_workers=threads) as pool:
        # With one thread the vector env's pool is its single thread: nothing runs "at once".
        busy = (lambda: native_at_once(task, reward, steps, pool, threads)) if threads > 1 else (lambda: 1.0)  # noqa: E731
        nat, v1, v8, v64, v64_one, nat_busy = rounds(
            runs,
            alone,
            lambda: vectors[1].rate(steps),
            lambda: vectors[8].rate(steps),
            lambda: vectors[64].rate(steps),
            lambda: one_thread.rate(steps),
            busy,
        )
    for n, per_thread in ((1, v1), (8, v8), (64, v64)):
        rate = statistics.median(per_thread)
        print(f"{task}_vector_env_{n} {rate * vectors[n].threads:.0f} steps/s")
        print(f"{task}_vector_env_{n}_per_thread {rate:.0f} steps/s/thread")
    print(f"vector_threads {threads} threads")
    print(f"{task}_vector_env_64_one_thread {statistics.median(v64_one):.0f} steps/s")
    print(f"vector64_one_thread_vs_native {paired(v64_one, nat):.3f} ratio")
    if threads > 1:
        print(f"{task}_rust_env_alone_{threads}_at_once {statistics.median(nat_busy):.0f} steps/s/thread")
        print(f"native_all_cores_busy_vs_alone {paired(nat_busy, nat):.3f} ratio")
        print(f"vector64_per_core_vs_native_all_cores_busy {paired(v64, nat_busy):.3f} ratio")
        print(f"vector64_per_core_vs_native {paired(v64, nat):.3f} ratio")

    cartpole = Single("CartPole-v1")
    print(f"cartpole_random {statistics.median(cartpole.rate(steps) for _ in range(runs)):.0f} steps/s")
    print(f"cpus_available {len(os.sched_getaffinity(0))} cpus")


if __name__ == "__main__":
    main()
