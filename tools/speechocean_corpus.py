"""Natural speech of many speakers: speechocean762 (../shared/speech-train), split by speaker.

What: 120 speakers of read English (non-native, Mandarin first language; 64 women and
girls, 56 men and boys, ages 6-37, 52 of them children of 12 or younger), 1,885
utterances, 1.84 h, FLAC at 11,025 Hz, with ARPAbet-39 phone times from pocketsphinx's
forced alignment (``<utt>.phones``; ``SIL`` pauses). Its README: boundaries on child and
accented speech can be 50-100 ms off: good for training in bulk, coarse for single frames.

The speakers are split once, by :func:`dev_speakers`: :data:`DEV_PER_GROUP` speakers of each
of the four groups (women, girls, men, boys; child = 12 or younger) are the dev set ``dev-so``
of ``benchmarks/accuracy.py --dev`` and are never trained on; the other 96 are the *train*
set of ``tools/train_mapping.py``. ``../shared/speech`` (the benchmark's real speech) is
never read here.

Licence: the speechocean762 corpus (Zhang et al., Interspeech 2021; OpenSLR 101, CC BY 4.0):
credit it wherever a model trained on it is shipped (the models' ``meta`` and the README do).

Command line::

    python tools/speechocean_corpus.py      # the split: speakers, utterances and seconds per set
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lipmotion.train.corpus import NAME_PREFIX as CORPUS_PREFIX
from lipmotion.train.corpus import Utterance, load_folder

#: The corpus folder (SPEAKERnnnn/<utt>.flac + <utt>.phones, spk2gender, spk2age).
CORPUS_DIR = Path(__file__).resolve().parents[2] / "shared" / "speech-train" / "speechocean762"
NAME_PREFIX = "so:"
#: Speakers per group (women, girls, men, boys) held out as the dev set: 24 of 120.
DEV_PER_GROUP = 6
#: The oldest age counted as a child.
CHILD_MAX_AGE = 12
CREDIT = ("speechocean762 (Zhang et al., Interspeech 2021; OpenSLR 101, CC BY 4.0), "
          "train speakers")


def available() -> bool:
    """True when the corpus folder is there."""
    return (CORPUS_DIR / "spk2gender").is_file()


def speakers() -> dict[str, tuple[str, int]]:
    """Speaker id (``0001``) -> (gender ``f``/``m``, age), for the speakers with a folder."""
    gender = dict(line.split() for line in (CORPUS_DIR / "spk2gender").read_text().splitlines()
                  if line.strip())
    age = dict(line.split() for line in (CORPUS_DIR / "spk2age").read_text().splitlines()
               if line.strip())
    return {s: (gender[s], int(age[s])) for s in sorted(gender)
            if s in age and (CORPUS_DIR / f"SPEAKER{s}").is_dir()}


def dev_speakers() -> list[str]:
    """The held-out speakers: in each group, sorted by id, every k-th so DEV_PER_GROUP are taken."""
    groups: dict[tuple[str, bool], list[str]] = {}
    for s, (g, a) in speakers().items():
        groups.setdefault((g, a <= CHILD_MAX_AGE), []).append(s)
    out = []
    for members in groups.values():
        step = len(members) / DEV_PER_GROUP
        out += [members[int(k * step)] for k in range(min(DEV_PER_GROUP, len(members)))]
    return sorted(out)


def set_speakers(which: str) -> list[str]:
    """The speakers of ``which``: ``"train"`` (96) or ``"dev"`` (24)."""
    if which not in ("train", "dev"):
        raise ValueError(f"unknown set {which!r}: 'train' or 'dev'")
    dev = set(dev_speakers())
    return [s for s in speakers() if (s in dev) == (which == "dev")]


def load_set(which: str) -> list[Utterance]:
    """The utterances of ``which``'s speakers, as Utterances named ``so:<speaker>/<utt>``."""
    out = []
    for s in set_speakers(which):
        for u in load_folder(CORPUS_DIR / f"SPEAKER{s}"):
            stem = u.name.removeprefix(CORPUS_PREFIX)
            out.append(Utterance(name=f"{NAME_PREFIX}{s}/{stem}", samples=u.samples, rate=u.rate,
                                 phones=u.phones, voice=f"speechocean762:{s}", text=u.text))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.parse_args(argv)
    if not available():
        print(f"{CORPUS_DIR}: not found", file=sys.stderr)
        return 1
    info = speakers()
    for which in ("train", "dev"):
        spk = set_speakers(which)
        utts = load_set(which)
        kinds = {(g, a <= CHILD_MAX_AGE) for g, a in (info[s] for s in spk)}
        print(f"{which}: {len(spk)} speakers ({len(kinds)} groups), {len(utts)} utterances, "
              f"{sum(u.samples.size / u.rate for u in utts):.0f} s")
    print("dev speakers:", " ".join(dev_speakers()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
