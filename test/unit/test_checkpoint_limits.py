"""Hostile checkpoint files: sizes and metadata are checked from the zip directory and the array headers before any
array is read into memory, so each is refused with a FuzzyQError naming the file (exit 2 from the CLI, no
traceback), and the input is left as it was."""

from __future__ import annotations

import io
import json
import re
import subprocess
import tracemalloc
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.benchmarks._hostile import NOT_REAL_DTYPES
from fuzzy_q_ros.core import checkpoint
from fuzzy_q_ros.core.checkpoint import load_learner, read_checkpoint, read_metadata, read_progress, save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.hosvd import reduce_rule_base

FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]


def entries_of(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {info.filename: archive.read(info) for info in archive.infolist()}


def write_zip(path: Path, entries: dict[str, bytes], compression: int = zipfile.ZIP_STORED) -> Path:
    with zipfile.ZipFile(path, "w", compression=compression) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    return path


def npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def meta_entry(text: str) -> bytes:
    return npy(np.frombuffer(text.encode(), dtype=np.uint8))


@pytest.fixture
def good(tmp_path: Path, trained_learner: Callable[..., FuzzyQLearner]) -> Path:
    return save_learner(tmp_path / "good.npz", trained_learner())


def refused(path: Path, match: str) -> None:
    before = path.read_bytes()
    with pytest.raises(FuzzyQError, match=match) as raised:
        load_learner(path)
    assert str(path) in str(raised.value)
    assert path.read_bytes() == before, "the input is left as it was"


@pytest.mark.parametrize("constant", ["Infinity", "-Infinity", "NaN"])
def test_non_finite_numbers_in_the_metadata_are_refused(good: Path, tmp_path: Path, constant: str) -> None:
    entries = entries_of(good)
    meta = json.loads(np.lib.format.read_array(io.BytesIO(entries["_meta.npy"])).tobytes())
    text = json.dumps(meta).replace(f'"episode": {meta["episode"]}', f'"episode": {constant}')
    assert constant in text
    bad = write_zip(tmp_path / "bad.npz", {**entries, "_meta.npy": meta_entry(text)})
    refused(bad, f"corrupt metadata: {constant} is not allowed")


@pytest.mark.parametrize(("value", "match"), [(10**400, "must be an integer"), (-1, "must be an integer"),
                                               (1.5, "must be an integer"), (True, "must be an integer")])
def test_counters_out_of_range_are_refused(good: Path, tmp_path: Path, value: object, match: str) -> None:
    entries = entries_of(good)
    meta = json.loads(np.lib.format.read_array(io.BytesIO(entries["_meta.npy"])).tobytes())
    meta["global_step"] = value
    bad = write_zip(tmp_path / "bad.npz", {**entries, "_meta.npy": meta_entry(json.dumps(meta))})
    refused(bad, f"'global_step' {match}")
    with pytest.raises(FuzzyQError, match=match):
        read_progress(bad)


def test_an_entry_declaring_more_elements_than_it_stores_is_refused_before_reading(good: Path,
                                                                                  tmp_path: Path) -> None:
    entries = entries_of(good)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**13,)})
    bad = write_zip(tmp_path / "bad.npz", {**entries, "q.npy": header.getvalue() + b"\0" * 64})
    refused(bad, r"entry 'q.npy' declares shape \(10000000000000,\) of float64 \(80000000000000 bytes\) but "
                 "stores 64")


def test_a_zip_bomb_is_refused_by_its_declared_size_without_the_memory(good: Path, tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(checkpoint, "MAX_CHECKPOINT_BYTES", 2**24)
    entries = entries_of(good)
    bomb = write_zip(tmp_path / "bomb.npz", {**entries, "filler.npy": npy(np.zeros(2**23))},
                     compression=zipfile.ZIP_DEFLATED)
    assert bomb.stat().st_size < 2**20 < 2**26 == 8 * 2**23
    tracemalloc.start()
    try:
        refused(bomb, "arrays of more than 16777216 bytes decompressed")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2**22, f"{peak} bytes were allocated while refusing a 64 MiB entry"


def test_object_arrays_and_unknown_npy_versions_are_refused(good: Path, tmp_path: Path) -> None:
    entries = entries_of(good)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "|O", "fortran_order": False, "shape": (1,)})
    refused(write_zip(tmp_path / "objects.npz", {**entries, "x.npy": header.getvalue() + b"\0" * 8}),
            "holds objects")
    refused(write_zip(tmp_path / "version.npz", {**entries, "x.npy": b"\x93NUMPY\x07\x00" + b"\0" * 64}),
            "no valid array header")


def test_metadata_is_read_without_the_arrays(good: Path) -> None:
    meta = read_metadata(good)
    assert meta["kind"] == "full"
    assert read_progress(good) == (meta["global_step"], meta["episode"]) == (300, 10)
    arrays, again = read_checkpoint(good)
    assert again == meta and "_meta" not in arrays


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory, trained_learner: Callable[..., FuzzyQLearner]) -> Path:
    return save_learner(tmp_path_factory.mktemp("pristine") / "good.npz", trained_learner())


@settings(max_examples=60, deadline=None)
@given(data=st.binary(max_size=400), cut=st.integers(0, 10_000))
def test_any_damage_to_a_checkpoint_is_a_clean_error(pristine: Path, data: bytes, cut: int) -> None:
    damaged = pristine.with_name("damaged.npz")
    raw = pristine.read_bytes()
    cut = min(cut, len(raw))
    damaged.write_bytes(raw[:cut] + data + raw[cut + len(data):])
    try:
        load_learner(damaged)
    except FuzzyQError as error:
        assert str(damaged) in str(error)


def test_compress_out_a_directory_exits_2_without_traceback(good: Path, tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    done = fuzzy_q("compress", "--checkpoint", good, "--ranks", "2,2,1,3", "--out", tmp_path)
    assert done.returncode == 2, done.stderr
    assert "is a directory" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize("dtype", NOT_REAL_DTYPES)
def test_arrays_that_are_not_real_numbers_are_refused_naming_the_entry(good: Path, tmp_path: Path, dtype: str,
                                                                        fuzzy_q: FuzzyQ) -> None:
    """``q`` stored as strings, complex numbers or integers was once cast by the readers (a ComplexWarning at most)
    and accepted by eval, compress, the learner and policy_node: every reader goes through this check (the format
    stores no integer array)."""
    entries = entries_of(good)
    q = np.load(io.BytesIO(entries["q.npy"]))
    entries["q.npy"] = npy(np.zeros(q.shape, dtype=dtype))
    forged = write_zip(tmp_path / "forged.npz", entries)
    refused(forged, re.escape(f"entry 'q.npy' holds {np.dtype(dtype)} values"))
    done = fuzzy_q("compress", "--checkpoint", forged, "--ranks", "2,2,1,3", "--out", tmp_path / "out.npz")
    assert done.returncode == 2 and "entry 'q.npy'" in done.stderr and "Traceback" not in done.stderr, done.stderr


@pytest.fixture
def reduced(tmp_path: Path, trained_learner: Callable[..., FuzzyQLearner]) -> Path:
    """A checkpoint of kind ``reduced`` (ranks 2, 2, 1, 3) of the trained rule base."""
    learner = trained_learner()
    rule_base = learner.value_function
    reduced = reduce_rule_base(rule_base.q, rule_base.partitions, rule_base.action_partition, ranks=(2, 2, 1, 3))
    return save_learner(tmp_path / "reduced.npz", FuzzyQLearner(reduced, learner.config, learner.rng))


@pytest.mark.parametrize(("entry", "shape"), [("q", (4, 4, 2, 5)), ("q", (3, 4, 2, 5, 1)), ("basis_0", (3, 2, 1)),
                                              ("singular_values_1", (5,)), ("singular_values_3", (5, 1))])
def test_reduced_arrays_of_other_shapes_than_the_partitions_imply_are_refused(
        reduced: Path, tmp_path: Path, entry: str, shape: tuple[int, ...]) -> None:
    """A reduced checkpoint's ``q`` (what a plain numpy reader takes for the consequents), bases and singular values
    of shapes its partitions deny were accepted: the reader ignored ``q`` and read a basis by its first and last
    axes."""
    entries = entries_of(reduced)
    entries[f"{entry}.npy"] = npy(np.zeros(shape))
    refused(write_zip(tmp_path / "forged.npz", entries), re.escape(f"entry {entry!r} has shape {shape}"))


def test_a_reduced_checkpoint_of_the_right_shapes_loads(reduced: Path) -> None:
    assert load_learner(reduced).value_function.ranks == (2, 2, 1, 3)
