"""``lipmotion calibrate -o profile.json --vowel a=a.wav --vowel i=i.wav ...`` (or ``--mic``).

Builds a speaker profile with :func:`lipmotion.mapping.calibrate.calibrate`;
use it with ``--profile profile.json`` in every command.
"""

from __future__ import annotations

import argparse

from ..errors import LipmotionError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="build a speaker profile from one recording per vowel (or a microphone session)",
        description="Build a speaker profile (small JSON) from recordings of sustained vowels "
        "a (father), e (bed), i (see), o (go), u (boot): --vowel a=a.wav --vowel i=i.wav ... "
        "(any subset; all five are best), or --mic for a guided microphone session.",
    )
    p.add_argument("-o", "--output", required=True, help="profile to write, e.g. profile.json")
    p.add_argument("--vowel", action="append", default=[], metavar="V=FILE",
                   help="a vowel recording, e.g. a=a.wav (repeatable; a vowel may be given twice)")
    p.add_argument("--mic", action="store_true", help="record the vowels from the microphone")
    p.add_argument("--seconds", type=float, default=2.0, help="seconds per vowel with --mic")
    p.add_argument("--device", default=None, help="input device for --mic (name or index)")
    p.add_argument("--name", default="", help="speaker name stored in the profile")
    p.set_defaults(func=run)


def parse_vowels(items: list[str]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for item in items:
        v, sep, path = item.partition("=")
        if not sep or not v.strip() or not path.strip():
            raise LipmotionError(f"--vowel {item!r}: write VOWEL=FILE, e.g. --vowel a=a.wav")
        out.setdefault(v.strip().lower(), []).append(path.strip())
    return out


def run(args: argparse.Namespace) -> int:
    from ..mapping.calibrate import VOWELS, calibrate, record_vowels

    vowels: dict = parse_vowels(args.vowel)
    if args.mic:
        if not 0.5 <= args.seconds <= 30:
            raise LipmotionError(f"--seconds {args.seconds}: use 0.5-30 seconds per vowel")
        device = int(args.device) if args.device and args.device.isdigit() else args.device
        for v, audio in record_vowels(tuple(VOWELS), args.seconds, device).items():
            vowels.setdefault(v, []).append(audio)
    if not vowels:
        raise LipmotionError("give vowel recordings (--vowel a=a.wav ...) or --mic")
    profile = calibrate(vowels, name=args.name)
    profile.save(args.output)
    scale = "with" if profile.cepstrum_scale is not None else "without"
    print(f"wrote {args.output}: {len(vowels)} vowels ({', '.join(sorted(vowels))}), speech level "
          f"{profile.speech_db:.1f} dB, {scale} vowel-space scaling")
    return 0
