"""Shared test fixtures: the shared data folder and a test-output folder a person can look at."""
from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"
WATERS_DIR = SHARED / "waters-geoface"
FIXTURES = SHARED / "fixtures"
TEST_OUTPUT = REPO / "test-output"

# The user's own configs folder (fas_control/paths.py) must not change what the tests read or write.
import atexit  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402

os.environ["FAS_CONTROL_CONFIGS"] = tempfile.mkdtemp(prefix="fas-control-test-configs-")
atexit.register(shutil.rmtree, os.environ["FAS_CONTROL_CONFIGS"], True)  # removed when the run ends
# Soundtracks play on the clock-only sink: the tests' own JACK server would otherwise look like a sound
# card to PortAudio, whose JACK host API then aborts the process at exit once that server has stopped.
os.environ["FAS_CONTROL_AUDIO"] = "clock"


@pytest.fixture(scope="session")
def waters_dir() -> Path:
    if not (WATERS_DIR / "faceline.dat").exists():
        pytest.skip(f"Waters geoface data not found at {WATERS_DIR}")
    return WATERS_DIR


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    if not FIXTURES.exists():
        pytest.skip(f"shared fixtures not found at {FIXTURES}")
    return FIXTURES


@pytest.fixture(scope="session")
def test_output() -> Path:
    TEST_OUTPUT.mkdir(exist_ok=True)
    return TEST_OUTPUT


# One JACK server for the whole run, shared by every test module that asks for `jack_server`.
from tests.jack_server import jack_server  # noqa: E402,F401
