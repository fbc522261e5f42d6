"""Shared fixtures: paths, the bundled gearbox, scenario files written on the fly.

DDS of the whole test session: this machine's loopback and one domain of its own (from the
process id, so that two sessions at once do not hear each other), set before any test module
imports rclpy; the processes the tests start inherit it.
"""
import os
from pathlib import Path

import pytest
import yaml

from pgbox_sim.model.gearbox_file import load_gearbox

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "test" / "data"
CONFIG = ROOT / "config"
SHARED_REFERENCE = ROOT.parent / "shared" / "reference"
REFERENCE_SCENARIOS = sorted(p.stem for p in DATA.glob("*.yaml"))
os.environ.update(ROS_DOMAIN_ID=str(20 + os.getpid() % 80), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


@pytest.fixture(scope="session")
def six_speed():
    return load_gearbox(CONFIG / "six_speed.yaml")


@pytest.fixture(scope="session")
def six_speed_dict():
    return yaml.safe_load((CONFIG / "six_speed.yaml").read_text())


@pytest.fixture
def write_yaml(tmp_path):
    """Write a mapping (or raw text) to a YAML file in tmp_path; return its path."""
    def write(content, name="scenario.yaml"):
        path = tmp_path / name
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        return path
    return write


def upshift_dict():
    """The 3->4 upshift scenario as a mapping (to modify in tests)."""
    return yaml.safe_load((DATA / "upshift_3_4.yaml").read_text())
