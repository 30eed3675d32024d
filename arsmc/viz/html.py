"""A standalone HTML page of a meshcat scene: the viewer and the scene in one file.

The page carries meshcat's bundled viewer (``main.min.js``) inline and the scene as
one gzip-compressed, base64-encoded stream of msgpack commands, which the page
inflates with the browser's ``DecompressionStream`` and replays in order. Nothing is
fetched from the network, so the file opens offline; compression keeps large COLLADA
meshes (the panda's visuals are 10 MB of XML) to a few megabytes.

The page sets ``data-arsmc-commands`` on ``<body>`` once the scene is loaded (and
``data-arsmc-error`` if it could not be), which is what the browser tests wait for.
"""

from __future__ import annotations

import base64
import gzip
import html
import importlib.util
import struct
from collections.abc import Sequence
from functools import cache
from pathlib import Path

from .commands import Command, pack

__all__ = ["pack_commands", "standalone_html", "viewer_script"]

_TEMPLATE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#arsmc-legend {{
  position: absolute; left: 8px; top: 8px; padding: 4px 8px; border-radius: 4px;
  font: 13px sans-serif; color: #fff; background: rgba(0, 0, 0, 0.45);
}}
#arsmc-legend span {{ display: inline-block; width: 10px; height: 10px; margin-right: 6px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="arsmc-legend">{legend}<div id="arsmc-status"></div></div>
<script>
{viewer}
</script>
<script id="arsmc-scene" type="application/octet-stream">{scene}</script>
<script>
(async function () {{
  const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  window.viewer = viewer;
  try {{
    if (typeof DecompressionStream === "undefined") {{
      throw new Error("this browser has no DecompressionStream; use a browser from 2023 on");
    }}
    const text = atob(document.getElementById("arsmc-scene").textContent.trim());
    const packed = new Uint8Array(text.length);
    for (let i = 0; i < text.length; i++) packed[i] = text.charCodeAt(i);
    const stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("gzip"));
    const bytes = new Uint8Array(await new Response(stream).arrayBuffer());
    const sizes = new DataView(bytes.buffer);
    let offset = 0, count = 0;
    while (offset < bytes.length) {{
      const size = sizes.getUint32(offset, true);
      offset += 4;
      viewer.handle_command_bytearray(bytes.slice(offset, offset + size));
      offset += size;
      count += 1;
    }}
    document.body.dataset.arsmcCommands = String(count);
  }} catch (error) {{
    document.getElementById("arsmc-status").textContent = "could not load the scene: " + error;
    document.body.dataset.arsmcError = String(error);
  }}
}})();
</script>
</body>
</html>
"""


@cache
def viewer_script() -> str:
    """meshcat's bundled viewer, the JavaScript that the page embeds."""
    # Found without importing meshcat, whose package imports its whole server (tornado).
    spec = importlib.util.find_spec("meshcat")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("meshcat is not installed (pip install meshcat)")
    folder = Path(next(iter(spec.submodule_search_locations)))
    path = folder / "viewer" / "dist" / "main.min.js"
    # An inline script ends at the first "</script"; the bundle has none, but be safe.
    return path.read_text(encoding="utf-8").replace("</script", "<\\/script")


def pack_commands(commands: Sequence[Command]) -> bytes:
    """Commands as one gzip stream of length-prefixed (uint32, little-endian) msgpack blobs."""
    blobs = []
    for command in commands:
        blob = pack(command)
        blobs.append(struct.pack("<I", len(blob)))
        blobs.append(blob)
    # mtime=0: the same scene gives the same bytes.
    return gzip.compress(b"".join(blobs), compresslevel=6, mtime=0)


def standalone_html(
    commands: Sequence[Command],
    title: str = "arsmc",
    legend: Sequence[tuple[str, tuple[float, float, float]]] = (),
) -> str:
    """A self-contained page that replays ``commands`` in meshcat's viewer.

    Args:
        commands: Viewer commands (:mod:`arsmc.viz.commands`), applied in order.
        title: Page title.
        legend: Lines of the legend drawn in the top left corner, each with an RGB
            colour in [0, 1].
    """
    items = "".join(
        f'<div><span style="background: {_css(color)}"></span>{html.escape(text)}</div>'
        for text, color in legend
    )
    scene = base64.b64encode(pack_commands(commands)).decode("ascii")
    return _TEMPLATE.format(
        title=html.escape(title), legend=items, viewer=viewer_script(), scene=scene
    )


def _css(color: tuple[float, float, float]) -> str:
    r, g, b = (round(255 * min(max(c, 0.0), 1.0)) for c in color)
    return f"rgb({r}, {g}, {b})"
