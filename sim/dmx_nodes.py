"""DMX-over-IP nodes on 127.0.0.1: an sACN (E1.31) receiver and an Art-Net node, each on a real UDP
socket, decoding packets the way a lighting node does and keeping every universe frame it got."""
from __future__ import annotations

import socket
import struct
import threading
import time

E131_PORT = 5568
ACN_ID = b"ASC-E1.17\x00\x00\x00"


class _UdpNode:
    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.frames: list[tuple[int, int, bytes]] = []  # (t_ns, universe, 512 levels)
        self.errors = 0
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=type(self).__name__, daemon=True)
        self._thread.start()

    def _loop(self):
        while not self._stop.is_set():
            try:
                data = self.sock.recv(2048)
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            got = self.decode(data)
            with self.lock:
                if got is None:
                    self.errors += 1
                elif got:
                    self.frames.append((time.monotonic_ns(), *got))

    def decode(self, data: bytes):
        raise NotImplementedError

    def close(self):
        self._stop.set()
        self._thread.join(2)
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SacnNode(_UdpNode):
    """An E1.31 data receiver: root layer (ACN id, vector 4), framing layer (universe), DMP layer (slots)."""

    def __init__(self, port: int = E131_PORT):
        super().__init__(port)

    def decode(self, data: bytes):
        if len(data) < 126 or data[4:16] != ACN_ID:
            return None
        root_vector = struct.unpack(">I", data[18:22])[0]
        if root_vector != 0x00000004:  # E1.31 data packet (discovery and sync are other vectors)
            return ()
        universe = struct.unpack(">H", data[113:115])[0]
        count = struct.unpack(">H", data[123:125])[0]  # start code + slots
        if data[125] != 0:
            return ()
        levels = data[126:125 + count]
        return universe, (bytes(levels) + bytes(512))[:512]


class ArtnetNode(_UdpNode):
    """An Art-Net node: ArtDmx packets (opcode 0x5000), 15-bit port address, up to 512 slots."""

    def __init__(self, port: int = 0):
        super().__init__(port)

    def decode(self, data: bytes):
        if len(data) < 18 or data[:8] != b"Art-Net\x00":
            return None
        opcode = struct.unpack("<H", data[8:10])[0]
        if opcode != 0x5000:
            return ()
        universe = data[14] | (data[15] & 0x7F) << 8
        length = struct.unpack(">H", data[16:18])[0]
        return universe, (bytes(data[18:18 + length]) + bytes(512))[:512]
