"""The same seeds and actions give bit-identical observations through Python and through Rust."""

import numpy as np

import wiresort


def test_observations_are_bit_identical_to_the_cli_rollout(cli, tmp_path):
    for task, n in [("sticks", 2), ("cables", 1)]:
        actions = np.random.default_rng(n).uniform(-1, 1, (12, 7)).astype(np.float32)
        np.save(tmp_path / "a.npy", actions.astype(np.float64))
        out = tmp_path / f"{task}.npy"
        cli("env", "rollout", "--task", task, "--sticks", n, "--seed", 9, "--actions", tmp_path / "a.npy", "--out", out)
        rust = np.load(out)
        env = wiresort.WireSortEnv(task, n)
        py = [env.reset(seed=9)[0]]
        for a in actions:
            py.append(env.step(a)[0])
        assert rust.shape == (len(actions) + 1, env.observation_space.shape[0])
        np.testing.assert_array_equal(rust.astype(np.float32), np.stack(py))
