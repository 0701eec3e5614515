"""Contact sheets: a grid of equally sized cells, each an image with its label underneath."""
from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

LABEL_HEIGHT = 18
PADDING = 4
SHEET_COLOR = (24, 24, 26)
LABEL_COLOR = (235, 235, 235)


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


def contact_sheet(images, labels=None, columns: int | None = None) -> np.ndarray:
    """One uint8 RGB image laying out `images` in a grid (row-major) with `labels` drawn under each."""
    images = [_as_rgb(image) for image in images]
    labels = [""] * len(images) if labels is None else [str(label) for label in labels]
    if len(labels) != len(images):
        raise ValueError(f"contact_sheet got {len(images)} images but {len(labels)} labels")
    rows, columns = grid_shape(len(images), columns)
    cell_h = max(image.shape[0] for image in images)
    cell_w = max(image.shape[1] for image in images)
    step_x, step_y = cell_w + PADDING, cell_h + LABEL_HEIGHT + PADDING
    sheet = Image.new("RGB", (columns * step_x + PADDING, rows * step_y + PADDING), SHEET_COLOR)
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default()
    for number, (image, label) in enumerate(zip(images, labels)):
        row, column = divmod(number, columns)
        x, y = PADDING + column * step_x, PADDING + row * step_y
        sheet.paste(Image.fromarray(image), (x + (cell_w - image.shape[1]) // 2, y))
        if label:
            draw.text((x + 2, y + cell_h + 3), label, fill=LABEL_COLOR, font=font)
    return np.asarray(sheet)


def cell_origin(number: int, columns: int, cell_size: tuple[int, int]) -> tuple[int, int]:
    """Top-left (x, y) of cell `number` in a sheet of `columns` columns with cells (height, width)."""
    row, column = divmod(number, columns)
    return PADDING + column * (cell_size[1] + PADDING), PADDING + row * (cell_size[0] + LABEL_HEIGHT + PADDING)
