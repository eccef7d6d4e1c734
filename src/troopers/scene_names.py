"""Which map sources name a 3-D voxel scene (a MAV run) rather than a planar map: light to
import, so that reading a planar scenario loads nothing of :mod:`troopers.space`."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["SCENE_SUFFIXES", "SCENE_KIND_NAMES", "is_scene_spec"]

#: File suffixes of voxel scenes.
SCENE_SUFFIXES = (".npz",)

#: Generator kinds of 3-D scenes (``gen:KIND:SEED``; their generators: :data:`troopers.space.voxel_file.SCENE_KINDS`).
SCENE_KIND_NAMES = ("city",)


def is_scene_spec(spec: str | os.PathLike[str]) -> bool:
    """Whether ``spec`` names a 3-D scene: ``gen:KIND...`` of a 3-D kind (:data:`SCENE_KIND_NAMES`),
    or a path with a voxel-file suffix (:data:`SCENE_SUFFIXES`); it need not be valid.

    >>> is_scene_spec("gen:city:3"), is_scene_spec("gen:rooms:3"), is_scene_spec("town.npz")
    (True, False, True)
    """
    text = os.fspath(spec)
    if not isinstance(text, str):
        return False
    if not isinstance(spec, os.PathLike) and text.startswith("gen:"):
        return text.split(":")[1] in SCENE_KIND_NAMES
    return Path(text).suffix.lower() in SCENE_SUFFIXES
