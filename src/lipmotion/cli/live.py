"""``lipmotion live``: the microphone drives the face; ``lipmotion devices``: list audio devices."""

from __future__ import annotations

import argparse
import sys

from .common import add_face_options, add_mapping_options, face_of, mapping_of, size_option


def add_live_output_options(p: argparse.ArgumentParser) -> None:
    """--no-window, --size, --view, --osc, --ws, --seed, --still: shared by ``live`` and ``play``."""
    g = p.add_argument_group("output")
    g.add_argument("--no-window", action="store_true",
                   help="run without a window (no display needed; for servers)")
    g.add_argument("--size", default="640x480", help="window size WIDTHxHEIGHT (default 640x480)")
    g.add_argument("--view", default="front", choices=("front", "three-quarter", "profile", "three_quarter"),
                   help="camera view (default front)")
    g.add_argument("--osc", metavar="HOST:PORT",
                   help="send ARKit blendshapes with the VMC protocol (OSC/UDP), e.g. 127.0.0.1:39539; "
                   "a bare PORT means 127.0.0.1")
    g.add_argument("--ws", metavar="[HOST:]PORT",
                   help="serve per-frame JSON over WebSocket on PORT (127.0.0.1 unless HOST is given)")
    g.add_argument("--ws-max-clients", type=int, default=64, metavar="N",
                   help="WebSocket clients served at once; more are refused (default %(default)s)")
    g.add_argument("--ws-origin", action="append", metavar="ORIGIN",
                   help="a browser origin allowed to connect, e.g. https://example.org (repeat for "
                   "several; * for any); default: pages served from localhost only")
    g.add_argument("--seed", type=int, default=0,
                   help="seeds the window's blinks and head motion (default 0)")
    g.add_argument("--still", action="store_true", help="no blinks and no head motion in the window")
    g.add_argument("--quiet", action="store_true", help="no status lines")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "live",
        help="animate the face from the microphone in real time (window, OSC/VMC, WebSocket)",
        description="Microphone -> streaming analysis -> causal mapping -> the face, in real time "
        "(about 46 ms from sound to mouth). Shows the head in a window with fps and latency, "
        "and/or streams ARKit weights over VMC (--osc) and frames as JSON (--ws). Stop with "
        "Ctrl-C, by closing the window, or with --duration.",
    )
    p.add_argument("--device", help="input device: number or part of the name (see `lipmotion devices`)")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--block", type=float, default=4.0, help="audio block, ms (default 4)")
    add_face_options(p)
    add_mapping_options(p, mode=False)
    add_live_output_options(p)
    p.set_defaults(func=run)

    d = sub.add_parser("devices", help="list the audio devices (for --device)",
                       description="List the audio devices PortAudio sees, with their numbers "
                       "for --device; the default input and output are marked.")
    d.set_defaults(func=run_devices)


def parse_outputs(args: argparse.Namespace) -> dict:
    """The window, OSC and WebSocket options as keyword arguments of run_live / run_play."""
    from ..live.osc import parse_host_port
    from ..render.options import RenderOptions

    osc = parse_host_port(args.osc) if args.osc else None
    ws = parse_host_port(args.ws, allow_any=True) if args.ws else None
    if args.ws_max_clients < 1:
        from ..errors import LipmotionError

        raise LipmotionError(f"--ws-max-clients must be 1 or more, got {args.ws_max_clients}")
    ws_options = {"max_clients": args.ws_max_clients, "origins": args.ws_origin}
    return dict(window=not args.no_window, osc=osc, ws=ws, size=size_option(args.size),
                render_options=RenderOptions(view=args.view), ws_options=ws_options,
                life=not args.still, seed=args.seed)


def status_printer(args: argparse.Namespace):
    if args.quiet:
        return None

    def report(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    return report


def run(args: argparse.Namespace) -> int:
    from ..errors import LipmotionError
    from ..live.app import check_duration, run_live

    check_duration(args.duration)
    if not 1.0 <= args.block <= 20.0:
        raise LipmotionError(f"--block must be 1-20 ms, got {args.block:g}")
    outputs = parse_outputs(args)
    from ..live.sources import input_device

    input_device(args.device)  # a missing or unknown device fails before the face is built
    profile, model = mapping_of(args)
    face = face_of(args)
    summary = run_live(args.device, face, profile, duration=args.duration,
                       block_seconds=args.block / 1000.0, status=status_printer(args),
                       model=model, **outputs)
    print(summary.describe())
    return 0


def run_devices(args: argparse.Namespace) -> int:
    from ..errors import LipmotionError
    from ..live.sources import list_devices

    devices = list_devices()
    if not devices:
        raise LipmotionError("no audio devices found; connect one, or start PulseAudio "
                             "(a null sink works as a virtual microphone)")
    for d in devices:
        print(d.describe())
    return 0
