"""Per-frame JSON to any number of WebSocket clients.

:class:`FrameServer` runs a ``websockets`` server on its own thread and event
loop. Each frame (see :meth:`lipmotion.live.loop.LiveFrame.to_dict`: time,
contractions, jaw angle, mouth measures, ARKit weights, latency) is one text
message::

    {"time": 1.23, "contractions": {"orbicularis_oris": 0.1, ...}, "jaw_angle": 8.5,
     "mouth": {"lip_gap": 0.9, ..., "lip_gap_norm": 0.18, ...},
     "arkit": {"jawOpen": 0.34, ...}, "latency": 0.038}

Slow clients: every client has its own queue of at most ``max_queue`` frames
and its own sender task. A client that reads slowly (or never) only fills its
own queue, where the oldest frames are dropped (counted in ``dropped``), and
its socket's bounded write buffer; the others get every frame, and memory does
not grow. A client that stops answering pings is disconnected by the library.

Client input: messages from clients are read and ignored; a message over
``max_message`` bytes, or anything not WebSocket, closes that one connection.

Binds 127.0.0.1 (this machine only) unless another host is given.

Who may connect: at most ``max_clients`` at once (more are answered HTTP 503),
and a browser page only from an allowed ``Origin`` (default: pages served from
localhost, 127.0.0.1 or [::1], any port), so a web site open in the user's
browser cannot read the stream; clients that send no Origin (programs, not
browsers) are accepted. Refused attempts are counted in ``refused``.
"""

from __future__ import annotations

import asyncio
import http
import re
import threading
from collections import deque

from ..errors import LipmotionError

#: Default for ``max_clients`` (``--ws-max-clients``).
DEFAULT_MAX_CLIENTS = 64

#: Origins allowed by default: pages served from this machine, any scheme and port.
LOCAL_ORIGIN = re.compile(r"^https?://(localhost|127\.0\.0\.1|\[::1\])(:\d+)?$", re.IGNORECASE)


def origin_allowed(origin: str | None, allowed: tuple[str, ...] | None) -> bool:
    """Whether a client sending ``origin`` (None: no Origin header, not a browser) may connect.

    ``allowed`` None: pages of this machine only; otherwise exact origins
    (``https://example.org``), or ``*`` for any.
    """
    if origin is None:
        return True
    if allowed is None:
        return bool(LOCAL_ORIGIN.match(origin))
    return "*" in allowed or origin.rstrip("/").lower() in {a.rstrip("/").lower() for a in allowed}


class _Client:
    __slots__ = ("ws", "queue", "event", "dropped")

    def __init__(self, ws, max_queue: int):
        self.ws = ws
        self.queue: deque[str] = deque()
        self.event = asyncio.Event()
        self.dropped = 0


class FrameServer:
    """A WebSocket server broadcasting frames.

    Parameters
    ----------
    port : int
        TCP port (0: any free port; read :attr:`port` after :meth:`start`).
    host : str
        Address to bind (default 127.0.0.1).
    max_queue : int
        Frames a client may have waiting before its oldest are dropped.
    write_limit : int
        Bytes the library buffers per client before a send waits.
    max_message : int
        Largest client message accepted, bytes.
    max_clients : int
        Clients served at once; more are refused (HTTP 503).
    origins : sequence of str, optional
        Browser origins allowed (``*``: any); default: localhost pages only.

    ``send(frame, arkit_names)`` is the sink interface of
    :class:`~lipmotion.live.loop.FrameHub`; :meth:`publish` sends any text.
    """

    def __init__(self, port: int, host: str = "127.0.0.1", max_queue: int = 16,
                 write_limit: int = 64 * 1024, max_message: int = 4096,
                 max_clients: int = DEFAULT_MAX_CLIENTS, origins=None):
        try:
            import websockets  # noqa: F401
            from websockets.asyncio.server import serve  # noqa: F401  (websockets >= 13)
        except ImportError:
            raise LipmotionError(
                "the WebSocket output needs the websockets package (13 or later); run: "
                "pip install 'lipmotion[live]'", parameter="ws"
            ) from None
        if not 0 <= int(port) <= 65535:
            raise LipmotionError(f"WebSocket port must be 0-65535, got {port}")
        self.host = host
        self.port = int(port)
        self.max_queue = max(1, int(max_queue))
        self.write_limit = int(write_limit)
        self.max_message = int(max_message)
        if int(max_clients) < 1:
            raise LipmotionError(f"max_clients {max_clients}: serve 1 client or more",
                                 parameter="max_clients")
        self.max_clients = int(max_clients)
        self.origins = None if origins is None else tuple(origins)
        self.refused = 0
        self.dropped = 0
        self.published = 0
        self.connections = 0
        self._clients: set[_Client] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stopping: asyncio.Event | None = None
        self._pending = 0

    # ------------------------------------------------------------------ server thread

    def _admit(self, connection, request):
        """The opening handshake's gate: the client cap and the Origin allow-list."""
        if not origin_allowed(request.headers.get("Origin"), self.origins):
            self.refused += 1
            return connection.respond(http.HTTPStatus.FORBIDDEN, "origin not allowed\n")
        if len(self._clients) + self._pending >= self.max_clients:
            self.refused += 1
            return connection.respond(http.HTTPStatus.SERVICE_UNAVAILABLE,
                                      f"too many clients (at most {self.max_clients})\n")
        self._pending += 1  # admitted; counted until its handler runs
        return None

    async def _handler(self, ws) -> None:
        self._pending = max(0, self._pending - 1)
        client = _Client(ws, self.max_queue)
        self._clients.add(client)
        self.connections += 1
        sender = asyncio.ensure_future(self._sender(client))
        try:
            async for _message in ws:  # client input is read and ignored
                pass
        except Exception:  # oversized, malformed or a dropped connection: just this client
            pass
        finally:
            self._clients.discard(client)
            sender.cancel()
            self.dropped += client.dropped

    async def _sender(self, client: _Client) -> None:
        try:
            while True:
                await client.event.wait()
                client.event.clear()
                while client.queue:
                    await client.ws.send(client.queue.popleft())
        except asyncio.CancelledError:
            raise
        except Exception:  # the connection closed while sending
            pass

    def _broadcast(self, text: str) -> None:
        self.published += 1
        for c in list(self._clients):
            if len(c.queue) >= self.max_queue:
                c.queue.popleft()
                c.dropped += 1
            c.queue.append(text)
            c.event.set()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._stopping = asyncio.Event()
        try:
            self._server = await serve(
                self._handler, self.host, self.port, max_size=self.max_message,
                write_limit=self.write_limit, max_queue=4, compression=None,
                process_request=self._admit)
        except OSError as exc:
            self._error = LipmotionError(
                f"cannot serve WebSocket on {self.host}:{self.port} ({exc.strerror or exc}); "
                "pick another port", parameter="ws")
            self._ready.set()
            return
        sock = next(iter(self._server.sockets))
        self.port = int(sock.getsockname()[1])
        self._ready.set()
        await self._stopping.wait()
        # no close handshake with clients that may not read: drop the connections
        self._server.close(close_connections=False)
        for c in list(self._clients):
            transport = getattr(c.ws, "transport", None)
            if transport is not None:
                transport.abort()
        try:
            await asyncio.wait_for(self._server.wait_closed(), 5.0)
        except TimeoutError:
            pass

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._main())
        finally:
            loop.close()

    # ------------------------------------------------------------------ public

    def start(self) -> FrameServer:
        """Bind and start serving; raises a clear error if the port is taken."""
        self._thread = threading.Thread(target=self._run, name="lipmotion-websocket", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            self._thread.join(2.0)
            raise self._error
        return self

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def clients(self) -> int:
        """Clients connected now."""
        return len(self._clients)

    def publish(self, text: str) -> None:
        """Queue a text message for every client (thread safe, never blocks)."""
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        try:
            loop.call_soon_threadsafe(self._broadcast, text)
        except RuntimeError:  # the loop is shutting down
            pass

    def send(self, frame, arkit_names) -> None:
        self.publish(frame.to_json(arkit_names))

    def close(self) -> None:
        loop = self._loop
        if loop is not None and not loop.is_closed() and self._stopping is not None:
            try:
                loop.call_soon_threadsafe(self._stopping.set)
            except RuntimeError:
                pass
        if self._thread is not None:
            self._thread.join(5.0)
        self.dropped += sum(c.dropped for c in self._clients)

    def __enter__(self) -> FrameServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["FrameServer"]
