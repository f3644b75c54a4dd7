"""Meshcat's standalone HTML built in-process, with no server and no socket.

meshcat's ``Visualizer.static_html()`` asks its server (over ZeroMQ) for the scene; the server
keeps a tree of the last command per path and pours it, with the viewer's ``main.min.js``,
into one HTML page. :class:`RecordingWindow` takes the same commands as meshcat's
``ViewerWindow`` (``send(command)``), keeps the same tree (``meshcat.servers.tree``) with the
server's rules, and writes the same page, so a ``meshcat.Visualizer(window=RecordingWindow())``
is used unchanged. ``tests/test_replay_servers.py`` compares its page with the server's.

:func:`add_overlay` then writes the run's name, its clock and a legend over the view: a
``<div>`` whose time the page updates from the animation player's own clock
(``viewer.animator.time``, the playback time the scrubber shows), so it follows play, pause
and scrubbing. The names are text a user wrote (a run file's ``meta``): escaped. The page
carries a Content-Security-Policy (:func:`content_security_policy`) that lets only its own
inline scripts run, named by their SHA-256 as the page is built, before any user text is in it.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import re
from collections.abc import Mapping
from pathlib import Path

import meshcat
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

from scara.core.errors import ScaraError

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


OVERLAY = """<div id="scara-overlay" style="position: absolute; left: 12px; top: 12px;
     padding: 8px 12px; border-radius: 6px; background: rgba(0, 0, 0, 0.55); color: #fff;
     font: 14px/1.45 system-ui, sans-serif; pointer-events: none; z-index: 10;">
  <div id="scara-title" style="font-weight: 600; font-size: 16px;">{title}</div>
  <div id="scara-run-name" style="font-size: 13px;">{name}</div>
  <div id="scara-time" style="font-variant-numeric: tabular-nums;">{clock}</div>
  <div style="font-size: 12px; opacity: 0.9;">{legend}</div>
</div>
<script>{script}</script>
"""
#: The overlay's script: numbers only (the clock), no user text.
OVERLAY_SCRIPT = """
(function () {{
  var clock = {clock_json};  // the run's time at the first and the last frame [s]
  var el = document.getElementById("scara-time");
  function text(t) {{
    return "t = " + t.toFixed(2) + " s of " + clock.t_end.toFixed(2) + " s" + clock.speed;
  }}
  function tick() {{
    var played = Math.min(1, Math.max(0, viewer.animator.time * clock.fps / (clock.frames - 1)));
    el.textContent = text(clock.t_start + played * (clock.t_end - clock.t_start));
    requestAnimationFrame(tick);
  }}
  tick();
}})();
"""
SWATCH = '<span style="color: #{color:06x};">&#9632;</span> {label}'


#: An inline script of a page (what the browser hashes: the text between the tags).
SCRIPT = re.compile(r"<script\b[^>]*>(.*?)</script\s*>", re.DOTALL | re.IGNORECASE)
#: What the replay needs besides its own scripts, found by loading it in headless Chromium
#: and reading the console's CSP violations: its inline styles (the viewer's and dat.GUI's,
#: inserted as it starts), dat.GUI's data: icons, and the scene's commands, which the page
#: fetches from data: URLs. Nothing else: no eval, no worker, no network.
POLICY = (
    "default-src 'none'",
    "style-src 'unsafe-inline'",
    "img-src data:",
    "connect-src data:",
    "base-uri 'none'",
    "form-action 'none'",
)


def script_hash(script: str) -> str:
    """The CSP source of an inline script: ``'sha256-...'`` of its text (UTF-8)."""
    digest = base64.b64encode(hashlib.sha256(script.encode("utf-8")).digest()).decode("ascii")
    return f"'sha256-{digest}'"


def content_security_policy(scripts: list[str]) -> str:
    """The replay's policy: only the inline ``scripts`` given run (by their hashes), plus
    :data:`POLICY`."""
    hashes = " ".join(dict.fromkeys(script_hash(s) for s in scripts if s)) or "'none'"
    return "; ".join([POLICY[0], f"script-src {hashes}", *POLICY[1:]])


def _with_policy(page: str, scripts: list[str]) -> str:
    """``page`` with the policy of ``scripts`` as a ``<meta>`` at the start of its head."""
    meta = (
        '<meta http-equiv="Content-Security-Policy" '
        f'content="{html.escape(content_security_policy(scripts), quote=False)}">'
    )
    head = re.search(r"<head\b[^>]*>(\s*<meta charset=[^>]*>)?", page, re.IGNORECASE)
    if head is None:
        raise ScaraError("the Meshcat page has no <head>: no place for its security policy")
    return page[: head.end()] + meta + page[head.end() :]


def add_overlay(
    page: str,
    name: str,
    title: str,
    t_start: float,
    t_end: float,
    frames: int,
    fps: int,
    speed: float = 1.0,
    legend: Mapping[str, int] | None = None,
) -> str:
    """``page`` with the run's ``title`` and ``name``, its clock and a ``legend`` over the view.

    The clock reads ``t = T s of t_end s``: frame ``f`` of ``frames`` (played at ``fps``)
    shows the run at ``t_start + f / (frames - 1) (t_end - t_start)`` [s]; `` (x speed)`` is
    added when the replay is not at speed 1. ``legend``: label -> colour 0xRRGGBB. The
    page's title becomes ``name``. ``title``, ``name`` and the legend's labels are escaped;
    the page gets a Content-Security-Policy under which only its inline scripts (Meshcat's
    ``page``'s and the clock's) run.
    """
    clock = {
        "t_start": float(t_start),
        "t_end": float(t_end),
        "frames": max(2, int(frames)),
        "fps": int(fps),
        "speed": "" if speed == 1 else f" (\u00d7{speed:g})",
    }
    first = f"t = {t_start:.2f} s of {t_end:.2f} s{clock['speed']}"  # before the script runs
    script = OVERLAY_SCRIPT.format(clock_json=json.dumps(clock).replace("</", "<\\/"))
    own = [*SCRIPT.findall(page), script]  # hashed before any user text is in the page
    overlay = OVERLAY.format(
        title=html.escape(title),
        name=html.escape(f"run {name}"),
        clock=html.escape(first),
        legend=" &nbsp; ".join(
            SWATCH.format(color=c, label=html.escape(k)) for k, c in (legend or {}).items()
        ),
        script=script,
    )
    titled = page.replace("<title>MeshCat</title>", f"<title>{html.escape(name)}</title>", 1)
    at = titled.rindex("</body>")
    return _with_policy(titled[:at] + overlay + titled[at:], own)
