import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))  # bruteforce.py, strategies.py


@pytest.fixture(scope="session")
def quadruped_path() -> Path:
    return ROOT / "specs" / "quadruped.yaml"


@pytest.fixture(scope="session")
def quadruped(quadruped_path):
    from dedsctl.spec import load_spec
    from dedsctl.synthesis import synthesize

    return synthesize(load_spec(quadruped_path))
