"""What a tab may send over viser's websocket: a whitelist read off each frame before viser
decodes it.

viser 1.1.1 acts on every client->server message type it knows, whichever page (or script)
sent it. Some of them do harm in a shared lesson server: ``ShareUrlRequest`` opens viser's
public share tunnel (the lesson server would be reachable from the internet),
``GuiFormDirtyMessage`` is relayed to every tab and kept for each new one (memory and traffic
grow without bound), and an upload is buffered whole at whatever size the client declares.
So each frame is read here first (only its ``type`` and, for uploads, a few fields) and
dropped unless it is one CBF Lab needs:

* the camera, GUI edits, drags of scene nodes and transform controls (what the page sends);
* uploads, refused on their declared size (and at most two at a time per tab), and cut off
  as soon as more bytes arrive than were declared, so at most ``max_upload`` bytes per
  transfer are ever held;
* a GUI edit is at most ``MAX_EDIT`` bytes (the page bridge's messages are 4 kB; a number or
  a slider a few bytes), and sets only a value its element accepts (``check_edit``, see
  ``app.ui.client_edits``).

A tab that sends faster than ``RATE`` frames a second is read more slowly (its own messages
wait; nothing is dropped and no other tab notices). Dropped frames are counted, and logged
once per type, briefly.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec

log = logging.getLogger("cbf_lab.wire")

ALLOWED = frozenset({
    "ViewerCameraMessage", "GuiUpdateMessage",
    "FileTransferStartUpload", "FileTransferPart",
    "TransformControlsUpdateMessage", "TransformControlsDragStartMessage",
    "TransformControlsDragEndMessage", "SceneNodeDragMessage", "SceneNodeClickMessage",
})
MAX_EDIT = 64 * 1024  # bytes of one GuiUpdateMessage frame
MAX_FRAME = 2 * 1024 * 1024  # bytes of any frame (an upload part included)
MAX_TRANSFERS = 2  # uploads in flight per tab
MAX_PARTS = 65536
RATE = 300.0  # frames per second a tab may send, on average
BURST = 600.0
UploadRefused = Callable[[Any, str, str], None]  # (connection, file name, message)
EditCheck = Callable[[str, object], bool]  # (element uuid, updates): may viser apply it?


class _Head(msgspec.Struct):
    type: str


class _Start(msgspec.Struct):
    transfer_uuid: str
    filename: str
    part_count: int
    size_bytes: int


class _Edit(msgspec.Struct):
    uuid: str
    updates: Any


class _Part(msgspec.Struct):
    transfer_uuid: str
    content: bytes


@dataclass
class Transfer:
    """An upload in flight. One that broke its declaration stays ``dead`` in its tab's slot:
    viser still holds what it received (up to the declared size) until the tab closes."""

    declared: int
    parts: int
    received: int = 0
    seen: int = 0
    dead: bool = False


@dataclass
class WireStats:
    """What the filter dropped, by message type (tests, diagnostics)."""

    dropped: Counter[str] = field(default_factory=Counter)
    uploads_refused: int = 0
    _logged: set[str] = field(default_factory=set)

    def drop(self, kind: str) -> None:
        self.dropped[kind] += 1
        if kind not in self._logged and len(self._logged) < 64:
            self._logged.add(kind)
            ours = kind.startswith(("a ", "an "))  # a description, not the client's text
            log.warning("a tab sent %s, which CBF Lab does not accept; dropped (logged once)",
                        kind if ours else _brief(kind))


def _brief(text: str, limit: int = 40) -> str:
    return repr(text if len(text) <= limit else text[:limit - 1] + "…")


class ConnectionFilter:
    """The whitelist for one websocket connection (see the module docstring)."""

    def __init__(self, stats: WireStats, max_upload: int,
                 on_upload_refused: UploadRefused | None = None, connection: Any = None,
                 check_edit: EditCheck | None = None) -> None:
        self.stats = stats
        self.check_edit = check_edit
        self.max_upload = max_upload
        self.on_upload_refused = on_upload_refused
        self.connection = connection
        self.transfers: dict[str, Transfer] = {}
        self._tokens = BURST
        self._last = time.monotonic()

    def admit(self, frame: object) -> bool:
        """Whether viser may see this frame."""
        if not isinstance(frame, bytes | bytearray | memoryview) or len(frame) > MAX_FRAME:
            self.stats.drop("an oversized or text frame")
            return False
        try:
            kind = msgspec.msgpack.decode(frame, type=_Head).type
        except (msgspec.DecodeError, msgspec.ValidationError):
            self.stats.drop("a malformed frame")
            return False
        if kind not in ALLOWED:
            self.stats.drop(kind)
            return False
        if kind == "GuiUpdateMessage":
            return self._edit(frame)
        if kind == "FileTransferStartUpload":
            return self._start(frame)
        if kind == "FileTransferPart":
            return self._part(frame)
        return True

    def _edit(self, frame: bytes) -> bool:
        if len(frame) > MAX_EDIT:
            self.stats.drop("an oversized GuiUpdateMessage")
            return False
        if self.check_edit is None:
            return True
        try:
            edit = msgspec.msgpack.decode(frame, type=_Edit)
        except (msgspec.DecodeError, msgspec.ValidationError):
            self.stats.drop("a malformed GuiUpdateMessage")
            return False
        if not self.check_edit(edit.uuid, edit.updates):
            self.stats.drop("a GuiUpdateMessage its element does not accept")
            return False
        return True

    def _start(self, frame: bytes) -> bool:
        try:
            start = msgspec.msgpack.decode(frame, type=_Start)
        except (msgspec.DecodeError, msgspec.ValidationError):
            self.stats.drop("a malformed FileTransferStartUpload")
            return False
        name = start.filename[:80]
        if start.size_bytes > self.max_upload:
            return self._refuse(name, f"{name} is {start.size_bytes / 2**20:.1f} MiB; uploads "
                                f"are limited to {self.max_upload / 2**20:g} MiB")
        if start.size_bytes < 0 or not 0 <= start.part_count <= MAX_PARTS:
            return self._refuse(name, f"{name}: the upload was malformed")
        if len(self.transfers) >= MAX_TRANSFERS:
            return self._refuse(name, f"{name}: wait until the uploads underway have finished")
        if start.transfer_uuid in self.transfers:
            return self._refuse(name, f"{name}: the upload was malformed")
        if start.part_count > 0:
            self.transfers[start.transfer_uuid] = Transfer(start.size_bytes, start.part_count)
        return True

    def _part(self, frame: bytes) -> bool:
        try:
            part = msgspec.msgpack.decode(frame, type=_Part)
        except (msgspec.DecodeError, msgspec.ValidationError):
            self.stats.drop("a malformed FileTransferPart")
            return False
        transfer = self.transfers.get(part.transfer_uuid)
        if transfer is None or transfer.dead:
            self.stats.drop("a FileTransferPart of no accepted upload")
            return False
        transfer.received += len(part.content)
        transfer.seen += 1
        if transfer.received > transfer.declared or transfer.seen > transfer.parts:
            transfer.dead = True
            self.stats.drop("a FileTransferPart beyond its declared size")
            return False
        if transfer.seen == transfer.parts:
            self.transfers.pop(part.transfer_uuid)  # viser assembles it now
        return True

    def _refuse(self, name: str, message: str) -> bool:
        self.stats.uploads_refused += 1
        if self.on_upload_refused is not None:
            try:
                self.on_upload_refused(self.connection, name, message)
            except Exception:  # telling the tab must not break its connection
                log.debug("upload refusal not shown", exc_info=True)
        return False

    async def pace(self) -> None:
        """Wait as long as this tab's send rate requires (a token bucket)."""
        now = time.monotonic()
        self._tokens = min(BURST, self._tokens + (now - self._last) * RATE)
        self._last = now
        if self._tokens < 1.0:
            await asyncio.sleep((1.0 - self._tokens) / RATE)
            self._tokens = 1.0
            self._last = time.monotonic()
        self._tokens -= 1.0


def guard(connection: Any, flt: ConnectionFilter) -> None:
    """Make ``connection.recv()`` return only frames ``flt`` admits (viser's consumer loop
    reads every frame through it)."""
    original = connection.recv

    async def recv(*args: Any, **kwargs: Any) -> Any:
        while True:
            frame = await original(*args, **kwargs)
            await flt.pace()
            if flt.admit(frame):
                return frame

    connection.recv = recv
