"""``lipmotion train --corpus DIR [--corpus DIR2 ...] -o MODEL_DIR``: train the mapping's
network on your own aligned speech (:func:`lipmotion.train.train`); use the folder with
``--model MODEL_DIR`` in every command."""

from __future__ import annotations

import argparse

from ..errors import LipmotionError, UsageError

#: The shipped networks' seed and L-BFGS iterations (lipmotion.train.NetworkSettings; named
#: here so ``--help`` imports no numerics; tests/test_train_cli.py checks they agree).
DEFAULT_SEED, DEFAULT_MAX_ITER = 7, 800


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="train the mapping's network on your own aligned speech (a folder for --model)",
        description="Train the mapping's frame-model network on folders of your own aligned "
        "speech, as the shipped one is trained (recording-condition and speed variants of every "
        "recording), and write a model folder for --model. A corpus folder holds recordings "
        "(<utt>.wav, .flac, ...) with <utt>.TextGrid (MFA's phones tier), <utt>.phones "
        "('start_s end_s LABEL' lines) or, for US English, only <utt>.txt (aligned by "
        "pocketsphinx) beside each; ARPAbet labels, or others with --phone-map. Needs "
        'pip install "lipmotion[train]" (praatio, pocketsphinx). Trains on your corpora alone '
        "(with --grow: adds units to the shipped networks); the shipped networks are trained on "
        "the project's own corpora too, which need Debian voice packages and the source tree's "
        "developer tools (python tools/train_mapping.py).",
    )
    p.add_argument("--corpus", action="append", required=True, metavar="DIR",
                   help="a folder of aligned recordings (repeatable: trained on together)")
    p.add_argument("-o", "--output", required=True, metavar="MODEL_DIR",
                   help="the model folder to write (a new one appears whole at the end; in an "
                   "existing one the mode's files are replaced)")
    p.add_argument("--mode", choices=("both", "offline", "causal"), default="both",
                   help="the networks to train: both (default), or offline (look-ahead) or "
                   "causal (live) alone")
    p.add_argument("--phone-map", metavar="TSV",
                   help="label<TAB>ARPAbet lines for labels other than ARPAbet (IPA, a "
                   "language's own phone set)")
    p.add_argument("--grow", action="store_true",
                   help="grow the shipped networks by units trained on your corpora instead of "
                   "training new ones on them alone: the shipped mapping stays where your "
                   "speech adds nothing (a few minutes of speech will do)")
    p.add_argument("--seed", type=int, default=None,
                   help=f"seed of the network's start and the variants (default {DEFAULT_SEED}, "
                   "the shipped networks')")
    p.add_argument("--max-iter", type=int, default=None, metavar="N",
                   help=f"L-BFGS iterations at most (default {DEFAULT_MAX_ITER}, about where "
                   "the fit converges; fewer: a quick, rougher model)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..io import is_stdout
    from ..train import NetworkSettings, train

    if is_stdout(args.output):
        raise LipmotionError(f"-o {args.output}: the model is a folder of files; give its name")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed {args.seed}: use 0 or more")
    if args.max_iter is not None and args.max_iter < 1:
        raise UsageError(f"--max-iter {args.max_iter}: use 1 or more")
    given = {"seed": args.seed, "max_iter": args.max_iter}
    settings = NetworkSettings(**{k: v for k, v in given.items() if v is not None})
    files = train(args.corpus, args.output, mode=args.mode, phone_map=args.phone_map,
                  settings=settings, progress=lambda line: print(line, flush=True),
                  grow=args.grow)
    for path in files.values():
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
    print(f"use it with --model {args.output}")
    return 0
