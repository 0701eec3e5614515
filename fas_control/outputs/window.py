"""`window:`: a desktop window (Tk) showing the latest frame; needs a display."""
from __future__ import annotations

import os
import threading

from fas_control.errors import FasError

from .base import Output, register


@register("window")
class WindowOutput(Output):
    """A desktop window (Tk) showing the latest frame; needs a display."""

    def __init__(self, title: str = "fas-control", **_context):
        title = title or "fas-control"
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
