"""Real hardware inputs. `open_device(spec)` picks the reader by the spec's scheme."""
from .base import DeviceReader, DeviceStatus, StatusReporter, known_schemes, open_device, parse_spec, register_scheme

__all__ = ["DeviceReader", "DeviceStatus", "StatusReporter", "known_schemes", "open_device", "parse_spec",
           "register_scheme"]
