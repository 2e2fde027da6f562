"""robomimic's own loader (the released package) reads a collected dataset: SequenceDataset over
`data/demo_i/obs/<key>` yields batches with the documented shapes."""

import json

import numpy as np
import pytest

import wiresort

SequenceDataset = pytest.importorskip("robomimic.utils.dataset").SequenceDataset
ObsUtils = pytest.importorskip("robomimic.utils.obs_utils")


@pytest.mark.parametrize("task, objects", [("sticks", 2), ("cables", 1)])
def test_sequence_dataset_reads_a_collected_file(tmp_path, task, objects):
    path = tmp_path / "demos.h5"
    wiresort.collect(path, 3, task=task, objects=objects, seed=1, workers=2)
    meta, demos = wiresort.read_dataset(path)
    fields = meta["obs_layout"]["fields"]
    keys = [f["name"] for f in fields]
    widths = {f["name"]: f["end"] - f["start"] for f in fields}
    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": keys, "rgb": []}})
    seq = 10
    ds = SequenceDataset(
        hdf5_path=str(path),
        obs_keys=keys,
        dataset_keys=("actions", "rewards", "dones"),
        seq_length=seq,
        pad_seq_length=True,
        hdf5_cache_mode="low_dim",
        hdf5_use_swmr=False,
        filter_by_attribute=None,
        load_next_obs=True,
    )
    assert len(ds) == sum(d["actions"].shape[0] for d in demos)
    batch = ds[0]
    assert batch["actions"].shape == (seq, 7) and batch["rewards"].shape == (seq,)
    for k in keys:
        assert batch["obs"][k].shape == (seq, widths[k]), k
        assert batch["next_obs"][k].shape == (seq, widths[k]), k
    # The same numbers as our reader: the first sequence of demo 0, field by field.
    flat = np.concatenate([batch["obs"][k] for k in keys], axis=1)
    np.testing.assert_array_equal(flat, demos[0]["obs"][:seq])
    np.testing.assert_array_equal(batch["actions"], demos[0]["actions"][:seq])
    env_args = json.loads(ds.hdf5_file["data"].attrs["env_args"])
    assert env_args["env_kwargs"]["sticks"] == objects
    train = SequenceDataset(hdf5_path=str(path), obs_keys=keys, dataset_keys=("actions",), seq_length=1,
                            hdf5_use_swmr=False, filter_by_attribute="train", load_next_obs=False)
    assert 0 < len(train) < len(ds)
