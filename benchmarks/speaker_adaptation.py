"""Speaker adaptation: a mapping retrained with one speaker's own aligned speech, scored on her
other recordings, against the shipped mapping.

    python benchmarks/speaker_adaptation.py                       # trains both modes: ~35 min on 2 cores
    python benchmarks/speaker_adaptation.py --mode offline        # the offline network only: ~17 min
    python benchmarks/speaker_adaptation.py --model-dir DIR       # score models trained before
    python benchmarks/speaker_adaptation.py --train-prompts 57    # less of her speech (142 s)

The speaker is the Asterisk prompts' (``tools/asterisk_corpus.py``: Allison Smith, natural US
English, G.722 telephone-band recordings; Debian's ``asterisk-core-sounds-en-g722`` and
``asterisk-core-sounds-en``, and pocketsphinx). Of the prompts that pocketsphinx aligns (453),
in name order, the even ones (227, about 6.8 minutes) are her "own recordings": they are written
as ``<name>.wav`` + ``<name>.txt`` (the transcript only) into ``WORK/corpus``, and
``tools/train_mapping.py --corpus WORK/corpus --out-dir WORK/model`` retrains the networks with
them added to the project's corpora, as a user would (:mod:`lipmotion.train.corpus` aligns the
transcripts). The odd ones (226), never trained on, are scored, with the metrics of
``benchmarks/accuracy.py`` (each the mean over the files), for the shipped networks and the
retrained ones. These prompts are ``accuracy.py``'s dev set ``dev-en``: a model trained here
is not one to score on ``dev-en`` (its speaker is then a training speaker) and is never shipped.
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import tempfile
from pathlib import Path

import accuracy  # first: it puts tools/ (the corpus builders) on sys.path
import asterisk_corpus
import espeak_corpus

from lipmotion.errors import LipmotionError
from lipmotion.face.rig import load_face
from lipmotion.mapping import load_model
from lipmotion.mapping.model import MODEL_FILES

ROOT = Path(__file__).resolve().parents[1]

SHOWN = ("r_open", "r_open_sp", "r_round", "r_shape", "closures", "pauses", "vowels")


def _stem(u) -> str:
    """A prompt's file stem: its Asterisk name with / as _."""
    return u.name.removeprefix(asterisk_corpus.NAME_PREFIX).replace("/", "_")


def split_prompts(work: Path, n_train: int | None = None) -> tuple[Path, list[dict]]:
    """Write the even prompts (the first ``n_train`` of them) as a corpus folder (WAV +
    transcript); the odd ones as test items."""
    utts = asterisk_corpus.load_set()
    own = utts[0::2][:n_train]
    corpus = work / "corpus"
    corpus.mkdir(parents=True, exist_ok=True)
    for u in own:
        espeak_corpus.write_wav(corpus / f"{_stem(u)}.wav", u.samples, u.rate)
        (corpus / f"{_stem(u)}.txt").write_text(u.text + "\n", encoding="utf-8")
    held_out = [dataclasses.replace(u, name=_stem(u)) for u in utts[1::2]]
    items = accuracy._written(held_out, work / "held_out", "held-out", "arpabet")
    seconds = sum(u.samples.size / u.rate for u in own)
    print(f"{len(own)} prompts to train on ({seconds:.0f} s), {len(items)} held out", flush=True)
    return corpus, items


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", choices=("both", "offline", "causal"), default="both",
                    help="which networks to retrain and score (default both)")
    ap.add_argument("--model-dir", type=Path, help="score these retrained models instead of training")
    ap.add_argument("--train-prompts", type=int, metavar="N",
                    help="train on the first N of the even prompts only (default: all 227)")
    ap.add_argument("--work", type=Path, help="working folder (default: a temporary one)")
    args = ap.parse_args(argv)
    if not asterisk_corpus.available():
        print(f"error: needs apt-get install {' '.join(asterisk_corpus.PACKAGES)} and "
              "pip install pocketsphinx", file=sys.stderr)
        return 1
    modes = ("offline", "causal") if args.mode == "both" else (args.mode,)
    if args.train_prompts is not None and args.train_prompts < 1:
        print("error: --train-prompts must be 1 or more", file=sys.stderr)
        return 1
    try:  # models trained before: a bad folder fails before the prompts are read
        adapted = {m: load_model(args.model_dir, m) for m in modes} if args.model_dir else None
    except LipmotionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory(prefix="lipmotion-adapt-") as tmp:
        work = args.work or Path(tmp)
        corpus, items = split_prompts(work, args.train_prompts)
        model_dir = args.model_dir
        if adapted is None:
            model_dir = work / "model"
            cmd = [sys.executable, str(ROOT / "tools" / "train_mapping.py"), "--corpus", str(corpus),
                   "--out-dir", str(model_dir), "--mode", args.mode]
            print("$", " ".join(cmd), flush=True)
            if subprocess.run(cmd).returncode != 0:
                print("error: tools/train_mapping.py failed (its message is above)", file=sys.stderr)
                return 1
            adapted = {m: load_model(model_dir, m) for m in modes}
        face = load_face()
        print(f"\n{'model':<10}{'mode':<9}" + "".join(f"{k:>11}" for k in SHOWN))
        for mode in modes:
            for label, model in (("shipped", None), ("adapted", adapted[mode])):
                out, secs = accuracy.run_lipmotion(items, mode, face, model=model)
                m = accuracy.evaluate(out, secs, items)["held-out"]
                print(f"{label:<10}{mode:<9}" + "".join(f"{m[k]:>11.3f}" for k in SHOWN), flush=True)
        kept = "" if args.work or args.model_dir else " (a temporary folder, deleted now: --work DIR keeps it)"
        print(f"\n({len(items)} held-out prompts of the speaker; the adapted models: {model_dir}{kept}, "
              f"{', '.join(MODEL_FILES[m] for m in modes)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
