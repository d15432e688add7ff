"""Checkpoints: bit-exact round trip (q, visits, counters, RNG stream), atomic writes, clear rejection of bad files."""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from fuzzy_q_ros.core.checkpoint import FORMAT_NAME, load_learner, read_checkpoint, save_learner, write_checkpoint
from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError

TrainedLearner = Callable[..., FuzzyQLearner]


def test_round_trip_is_bit_exact_and_the_rng_continues(tmp_path: Path, trained_learner: TrainedLearner) -> None:
    learner = trained_learner()
    path = save_learner(tmp_path / "fql.npz", learner)
    loaded = load_learner(path)
    for name in ("q", "visits"):
        original, restored = getattr(learner.value_function, name), getattr(loaded.value_function, name)
        assert restored.dtype == original.dtype and restored.shape == original.shape
        assert restored.tobytes() == original.tobytes()
    assert loaded.value_function.partitions == learner.value_function.partitions
    assert loaded.value_function.action_partition == learner.value_function.action_partition
    assert loaded.config == learner.config
    assert (loaded.episode, loaded.global_step) == (learner.episode, learner.global_step) == (10, 300)
    states = np.random.default_rng(5).uniform([0, -1, 0], [1, 1, 2], size=(50, 3))
    assert [learner.act(s) for s in states] == [loaded.act(s) for s in states]
    assert learner.rng.random() == loaded.rng.random()


def test_the_q_tensor_is_readable_by_plain_numpy(tmp_path: Path, trained_learner: TrainedLearner) -> None:
    learner = trained_learner()
    path = save_learner(tmp_path / "fql.npz", learner)
    with np.load(path, allow_pickle=False) as archive:
        np.testing.assert_array_equal(archive["q"], learner.value_function.q)
        meta = json.loads(archive["_meta"].tobytes())
    assert meta["format"] == FORMAT_NAME and meta["version"] == 1 and meta["kind"] == "full"
    assert not list(tmp_path.glob(".*.tmp"))


def overwrite_entry(path: Path, arrays: dict, meta: dict) -> None:
    """Write a checkpoint-like npz directly (bypassing validation) to forge bad files."""
    entries = dict(arrays)
    entries["_meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with path.open("wb") as out:
        np.savez(out, **entries)


def test_bad_files_are_rejected_with_the_file_named(tmp_path: Path, trained_learner: TrainedLearner) -> None:
    good = save_learner(tmp_path / "good.npz", trained_learner())
    arrays, meta = read_checkpoint(good)
    raw = good.read_bytes()
    cases = {
        "missing.npz": None,
        "truncated.npz": raw[: len(raw) // 2],
        "garbage.npz": b"not a zip file at all" * 10,
        "empty.npz": b"",
    }
    for name, content in cases.items():
        if content is not None:
            (tmp_path / name).write_bytes(content)
    forged = {
        "no_meta.npz": (arrays, None),
        "foreign.npz": (arrays, {**meta, "format": "something.else"}),
        "newer.npz": (arrays, {**meta, "version": 2}),
        "kind.npz": (arrays, {**meta, "kind": "sparse-magic"}),
        "shape.npz": ({**arrays, "q": arrays["q"][:, :2]}, meta),
        "visits.npz": ({**arrays, "visits": arrays["visits"][..., :3]}, meta),
        "no_q.npz": ({k: v for k, v in arrays.items() if k != "q"}, meta),
        "config.npz": (arrays, {**meta, "config": {**meta["config"], "discount": 7.0}}),
        "rng.npz": (arrays, {**meta, "rng": {"bit_generator": "NoSuchGenerator"}}),
    }
    for name, (entries, forged_meta) in forged.items():
        if forged_meta is None:
            with (tmp_path / name).open("wb") as out:
                np.savez(out, **entries)
        else:
            overwrite_entry(tmp_path / name, entries, forged_meta)
    messages = {
        "missing.npz": "no such file", "truncated.npz": "truncated or corrupt", "garbage.npz": "truncated or corrupt",
        "empty.npz": "truncated or corrupt", "no_meta.npz": "not a fuzzy_q_ros checkpoint", "foreign.npz": "format",
        "newer.npz": "version 2", "kind.npz": "unknown kind", "shape.npz": "shape", "visits.npz": "shape",
        "no_q.npz": "missing entry 'q'", "config.npz": "FQLConfig.discount", "rng.npz": "bit generator",
    }
    for name, message in messages.items():
        with pytest.raises(FuzzyQError, match=message) as error:
            load_learner(tmp_path / name)
        assert name in str(error.value)


def test_a_failed_write_leaves_the_existing_checkpoint_intact(tmp_path: Path, trained_learner: TrainedLearner) -> None:
    path = save_learner(tmp_path / "fql.npz", trained_learner(0))
    before = path.read_bytes()
    with pytest.raises(FuzzyQError, match="JSON"):
        write_checkpoint(path, {"q": np.zeros(3)}, {"kind": "full", "bad": object()})
    with pytest.raises(FuzzyQError, match="pickle"):
        write_checkpoint(path, {"q": np.array([object()])}, {"kind": "full"})
    with pytest.raises(FuzzyQError, match="kind"):
        write_checkpoint(path, {"q": np.zeros(3)}, {})
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fql.npz"]
    (tmp_path / "corrupt.npz").write_bytes(before[:100])
    with pytest.raises(FuzzyQError):
        load_learner(tmp_path / "corrupt.npz")
    assert path.read_bytes() == before
    save_learner(path, trained_learner(1))
    assert path.read_bytes() != before
    assert zipfile.is_zipfile(path)


def test_generic_checkpoint_round_trip_for_other_kinds(tmp_path: Path) -> None:
    arrays = {"core": np.arange(6.0).reshape(2, 3), "basis_0": np.eye(2)}
    path = write_checkpoint(tmp_path / "reduced.npz", arrays, {"kind": "reduced", "ranks": [2, 3]})
    read_arrays, meta = read_checkpoint(path)
    assert meta["kind"] == "reduced" and meta["ranks"] == [2, 3]
    assert sorted(read_arrays) == ["basis_0", "core"]
    np.testing.assert_array_equal(read_arrays["core"], arrays["core"])
