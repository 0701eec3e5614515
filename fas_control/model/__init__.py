"""The face model: muscles, jaw, rigs and faces (pure numpy), combined by the Deformer."""
from .deformer import COMBINE_MODES, JAW_RANGE, MUSCLE_RANGE, Deformer, muscle_displacement
from .face import Face
from .faces import load_face, read_landmarks
from .muscles import VARIANTS
from .rig import Rig, load_rig, parse_rig, umeyama

__all__ = ["COMBINE_MODES", "JAW_RANGE", "MUSCLE_RANGE", "VARIANTS", "Deformer", "Face", "Rig",
           "load_face", "load_rig", "muscle_displacement", "parse_rig", "read_landmarks", "umeyama"]
