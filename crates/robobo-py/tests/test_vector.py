"""The vector env: the same trajectories as single envs, Gymnasium 1.x's next-step autoreset, batched
numpy arrays, and its checks."""

import gymnasium as gym
import numpy as np
import pytest

import robobo_lab


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_each_env_plays_the_single_envs_trajectory(threads):
    # 1: every env on the calling thread; 2 and 3: shares of ceil(4 / threads) = 2 envs, the first on the
    # calling thread, the other on a worker of the pool.
    n, steps = 4, 40
    vec = robobo_lab.VectorEnv("collect", num_envs=n, reward="observation", threads=threads)
    assert vec.native.threads == threads
    obs, _ = vec.reset(seed=10)
    assert obs.shape == (n, vec.single_observation_space.shape[0]) and obs.dtype == np.float32
    assert obs in vec.observation_space
    rng = np.random.default_rng(0)
    actions = rng.integers(vec.single_action_space.n, size=(steps, n))
    batch = [vec.step(a)[:4] for a in actions]
    for i in range(n):
        single = gym.make("RoboboLab/Collect-v0", reward="observation")
        first, _ = single.reset(seed=10 + i)
        assert np.array_equal(first, obs[i])
        for t in range(steps):
            o, r, term, trunc, _ = single.step(int(actions[t, i]))
            assert np.array_equal(o, batch[t][0][i])
            assert (np.float32(r), term, trunc) == (batch[t][1][i], batch[t][2][i], batch[t][3][i])


def test_next_step_autoreset(short_collect):
    vec = robobo_lab.VectorEnv(short_collect, num_envs=2, reward="observation")
    vec.reset(seed=0)
    for _ in range(5):
        _, _, terminated, truncated, _ = vec.step(np.zeros(2, dtype=np.int64))
        assert not truncated.any() and not terminated.any()
    _, rewards, terminated, truncated, _ = vec.step(np.zeros(2, dtype=np.int64))
    assert truncated.all() and not terminated.any()
    # The next step resets (the action is ignored): reward 0, neither flag, a first observation.
    obs, rewards, terminated, truncated, infos = vec.step(np.array([3, 4]))
    assert (rewards == 0).all() and not terminated.any() and not truncated.any()
    assert (infos["metric"] == 0).all()
    # Reset episodes draw their seeds from each env's stream: the same again after the same reset.
    again = robobo_lab.VectorEnv(short_collect, num_envs=2, reward="observation")
    again.reset(seed=0)
    for _ in range(6):
        again.step(np.zeros(2, dtype=np.int64))
    assert np.array_equal(again.step(np.array([0, 0]))[0], obs)


def test_make_vec_and_bad_actions():
    vec = gym.make_vec("RoboboLab/Avoid-v0", num_envs=3, vectorization_mode="vector_entry_point", reward="observation")
    assert isinstance(vec, robobo_lab.VectorEnv) and vec.num_envs == 3
    vec.reset(seed=1)
    vec.step(vec.action_space.sample())
    with pytest.raises(TypeError, match=r"shape \(3,\)"):
        vec.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(TypeError, match="integer"):
        vec.step(np.zeros(3))
    with pytest.raises(ValueError, match="out of range|action"):
        vec.step(np.array([0, 99, 0]))


def test_reset_without_a_seed_draws_the_episodes():
    vec = robobo_lab.VectorEnv("collect", num_envs=2, reward="observation")
    obs, _ = vec.reset()
    assert obs.shape == (2, vec.single_observation_space.shape[0])
    # Seeded, the draws of a later unseeded reset are the same from the same seed.
    vec.reset(seed=3)
    again = robobo_lab.VectorEnv("collect", num_envs=2, reward="observation")
    again.reset(seed=3)
    assert np.array_equal(vec.reset()[0], again.reset()[0])
