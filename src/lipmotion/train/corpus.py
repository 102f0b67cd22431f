"""Your own aligned speech as training data: the reader of ``lipmotion train --corpus DIR``.

A folder (searched recursively) of recordings, each with its phone alignment beside it under
the same stem::

    DIR/<any/sub/folders>/<utt>.wav            any format libsndfile reads (WAV, FLAC, OGG, AIFF,
                                               MP3 ...: :func:`audio_suffixes`)
    DIR/<any/sub/folders>/<utt>.TextGrid       a Praat TextGrid with a phone tier (the Montreal
                                               Forced Aligner's output: tier ``phones``, or
                                               ``<speaker> - phones``), read with praatio
    DIR/<any/sub/folders>/<utt>.phones         or lines ``start_s end_s LABEL`` (the format of
                                               ../shared/speech's ``*.arpa.phones``)
    DIR/<any/sub/folders>/<utt>.txt            or only the transcript (also ``.lab``, the Montreal
                                               Forced Aligner's input): US English, aligned
                                               here by pocketsphinx (its en-us model, CMUdict)

Labels are ARPAbet (CMUdict's, as MFA's ``english_us_arpa`` model writes them: stress digits
are ignored; ``AH0`` is the schwa), with ``sil``, ``sp``, ``spn``, ``pau`` or an empty label
for pauses. Any other phone set (IPA, a language's own symbols) needs a phone map: a
tab-separated file of ``label<TAB>ARPAbet`` lines (a third column, if any, is the ARPAbet
and the first a free note, as in ../shared/speech/phone_map_to_arpabet.tsv). A label that is
neither ARPAbet nor in the map is an error that names it: an unknown label would otherwise
train as a half-open consonant. Gaps between labelled intervals are pauses; a recording's
end past its last label is a pause too.

A transcript is aligned by :class:`CorpusAligner`, as the project's Asterisk prompts are
(``tools/asterisk_corpus.py``; 10-ms phones, expect 10-20 ms boundaries). Words are spelt out: a
transcript with a digit or a symbol ("9", "#", "%"), or a word not in CMUdict, is left out with
the reason, never guessed; so is one that pocketsphinx cannot align. Other languages need an
aligner of their own (MFA) and its TextGrids. TextGrids need praatio and transcripts
pocketsphinx: ``pip install "lipmotion[train]"``.

Python::

    from lipmotion.train.corpus import load_folder, read_phone_map
    utts = load_folder("my_corpus", phone_map=read_phone_map("ipa.tsv"))
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import LipmotionError
from ..mapping.phones import ARPABET, ARPABET_DIPHTHONGS, read_phones
from ..transcript.align import PS_RATE

#: Utterance names are NAME_PREFIX + the recording's path under the folder, without suffix.
NAME_PREFIX = "corpus:"
#: Label files looked for beside a recording, in this order.
LABEL_SUFFIXES = (".TextGrid", ".textgrid", ".arpa.phones", ".phones")
#: Transcripts looked for beside a recording without labels (aligned by pocketsphinx).
TRANSCRIPT_SUFFIXES = (".txt", ".lab")
#: Labels that mean a pause (compared in upper case).
PAUSE_LABELS = frozenset({"", "SIL", "SP", "SPN", "PAU", "<SIL>", "<SP>", "SILENCE"})
_EXTRA = frozenset({"AX", "AXR", "AH0"})
#: What a folder must hold, for the messages.
_LAYOUT = "<utt>.wav + <utt>.TextGrid, <utt>.phones or <utt>.txt"


@dataclass(frozen=True)
class Utterance:
    """One recording with its phone times (a training utterance).

    Attributes
    ----------
    name : str
        Its name in the training set, e.g. ``corpus:spk1/u1`` or ``en-us_m3_00``.
    samples : ndarray, float32, shape (n,)
        Audio in [-1, 1] at ``rate``.
    rate : int
        Sample rate, Hz.
    phones : list of (start_s, end_s, label)
        Contiguous phone segments covering the audio; label ``sil`` for pauses.
    voice, text : str
    """

    name: str
    samples: np.ndarray
    rate: int
    phones: list[tuple[float, float, str]]
    voice: str
    text: str


class CorpusError(LipmotionError):
    """A problem with a corpus folder, a label file or a phone map (one line, for the user)."""


def read_phone_map(path: str | os.PathLike) -> dict[str, str]:
    """A phone map file -> {label: ARPAbet label}.

    Lines ``label<TAB>arpabet`` (or ``note<TAB>label<TAB>arpabet``); blank lines and lines
    starting with ``#`` are skipped, and so is a first line whose last column says ``arpabet``
    (a header).
    """
    p = Path(path)
    if not p.is_file():
        raise CorpusError(f"{p}: no such phone map; give a tab-separated file of label<TAB>ARPAbet lines")
    out: dict[str, str] = {}
    for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        cols = line.rstrip("\n").split("\t")
        if len(cols) < 2:
            raise CorpusError(f"{p}:{n}: expected label<TAB>ARPAbet, got {line!r}")
        label, arpa = cols[-2].strip(), cols[-1].strip()
        if n == 1 and arpa.lower().startswith("arpabet"):
            continue
        if not known_label(arpa):
            raise CorpusError(f"{p}:{n}: {arpa!r} is not an ARPAbet label (e.g. AA, IY, P, sil)")
        out[label] = arpa
    if not out:
        raise CorpusError(f"{p}: no label<TAB>ARPAbet lines in the phone map")
    return out


def known_label(label: str) -> bool:
    """Whether ``label`` is an ARPAbet-39 phone (stress digits allowed), AX/AXR, or a pause."""
    lab = label.strip().upper()
    if lab in PAUSE_LABELS or lab in _EXTRA:
        return True
    lab = lab.rstrip("012")
    return lab in ARPABET or lab in ARPABET_DIPHTHONGS


def read_labels(path: Path) -> list[tuple[float, float, str]]:
    """The (start_s, end_s, label) intervals of a TextGrid's phone tier or a ``.phones`` file."""
    if path.suffix.lower() == ".textgrid":
        return _textgrid_phones(path)
    try:
        return read_phones(path)
    except LipmotionError as exc:
        raise CorpusError(str(exc)) from None


def _textgrid_phones(path: Path) -> list[tuple[float, float, str]]:
    try:
        from praatio import textgrid
    except ImportError:
        raise CorpusError('reading TextGrids needs praatio: pip install "lipmotion[train]"') from None
    try:
        tg = textgrid.openTextgrid(str(path), includeEmptyIntervals=False, reportingMode="silence")
    except Exception as exc:  # praatio raises many kinds on a broken file
        raise CorpusError(f"{path}: not a readable TextGrid ({type(exc).__name__}: {exc})") from None
    tiers = [n for n in tg.tierNames if isinstance(tg.getTier(n), textgrid.IntervalTier)]
    phone_tiers = [n for n in tiers if n.strip().lower() == "phones"] or \
                  [n for n in tiers if "phone" in n.lower()]
    if len(phone_tiers) != 1:
        raise CorpusError(f"{path}: expected one interval tier named 'phones' (or '<speaker> - phones'), "
                          f"found tiers {tiers}")
    return [(float(e.start), float(e.end), e.label) for e in tg.getTier(phone_tiers[0]).entries]


def audio_suffixes() -> frozenset[str]:
    """File suffixes of the audio formats this machine's libsndfile reads (``.wav``, ``.flac``,
    ``.ogg``, ``.mp3`` with libsndfile >= 1.1, ...), plus their common aliases."""
    import soundfile as sf

    found = {"." + name.lower() for name in sf.available_formats()} - {".raw"}  # raw: no header
    aliases = {".aiff": ".aif", ".ogg": ".oga", ".wav": ".wave"}
    return frozenset(found | {alias for name, alias in aliases.items() if name in found}
                     | ({".opus"} if ".ogg" in found else set()))


def label_file(audio: Path, suffixes: tuple[str, ...] = LABEL_SUFFIXES) -> Path | None:
    """The alignment beside a recording (:data:`LABEL_SUFFIXES`), or None."""
    stem = audio.with_suffix("")
    for suffix in suffixes:
        candidate = stem.parent / (stem.name + suffix)
        if candidate.is_file():
            return candidate
    return None


#: Characters that a speaker says as words the transcript does not spell ("press 9", "#" for
#: "pound", "H.323", "28.8 kilobit"), or that mark a note ("(1 second of silence)", "at [@]"):
#: such a transcript is left out, never guessed (dropping them misaligned every word after).
UNSPELT = re.compile(r"[0-9#*@$+=/&%()\[\]]")


def spelt_words(text: str) -> list[str] | None:
    """The transcript as pocketsphinx's lower-case words; None where a word is not spelt out
    (:data:`UNSPELT`: a digit, a symbol, a bracketed note) or there is no word."""
    if UNSPELT.search(text):
        return None
    return re.sub(r"[^a-z' ]", " ", text.lower().replace("-", " ")).split() or None


class CorpusAligner:
    """pocketsphinx's forced alignment of a transcript, as the training corpora are aligned:
    phone segments (start_s, end_s, ARPAbet), ``sil`` for its pauses.

    The decoder of :class:`lipmotion.transcript.align.PocketsphinxAligner`, with phones of its
    own: only CMUdict's words (an unknown word leaves the recording out instead of being spelt
    by espeak-ng), and the last phone stretched to the recording's end (where
    PocketsphinxAligner adds a pause of the last 5-16 ms), as the shipped training data and the
    dev set ``dev-en`` were built. Raises CorpusError when pocketsphinx is not installed.
    """

    #: pocketsphinx's sample rate, Hz.
    RATE = PS_RATE

    def __init__(self) -> None:
        from ..transcript.align import PocketsphinxAligner

        try:
            self._ps = PocketsphinxAligner()
        except LipmotionError:
            raise CorpusError('aligning transcripts needs pocketsphinx: pip install "lipmotion[train]"') from None

    def align(self, samples: np.ndarray, words: list[str]) -> list[tuple[float, float, str]] | None:
        """Phones of ``words`` in ``samples`` (16,000 Hz); None if a word is unknown or it fails."""
        if not all(self._ps.knows(w) for w in words):
            return None
        got = self._ps.segments(samples, words)
        if got is None:
            return None
        segments, _ = got
        phones: list[tuple[float, float, str]] = []
        for start, frames, name, _ in segments:
            s, e = start / 100.0, (start + frames) / 100.0
            lab = "sil" if name == "SIL" else name
            if phones and lab == "sil" and phones[-1][2] == "sil":
                phones[-1] = (phones[-1][0], e, "sil")
            elif e > s:
                phones.append((s, e, lab))
        if not phones:
            return None
        s, e, lab = phones[-1]
        phones[-1] = (s, max(e, samples.size / self.RATE), lab)  # the last phone reaches the end
        return phones

    def align_text(self, samples: np.ndarray, rate: int, text: str) -> tuple[list | None, str]:
        """(phones, "") or (None, why not) for ``text`` spoken in ``samples`` at ``rate``."""
        from ..audio import resample

        words = spelt_words(text)
        if words is None:
            return None, "its transcript has a digit or a symbol, or no words (spell them out)"
        unknown = sorted({w for w in words if not self._ps.knows(w)})
        if unknown:
            return None, f"words not in pocketsphinx's dictionary: {' '.join(unknown[:5])}"
        x = samples if rate == self.RATE else resample(samples, rate, self.RATE)
        phones = self.align(np.asarray(x, np.float32), words)
        if phones is None:
            return None, "pocketsphinx could not align it"
        return phones, ""  # seconds: the same at the file's own rate


def phones_of(intervals: list[tuple[float, float, str]], duration: float, source: Path,
              phone_map: dict[str, str] | None = None) -> list[tuple[float, float, str]]:
    """Contiguous (start_s, end_s, ARPAbet label) segments covering 0..duration.

    Labels go through ``phone_map`` first; gaps and the end past the last label become ``sil``.
    Raises CorpusError for an unknown label, overlapping intervals or labels past the audio.
    """
    phone_map = phone_map or {}
    out: list[tuple[float, float, str]] = []
    t = 0.0
    unknown: set[str] = set()
    for start, end, label in sorted(intervals):
        lab = phone_map.get(label.strip(), label.strip())
        if not known_label(lab):
            unknown.add(label.strip())
            continue
        if end <= start:
            continue
        if start < t - 1e-3:
            raise CorpusError(f"{source}: phone intervals overlap at {start:.3f} s")
        if start > duration + 0.05:
            raise CorpusError(f"{source}: a phone starts at {start:.3f} s, after the recording's "
                              f"end ({duration:.3f} s): is it this recording's alignment?")
        if start > t + 1e-6:
            out.append((t, start, "sil"))
        out.append((max(start, t), min(end, duration), "sil" if lab.upper() in PAUSE_LABELS else lab))
        t = min(end, duration)
    if unknown:
        raise CorpusError(f"{source}: labels that are not ARPAbet: {' '.join(sorted(unknown))}; "
                          "map them with --phone-map label<TAB>ARPAbet")
    if duration > t + 1e-6:
        out.append((t, duration, "sil"))
    return [seg for seg in out if seg[1] > seg[0]]


def load_folder(folder: str | os.PathLike, phone_map: dict[str, str] | None = None,
                skipped: list | None = None) -> list[Utterance]:
    """Every recording under ``folder`` with an alignment (or a transcript) beside it, as Utterances.

    Samples are mono float32 (channels averaged) at the file's own rate. ``skipped``, if given,
    collects ``(path, reason)`` for audio files left out (nothing beside them, a transcript that
    cannot be aligned). An utterance with a transcript beside it (``.txt``, ``.lab``) keeps it as
    its ``text`` ("" for the others). Raises CorpusError if the folder is missing or nothing in it can be used.
    """
    import soundfile as sf

    root = Path(folder)
    if not root.is_dir():
        raise CorpusError(f"{root}: no such folder; give a folder of recordings with their "
                          f"alignments ({_LAYOUT})")
    out = []
    aligner = None
    for audio in sorted(p for p in root.rglob("*") if p.is_file()):
        if audio.suffix.lower() not in audio_suffixes():
            continue
        labels = label_file(audio)
        transcript = label_file(audio, TRANSCRIPT_SUFFIXES)
        if labels is None and transcript is None:
            if skipped is not None:
                skipped.append((audio, "no alignment or transcript beside it"))
            continue
        try:
            x, rate = sf.read(str(audio), dtype="float32", always_2d=True)
        except Exception as exc:  # soundfile's errors name the file's problem
            raise CorpusError(f"{audio}: not a readable recording ({exc})") from None
        x = x.mean(axis=1)
        # beside an alignment the transcript is only kept as the text: never a reason to fail
        try:
            text = "" if transcript is None else transcript.read_text(
                encoding="utf-8", errors="strict" if labels is None else "replace")
        except UnicodeDecodeError as exc:
            raise CorpusError(f"{transcript}: not UTF-8 text (byte {exc.start}); save the "
                              "transcript as UTF-8") from None
        if labels is None:
            aligner = aligner or CorpusAligner()
            aligned, why = aligner.align_text(x, rate, text)
            if aligned is None:
                if skipped is not None:
                    skipped.append((audio, why))
                continue
            phones = phones_of(aligned, x.size / rate, transcript)
        else:
            phones = phones_of(read_labels(labels), x.size / rate, labels, phone_map)
        if not any(lab != "sil" for _, _, lab in phones):
            if skipped is not None:
                skipped.append((audio, "its alignment has no phones"))
            continue
        name = NAME_PREFIX + audio.relative_to(root).with_suffix("").as_posix()
        out.append(Utterance(name=name, samples=x, rate=int(rate), phones=phones,
                             voice=f"corpus:{root.name}", text=text.strip()))
    if not out:
        raise CorpusError(f"{root}: no recording with an alignment beside it (<utt>.wav + "
                          "<utt>.TextGrid, <utt>.phones or an alignable <utt>.txt)")
    return out


def summary(folder: str | os.PathLike, found: list[Utterance], skipped: list) -> str:
    """The one-line account of a folder read: recordings, seconds, what was left out."""
    return (f"{folder}: {len(found)} aligned recordings "
            f"({sum(u.samples.size / u.rate for u in found):.0f} s)"
            + (f"; {len(skipped)} audio files left out, e.g. {skipped[0][0].name}: {skipped[0][1]}"
               if skipped else ""))
