"""The live loop: device readers -> queue -> frame loop -> render thread -> outputs, with the take log beside it."""
from .loop import LiveSession, LiveSummary
from .stats import LiveStats

__all__ = ["LiveSession", "LiveSummary", "LiveStats"]
