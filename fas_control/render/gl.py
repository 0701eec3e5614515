"""Choose the headless OpenGL platform (EGL or OSMesa) once, before PyOpenGL is imported.

PyOpenGL reads PYOPENGL_PLATFORM at import time, so every module that needs GL calls
`choose_platform()` first; it probes the system libraries with ctypes (without importing
PyOpenGL), sets the variable and remembers the answer for the rest of the process.
Order: the `requested` argument (e.g. a `--gl` option), then $FAS_CONTROL_GL, then an existing
$PYOPENGL_PLATFORM, else EGL if it initialises, else OSMesa.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import threading

from ..errors import FasError

PLATFORMS = ("egl", "osmesa")
PACKAGES = {"egl": "libegl1 libegl-mesa0", "osmesa": "libosmesa6"}
LIBRARIES = {"egl": ("EGL", "libEGL.so.1"), "osmesa": ("OSMesa", "libOSMesa.so.8", "libOSMesa.so.6")}

_chosen: str | None = None
_lock = threading.Lock()

EGL_PLATFORM_DEVICE_EXT = 0x313F


def add_gl_argument(parser) -> None:
    """Add the `--gl {auto,egl,osmesa}` option a rendering command offers."""
    parser.add_argument("--gl", choices=("auto",) + PLATFORMS, default="auto",
                        help="offscreen OpenGL platform (default: EGL, else OSMesa; env FAS_CONTROL_GL)")


def _load_library(platform: str):
    """The first loadable shared library for `platform`, or None."""
    for name in LIBRARIES[platform]:
        path = ctypes.util.find_library(name) if not name.startswith("lib") else name
        if not path:
            continue
        try:
            return ctypes.CDLL(path)
        except OSError:
            continue
    return None


def _egl_works() -> str | None:
    """None if an EGL device display initialises, else why not."""
    lib = _load_library("egl")
    if lib is None:
        return "libEGL not found"
    try:
        get_proc = lib.eglGetProcAddress
        get_proc.restype = ctypes.c_void_p
        get_proc.argtypes = [ctypes.c_char_p]
        query_addr = get_proc(b"eglQueryDevicesEXT")
        display_addr = get_proc(b"eglGetPlatformDisplayEXT")
        lib.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        lib.eglTerminate.argtypes = [ctypes.c_void_p]
        if query_addr and display_addr:
            query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.c_void_p,
                                     ctypes.POINTER(ctypes.c_int))(query_addr)
            count = ctypes.c_int(0)
            if not query(0, None, ctypes.byref(count)) or count.value < 1:
                return "no EGL device"
            devices = (ctypes.c_void_p * count.value)()
            query(count.value, devices, ctypes.byref(count))
            get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p,
                                           ctypes.c_void_p)(display_addr)
            display = get_display(EGL_PLATFORM_DEVICE_EXT, devices[0], None)
        else:
            lib.eglGetDisplay.restype = ctypes.c_void_p
            lib.eglGetDisplay.argtypes = [ctypes.c_void_p]
            display = lib.eglGetDisplay(None)
        if not display:
            return "no EGL display"
        major, minor = ctypes.c_int(), ctypes.c_int()
        if not lib.eglInitialize(display, ctypes.byref(major), ctypes.byref(minor)):
            return "eglInitialize failed"
        lib.eglTerminate(display)
    except (OSError, AttributeError) as exc:
        return f"EGL probe failed ({exc})"
    return None


def _osmesa_works() -> str | None:
    """None if libOSMesa loads and has the context call pyrender uses, else why not."""
    lib = _load_library("osmesa")
    if lib is None:
        return "libOSMesa not found"
    if not hasattr(lib, "OSMesaCreateContextAttribs"):
        return "libOSMesa lacks OSMesaCreateContextAttribs (too old)"
    return None


PROBES = {"egl": _egl_works, "osmesa": _osmesa_works}


def _missing(platform: str, why: str) -> FasError:
    return FasError(f"offscreen OpenGL: {platform} is not usable ({why}); "
                    f"install the system package {PACKAGES[platform]}")


def choose_platform(requested: str | None = None) -> str:
    """Pick and set PYOPENGL_PLATFORM (egl or osmesa) once per process; return it."""
    with _lock:
        return _choose(requested)


def _choose(requested: str | None) -> str:
    global _chosen
    if requested in (None, "", "auto"):
        requested = os.environ.get("FAS_CONTROL_GL") or os.environ.get("PYOPENGL_PLATFORM") or None
        if requested == "auto":
            requested = None
    if requested is not None:
        requested = requested.lower()
        if requested not in PLATFORMS:
            raise FasError(f"offscreen OpenGL: unknown platform {requested!r}; "
                           f"choose one of {', '.join(PLATFORMS)}")
    if _chosen is not None:
        if requested not in (None, _chosen):
            raise FasError(f"offscreen OpenGL: this process already uses {_chosen}; "
                           f"cannot switch to {requested}")
        return _chosen
    if "OpenGL.platform" in sys.modules:  # PyOpenGL fixed its platform when it loaded
        current = os.environ.get("PYOPENGL_PLATFORM")
        if current not in PLATFORMS or requested not in (None, current):
            raise FasError(f"offscreen OpenGL: PyOpenGL was loaded with PYOPENGL_PLATFORM={current} before "
                           "fas_control.render.gl.choose_platform() ran; choose the platform first")
        requested = current
    candidates = (requested,) if requested else PLATFORMS
    reasons = []
    for platform in candidates:
        why = PROBES[platform]()
        if why is None:
            os.environ["PYOPENGL_PLATFORM"] = platform
            _chosen = platform
            return platform
        reasons.append((platform, why))
    if len(reasons) == 1:
        raise _missing(*reasons[0])
    detail = "; ".join(f"{p}: {w}" for p, w in reasons)
    raise FasError(f"offscreen OpenGL: neither EGL nor OSMesa works ({detail}); install the system "
                   f"package {PACKAGES['osmesa']} (or {PACKAGES['egl']})")


def chosen_platform() -> str | None:
    """The platform chosen so far in this process, or None."""
    return _chosen
