"""Shared fixtures: paths, the bundled gearbox, scenario files written on the fly."""
from pathlib import Path

import pytest
import yaml

from pgbox_sim.gearbox import load_gearbox

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "test" / "data"
CONFIG = ROOT / "config"
SHARED_REFERENCE = ROOT.parent / "shared" / "reference"
REFERENCE_SCENARIOS = sorted(p.stem for p in DATA.glob("*.yaml"))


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
