"""What a run's files must hold, not only that they are there: a picture that decodes to
the camera's size and shows something, a CSV with its columns and rows of one length, a
mesh with faces. For the tests that used to check a file's existence alone."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def camera_size(scene) -> tuple[int, int]:
    """The scene's camera's picture size (width, height) [px], for :func:`picture`."""
    return scene.camera.width_px, scene.camera.height_px


def picture(path: Path, size_px: tuple[int, int] | None = None) -> np.ndarray:
    """The PNG at ``path`` decoded (``size_px``: its width and height, where known), not
    one flat colour (a picture of something: its pixels' spread over 5 of 255)."""
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert image is not None, f"{path}: not a picture"
    if size_px is not None:
        assert (image.shape[1], image.shape[0]) == tuple(size_px), (path, image.shape)
    assert float(image.std()) > 5.0, f"{path}: one flat colour"
    return image


def table(path: Path, columns: tuple[str, ...] = (), comment: str = "#") -> list[dict]:
    """The CSV at ``path`` (lines starting with ``comment`` before its header left out):
    its header holding ``columns``, at least one row, every row as long as the header."""
    with open(path, newline="") as f:
        lines = [line for line in f if not line.startswith(comment)]
    rows = list(csv.reader(lines))
    assert len(rows) >= 2, f"{path}: no rows"
    header = rows[0]
    assert set(columns) <= set(header), (path, header)
    assert all(len(r) == len(header) for r in rows[1:]), f"{path}: rows of other lengths"
    return [dict(zip(header, r, strict=True)) for r in rows[1:]]


def mesh(path: Path) -> None:
    """The OBJ at ``path`` loads as a mesh with faces and a volume's extent."""
    import trimesh

    m = trimesh.load(path, force="mesh")
    assert len(m.faces) > 0 and len(m.vertices) >= 4, f"{path}: no mesh"
    assert float(np.min(m.extents)) > 0.0, (path, m.extents)
