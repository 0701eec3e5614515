"""MIDI figures for bench/devices.py: decoder throughput and JACK arrival-to-event latency.

Every figure comes with a baseline measured in the same run:
- decoder events/s vs mido.Parser messages/s on the same bytes (framing only, no events);
- reader latency (send -> ControlEvent.t_ns) vs a bare rtmidi callback on the same JACK port.
Run alone: .venv/bin/python bench/_midi_bench.py
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import mido  # noqa: E402

from fas_control.devices.midi import MidiDecoder  # noqa: E402


def _rate(fn, data, repeats: int = 3) -> tuple[float, int]:
    """Best items/s over a few runs; fn(data) returns how many items it produced."""
    best, produced = 0.0, 0
    for _ in range(repeats):
        start = time.perf_counter()
        produced = fn(data)
        best = max(best, produced / (time.perf_counter() - start))
    return best, produced


def _decoder_rows(n: int = 20000) -> list[tuple]:
    rng = np.random.default_rng(0)
    plain = np.stack([np.full(n, 0xB0), rng.integers(64, 96, n), rng.integers(0, 128, n)], 1)
    chunks = [row.tolist() for row in plain]  # rtmidi hands over one message per callback
    stream = [b for chunk in chunks for b in chunk]

    def decode_chunks(chunks):
        decoder = MidiDecoder("bench")
        return sum(len(decoder.feed_bytes(c, 0)) for c in chunks)

    def mido_parse(stream):
        return len(list(mido.Parser(stream)))

    def decode_14bit(chunks):
        decoder = MidiDecoder("bench", cc14=range(32))
        return sum(len(decoder.feed_bytes(c, i * 1000)) for i, c in enumerate(chunks))

    fine = [[0xB0, n % 32 + 32 * k, v] for n, v in zip(range(n // 2), rng.integers(0, 128, n // 2)) for k in (0, 1)]
    base, _ = _rate(mido_parse, stream)
    ours, _ = _rate(decode_chunks, chunks)
    ours14, _ = _rate(decode_14bit, fine)
    return [("midi decoder 7-bit CC events/s (vs mido.Parser msgs/s)", ours, base, ours / base),
            ("midi decoder 14-bit CC events/s (vs mido.Parser msgs/s)", ours14, base, ours14 / base)]


def _jack_rows(count: int = 400, spacing_s: float = 0.002) -> list[tuple]:
    import queue

    import rtmidi

    from fas_control import devices
    from fas_control.devices.midi import jack_running
    from fas_control.sim.midi_box import JackServer, MidiBox

    server = None
    if not jack_running(quick=True):
        server = JackServer(name=f"fas-bench-{os.getpid()}").start()
    try:
        with MidiBox("jack") as box:
            reader = devices.open_device(box.reader_spec(), alias="bench")
            events: queue.Queue = queue.Queue()
            reader.start(events.put)
            raw_times: list[tuple[int, tuple]] = []
            floor = rtmidi.MidiIn(rtapi=rtmidi.API_UNIX_JACK, name="fas-bench-floor")
            ports = floor.get_ports()
            floor.open_port(next(i for i, p in enumerate(ports) if box.port_name in p))
            floor.set_callback(lambda msg, _d, now=time.monotonic_ns: raw_times.append((now(), tuple(msg[0]))))
            deadline = time.monotonic() + 3
            while reader.status().state != "connected" and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(0.1)
            xruns = server.xruns() if server is not None else None
            for i in range(count):
                box.send(f"ch1.cc{64 + i % 2}", (i // 2 % 120 + 1) / 127)
                time.sleep(spacing_s)
            time.sleep(0.2)
            reader.stop()
            floor.cancel_callback()
            floor.close_port()
            floor.delete()
            got = []
            while not events.empty():
                got.append(events.get())
        if server is not None:
            xruns = server.xruns() - xruns
        by_bytes = {}
        for t, _control, _raw, data in box.sent:
            by_bytes.setdefault(tuple(data), []).append(t)

        def latency_ms(arrivals):
            """Arrival minus the latest send of the same message before it (drops do not shift pairs)."""
            out = []
            for t, key in arrivals:
                sends = [s for s in by_bytes.get(key, []) if s <= t]
                if sends:
                    out.append((t - sends[-1]) / 1e6)
            return np.array(out)

        ours = latency_ms([(e.t_ns, (0xB0, int(e.control.split("cc")[1]), e.raw)) for e in got])
        floor_ms = latency_ms(raw_times)
        note = "" if xruns is None else f", {xruns} xruns"
        rows = []
        for label, q in (("median", 50), ("p99", 99)):
            a, b = float(np.percentile(ours, q)), float(np.percentile(floor_ms, q))
            rows.append((f"midi JACK send->event latency {label} ms (vs bare rtmidi{note})", a, b,
                         a / b if b > 0 else float("nan")))
        rows.append(("midi JACK events delivered (vs sent)", float(len(got)), float(len(box.sent)),
                     len(got) / max(1, len(box.sent))))
        return rows
    finally:
        if server is not None:
            server.stop()


def bench_midi() -> list[tuple[str, float, float, float]]:
    """Rows of (name, figure, baseline, ratio)."""
    rows = _decoder_rows()
    try:
        rows += _jack_rows()
    except Exception as exc:  # no jackd: report, keep the decoder figures
        rows.append((f"midi JACK latency: not measured ({exc})", float("nan"), float("nan"), float("nan")))
    return rows


if __name__ == "__main__":
    for name, figure, baseline, ratio in bench_midi():
        print(f"{name:70s} {figure:12.3f} {baseline:12.3f}  x{ratio:.2f}")
