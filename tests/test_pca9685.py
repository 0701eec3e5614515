"""The PCA9685 sketch's protocol code (devices/firmware/pca9685_servo/servo_protocol.c), built with cc
and fed the bytes our pca9685 output writes into a real pty."""
from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import time
import tty

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fas_control.outputs.pca9685 import Transport, servo_frame
from fas_control.paths import REPO_ROOT

FIRMWARE = REPO_ROOT / "devices" / "firmware" / "pca9685_servo"
CHANNELS, MAX_FRAME = 16, 3 + 3 * 16 + 2


class Rx(ctypes.Structure):
    _fields_ = [("buf", ctypes.c_uint8 * (MAX_FRAME + 8)), ("len", ctypes.c_size_t), ("overflow", ctypes.c_uint8),
                ("target_qus", ctypes.c_uint16 * CHANNELS), ("frames", ctypes.c_uint32),
                ("bad_frames", ctypes.c_uint32), ("clamped", ctypes.c_uint32), ("last_seq", ctypes.c_int)]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.fail("no C compiler (cc) to build the sketch's protocol code")
    out = tmp_path_factory.mktemp("fw") / "libservo.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-Wall", "-Werror", "-std=c99", "-o", str(out),
                    str(FIRMWARE / "servo_protocol.c")], check=True)
    lib = ctypes.CDLL(str(out))
    lib.servo_rx_byte.argtypes = [ctypes.POINTER(Rx), ctypes.c_uint8]
    lib.servo_qus_to_ticks.restype = ctypes.c_uint16
    lib.servo_crc16.restype = ctypes.c_uint16
    return lib


def board(lib):
    rx = Rx()
    lib.servo_rx_init(ctypes.byref(rx))
    return rx


def feed(lib, rx, data: bytes) -> int:
    return sum(lib.servo_rx_byte(ctypes.byref(rx), b) for b in data)


def test_crc_matches_the_host(lib):
    from fas_control.devices.protocols import crc16_ccitt_false

    data = bytes(range(40))
    assert lib.servo_crc16(data, len(data)) == crc16_ccitt_false(data)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.integers(0, 15), st.integers(0, 65535), min_size=1, max_size=16), st.integers(0, 255))
def test_board_applies_what_the_host_sends_clamped_to_its_own_limits(lib, targets, seq):
    rx = board(lib)
    assert feed(lib, rx, servo_frame(seq, list(targets), list(targets.values()))) == 1
    for ch, v in targets.items():
        assert rx.target_qus[ch] == min(max(v, 2000), 10000)
    assert rx.frames == 1 and rx.bad_frames == 0 and rx.last_seq == seq


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=1, max_size=120), st.integers(0, 60))
def test_corrupt_frames_never_move_a_servo(lib, noise, flip):
    rx = board(lib)
    good = servo_frame(1, [0, 1], [6000, 6400])
    bad = bytearray(good)
    bad[flip % (len(bad) - 1)] ^= 0x5A  # one damaged byte (never the delimiter)
    feed(lib, rx, noise + b"\x00" + bytes(bad))
    if rx.frames:  # a damaged byte that COBS and the CRC both missed would be a 1-in-65536 fluke
        pytest.fail("a corrupt frame was applied")
    assert list(rx.target_qus) == [0] * 16
    assert feed(lib, rx, good) == 1 and rx.target_qus[0] == 6000  # and it resynchronises on the next


def test_ticks_at_50_hz(lib):
    assert lib.servo_qus_to_ticks(1500 * 4) == 307  # 1.5 ms of 20 ms * 4096
    assert lib.servo_qus_to_ticks(1000 * 4) == 205 and lib.servo_qus_to_ticks(2000 * 4) == 410


def test_output_over_a_pty_reaches_the_board_code(lib):
    from fas_control.outputs.actuator_config import load_actuators

    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        path = os.ttyname(slave)
        acts = load_actuators(REPO_ROOT / "configs" / "actuators" / "maestro-head.toml").actuators[:3]
        out = Transport(path, acts)
        rx = board(lib)
        for value in (4400, 5000, 6000):
            out.send(np.array([0, 1, 2]), np.array([value, value + 4, value + 8]))
        time.sleep(0.1)
        os.set_blocking(master, False)
        data = os.read(master, 4096)
        assert feed(lib, rx, data) == 3 and rx.bad_frames == 0
        assert list(rx.target_qus[:3]) == [6000, 6004, 6008]
        out.close()
    finally:
        os.close(master)
        os.close(slave)
