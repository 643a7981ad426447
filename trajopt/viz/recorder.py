"""A meshcat window without a server: records the scene and writes it as one static page.

meshcat's own `static_html()` asks a running server for its scene tree; this window keeps the
same tree (meshcat's `SceneTree`, with the server's rules for replacing objects, properties and
animations) in-process, so pages can be written on a headless machine without opening ports.
The page embeds meshcat's viewer script and decodes the commands synchronously, in order.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import meshcat
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"


class RecordingWindow:
    """Stands in for `meshcat.visualizer.ViewerWindow`: `send` stores instead of forwarding."""

    web_url = None

    def __init__(self) -> None:
        self.tree = SceneTree()

    def send(self, command) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data["path"].split("/") if p]
        node = find_node(self.tree, path)
        kind = data["type"]
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise ValueError(f"meshcat command {kind!r} cannot be recorded")

    def commands(self) -> list[bytes]:
        """The scene as msgpack commands, in the order meshcat's server replays them."""
        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def close(self) -> None:
        pass


def recording_visualizer() -> meshcat.Visualizer:
    """A `meshcat.Visualizer` drawing into a :class:`RecordingWindow`."""
    return meshcat.Visualizer(window=RecordingWindow())


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#trajopt-overlay {{ position: absolute; left: 10px; top: 10px; padding: 6px 10px;
  font: 14px sans-serif; color: #fff; background: rgba(0, 0, 0, 0.45); border-radius: 4px;
  pointer-events: none; white-space: pre; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="trajopt-overlay"></div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  function bytes(s) {{
    var b = atob(s), u = new Uint8Array(b.length);
    for (var i = 0; i < b.length; i++) u[i] = b.charCodeAt(i);
    return u;
  }}
  var commands = {commands};
  for (var i = 0; i < commands.length; i++) viewer.handle_command_bytearray(bytes(commands[i]));
}})();
</script>
<script>
{extra_js}
</script>
</body>
</html>
"""


def page_html(window: RecordingWindow, title: str = "trajopt replay", extra_js: str = "") -> str:
    """A self-contained page (viewer script, scene, animation) that plays without a server."""
    encoded = [base64.b64encode(c).decode("ascii") for c in window.commands()]
    return _PAGE.format(
        title=html.escape(title),
        viewer_js=VIEWER_JS.read_text(),
        commands=json.dumps(encoded),
        extra_js=extra_js,
    )
