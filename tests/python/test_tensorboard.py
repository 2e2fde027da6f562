"""Training runs write TensorBoard event files that TensorBoard's own reader loads: the same
numbers as metrics.jsonl, at the epochs (BC) or env steps (residual / SAC) they were logged."""

import json

import pytest

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import wiresort


def _scalars(run_dir):
    acc = EventAccumulator(str(run_dir))
    acc.Reload()
    return acc, {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_a_bc_run_shows_its_losses_in_tensorboard(cli, tmp_path):
    data = tmp_path / "demos.h5"
    wiresort.collect(str(data), 3, objects=1, seed=5)
    run = tmp_path / "bc"
    cli("train", "bc", "--dataset", data, "--out", run, "--epochs", "3", "--hidden", "16,16", "--threads", "1")
    _, scalars = _scalars(run)
    lines = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [s for s, _ in scalars["train_loss"]] == [1, 2, 3]
    for (step, value), line in zip(scalars["valid_loss"], lines):
        assert step == line["epoch"]
        assert value == pytest.approx(line["valid_loss"], rel=1e-6)
    assert {"train_loss", "valid_loss", "lr", "best"} <= set(scalars)

    # --no-tensorboard writes none; a run started over keeps none of the old curves.
    quiet = tmp_path / "bc_off"
    cli("--no-tensorboard", "train", "bc", "--dataset", data, "--out", quiet, "--epochs", "1", "--hidden", "16,16", "--threads", "1")
    assert not list(quiet.glob("events.out.tfevents.*"))
    cli("train", "bc", "--dataset", data, "--out", run, "--epochs", "1", "--hidden", "16,16", "--threads", "1", "--force")
    assert len(list(run.glob("events.out.tfevents.*"))) == 1
    _, scalars = _scalars(run)
    assert [s for s, _ in scalars["train_loss"]] == [1]
