"""A headless browser tab that speaks viser 1.1.1's websocket protocol, for tests and load
benches: it connects as a page would (subprotocol, Origin), sends the camera message that makes
a session start, keeps the GUI it is sent (by uuid and by label), and drives inputs the way a
browser does. It counts what it receives (bytes per second).

Wire format (see ``viser.infra._infra._message_producer``): server -> client frames are
[8 B msgpack size][8 B compressed size][zstd msgpack {"messages": [...]}][padding][raw
buffers]; client -> server frames are plain msgpack maps with a ``type`` key.
"""

from __future__ import annotations

import asyncio
import html
import json
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec
import viser
import websockets
import zstandard

SUBPROTOCOL = f"viser-v{viser.__version__}"


@dataclass
class Gui:
    uuid: str
    type: str
    label: str | None
    value: Any = None
    content: str | None = None
    props: dict[str, Any] = field(default_factory=dict)


class ViserTab:
    """One tab. ``await tab.open()``, then read ``tab.gui`` and drive it with ``set``.
    ``on_change(gui)`` (optional) sees every GUI element the server adds or updates, when it
    arrives (a load bench times the clock text this way); ``closed`` is set when the server
    ends the connection, after which a browser would reconnect with a new tab."""

    def __init__(self, url: str, origin: str | None = None, width: int = 1280,
                 height: int = 800) -> None:
        self.url = url
        self.origin = origin
        self.size = (width, height)
        self.gui: dict[str, Gui] = {}
        self.received_bytes = 0
        self.frames = 0
        self.opened_at = 0.0
        self.notifications: list[dict[str, Any]] = []
        self._ws: Any = None
        self._reader: asyncio.Task | None = None
        self._zstd = zstandard.ZstdDecompressor()
        self._bridge_n = 0
        self.on_change: Callable[[Gui], None] | None = None
        self.closed = asyncio.Event()

    async def open(self, camera: bool = True) -> None:
        headers = {"Origin": self.origin} if self.origin else None
        self._ws = await websockets.connect(self.url, subprotocols=[SUBPROTOCOL],
                                            additional_headers=headers, max_size=2**26,
                                            compression=None)
        self.opened_at = time.monotonic()
        self._reader = asyncio.create_task(self._read())
        if camera:
            await self.send_camera()

    async def close(self) -> None:
        if self._ws is not None:
            await self._ws.close()
        if self._reader is not None:
            self._reader.cancel()

    async def send(self, message: dict[str, Any]) -> None:
        await self._ws.send(msgspec.msgpack.encode(message))

    async def send_camera(self) -> None:
        w, h = self.size
        await self.send({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0),
                         "position": (3.0, -3.0, 3.0), "fov": 0.9, "near": 0.01,
                         "far": 1000.0, "image_height": h, "image_width": w,
                         "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)})

    # -- reading -------------------------------------------------------------------------------
    async def _read(self) -> None:
        try:
            async for frame in self._ws:
                if isinstance(frame, str):
                    continue
                self.received_bytes += len(frame)
                self.frames += 1
                size = int.from_bytes(frame[8:16], "little")
                inner = msgspec.msgpack.decode(self._zstd.decompress(frame[16:16 + size]))
                for message in inner.get("messages", ()):
                    self._apply(message)
        except websockets.ConnectionClosed:
            pass
        finally:
            self.closed.set()

    def _apply(self, m: dict[str, Any]) -> None:
        kind = m.get("type", "")
        if kind == "GuiRemoveMessage":
            self.gui.pop(m.get("uuid"), None)
        elif kind == "GuiUpdateMessage" and m.get("uuid") in self.gui:
            g = self.gui[m["uuid"]]
            for key, value in (m.get("updates") or {}).items():
                g.props[key] = value
                if key == "value":
                    g.value = value
                if key == "content":
                    g.content = value
            if self.on_change is not None:
                self.on_change(g)
        elif kind == "NotificationShowMessage":
            self.notifications.append(m.get("props") or m)
        elif "uuid" in m and "props" in m and kind.startswith("Gui"):
            props = m["props"] or {}
            g = self.gui[m["uuid"]] = Gui(m["uuid"], kind, props.get("label"),
                                          m.get("value", props.get("value")),
                                          props.get("content"), dict(props))
            if self.on_change is not None:
                self.on_change(g)

    # -- finding and driving inputs -------------------------------------------------------------
    def find(self, label: str, kind: str | None = None) -> Gui | None:
        for g in self.gui.values():
            if g.label == label and (kind is None or g.type == kind):
                return g
        return None

    def html(self, needle: str) -> str | None:
        """The content of the first HTML element that contains ``needle``."""
        for g in self.gui.values():
            if g.content and needle in g.content:
                return g.content
        return None

    async def wait_for(self, label: str, timeout: float = 15.0) -> Gui:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            g = self.find(label)
            if g is not None:
                return g
            await asyncio.sleep(0.05)
        raise TimeoutError(f"no GUI element labelled {label!r} after {timeout} s")

    async def set(self, label: str, value: Any) -> None:
        """Change an input as a browser does (a button press is ``True``)."""
        g = self.find(label)
        if g is None:
            raise KeyError(label)
        await self.send({"type": "GuiUpdateMessage", "uuid": g.uuid,
                         "updates": {"value": value}})

    async def bridge(self, kind: str, **fields: Any) -> None:
        """What the page script sends through the hidden ``cbf-bridge`` input."""
        self._bridge_n += 1
        await self.set("cbf-bridge", json.dumps({"n": self._bridge_n, "kind": kind, **fields}))

    def state(self, attribute: str) -> str | None:
        """An attribute of the session's hidden ``.cbf-state`` element (``data-open``, ...)."""
        text = self.html('class="cbf-state"')
        m = re.search(rf'{re.escape(attribute)}="([^"]*)"', text or "")
        return html.unescape(m.group(1)) if m else None

    async def ready(self, timeout: float = 15.0) -> str:
        """Do what the page script does once the open lesson's text has rendered: send
        ``ready`` for that opening, so the run starts now instead of after the server's
        fallback timeout. Returns the opening's number."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            opened = self.state("data-open")
            if opened and opened != "0" and self.find("cbf-bridge") is not None:
                await self.bridge("ready", open=opened)
                return opened
            await asyncio.sleep(0.05)
        raise TimeoutError(f"no lesson opened after {timeout} s")
