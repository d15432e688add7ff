"""The package metadata is coherent: package.xml, setup.py's console scripts, the installed version."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from importlib.metadata import entry_points, version
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]


def test_package_xml_names_the_package() -> None:
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "fuzzy_q_ros"
    assert root.find("export/build_type").text == "ament_python"
    assert {"rclpy", "sensor_msgs", "geometry_msgs", "std_msgs", "rosgraph_msgs"} <= {
        dep.text for dep in root.findall("exec_depend")
    }


def test_version_has_one_source(fuzzy_q: FuzzyQ) -> None:
    xml_version = ET.parse(ROOT / "package.xml").getroot().findtext("version")
    assert version("fuzzy_q_ros") == xml_version
    out = fuzzy_q("--version")
    assert out.returncode == 0
    assert out.stdout.strip() == f"fuzzy_q {xml_version}"


def test_every_console_script_resolves_to_a_callable() -> None:
    scripts = [ep for ep in entry_points(group="console_scripts") if ep.dist and ep.dist.name == "fuzzy_q_ros"]
    assert "fuzzy_q" in {ep.name for ep in scripts}
    for ep in scripts:
        module_name, _, attr = ep.value.partition(":")
        assert callable(getattr(importlib.import_module(module_name), attr)), ep.value


def test_packages_import_without_rclpy() -> None:
    code = (
        "import sys; sys.modules['rclpy'] = None\n"
        "import fuzzy_q_ros, sim_node, msg_tools\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


COMMANDS = {"bag", "bench", "compress", "eval", "sweep", "topic", "train"}
"""The sub-commands the README documents."""


@pytest.mark.slow
def test_cli_help_lists_every_command_and_each_has_its_own_help(fuzzy_q: FuzzyQ) -> None:
    out = fuzzy_q("--help")
    assert out.returncode == 0, out.stderr
    listed = set(re.findall(r"^    (\w+)  ", out.stdout, re.MULTILINE))
    assert listed == COMMANDS
    for command in sorted(COMMANDS):
        help_text = fuzzy_q(command, "--help")
        assert help_text.returncode == 0, help_text.stderr
        assert help_text.stdout.startswith(f"usage: fuzzy_q {command} "), help_text.stdout
