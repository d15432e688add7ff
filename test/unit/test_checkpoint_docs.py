"""docs/checkpoint.md and the checkpoint writer name the same keys: the ``_meta`` table, the ``config`` fields and the
entries of the ``full`` kind, read from the page and from a checkpoint written now."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np

from fuzzy_q_ros.core.checkpoint import save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.navigation.state import StateDesign

PAGE = Path(__file__).resolve().parents[2] / "docs" / "checkpoint.md"


def _section(title: str) -> str:
    text = PAGE.read_text()
    found = re.search(rf"^## {re.escape(title)}.*?\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert found is not None, f"docs/checkpoint.md has no section '## {title}'"
    return found.group(1)


def _first_column(section: str) -> list[str]:
    """The backticked names in the first column of a section's table (``basis_<n>`` stays a pattern)."""
    return re.findall(r"^\| `([^`]+)`", section, re.M)


def _written(tmp_path: Path) -> tuple[dict, set[str]]:
    learner = FuzzyQLearner(StateDesign(sectors=2, memory=False, actions=4).rule_base(), FQLConfig(seed=2))
    path = save_learner(tmp_path / "c.npz", learner, task={"robot": "omni"})
    with np.load(path, allow_pickle=False) as stored:
        meta = json.loads(stored["_meta"].tobytes().decode("utf-8"))
        return meta, set(stored.files) - {"_meta"}


def test_the_meta_table_names_every_key_the_writer_writes(tmp_path: Path) -> None:
    meta, _ = _written(tmp_path)
    assert sorted(_first_column(_section("`_meta`"))) == sorted(meta)


def test_the_config_row_lists_every_fqlconfig_field(tmp_path: Path) -> None:
    meta, _ = _written(tmp_path)
    row = next(line for line in _section("`_meta`").splitlines() if line.startswith("| `config` |"))
    documented = re.findall(r"`(\w+)`", row.split("|")[2].split(":", 1)[1])
    fields = [field.name for field in dataclasses.fields(FQLConfig)]
    assert documented == fields == list(meta["config"]), "docs/checkpoint.md's config fields, in the writer's order"


def test_the_full_kind_table_names_every_array(tmp_path: Path) -> None:
    _, arrays = _written(tmp_path)
    patterns = [re.escape(name).replace(re.escape("<n>"), r"\d+") for name in
                _first_column(_section("Kind `full`"))]
    unmatched = sorted(name for name in arrays if not any(re.fullmatch(pattern, name) for pattern in patterns))
    assert unmatched == [], "arrays the full kind writes that docs/checkpoint.md does not name"
    assert all(any(re.fullmatch(pattern, name) for name in arrays) for pattern in patterns), \
        "docs/checkpoint.md names arrays the full kind does not write"
