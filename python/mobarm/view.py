# SPDX-License-Identifier: BSD-3-Clause
"""A 3D replay of a run as one self-contained HTML file (work in progress): meshcat's viewer (the
three.js bundle its PyPI wheel ships) inlined, the scene and an animation given to it as msgpack
commands, so the file opens offline with a time slider, play/pause and speed."""
from __future__ import annotations

import base64
import importlib.resources
from typing import Any, Iterable


def html(commands: Iterable[Any], title: str = "mobarm") -> str:
    """The page for meshcat commands (meshcat.commands.SetObject, SetTransform, SetAnimation)."""
    import umsgpack

    viewer = (importlib.resources.files("meshcat") / "viewer" / "dist" / "main.min.js").read_text()
    calls = "\n".join(
        'viewer.handle_command_bytearray(Uint8Array.from(atob("'
        + base64.b64encode(umsgpack.packb(c.lower())).decode() + '"), ch => ch.charCodeAt(0)));' for c in commands)
    return (f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{title}</title>'
            '<style>body {margin: 0} #meshcat-pane {width: 100vw; height: 100vh; overflow: hidden}</style>'
            f'</head><body><div id="meshcat-pane"></div><script>{viewer}</script>'
            '<script>var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
            f'{calls}\n</script></body></html>')
