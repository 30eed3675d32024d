"""Whether a standalone page will load: the scene's commands checked as the browser reads them.

The scene's fallback (:func:`arsmc.viz.scene.scene_objects`) replaces each mesh it knows
the browser cannot draw. This is the check after it, on what the page embeds, so that
``arsmc view --html`` never writes a page that will not load, whatever slipped through:

- every object's geometries and materials are the ones it refers to;
- every embedded mesh is one the viewer's loaders read (STL whose size holds its
  triangles, OBJ whose faces do not mix attributes, a COLLADA document), and not empty;
- every matrix and animation track is finite numbers;
- the encoded scene fits in one browser string (the page decodes it with ``atob``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import umsgpack

from .commands import Command
from .scene import mesh_problem

__all__ = ["MAX_SCENE_CHARACTERS", "page_problems"]

MAX_SCENE_CHARACTERS = (1 << 29) - 24
"""The longest string Chromium's JavaScript engine holds (V8's limit, 2^29 - 24): the page's
base64 scene must fit in one."""


def page_problems(commands: Sequence[Command], encoded_size: int = 0) -> list[str]:
    """What would stop a page of ``commands`` from loading, one entry per problem
    (empty: it loads). ``encoded_size``: length of the page's base64 scene [characters]."""
    problems = []
    for command in commands:
        where = command.get("path", "")
        kind = command.get("type")
        if kind == "set_object":
            problems += [f"{where}: {p}" for p in _object_problems(command.get("object"))]
        elif kind == "set_transform" and not _finite(command.get("matrix")):
            problems.append(f"{where}: its transform is not finite numbers")
        elif kind == "set_animation":
            for clip in command.get("animations", []):
                tracks = _tracks(clip)
                if not all(_finite(t.get("values")) and _finite(t.get("times")) for t in tracks):
                    problems.append(f"{clip.get('path', '')}: its animation is not finite numbers")
    if encoded_size > MAX_SCENE_CHARACTERS:
        problems.append(
            f"the scene is {encoded_size / 1e6:.0f} million characters, more than a browser "
            f"holds in one string ({MAX_SCENE_CHARACTERS / 1e6:.0f} million); use a lower --fps, "
            "--geometry collision or a shorter run"
        )
    return problems


def _object_problems(obj: Any) -> Iterator[str]:
    if not isinstance(obj, dict) or not isinstance(obj.get("object"), dict):
        yield "not a three.js object"
        return
    node = obj["object"]
    geometries = {g.get("uuid"): g for g in obj.get("geometries", []) if isinstance(g, dict)}
    materials = {m.get("uuid") for m in obj.get("materials", []) if isinstance(m, dict)}
    if not _finite(node.get("matrix", [0.0])):
        yield "its matrix is not finite numbers"
    if node.get("type") == "_meshfile_object":  # a COLLADA file with its own materials
        yield from _mesh_problems(node.get("format"), node.get("data"))
        return
    if "geometry" in node and node["geometry"] not in geometries:
        yield "refers to a geometry it does not carry"
    if "material" in node and node["material"] not in materials:
        yield "refers to a material it does not carry"
    for geometry in geometries.values():
        if geometry.get("type") == "_meshfile_geometry":
            yield from _mesh_problems(geometry.get("format"), geometry.get("data"))
        data = geometry.get("data")
        attributes = data.get("attributes", {}) if isinstance(data, dict) else {}
        for attribute in attributes.values():
            if not _finite(attribute.get("array")):
                yield "a vertex array that is not finite numbers"


def _mesh_problems(mesh_format: Any, data: Any) -> Iterator[str]:
    if isinstance(data, umsgpack.Ext):
        data = data.data
    if not isinstance(data, (bytes, str)) or not data:
        yield f"an empty {mesh_format} mesh"
        return
    problem = mesh_problem(str(mesh_format), data)
    if problem:
        yield f"its {mesh_format} mesh cannot be drawn ({problem})"


def _tracks(clip: dict[str, Any]) -> list[dict[str, Any]]:
    inner = clip.get("clip", {})
    return [t for t in inner.get("tracks", []) if isinstance(t, dict)]


def _finite(values: Any) -> bool:
    """Whether ``values`` (a list of numbers or a Float32Array) holds finite numbers only."""
    if values is None:
        return True
    if isinstance(values, umsgpack.Ext):
        if values.type != 0x17:  # Float32Array; other typed arrays are integers
            return True
        array = np.frombuffer(values.data, dtype=np.float32)
    else:
        try:
            array = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            return False
    return bool(np.all(np.isfinite(array)))
