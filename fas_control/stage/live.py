"""`fas-control live --stage PORT [--listen ADDR]`: the stage's part of starting a live session."""
from __future__ import annotations

import sys

from fas_control.errors import FasError

from .bindings import install
from .server import StageServer, TappedReader, new_token


class StageSetup:
    """Before the readers open: the mapping gets the stage's bindings and the `web:` device.
    After: the server starts, hardware readers are tapped for learning; `attach(session)` last."""

    def __init__(self, pipeline, mapping_path):
        self.pipeline, self.mapping_path = pipeline, mapping_path
        self.text, self.alias = install(pipeline, mapping_path)
        self.server = None
        self.session = None
        self._pending = False

    def start(self, port: int, readers: dict, listen: str | None = None) -> StageServer:
        """Start the server; returns it (an image sink for the session's outputs)."""
        host = listen or "127.0.0.1"
        token = new_token() if listen and listen not in ("127.0.0.1", "localhost", "::1") else None
        web = readers.get(self.alias)
        self.server = StageServer(port, self.pipeline, web, self.alias, host=host, token=token,
                                  mapping_path=self.mapping_path, on_mapping=self.learned)
        for alias, reader in list(readers.items()):
            if alias != self.alias:
                readers[alias] = TappedReader(reader, self.server)
        if token:
            print(f"stage: serving {host} too: access token {token} (every request needs ?token=...; "
                  f"the address below has it)", file=sys.stderr)
        print(f"stage: {self.server.url}", file=sys.stderr)
        return self.server

    def attach(self, session) -> None:
        self.session = session
        session.header["mapping_text"] = self.text  # the take embeds the stage's bindings: replay maps alike
        self.server.attach(session)

    def learned(self) -> None:
        """A binding was learned into the mapping file: use it now, or when the take being recorded stops."""
        if self.session is not None and getattr(self.session, "_writer", None) is not None:
            self.server.say("the learned binding works from the next start (a take is being recorded)")
            return
        old = self.pipeline.engine
        try:
            self.text, _ = install(self.pipeline, self.mapping_path)
        except FasError as exc:
            self.server.say(f"the mapping does not load after learning: {exc}")
            return
        for event in list(getattr(old, "_last_event", {}).values()):  # the controls stay where they are
            self.pipeline.engine.handle(event)
        if self.session is not None:
            self.session.header["mapping_text"] = self.text
