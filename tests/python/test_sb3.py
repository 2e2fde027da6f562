"""Stable-Baselines3 trains on a wiresort env and on the native vector env (a smoke test: a few
thousand steps without error, not a result)."""

import gymnasium as gym
import numpy as np
import pytest

import wiresort

sb3 = pytest.importorskip("stable_baselines3")


def test_sac_on_a_gym_env():
    env = gym.make("wiresort/Sticks-N1-v0", horizon=100)
    model = sb3.SAC("MlpPolicy", env, learning_starts=200, batch_size=64, policy_kwargs={"net_arch": [64, 64]},
                    train_freq=4, seed=0, device="cpu")
    model.learn(2_000)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (7,) and np.all(np.abs(action) <= 1)


def test_ppo_on_the_native_vector_env():
    from wiresort.sb3 import WireSortSb3VecEnv

    venv = WireSortSb3VecEnv(num_envs=4, objects=1, horizon=50)
    model = sb3.PPO("MlpPolicy", venv, n_steps=128, batch_size=128, n_epochs=2, seed=0, device="cpu",
                    policy_kwargs={"net_arch": [64, 64]})
    model.learn(2_048)
    report = wiresort.evaluate(lambda o: model.predict(o, deterministic=True)[0], wiresort.WireSortEnv(horizon=50),
                               episodes=2, seed=1)
    assert report["episodes"] == 2 and 0.0 <= report["success_rate"] <= 1.0
