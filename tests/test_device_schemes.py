"""Input schemes register themselves: no table to edit, no simulator patching a reader's methods."""
from __future__ import annotations

import queue
import sys
import textwrap

import pytest

from fas_control import devices
from fas_control.devices import base
from fas_control.errors import FasError


def test_the_shipped_schemes_are_found_without_a_table():
    assert not hasattr(base, "SCHEME_MODULES")
    assert {"midi", "hid", "serial", "sim"} <= set(base.known_schemes())


def test_a_new_scheme_is_one_new_module(tmp_path, monkeypatch):
    """A module on a searched package path that calls register_scheme is found on first use."""
    package = tmp_path / "extra_inputs"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "loopback.py").write_text(textwrap.dedent('''
        from fas_control.devices.base import DeviceReader, register_scheme

        class Loopback(DeviceReader):
            def _run(self, stop):
                stop.wait()

        register_scheme("loopback", lambda target, options, spec="", alias=None: Loopback(spec, alias))
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(base, "SCHEME_PACKAGES", (*base.SCHEME_PACKAGES, "extra_inputs"))
    try:
        reader = devices.open_device("loopback:x", alias="lb")
        assert type(reader).__name__ == "Loopback" and reader.alias == "lb"
        assert "loopback" in base.known_schemes()
    finally:
        base._FACTORIES.pop("loopback", None)
        sys.modules.pop("extra_inputs.loopback", None)


def test_unknown_scheme_names_the_known_ones():
    with pytest.raises(FasError, match=r"unknown scheme 'mdi' \(one of .*hid.*midi.*serial.*sim"):
        devices.open_device("mdi:nano")


def test_a_sim_reader_keeps_its_class_methods_and_plays_on_start():
    reader = devices.open_device("sim:midi?transport=inproc&script=demo", alias="box")
    assert "start" not in vars(reader) and "stop" not in vars(reader)  # no monkeypatching
    q = queue.Queue()
    reader.start(q.put)
    try:
        event = q.get(timeout=3.0)
        assert event.device == "box"
    finally:
        reader.stop()
    assert reader.box.port_name not in devices.midi.INPROC.port_names()  # the closer closed the box
