"""The mapping layer: control events -> FaceState (AUs, emotions, muscles, jaw) and actions."""
from .config import Binding, DeviceEntry, Mapping, Smoothing, Target, load_mapping, parse_mapping, parse_target
from .engine import Action, MappingEngine

__all__ = ["Action", "Binding", "DeviceEntry", "Mapping", "MappingEngine", "Smoothing", "Target",
           "load_mapping", "parse_mapping", "parse_target"]
