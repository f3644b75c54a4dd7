"""Meshcat's standalone HTML built in-process, with no server and no socket.

meshcat's ``Visualizer.static_html()`` asks its server (over ZeroMQ) for the scene; the server
keeps a tree of the last command per path and pours it, with the viewer's ``main.min.js``,
into one HTML page. :class:`RecordingWindow` takes the same commands as meshcat's
``ViewerWindow`` (``send(command)``), keeps the same tree (``meshcat.servers.tree``) with the
server's rules, and writes the same page, so a ``meshcat.Visualizer(window=RecordingWindow())``
is used unchanged. ``tests/test_replay.py`` compares its page with the server's.
"""

from __future__ import annotations

import base64
from pathlib import Path

import meshcat
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

from scara.errors import ScaraError

MAIN_MIN_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"

# The page of meshcat 0.3.2 (meshcat/servers/zmqserver.py, ``get_scene``), byte for byte.
PAGE = """
                <!DOCTYPE html>
                <html>
                    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
                    <body>
                        <div id="meshcat-pane">
                        </div>
                        <script>
                            {mainminjs}
                        </script>
                        <script>
                            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
                            {commands}
                        </script>
                         <style>
                            body {{margin: 0; }}
                            #meshcat-pane {{
                                width: 100vw;
                                height: 100vh;
                                overflow: hidden;
                            }}
                        </style>
                        <script id="embedded-json"></script>
                    </body>
                </html>
            """

COMMAND = """
fetch("data:application/octet-binary;base64,{}")
    .then(res => res.arrayBuffer())
    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));
    """


class RecordingWindow:
    """A meshcat viewer window that records the scene instead of sending it to a server."""

    web_url = None  # nothing is served
    server_proc = None

    def __init__(self) -> None:
        self.tree = SceneTree()

    def send(self, command) -> None:
        """Apply one meshcat command (``SetObject``, ``SetTransform``, ...) to the scene tree."""
        data = command.lower()
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        blob = umsgpack.packb(data)
        if kind == "set_transform":
            find_node(self.tree, path).transform = blob
        elif kind == "set_object":
            node = find_node(self.tree, path)
            node.object, node.properties = blob, []
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(blob)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = blob
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise ScaraError(f"a standalone Meshcat scene cannot take the command {kind!r}")

    def get_scene(self) -> str:
        """The standalone HTML page of the scene: the viewer inlined, then every command."""
        blobs = []
        for node in walk(self.tree):
            blobs += [node.object] if node.object is not None else []
            blobs += node.properties
            blobs += [node.transform] if node.transform is not None else []
            blobs += [node.animation] if node.animation is not None else []
        commands = "".join(COMMAND.format(base64.b64encode(b).decode("utf-8")) for b in blobs)
        return PAGE.format(mainminjs=MAIN_MIN_JS.read_text(encoding="utf-8"), commands=commands)
