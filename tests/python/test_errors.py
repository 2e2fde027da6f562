"""Bad input raises Python exceptions with the CLI's messages; the interpreter never crashes."""

import gymnasium as gym
import numpy as np
import pytest

import wiresort


@pytest.fixture
def env():
    e = gym.make("wiresort/Sticks-N1-v0")
    e.reset(seed=0)
    return e


def test_wrong_action_shape(env):
    with pytest.raises(ValueError, match=r"action has 6 values, expected 7"):
        env.step(np.zeros(6, np.float32))
    with pytest.raises(ValueError, match=r"action has shape \(7, 1\), expected \(7,\)"):
        env.step(np.zeros((7, 1), np.float32))


def test_wrong_action_dtype(env):
    with pytest.raises(ValueError, match="dtype <U1"):
        env.step(np.array(list("abcdefg")))


def test_nan_action(env):
    a = np.zeros(7, np.float32)
    a[2] = np.nan
    with pytest.raises(ValueError, match=r"action value 2 \(dz\) is NaN: actions must be finite"):
        env.step(a)


def test_vector_env_checks_every_row_before_stepping():
    venv = wiresort.WireSortVectorEnv(num_envs=2, threads=1)
    venv.reset(seed=0)
    a = np.zeros((2, 7), np.float32)
    a[1, 6] = np.inf
    with pytest.raises(ValueError, match=r"action value 6 \(grip\) is inf"):
        venv.step(a)
    assert venv.native.episodes() == [0, 0]
    with pytest.raises(ValueError, match=r"expected \(2, 7\)"):
        venv.step(np.zeros((3, 7), np.float32))


def test_unknown_and_bad_config_fields():
    with pytest.raises(ValueError, match="unknown field `horizn`"):
        gym.make("wiresort/Sticks-N1-v0", horizn=10)
    with pytest.raises(ValueError, match=r"config field `horizon`"):
        wiresort.make_config(horizon=0)
    with pytest.raises(ValueError, match="task: unknown variant `rope`"):
        wiresort.make_config("rope")


def test_the_object_count_under_any_name_takes_that_counts_defaults():
    with pytest.raises(ValueError, match=r"config field `wires`: 9 is not in 1..=8"):
        gym.make("wiresort/Wires-N2-v0", wires=9)
    with pytest.raises(ValueError, match=r"given twice"):
        wiresort.make_config("cables", 2, wires=3, sticks=3)
    three = wiresort.make_config("cables", 2, wires=3)
    assert three == wiresort.make_config("cables", 3)
    assert three["cables"]["comb"] == "solid" and three["horizon"] == 550


def test_step_after_the_end_and_before_reset():
    env = wiresort.WireSortEnv(horizon=1)
    with pytest.raises(ValueError, match="call reset first"):
        env.step(np.zeros(7, np.float32))
    env.reset(seed=0)
    env.step(np.zeros(7, np.float32))
    with pytest.raises(ValueError, match="call reset first"):
        env.step(np.zeros(7, np.float32))


def test_missing_checkpoint_and_dataset(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        wiresort.Policy(tmp_path / "nowhere")
    with pytest.raises(FileNotFoundError, match="no such file"):
        wiresort.read_dataset(tmp_path / "missing.h5")


def test_corrupt_dataset_and_checkpoint_for_another_task(tmp_path, root):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not an hdf5 file")
    with pytest.raises(ValueError, match="bad.h5"):
        wiresort.read_dataset(bad)
    policy = wiresort.Policy(root / "results/n1_mlp_obs_dart")
    with pytest.raises(ValueError, match="trained on"):
        policy.act(np.zeros(70, np.float32))
    with pytest.raises(ValueError, match="trained on the sticks task with 1"):
        wiresort.evaluate(policy, wiresort.WireSortEnv(objects=2), episodes=1)
    with pytest.raises(ValueError, match="trained on the sticks task with 1"):
        wiresort.evaluate(policy, gym.make("wiresort/Sticks-N2-v0"), episodes=1)


def test_a_phase_source_names_a_real_detector_for_a_phase_policy(tmp_path, root):
    run, detector = root / "results/n2_random_mlp_obsphase_200_gmm2_ens3", root / "results/n2_phase_gru_200_noise0.1"
    with pytest.raises(ValueError, match="phase source `oracle`"):
        wiresort.Policy(run, phase_source="oracle")
    with pytest.raises(ValueError, match="need a detector"):
        wiresort.Policy(run, phase_source="learned")
    with pytest.raises(ValueError, match="the detector would not be used"):
        wiresort.Policy(run, phase_source="tracker", phase_model=detector)
    with pytest.raises(FileNotFoundError, match="nowhere"):
        wiresort.Policy(run, phase_model=tmp_path / "nowhere")
    with pytest.raises(ValueError, match="no detector.json there"):
        wiresort.Policy(run, phase_model=tmp_path)
    with pytest.raises(ValueError, match="takes no phase context"):
        wiresort.Policy(root / "results/n1_mlp_obs_dart", phase_model=detector)


def test_an_existing_dataset_is_not_replaced_and_the_error_says_how(tmp_path):
    out = tmp_path / "d.h5"
    wiresort.collect(str(out), 1, objects=1, seed=3)
    with pytest.raises(ValueError, match=r"d\.h5: already exists; .*overwrite=True"):
        wiresort.collect(str(out), 1, objects=1, seed=3)
    wiresort.collect(str(out), 1, objects=1, seed=3, overwrite=True)
