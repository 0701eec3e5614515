"""Device-layer figures, each next to a baseline measured in the same run (the ratio is what counts).

- parser throughput, events/s: text lines, COBS frames, HID reports (and MIDI, bench/_midi_bench.py),
  each against the bare framing of the same bytes (split lines / split + COBS-decode / int.from_bytes);
- latency over a real pty: write -> ControlEvent emitted by the real SerialReader (pyserial + parser)
  against the transport's own floor (os.write -> os.read of the slave, no parsing), median and p99;
  and arrival -> emit (t_ns taken at read return -> the event handed to emit).

Run: .venv/bin/python bench/devices.py [--no-midi] [--samples N]
"""
from __future__ import annotations

import argparse
import os
import struct
import sys
import threading
import time
import tty

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from cobs import cobs  # noqa: E402

from fas_control.devices.hid_descriptor import HidReportDecoder, build_report, parse_descriptor  # noqa: E402
from fas_control.devices.protocols import CobsFrameParser, TextLineParser, encode_cobs_frame  # noqa: E402
from fas_control.devices.serial import SerialReader  # noqa: E402
from fas_control.sim.hid_box import AXES, SLIDER_BOX_DESCRIPTOR  # noqa: E402
from fas_control.sim.serial_box import SerialBox  # noqa: E402


def best_rate(fn, repeats: int = 3) -> float:
    """Best items/s over a few runs; fn() returns how many items it produced."""
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        n = fn()
        best = max(best, n / (time.perf_counter() - start))
    return best


def chunks_of(data: bytes, size: int = 4096) -> list[bytes]:
    return [data[i:i + size] for i in range(0, len(data), size)]


def parser_rows(n: int = 20000) -> list[tuple]:
    rng = np.random.default_rng(0)
    raw = rng.integers(0, 1024, (n, 6))
    raw[1::2] = 1023 - raw[::2][: len(raw[1::2])]  # every value changes every sample
    text = chunks_of(b"".join((" ".join(f"pot{i}={v}" for i, v in enumerate(row)) + "\n").encode()
                              for row in raw.tolist()))
    frames = chunks_of(b"".join(encode_cobs_frame(k, list(enumerate(row))) for k, row in enumerate(raw.tolist())))
    layout = parse_descriptor(SLIDER_BOX_DESCRIPTOR)
    hid_raw = rng.integers(0, 1024, (n, 8))
    hid_raw[1::2] = 1023 - hid_raw[::2][: len(hid_raw[1::2])]
    reports = [build_report(layout.reports[1], dict(zip(AXES, row))) for row in hid_raw.tolist()]

    def text_events():
        parser = TextLineParser("b")
        return sum(len(parser.feed(c, 0)) for c in text)

    text_stream, frame_stream = b"".join(text), b"".join(frames)

    def text_split():  # bare decoding: lines -> (name, int) pairs, no checks, no events
        n = 0
        for line in text_stream.split(b"\n"):
            for token in line.split():
                name, _, value = token.partition(b"=")
                int(value)
                n += 1
        return n

    def cobs_events():
        parser = CobsFrameParser("b")
        return sum(len(parser.feed(c, 0)) for c in frames)

    def cobs_split():  # bare decoding: split on 0x00, COBS-decode, unpack (ch, value), no checks, no events
        return sum(len(list(struct.iter_unpack("<BH", cobs.decode(f)[3:-2])))
                   for f in frame_stream.split(b"\x00") if f)

    def hid_events():
        decoder = HidReportDecoder("b", layout)
        return sum(len(decoder.feed(r, 0)) for r in reports)

    offsets = [f.bit_offset for f in layout.reports[1].fields if f.kind == "abs"]

    def hid_bits():  # bare decoding: int.from_bytes, shift and mask each axis, no checks, no events
        n = 0
        for r in reports:
            bits = int.from_bytes(r, "little")
            n += len([(bits >> o) & 0x3FF for o in offsets])
        return n

    return [
        ("text parser events/s (vs bare split+int values/s)", best_rate(text_events), best_rate(text_split)),
        ("COBS parser events/s (vs bare cobs.decode+unpack values/s)", best_rate(cobs_events), best_rate(cobs_split)),
        ("HID decoder events/s (vs bare shift+mask axes/s)", best_rate(hid_events), best_rate(hid_bits)),
    ]


def pty_floor(samples: int, spacing_s: float) -> np.ndarray:
    """os.write on the master -> os.read return on the slave, ns, with no parsing at all."""
    master, slave = os.openpty()
    tty.setraw(slave)
    got: list[int] = []
    done = threading.Event()

    def read():
        while len(got) < samples:
            data = os.read(slave, 4096)
            t = time.monotonic_ns()
            got.extend([t] * data.count(b"\n"))
        done.set()

    threading.Thread(target=read, daemon=True).start()
    sent = []
    for _ in range(samples):
        sent.append(time.monotonic_ns())
        os.write(master, b"pot0=512\n")
        time.sleep(spacing_s)
    done.wait(5)
    os.close(master)
    os.close(slave)
    return np.asarray(got[:samples]) - np.asarray(sent[: len(got)])


def reader_latency(samples: int, spacing_s: float, protocol: str) -> tuple[np.ndarray, np.ndarray]:
    """(write -> emit, arrival t_ns -> emit) in ns through the real SerialReader over a pty."""
    box = SerialBox(protocol, "idle")
    reader = SerialReader("bench", "bench", box.path, protocol=protocol)
    emitted: dict[int, tuple[int, int]] = {}  # pot0/ch0 raw value -> (arrival t_ns, emit time)

    def emit(event):
        if event.control in ("pot0", "ch0"):
            emitted[event.raw] = (event.t_ns, time.monotonic_ns())

    reader.start(emit)
    deadline = time.monotonic() + 3
    while reader.status().state != "connected" and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.05)
    sent = []
    for k in range(samples):  # pot0 carries the sample number, so each event is matched to its write
        sent.append(time.monotonic_ns())
        box.send_raw([k + 1] + [0] * 5)
        time.sleep(spacing_s)
    time.sleep(0.2)
    reader.stop()
    box.close()
    matched = [(sent[raw - 1], a, b) for raw, (a, b) in emitted.items() if 1 <= raw <= len(sent)]
    t_sent, t_arrival, t_emit = (np.asarray(c) for c in zip(*matched))
    return t_emit - t_sent, t_emit - t_arrival


def latency_rows(samples: int, spacing_s: float = 0.002) -> list[tuple]:
    floor = pty_floor(samples, spacing_s)
    rows = []
    for protocol in ("text", "cobs"):
        end_to_end, arrival_to_emit = reader_latency(samples, spacing_s, protocol)
        for label, q in (("median", 50), ("p99", 99)):
            ours, base = np.percentile(end_to_end, q) / 1e6, np.percentile(floor, q) / 1e6
            rows.append((f"{protocol} pty write->event {label} ms (vs raw pty write->read)", ours, base))
        rows.append((f"{protocol} arrival->emit median ms (vs raw pty write->read median)",
                     np.median(arrival_to_emit) / 1e6, np.median(floor) / 1e6))
        rows.append((f"{protocol} events delivered (vs samples sent)", float(len(end_to_end)), float(samples)))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-midi", action="store_true", help="skip the MIDI figures")
    ap.add_argument("--samples", type=int, default=500, help="latency samples per protocol (at most 1023)")
    args = ap.parse_args(argv)
    rows = [(name, a, b, a / b if b else float("nan")) for name, a, b in parser_rows() + latency_rows(args.samples)]
    if not args.no_midi:
        try:
            from bench._midi_bench import bench_midi

            rows += bench_midi()
        except ImportError as exc:
            rows.append((f"midi: not measured ({exc})", float("nan"), float("nan"), float("nan")))
    print(f"{'figure':72s} {'ours':>14s} {'baseline':>14s} {'ratio':>8s}")
    for name, figure, baseline, ratio in rows:
        print(f"{name:72s} {figure:14.3f} {baseline:14.3f} {ratio:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
