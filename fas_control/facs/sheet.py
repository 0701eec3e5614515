"""Contact sheet of an AU library: one rendered face per AU at full intensity, labelled with its
number and name, large enough for a person to judge each AU."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..state import FaceState
from .faces import load_deformer
from .library import load_library
from .resolve import Resolver


def au_vertices(deformer, library, keys: list[str]):
    """[(label, vertices)] for the neutral face and each AU key at full intensity."""
    resolver = Resolver(library, deformer.muscle_names, deformer.sides)
    out = [("neutral", deformer.deform({}, jaw=0.0))]
    for key in keys:
        activations, jaw = resolver.resolve(FaceState(aus={key: 1.0}))
        number = int(key.lstrip("LR"))
        out.append((f"AU{key}\n{library.aus[number].name}", deformer.deform(activations, jaw=jaw)))
    return out


def save_image(image, path) -> Path:
    """Write an RGB uint8 array (or a PIL image) as PNG."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not hasattr(image, "save"):
        image = Image.fromarray(np.asarray(image, dtype=np.uint8))
    image.save(path)
    return path


SHEET_CELL = 360  # pixels per face: wrinkles, lids and lip shapes readable at 100 %
SHEET_ZOOM = 1.4  # the sheet is for reading faces: brows to chin fill the cell


def write_au_sheet(face_spec: str, library_path, out_path, size: int | None = None, resolution: int | None = None,
                   keys: list[str] | None = None, view: str = "front", zoom: float = SHEET_ZOOM) -> Path:
    """Render every AU of the library on the face (`size` px cells, default SHEET_CELL; camera
    `view` and `zoom` as Renderer) and write the labelled sheet to `out_path`."""
    from ..render import Renderer, contact_sheet
    from ..render.renderer import STILL_SAMPLES

    face, _rig, deformer = load_deformer(face_spec, resolution)
    library = load_library(library_path, deformer.muscle_names)
    keys = keys if keys is not None else [str(n) for n in library.aus]
    frames = au_vertices(deformer, library, keys)
    size = SHEET_CELL if size is None else int(size)
    renderer = Renderer(face, size, size, view=view, zoom=zoom, samples=STILL_SAMPLES)  # stills: smooth outlines
    try:
        images = [renderer.render(vertices) for _, vertices in frames]
    finally:
        close = getattr(renderer, "close", None)
        if close:
            close()
    return save_image(contact_sheet(images, [label for label, _ in frames]), out_path)
