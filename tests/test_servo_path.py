"""The input -> actuator path's plumbing: one write per servo frame, real-time priority for its threads."""
from __future__ import annotations

import os
import threading

import pytest
import serial

from fas_control.live.servo import OUTPUT_RT_PRIORITY, READER_RT_PRIORITY, raise_priority, raise_reader_priority
from fas_control.outputs.serial_write import write_now
from fas_control.sim.maestro_box import MaestroBox


def test_write_now_puts_every_byte_on_the_wire_in_order():
    with MaestroBox() as twin:
        port = serial.Serial(twin.path, 115200, timeout=0.2, write_timeout=0.5)
        frames = [bytes((0x84, ch, q & 0x7F, q >> 7)) for ch in range(6) for q in (4000, 6000, 8000)]
        for frame in frames:
            write_now(port, frame)
        deadline = threading.Event()
        for _ in range(100):
            if len(twin.targets()) == len(frames):
                break
            deadline.wait(0.02)
        port.close()
        assert [(c.channel, c.value) for c in twin.targets()] == [(f[1], f[2] | f[3] << 7) for f in frames]


def test_write_now_on_a_lost_port_raises_a_serial_error():
    with MaestroBox() as twin:
        port = serial.Serial(twin.path, 115200, timeout=0.2, write_timeout=0.5)
        twin.unplug()  # the controller's end is gone: the kernel refuses the write
        with pytest.raises(serial.SerialException):
            for _ in range(200):  # a pty takes some bytes after its other end closed, then fails
                write_now(port, b"\x84\x00\x00\x20" * 64)
        port.close()


class PortWithoutFd:
    """A port object without a file descriptor (a test double, a non-posix port): pyserial's write is used."""

    def __init__(self):
        self.written = b""

    def write(self, data):
        self.written += data
        return len(data)


def test_write_now_falls_back_to_the_ports_own_write():
    port = PortWithoutFd()
    write_now(port, b"\x84\x01\x02\x03")
    assert port.written == b"\x84\x01\x02\x03"


def _policy_in_thread(fn):
    out = {}

    def run():
        out["raised"] = fn()
        tid = threading.get_native_id()
        out["policy"], out["priority"] = os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority

    t = threading.Thread(target=run)
    t.start()
    t.join()
    return out


def _may_run_realtime() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (OSError, AttributeError):
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


@pytest.mark.skipif(not _may_run_realtime(), reason="needs the right to SCHED_FIFO (root or an rtprio limit)")
def test_reader_threads_run_realtime_just_below_the_servo_thread(monkeypatch):
    monkeypatch.delenv("FAS_CONTROL_RT", raising=False)
    reader = _policy_in_thread(raise_reader_priority)
    servo = _policy_in_thread(lambda: raise_priority(realtime=True))
    assert reader == {"raised": True, "policy": os.SCHED_FIFO, "priority": READER_RT_PRIORITY}
    assert servo["priority"] == OUTPUT_RT_PRIORITY > READER_RT_PRIORITY


@pytest.mark.skipif(not _may_run_realtime(), reason="needs the right to SCHED_FIFO (root or an rtprio limit)")
def test_a_thread_already_realtime_keeps_its_own_priority(monkeypatch):
    monkeypatch.delenv("FAS_CONTROL_RT", raising=False)

    def jack_like():  # a JACK client's process thread is already SCHED_FIFO, higher than ours
        os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(60))
        return raise_reader_priority()

    assert _policy_in_thread(jack_like) == {"raised": True, "policy": os.SCHED_FIFO, "priority": 60}


def test_fas_control_rt_0_keeps_readers_off_realtime(monkeypatch):
    monkeypatch.setenv("FAS_CONTROL_RT", "0")
    out = _policy_in_thread(raise_reader_priority)
    assert out["policy"] == os.SCHED_OTHER


class RecordingSession:
    """Stands in for LiveSession on the servo side: records which thread applied the events."""

    def __init__(self, fail: bool = False):
        self.applied_on: list[str] = []
        self.fail = fail
        self.applied = threading.Event()

    def _servo_events(self):
        if self.pending:
            self.pending = False
            self.applied_on.append(threading.current_thread().name)
            self.applied.set()
            if self.fail:
                raise ValueError("a bad actuator value")

    def _servo_tick(self, t):
        pass

    pending = False


def _event_from(name: str, servo, before=None) -> dict:
    out = {}

    def run():
        if before is not None:
            before()
        servo.session.pending = True
        try:
            servo.on_event()
        except Exception as exc:  # noqa: BLE001 - the test says so
            out["raised"] = exc
        tid = threading.get_native_id()
        out["policy"], out["priority"] = os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority

    t = threading.Thread(target=run, name=name)
    t.start()
    t.join()
    assert servo.session.applied.wait(2.0)
    return out


@pytest.fixture
def servo(monkeypatch):
    import time

    from fas_control.live.servo import ServoThread

    monkeypatch.delenv("FAS_CONTROL_RT", raising=False)
    thread = ServoThread(RecordingSession(), rate_hz=50)
    thread.start(time.monotonic_ns())
    yield thread
    thread.stop()


@pytest.mark.skipif(not _may_run_realtime(), reason="needs the right to SCHED_FIFO (root or an rtprio limit)")
def test_a_reader_thread_steps_the_actuators_itself_at_real_time_priority(servo):
    out = _event_from("reader:box", servo)
    assert servo.session.applied_on == ["reader:box"]
    assert (out["policy"], out["priority"]) == (os.SCHED_FIFO, READER_RT_PRIORITY)


def test_another_thread_wakes_the_servo_thread_and_stays_off_realtime(servo):
    out = _event_from("stage", servo)  # the stage's event loop also feeds events (devices/web.py)
    assert servo.session.applied_on == ["fas-servo"]
    assert out["policy"] == os.SCHED_OTHER


@pytest.mark.skipif(not _may_run_realtime(), reason="needs the right to SCHED_FIFO (root or an rtprio limit)")
def test_a_thread_already_realtime_hands_its_events_to_the_servo_thread(servo):
    out = _event_from("reader:jack", servo, before=lambda: os.sched_setscheduler(
        threading.get_native_id(), os.SCHED_FIFO, os.sched_param(60)))
    assert servo.session.applied_on == ["fas-servo"]
    assert (out["policy"], out["priority"]) == (os.SCHED_FIFO, 60)


@pytest.mark.skipif(not _may_run_realtime(), reason="needs the right to SCHED_FIFO (root or an rtprio limit)")
def test_a_failing_step_on_a_reader_thread_is_logged_not_raised(monkeypatch, caplog):
    import time

    from fas_control.live.servo import ServoThread

    monkeypatch.delenv("FAS_CONTROL_RT", raising=False)
    servo = ServoThread(RecordingSession(fail=True), rate_hz=50)
    servo.start(time.monotonic_ns())
    try:
        out = _event_from("reader:box", servo)
        assert "raised" not in out  # the reader goes on reading
        assert servo.session.applied_on == ["reader:box"]
        assert "a bad actuator value" in caplog.text
    finally:
        servo.stop()


@pytest.mark.skipif(not _may_run_realtime(), reason="needs the right to SCHED_FIFO (root or an rtprio limit)")
def test_a_c_librarys_callback_thread_goes_realtime_but_only_wakes_the_servo_thread(servo):
    import ctypes

    out = {}
    done = threading.Event()

    @ctypes.CFUNCTYPE(None)
    def callback():  # called on a thread Python did not start, as RtMidi calls its MIDI callback
        servo.session.pending = True
        servo.on_event()
        tid = threading.get_native_id()
        out["policy"], out["priority"] = os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority
        done.set()

    libc = ctypes.CDLL(None)
    thread_id = ctypes.c_ulong()
    start = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_void_p)(lambda _: callback() or None)
    assert libc.pthread_create(ctypes.byref(thread_id), None, start, None) == 0
    assert done.wait(2.0)
    libc.pthread_join(thread_id, None)
    assert servo.session.applied.wait(2.0)
    assert servo.session.applied_on == ["fas-servo"]
    assert (out["policy"], out["priority"]) == (os.SCHED_FIFO, READER_RT_PRIORITY)
