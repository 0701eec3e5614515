"""`preview:PORT`: a small page and an MJPEG stream on 127.0.0.1 (never another address unless asked).

Idle connections time out, the listen backlog is large, and `/status` is strict JSON (NaN, inf -> null)."""
from __future__ import annotations

import io
import json
import math
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from fas_control.errors import FasError

from .base import Output, register

IDLE_TIMEOUT_S = 10.0  # a connection that sends nothing for this long is closed (its thread ends)
LISTEN_BACKLOG = 128


def strict_json(value):
    """`value` with every NaN or infinity (at any depth) replaced by None, so json.dumps(allow_nan=False) works."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return strict_json(value.item())
    return value


class _Server(ThreadingHTTPServer):
    request_queue_size = LISTEN_BACKLOG
    daemon_threads = True


@register("preview")
class PreviewServer(Output):
    """A small page and an MJPEG stream on 127.0.0.1 (never another address unless asked)."""

    PAGE = b"""<!doctype html><html><head><title>fas-control</title>
<style>body{background:#222;color:#ddd;font:14px monospace;text-align:center}img{max-width:95vw}</style>
</head><body><img src="/stream" alt="live face"><pre id="s"></pre>
<script>setInterval(async()=>{try{const r=await fetch('/status');
document.getElementById('s').textContent=JSON.stringify(await r.json(),null,1)}catch(e){}},1000)</script>
</body></html>"""

    def __init__(self, port, host: str = "127.0.0.1", status=lambda: {}, quality: int = 85, **_context):
        port = int(port)
        self._cond = threading.Condition()
        self._jpeg: bytes | None = None
        self._seq = 0
        self._closed = False
        self._quality = quality
        self._status = status
        server = self

        class Handler(BaseHTTPRequestHandler):
            timeout = IDLE_TIMEOUT_S  # socket timeout: an idle or stalled client is dropped

            def log_message(self, *args):  # quiet
                pass

            def do_GET(self):
                if self.path in ("/", "/index.html"):
                    self._send(200, "text/html", server.PAGE)
                elif self.path == "/status":
                    self._send(200, "application/json", json.dumps(strict_json(server._status()), allow_nan=False).encode())
                elif self.path == "/frame.jpg":
                    jpeg = server.wait_frame(-1, timeout=2.0)[1]
                    self._send(200, "image/jpeg", jpeg or b"")
                elif self.path == "/stream":
                    self.send_response(200)
                    self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                    self.end_headers()
                    seq = -1
                    try:
                        while not server._closed:
                            seq, jpeg = server.wait_frame(seq, timeout=1.0)
                            if jpeg is None:
                                continue
                            self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                                             + str(len(jpeg)).encode() + b"\r\n\r\n" + jpeg + b"\r\n")
                    except (BrokenPipeError, ConnectionResetError, TimeoutError):
                        pass
                else:
                    self._send(404, "text/plain", b"not found")

            def _send(self, code, ctype, body):
                self.send_response(code)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

        try:
            self._httpd = _Server((host, port), Handler)
        except OSError as exc:
            raise FasError(f"preview: cannot listen on {host}:{port}: {exc.strerror or exc}") from exc
        self._httpd.daemon_threads = True
        self.address = self._httpd.server_address
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="preview", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://{self.address[0]}:{self.address[1]}/"

    def wait_frame(self, after_seq: int, timeout: float):
        with self._cond:
            self._cond.wait_for(lambda: self._seq > after_seq and self._jpeg is not None or self._closed, timeout)
            return self._seq, self._jpeg

    def write(self, k, t_ns, image):
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(image).save(buf, format="JPEG", quality=self._quality)
        with self._cond:
            self._jpeg = buf.getvalue()
            self._seq += 1
            self._cond.notify_all()

    def close(self):
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._httpd.shutdown()
        self._httpd.server_close()
