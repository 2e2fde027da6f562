"""Datasets from Python (byte-identical to the CLI, readable as NumPy and by h5py) and
committed checkpoints evaluated from Python (the same numbers as `wiresort eval`)."""

import json

import numpy as np
import pytest

import wiresort


def test_collect_is_byte_identical_to_the_cli_and_reads_into_numpy(cli, tmp_path):
    py_file, cli_file = tmp_path / "py.h5", tmp_path / "cli.h5"
    report = wiresort.collect(py_file, 2, objects=2, order="random", seed=4, workers=1)
    assert report["demos"] == 2 and py_file.exists()
    cli("collect", "--sticks", 2, "--episodes", 2, "--order", "random", "--seed", 4, "--workers", 2, "--out", cli_file)
    assert py_file.read_bytes() == cli_file.read_bytes()
    meta, demos = wiresort.read_dataset(py_file)
    assert meta["env_config"]["sticks"] == 2 and meta["order_mode"] == "random"
    for demo in demos:
        t = demo["actions"].shape[0]
        assert demo["obs"].shape == demo["next_obs"].shape == (t, 70) and demo["obs"].dtype == np.float32
        assert demo["actions"].shape == (t, 7) and demo["rewards"].shape == (t,)
        assert demo["phase"].dtype == np.uint8 and demo["dones"][-1] == 1 and demo["episode_success"]
        assert demo["states"].dtype == np.float64 and demo["states"].shape[0] == t


def test_h5py_reads_the_same_arrays(tmp_path):
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "d.h5"
    wiresort.collect(path, 1, seed=2, workers=1)
    meta, demos = wiresort.read_dataset(path)
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f["data/demo_0/actions"][()], demos[0]["actions"])
        for field in meta["obs_layout"]["fields"]:
            a, b = field["start"], field["end"]
            np.testing.assert_array_equal(f["data/demo_0/obs"][field["name"]][()], demos[0]["obs"][:, a:b])


@pytest.mark.parametrize("run", ["results/n1_mlp_obs_dart", "results/w1_mlp_obs"])
def test_a_committed_checkpoint_reproduces_wiresort_eval(cli, root, run):
    path = root / run
    policy = wiresort.Policy(path)
    ours = wiresort.evaluate(policy, episodes=6, seed=1000, workers=2)
    theirs = json.loads(cli("eval", "--checkpoint", path, "--episodes", 6, "--seed", 1000, "--json"))
    assert ours["success_rate"] == theirs["success_rate"] and ours["per_episode"] == theirs["per_episode"]
    # The Python loop over the same seeds (what any callable policy gets) gives the same episodes.
    loop = wiresort.evaluate(lambda obs: policy.act(obs), policy.make_env(), episodes=3, seed=1000)
    loop_policy = wiresort._evaluate_loop(policy, policy.make_env(), 3, 1000)
    for a, b in zip(loop_policy["per_episode"], theirs["per_episode"][:3]):
        assert a["seed"] == b["seed"] and a["success"] == b["success"] and a["length"] == b["length"]
        assert a["ret"] == pytest.approx(b["ret"], rel=1e-9)
    assert loop["episodes"] == 3


def test_an_obs_phase_policy_takes_its_context_from_a_learned_detector(cli, root):
    run, detector = root / "results/n2_random_mlp_obsphase_200_gmm2_ens3", root / "results/n2_phase_gru_200_noise0.1"
    policy = wiresort.Policy(run, phase_model=detector)
    assert "task='sticks', objects=2, phase_source=None, phase_model=" in repr(policy)
    ours = wiresort.evaluate(policy, episodes=4, seed=1000, workers=2)
    theirs = json.loads(cli("eval", "--checkpoint", run, "--phase-model", detector, "--episodes", 4, "--seed", 1000,
                            "--json"))
    assert ours["per_episode"] == theirs["per_episode"]
    # Stepped from Python, the policy feeds the same detector: the same episodes.
    loop = wiresort._evaluate_loop(policy, policy.make_env(), 2, 1000)
    for a, b in zip(loop["per_episode"], theirs["per_episode"]):
        assert (a["seed"], a["success"], a["length"]) == (b["seed"], b["success"], b["length"])
    # The source is what changes the episodes: the tracker's context gives others.
    tracker = wiresort.evaluate(wiresort.Policy(run, phase_source="tracker"), episodes=4, seed=1000, workers=2)
    assert tracker["per_episode"] != ours["per_episode"]
