"""The `jack_server` fixture: a JACK server with the dummy driver for the MIDI tests (session scope).

tests/conftest.py imports it, so every test module shares one server.
"""
from __future__ import annotations

import shutil

import pytest

from fas_control.errors import FasError
from fas_control.sim.midi_box import JackServer


@pytest.fixture(scope="session")
def jack_server():
    """A running `jackd --no-realtime -d dummy` named fas-test-PID; JACK_DEFAULT_SERVER points at it."""
    if shutil.which("jackd") is None:
        pytest.fail("jackd not found: install jackd2 (apt-get install jackd2); the MIDI tests need a JACK server")
    server = JackServer(timeout=30.0)
    try:
        server.start()
    except FasError as exc:
        pytest.fail(f"could not start the JACK server: {exc}")
    try:
        yield server
    finally:
        server.stop()
