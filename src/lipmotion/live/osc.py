"""ARKit blendshape weights over the VMC protocol (OSC over UDP), as VTuber apps receive them.

The Virtual Motion Capture protocol (VMC) carries blendshapes as OSC messages:
``/VMC/Ext/Blend/Val`` with a name (string) and a value (float), one per
shape, then ``/VMC/Ext/Blend/Apply`` (no arguments) to apply them together.
:class:`VmcSender` sends the 52 ARKit weights of each frame that way through
python-osc (each frame as one OSC bundle of the 52 values and the Apply, so a
receiver never applies half a frame; python-osc, VSeeFace, VNyan, Warudo and
other VMC receivers read bundles). The default target is this machine
(127.0.0.1, port 39539, VMC's usual port); another host only when given.
"""

from __future__ import annotations

import socket

import numpy as np

from ..errors import LipmotionError

#: VMC's usual receiving port.
VMC_PORT: int = 39539
VAL_ADDRESS = "/VMC/Ext/Blend/Val"
APPLY_ADDRESS = "/VMC/Ext/Blend/Apply"


def parse_host_port(text: str, default_host: str = "127.0.0.1",
                    allow_any: bool = False) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT`` or ``PORT`` -> (host, port); a clear error otherwise.

    ``allow_any`` accepts port 0 (a server then picks a free port).
    """
    s = str(text).strip()
    host, sep, port = s.rpartition(":")
    if not sep:
        host, port = "", s
    host = host.strip("[]") or default_host
    try:
        p = int(port)
    except ValueError:
        raise LipmotionError(f"{text!r}: expected HOST:PORT, e.g. 127.0.0.1:{VMC_PORT}") from None
    if not (0 if allow_any else 1) <= p <= 65535:
        raise LipmotionError(f"{text!r}: port must be {0 if allow_any else 1}-65535")
    return host, p


def vmc_bundle(names, weights) -> bytes:
    """One frame as an OSC bundle: a ``/VMC/Ext/Blend/Val name value`` per shape, then Apply."""
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    bundle = OscBundleBuilder(IMMEDIATELY)
    for name, w in zip(names, np.asarray(weights, dtype=np.float64), strict=True):
        m = OscMessageBuilder(VAL_ADDRESS)
        m.add_arg(str(name), "s")
        m.add_arg(float(w), "f")
        bundle.add_content(m.build())
    bundle.add_content(OscMessageBuilder(APPLY_ADDRESS).build())
    return bundle.build().dgram


class VmcEncoder:
    """Fast :func:`vmc_bundle` for a fixed list of names.

    The bundle is built once by python-osc; each frame only the 4-byte
    big-endian float of every ``Val`` message is rewritten (each message ends
    with its float argument), so a frame costs a few microseconds.
    """

    def __init__(self, names):
        self.names = tuple(str(n) for n in names)
        template = bytearray(vmc_bundle(self.names, np.zeros(len(self.names))))
        # bundle: "#bundle\0" + 8-byte time tag, then (int32 size, message) per element
        offsets = []
        pos = 16
        for _ in range(len(self.names) + 1):
            size = int.from_bytes(template[pos:pos + 4], "big")
            offsets.append(pos + 4 + size - 4)  # the message's last 4 bytes: the float
            pos += 4 + size
        self._template = template
        self._offsets = np.asarray(offsets[:-1])
        self._buf = np.frombuffer(self._template, dtype=np.uint8)

    def encode(self, weights) -> bytes:
        w = np.asarray(weights, dtype=">f4").reshape(-1)
        if w.size != len(self.names):
            raise ValueError(f"expected {len(self.names)} weights, got {w.size}")
        raw = np.frombuffer(w.tobytes(), dtype=np.uint8).reshape(-1, 4)
        for k in range(4):
            self._buf[self._offsets + k] = raw[:, k]
        return bytes(self._template)


class VmcSender:
    """Sends each frame's ARKit weights to a VMC receiver over UDP.

    Parameters
    ----------
    host : str
        Receiver address (default this machine only).
    port : int
        Receiver UDP port (default 39539).

    ``send(frame, arkit_names)`` is the sink interface of
    :class:`~lipmotion.live.loop.FrameHub`.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = VMC_PORT):
        try:
            import pythonosc  # noqa: F401  (the encoder needs it)
        except ImportError:
            raise LipmotionError("VMC output needs the python-osc package; run: pip install "
                                 "'lipmotion[live]'", parameter="osc") from None
        self.host, self.port = host, int(port)
        try:
            info = socket.getaddrinfo(host, self.port, type=socket.SOCK_DGRAM)[0]
            self._sock = socket.socket(info[0], socket.SOCK_DGRAM)
            self._address = info[4]
        except OSError as exc:
            raise LipmotionError(f"cannot send OSC to {host}:{port} ({exc}); check the address") from None
        self._encoder: VmcEncoder | None = None
        self.sent = 0
        self.errors = 0

    def send_weights(self, names, weights) -> None:
        """Send one frame of weights (names and values in the same order)."""
        names = tuple(names)
        if self._encoder is None or self._encoder.names != names:
            self._encoder = VmcEncoder(names)
        try:
            self._sock.sendto(self._encoder.encode(weights), self._address)
            self.sent += 1
        except OSError:  # receiver gone / network down: count, keep going
            self.errors += 1

    def send(self, frame, arkit_names) -> None:
        self.send_weights(arkit_names, frame.arkit)

    def close(self) -> None:
        self._sock.close()


__all__ = ["APPLY_ADDRESS", "VAL_ADDRESS", "VMC_PORT", "VmcEncoder", "VmcSender", "parse_host_port", "vmc_bundle"]
