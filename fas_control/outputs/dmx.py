"""DMX512 universes shared by the dmx (Enttec), sacn and artnet outputs: 512 slots, actuator channel c
(0-based) is slot c + 1; an actuator whose range goes past 255 takes two slots (coarse, fine)."""
from __future__ import annotations

from urllib.parse import parse_qs

import numpy as np

from fas_control.errors import FasError

SLOTS = 512


class Universe:
    """The 512 slots of one universe; `update(channels, values)` writes integer levels, 16-bit where asked."""

    def __init__(self, actuators):
        self.data = bytearray(SLOTS)
        self.wide = {a.channel: a.hi > 255 for a in actuators}
        for a in actuators:
            if a.channel + (2 if self.wide[a.channel] else 1) > SLOTS:
                raise FasError(f"actuator {a.name}: channel {a.channel} does not fit in a DMX universe")

    def update(self, channels, values) -> bytes:
        for ch, v in zip(np.asarray(channels).tolist(), np.asarray(values).tolist()):
            v = int(v)
            if self.wide[ch]:
                self.data[ch], self.data[ch + 1] = (v >> 8) & 0xFF, v & 0xFF
            else:
                self.data[ch] = max(0, min(255, v))
        return bytes(self.data)


def options(rest: str, allowed: dict, scheme: str) -> tuple[str, dict]:
    """`TARGET?key=value&...` -> (TARGET, options with integer values), checking the keys."""
    target, _, query = rest.partition("?")
    opts = {k: v[-1] for k, v in parse_qs(query).items()}
    unknown = set(opts) - set(allowed)
    if unknown:
        raise FasError(f"{scheme}:{rest}: unknown option {', '.join(sorted(unknown))} ({', '.join(allowed)})")
    out = dict(allowed)
    for key, value in opts.items():
        try:
            out[key] = int(value)
        except ValueError:
            raise FasError(f"{scheme}:{rest}: {key} must be a whole number") from None
    return target, out
