"""Checkpoints: one ``.npz`` file holding a learner's value function, hyper-parameters, counters and RNG state.

File layout (readable by any numpy, ``allow_pickle=False``): every array is a plain npz entry, plus the entry
``_meta``, a uint8 array holding UTF-8 JSON with

* ``format`` = ``"fuzzy_q_ros.core.checkpoint"`` and ``version`` (:data:`FORMAT_VERSION`; a newer or older version is
  refused with a clear error),
* ``kind``: ``"full"`` (a :class:`~fuzzy_q_ros.core.rule_base.RuleBase`; arrays ``q`` (I_1, …, I_N, U), ``visits``,
  ``state_centres_<n>`` (I_n,), ``action_centres`` (U,)) or a kind a layer above registers with
  :func:`register_kind` when it is imported (``"reduced"``, ``"reduced_learning"``, each with its own arrays),
* for learner checkpoints: ``value_function`` (the value function's own metadata), ``config`` (the
  :class:`~fuzzy_q_ros.core.fuzzy_q_learning.FQLConfig` fields), ``rng`` (``Generator.bit_generator.state``),
  ``episode`` and ``global_step``, and optionally ``task``: a JSON object describing the task the learner was
  trained on (the navigation task stores ``{"robot": ...}``, the robot its actions command).

Writes are atomic: the file is written to a temporary file in the destination directory, flushed to disk and
renamed over the destination with ``os.replace``, so a crash or an error never leaves a half-written checkpoint and
an existing one stays intact. Reading a missing, truncated, corrupt, foreign or incompatible file raises
FuzzyQError naming the file and the problem.

Limits, checked from the zip directory and each entry's ``.npy`` header before any array is read into memory: at
most :data:`MAX_ENTRIES` entries, each one's size as stored equal to what its header declares (shape × item size),
at most :data:`MAX_CHECKPOINT_BYTES` of arrays in all once decompressed (a zip bomb is refused by its declared
sizes), every array of real floating point (:data:`ARRAY_KIND`), a metadata entry of at most
:data:`MAX_META_BYTES` holding strict JSON (no ``NaN`` or ``Infinity``), and
counters in ``[0, 2**63)``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner, ValueFunction
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.errors import FuzzyQError

MAX_CHECKPOINT_BYTES = 2**31
"""Bytes of all arrays of a checkpoint together, decompressed (the default full rule base needs about 34 MB)."""
MAX_META_BYTES = 2**24
MAX_ENTRIES = 4096
MAX_COUNTER = 2**63 - 1
ARRAY_KIND = "f"
"""The numpy dtype kind of every checkpoint array: real floating point (the format stores no integer counts, visit
counts are summed firing strengths). Integers, strings, complex numbers, booleans, dates and raw bytes are refused
from the header, before any reader would cast them."""
NPY_HEADER_READERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
FORMAT_NAME = "fuzzy_q_ros.core.checkpoint"
FORMAT_VERSION = 1
META_ENTRY = "_meta"

KindReader = Callable[[Mapping[str, np.ndarray], Mapping[str, Any], Path], ValueFunction]
"""Rebuilds the value function of one checkpoint kind from its ``(arrays, value-function metadata, path)``."""
READERS: dict[str, KindReader] = {}
"""Checkpoint kind -> its reader, filled by :func:`register_kind` from the module that defines the kind."""


def register_kind(kind: str, reader: KindReader) -> None:
    """Let :func:`load_learner` rebuild value functions of checkpoint ``kind`` with ``reader``.

    The layer that defines a kind registers it when its module is imported, so that the core never imports a layer
    above it; registering a kind again replaces its reader.
    """
    READERS[kind] = reader


def write_checkpoint(path: str | os.PathLike, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> Path:
    """Atomically write ``arrays`` and the JSON-able ``meta`` (which must name its ``kind``) to ``path``.

    ``format`` and ``version`` are added to the metadata. Returns the path written.
    """
    path = Path(path)
    if path.is_dir():
        raise FuzzyQError(f"checkpoint {path}: is a directory; give a file name (e.g. {path / 'checkpoint.npz'})")
    if "kind" not in meta:
        raise FuzzyQError(f"checkpoint {path}: metadata must name its kind (e.g. 'full' or 'reduced')")
    if META_ENTRY in arrays:
        raise FuzzyQError(f"checkpoint {path}: {META_ENTRY!r} is reserved for the metadata")
    try:
        text = json.dumps({"format": FORMAT_NAME, "version": FORMAT_VERSION, **meta}, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise FuzzyQError(f"checkpoint {path}: metadata is not JSON-able: {error}") from None
    entries = {name: np.asarray(array) for name, array in arrays.items()}
    if any(array.dtype == object for array in entries.values()):
        raise FuzzyQError(f"checkpoint {path}: object arrays cannot be stored without pickle")
    entries[META_ENTRY] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    if not path.parent.is_dir():
        raise FuzzyQError(f"checkpoint {path}: directory {path.parent} does not exist")
    temporary = None
    try:
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp", delete=False) as out:
            temporary = Path(out.name)
            np.savez(out, **entries)
            out.flush()
            os.fsync(out.fileno())
        os.replace(temporary, path)
    except BaseException:
        if temporary is not None:
            temporary.unlink(missing_ok=True)
        raise
    return path


def _reject_constant(name: str) -> None:
    raise ValueError(f"{name} is not allowed")


def check_archive(path: Path, archive: zipfile.ZipFile) -> None:
    """Refuse an archive whose directory or array headers exceed the limits (module docstring), reading only the
    headers."""
    infos = archive.infolist()
    if len(infos) > MAX_ENTRIES:
        raise FuzzyQError(f"checkpoint {path}: {len(infos)} entries, more than {MAX_ENTRIES}")
    total = 0
    for info in infos:
        if info.filename == META_ENTRY + ".npy":
            if info.file_size > MAX_META_BYTES:
                raise FuzzyQError(f"checkpoint {path}: metadata of {info.file_size} bytes, more than {MAX_META_BYTES}")
            continue
        total += info.file_size
        if total > MAX_CHECKPOINT_BYTES:
            raise FuzzyQError(f"checkpoint {path}: arrays of more than {MAX_CHECKPOINT_BYTES} bytes decompressed "
                              f"(entry {info.filename!r} declares {info.file_size}); refused before reading")
        with archive.open(info) as entry:
            try:
                read_header = NPY_HEADER_READERS.get(np.lib.format.read_magic(entry))
                if read_header is None:
                    raise ValueError("unsupported .npy format version")
                shape, _, dtype = read_header(entry)
            except (ValueError, OSError, EOFError, SyntaxError, TypeError) as error:
                raise FuzzyQError(f"checkpoint {path}: entry {info.filename!r} has no valid array header: "
                                  f"{error}") from None
            header = entry.tell()
        if dtype.hasobject:
            raise FuzzyQError(f"checkpoint {path}: entry {info.filename!r} holds objects (pickle), refused")
        if dtype.kind != ARRAY_KIND:
            raise FuzzyQError(f"checkpoint {path}: entry {info.filename!r} holds {dtype} values; a checkpoint's "
                              "arrays are real floating point")
        declared = math.prod(shape) * dtype.itemsize
        if declared + header != info.file_size:
            raise FuzzyQError(f"checkpoint {path}: entry {info.filename!r} declares shape {shape} of {dtype} "
                              f"({declared} bytes) but stores {info.file_size - header}")


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read every array and the metadata of a checkpoint, after checking the limits (module docstring) on its
    headers; FuzzyQError naming the file and the problem otherwise."""
    path = Path(path)
    meta = read_metadata(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files if name != META_ENTRY}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
        raise FuzzyQError(f"checkpoint {path}: not a readable npz file (truncated or corrupt?): {error}") from None
    return arrays, meta


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The metadata of a checkpoint, after checking the limits on its headers; no array is read."""
    path = Path(path)
    if not path.is_file():
        raise FuzzyQError(f"checkpoint {path}: no such file")
    try:
        with zipfile.ZipFile(path) as archive:
            check_archive(path, archive)
            try:
                with archive.open(META_ENTRY + ".npy") as entry:
                    raw = np.lib.format.read_array(entry, allow_pickle=False)
            except KeyError:
                raw = None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError) as error:
        raise FuzzyQError(f"checkpoint {path}: not a readable npz file (truncated or corrupt?): {error}") from None
    if raw is None or raw.dtype != np.uint8 or raw.ndim != 1:
        raise FuzzyQError(f"checkpoint {path}: no {META_ENTRY!r} metadata entry: not a fuzzy_q_ros checkpoint")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as error:
        raise FuzzyQError(f"checkpoint {path}: corrupt metadata: {error}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise FuzzyQError(f"checkpoint {path}: format is {meta.get('format') if isinstance(meta, dict) else meta!r}, "
                          f"expected {FORMAT_NAME!r}")
    if meta.get("version") != FORMAT_VERSION:
        raise FuzzyQError(f"checkpoint {path}: format version {meta.get('version')!r} is not supported by this "
                          f"fuzzy_q_ros (reads version {FORMAT_VERSION})")
    return meta


def counter(meta: Mapping[str, Any], key: str, path: Path) -> int:
    """The non-negative integer counter ``key`` of learner metadata (below 2**63)."""
    value = meta.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_COUNTER:
        raise FuzzyQError(f"checkpoint {path}: learner metadata {key!r} must be an integer in [0, {MAX_COUNTER}], "
                          f"got {value!r}")
    return value


class LearnerProgress(NamedTuple):
    """A learner's position in its run: learning steps and finished episodes."""

    global_step: int = 0
    episode: int = 0


def read_progress(path: str | os.PathLike) -> LearnerProgress:
    """The ``global_step`` and ``episode`` of a learner checkpoint, reading only its metadata."""
    path = Path(path)
    meta = read_metadata(path)
    return LearnerProgress(counter(meta, "global_step", path), counter(meta, "episode", path))


def kind_reader(kind: object, path: Path) -> KindReader:
    """The registered reader of checkpoint ``kind``; FuzzyQError naming the known kinds otherwise."""
    reader = READERS.get(kind) if isinstance(kind, str) else None
    if reader is None:
        raise FuzzyQError(f"checkpoint {path}: unknown kind {kind!r}; known: {sorted(READERS)} (a kind is known once "
                          f"the module defining it is imported)")
    return reader


def generator_from_state(state: object, path: Path) -> np.random.Generator:
    """A numpy Generator restored from ``bit_generator.state`` as stored in the metadata."""
    name = state.get("bit_generator") if isinstance(state, dict) else None
    bit_generator_class = getattr(np.random, name, None) if isinstance(name, str) else None
    if not (isinstance(bit_generator_class, type) and issubclass(bit_generator_class, np.random.BitGenerator)):
        raise FuzzyQError(f"checkpoint {path}: RNG state names no numpy bit generator: {name!r}")
    bit_generator = bit_generator_class()
    try:
        bit_generator.state = state
    except (TypeError, ValueError, KeyError) as error:
        raise FuzzyQError(f"checkpoint {path}: invalid RNG state: {error}") from None
    return np.random.Generator(bit_generator)


def save_learner(path: str | os.PathLike, learner: FuzzyQLearner, task: Mapping[str, Any] | None = None) -> Path:
    """Atomically write ``learner`` (value function, config, counters, RNG state) and the JSON-able ``task``
    description, if any, to ``path``; returns the path."""
    vf = learner.value_function
    meta = {
        **({"task": dict(task)} if task else {}),
        "kind": vf.checkpoint_kind,
        "value_function": vf.checkpoint_meta(),
        "config": learner.config.to_dict(),
        "rng": learner.rng.bit_generator.state,
        "episode": learner.episode,
        "global_step": learner.global_step,
    }
    return write_checkpoint(path, vf.checkpoint_arrays(), meta)


def read_task(path: str | os.PathLike) -> dict[str, Any]:
    """The ``task`` description of a learner checkpoint (``{}`` when it has none), reading only its metadata."""
    path = Path(path)
    task = read_metadata(path).get("task", {})
    if not isinstance(task, dict):
        raise FuzzyQError(f"checkpoint {path}: learner metadata 'task' must be a JSON object, got {task!r}")
    return task


def load_learner(path: str | os.PathLike) -> FuzzyQLearner:
    """Rebuild the learner saved by :func:`save_learner`: same value function, config, counters and RNG stream."""
    path = Path(path)
    arrays, meta = read_checkpoint(path)
    try:
        config = FQLConfig.from_dict(meta["config"])
        value_meta, rng_state = meta["value_function"], meta["rng"]
        episode, global_step = counter(meta, "episode", path), counter(meta, "global_step", path)
    except KeyError as error:
        raise FuzzyQError(f"checkpoint {path}: missing learner metadata {error}") from None
    except (TypeError, ValueError, OverflowError) as error:
        raise FuzzyQError(f"checkpoint {path}: invalid learner metadata: {error}") from None
    value_function = kind_reader(meta.get("kind"), path)(arrays, value_meta, path)
    learner = FuzzyQLearner(value_function, config, generator_from_state(rng_state, path))
    learner.episode, learner.global_step = episode, global_step
    return learner


register_kind(RuleBase.checkpoint_kind, RuleBase.from_checkpoint)
