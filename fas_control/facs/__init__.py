"""The FACS layer: AU libraries, FACS expressions, emotion presets and their resolution to muscles + jaw."""
from .editor import delete_au, record_au, set_au
from .emotions import Emotions, MissingAUWarning, agreement_errors, lacking_aus, load_emotions
from .expression import (FACS_LETTERS, ExpressionError, format_expression, from_letter, from_openface,
                         intensity, parse_expression, split_key)
from .library import (AU_MAX, AU_MIN, FACS_NAMES, JAW_MAX, JAW_MIN, MUSCLE_MAX, MUSCLE_MIN, AUEntry, AULibrary,
                      dumps_library, load_library, save_library)
from .resolve import Resolver, resolve

__all__ = [
    "AUEntry", "AULibrary", "AU_MAX", "AU_MIN", "Emotions", "ExpressionError", "FACS_LETTERS", "FACS_NAMES",
    "JAW_MAX", "JAW_MIN", "MUSCLE_MAX", "MUSCLE_MIN", "MissingAUWarning", "Resolver", "agreement_errors", "delete_au",
    "dumps_library", "format_expression", "from_letter", "from_openface", "intensity", "lacking_aus", "load_emotions",
    "load_library", "parse_expression", "record_au", "resolve", "save_library", "set_au", "split_key",
]
