"""The live terminal: whole lines (log records, a device's reason for being missing, feedback for
layer, emotion and record_au changes) print above the status line, which a terminal rewrites in place
with a carriage return, so a log line never glues onto it."""
from __future__ import annotations

import logging
import threading

from fas_control.devices.base import StatusReporter

LOGGER = "fas_control"


class LiveConsole(logging.Handler):
    """Owns one stream: `status(text)` rewrites the status line, `say(text)` prints a whole line above it.
    While attached it is the handler of the `fas_control` logger (INFO and up)."""

    def __init__(self, stream):
        super().__init__(logging.INFO)
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._shown = False  # a status line is on the terminal without its newline
        self._io = threading.Lock()
        self._devices = StatusReporter(self.say)
        self._layers: tuple = ()
        self._emotions: set[str] = set()
        self._logger = self._level = None

    # --- the terminal ------------------------------------------------------------------------
    def say(self, text: str) -> None:
        with self._io:
            if self._shown:
                self.stream.write("\r\033[K")
                self._shown = False
            self.stream.write(text + "\n")
            self.stream.flush()

    def status(self, text: str, final: bool = False) -> None:
        with self._io:
            end = "\n" if final or not self.tty else ""
            self.stream.write(("\r\033[K" if self.tty else "") + text + end)
            self.stream.flush()
            self._shown = self.tty and not final

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.say(f"{record.levelname.lower()}: {record.getMessage()}" if record.levelno >= logging.WARNING
                     else record.getMessage())
        except Exception:
            self.handleError(record)

    def attach(self) -> "LiveConsole":
        self._logger = logging.getLogger(LOGGER)
        self._level = self._logger.level
        if self._logger.getEffectiveLevel() > logging.INFO:
            self._logger.setLevel(logging.INFO)
        self._logger.addHandler(self)
        return self

    def detach(self) -> None:
        if self._logger is not None:
            self._logger.removeHandler(self)
            self._logger.setLevel(self._level)
            self._logger = None

    # --- what changed ------------------------------------------------------------------------
    def watch(self, readers, engine=None) -> None:
        """Say each device's state and reason when it changes, and the layers and emotions switched
        on or off since the last call."""
        self._devices.check(readers)
        if engine is None:
            return
        layers = tuple(getattr(engine, "layers", ()))
        if layers != self._layers:
            for name in layers:
                if name not in self._layers:
                    self.say(f"layer {name} on")
            for name in self._layers:
                if name not in layers:
                    self.say(f"layer {name} off")
            self._layers = layers
        state = getattr(engine, "_state", None)
        emotions = {n for n, v in getattr(state, "emotions", {}).items() if v > 0}
        for name in sorted(emotions - self._emotions):
            self.say(f"emotion {name} on ({state.emotions[name]:g})")
        for name in sorted(self._emotions - emotions):
            self.say(f"emotion {name} off")
        self._emotions = emotions
