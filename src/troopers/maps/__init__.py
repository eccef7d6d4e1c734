"""Occupancy maps: ROS map files, plain images, built-in scenes and seeded generators.

The usual entry point is :func:`load_map`, which accepts a ``.yaml`` ROS map, an image (with a
resolution), a built-in scene name such as ``"paper-fig3"`` or a generator spec such as
``"gen:rooms:3"``.
"""

from __future__ import annotations

from .builtin import BUILTIN_MAPS, DEFAULT_MAP, builtin_map, builtin_names
from .generate import GENERATORS, generate
from .io import classify_image, load_map, read_image_map, read_ros_map, write_ros_map

__all__ = [
    "BUILTIN_MAPS",
    "DEFAULT_MAP",
    "GENERATORS",
    "builtin_map",
    "builtin_names",
    "classify_image",
    "generate",
    "load_map",
    "read_image_map",
    "read_ros_map",
    "write_ros_map",
]
