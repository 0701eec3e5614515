"""Where rendered frames go: a video or PNG folder, a browser preview, a desktop window, or nowhere."""
from __future__ import annotations

import io
import json
import os
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np

from fas_control.errors import FasError


class Output:
    """A frame sink; `write` is called on the render thread, so it must be quick."""

    def write(self, k: int, t_ns: int, image: np.ndarray) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass


class VideoOutput(Output):
    """MP4 (imageio-ffmpeg) or, when the path is a folder or has no suffix, numbered PNG files."""

    def __init__(self, path, fps: float):
        from fas_control.render import VideoWriter

        self.path = Path(path)
        self._writer = VideoWriter(self.path, fps)
        self.frames = 0

    def write(self, k, t_ns, image):
        self._writer.append(image)
        self.frames += 1

    def close(self):
        self._writer.close()


class PreviewServer(Output):
    """A small page and an MJPEG stream on 127.0.0.1 (never another address unless asked)."""

    PAGE = b"""<!doctype html><html><head><title>fas-control</title>
<style>body{background:#222;color:#ddd;font:14px monospace;text-align:center}img{max-width:95vw}</style>
</head><body><img src="/stream" alt="live face"><pre id="s"></pre>
<script>setInterval(async()=>{try{const r=await fetch('/status');
document.getElementById('s').textContent=JSON.stringify(await r.json(),null,1)}catch(e){}},1000)</script>
</body></html>"""

    def __init__(self, port: int, host: str = "127.0.0.1", status=lambda: {}, quality: int = 85):
        self._cond = threading.Condition()
        self._jpeg: bytes | None = None
        self._seq = 0
        self._closed = False
        self._quality = quality
        self._status = status
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet
                pass

            def do_GET(self):
                if self.path in ("/", "/index.html"):
                    self._send(200, "text/html", server.PAGE)
                elif self.path == "/status":
                    self._send(200, "application/json", json.dumps(server._status()).encode())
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
                    except (BrokenPipeError, ConnectionResetError):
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
            self._httpd = ThreadingHTTPServer((host, port), Handler)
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


class WindowOutput(Output):
    """A desktop window (Tk) showing the latest frame; needs a display."""

    def __init__(self, title: str = "fas-control"):
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            raise FasError("--window: no display found (DISPLAY is not set); use --preview PORT or --headless")
        try:
            import tkinter  # noqa: F401
            from PIL import ImageTk  # noqa: F401
        except ImportError as exc:
            raise FasError(f"--window needs Tk ({exc}); on Debian/Ubuntu: sudo apt-get install python3-tk") from exc
        self._title = title
        self.shown = 0  # frames put on screen
        self._latest = None
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="window", daemon=True)
        self._thread.start()
        self._ready.wait(5)

    def _run(self):
        import tkinter as tk
        from PIL import Image, ImageTk

        root = tk.Tk()
        root.title(self._title)
        label = tk.Label(root, bg="black")
        label.pack()
        self._ready.set()

        def refresh():
            if self._closed.is_set():
                root.destroy()
                return
            with self._lock:
                image, self._latest = self._latest, None
            if image is not None:
                photo = ImageTk.PhotoImage(Image.fromarray(image))
                label.configure(image=photo)
                label.image = photo
                self.shown += 1
            root.after(8, refresh)

        root.protocol("WM_DELETE_WINDOW", self._closed.set)
        root.after(8, refresh)
        root.mainloop()
        # Tk objects must die on the thread that made them (else Tcl aborts the process)
        label.image = None
        label = root = refresh = None  # noqa: F841 (dropped here, on the Tk thread)
        import gc

        gc.collect()

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    def write(self, k, t_ns, image):
        with self._lock:
            self._latest = image

    def close(self):
        self._closed.set()
        self._thread.join(2)
