"""Contact sheets: a grid of equally sized cells, each an image with its label (one or more lines,
centred, in a font sized to the cell) underneath."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

PADDING = 6
SHEET_COLOR = (24, 24, 26)
LABEL_COLOR = (235, 235, 235)
NOTE_COLOR = (170, 172, 178)  # lines after the first: the AU's name under its number
MIN_FONT, MAX_FONT = 11, 26


def _as_rgb(image) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.shape[2] == 4:
        image = image[:, :, :3]
    if image.dtype != np.uint8:
        image = np.clip(image, 0, 255).astype(np.uint8)
    return image


def grid_shape(count: int, columns: int | None = None) -> tuple[int, int]:
    """(rows, columns) for `count` cells; columns default to ceil(sqrt(count))."""
    if count < 1:
        raise ValueError("contact_sheet needs at least one image")
    columns = max(1, min(count, columns or math.ceil(math.sqrt(count))))
    return math.ceil(count / columns), columns


def font_size_for(cell_width: int) -> int:
    """Label font size in pixels for cells `cell_width` wide (about 1/15 of it, 11 to 26)."""
    return int(np.clip(cell_width // 15, MIN_FONT, MAX_FONT))


def label_height(font_size: int, lines: int) -> int:
    """Height of a label strip of `lines` lines (0: no strip) at `font_size`."""
    return 0 if lines <= 0 else lines * line_step(font_size) + 6


def line_step(font_size: int) -> int:
    return int(round(font_size * 1.3))


@lru_cache(maxsize=16)
def _font(size: int):
    """Pillow's scalable default font at `size` px (its bitmap font where FreeType is missing)."""
    try:
        return ImageFont.load_default(size=size)
    except (OSError, TypeError, AttributeError):
        return ImageFont.load_default()


def _fitting_font(draw, text: str, size: int, width: int):
    """The largest font, at most `size`, in which `text` fits `width` pixels (or MIN_FONT)."""
    while size > MIN_FONT and draw.textlength(text, font=_font(size)) > width:
        size -= 1
    return _font(size)


def sheet_geometry(images, labels, columns: int | None = None) -> dict:
    """Layout of contact_sheet: rows, columns, cell (height, width), font size, label strip height."""
    rows, columns = grid_shape(len(images), columns)
    cell_h = max(np.shape(image)[0] for image in images)
    cell_w = max(np.shape(image)[1] for image in images)
    font_size = font_size_for(cell_w)
    lines = max((len(str(label).split("\n")) for label in labels if str(label)), default=0)
    return {"rows": rows, "columns": columns, "cell": (cell_h, cell_w), "font_size": font_size,
            "label_height": label_height(font_size, lines)}


def cell_origin(number: int, columns: int, cell_size: tuple[int, int], label_strip: int = 0) -> tuple[int, int]:
    """Top-left (x, y) of cell `number` in a sheet of `columns` columns with cells (height, width)
    and label strips `label_strip` pixels high (sheet_geometry's "label_height")."""
    row, column = divmod(number, columns)
    return PADDING + column * (cell_size[1] + PADDING), PADDING + row * (cell_size[0] + label_strip + PADDING)


def contact_sheet(images, labels=None, columns: int | None = None) -> np.ndarray:
    """One uint8 RGB image laying out `images` in a grid (row-major) with `labels` under each;
    a label's lines ("AU12\\nlip corner puller") are centred, the first bright, the rest grey."""
    images = [_as_rgb(image) for image in images]
    labels = [""] * len(images) if labels is None else [str(label) for label in labels]
    if len(labels) != len(images):
        raise ValueError(f"contact_sheet got {len(images)} images but {len(labels)} labels")
    geometry = sheet_geometry(images, labels, columns)
    rows, columns = geometry["rows"], geometry["columns"]
    cell_h, cell_w = geometry["cell"]
    strip, font_size = geometry["label_height"], geometry["font_size"]
    sheet = Image.new("RGB", (columns * (cell_w + PADDING) + PADDING, rows * (cell_h + strip + PADDING) + PADDING),
                      SHEET_COLOR)
    draw = ImageDraw.Draw(sheet)
    for number, (image, label) in enumerate(zip(images, labels)):
        x, y = cell_origin(number, columns, (cell_h, cell_w), strip)
        sheet.paste(Image.fromarray(image), (x + (cell_w - image.shape[1]) // 2, y))
        for k, line in enumerate(label.split("\n") if label else []):
            font = _fitting_font(draw, line, font_size, cell_w - 4)
            width = draw.textlength(line, font=font)
            draw.text((x + (cell_w - width) / 2, y + cell_h + 3 + k * line_step(font_size)), line,
                      fill=LABEL_COLOR if k == 0 else NOTE_COLOR, font=font)
    return np.asarray(sheet)
