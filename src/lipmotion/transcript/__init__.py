"""Transcript-aided lip sync: when the words are known, the phones drive the muscles.

    from lipmotion.pipeline import lipsync
    result = lipsync("line.wav", transcript="Bob bought a pumpkin pie.")          # US English
    result = lipsync("zeile.wav", transcript=Path("zeile.txt"), language="de")    # by DTW
    result.alignment.method        # "pocketsphinx" or "dtw"
    result.alignment.fallback      # ((start_s, end_s), ...) where the audio-only mapping is used

An option on top of the paper's audio-only mapping, which stays the default. The chain:

1. **words -> phones -> alignment** (:mod:`lipmotion.transcript.align`): for ``en-us``,
   pocketsphinx's forced alignment with CMUdict (words it lacks spelt by espeak-ng); for any
   other espeak-ng language, the transcript said by espeak-ng with its phoneme times and
   matched to the recording by DTW on the project's own features. If pocketsphinx cannot align
   an English transcript (or is not installed), DTW does it.
2. **phones -> articulatory targets** by coarticulation (:mod:`lipmotion.transcript.coarticulation`:
   Cohen-Massaro dominance functions over the phone table; p/b/m always close the lips).
3. **the audio still decides** the pauses (every pause without sound of at least
   :data:`REST_GAP_S` is at rest here too, and after DTW every stretch that long where the
   audio-only mapping holds the mouth at rest: :data:`AUDIO_REST_METHODS`) and part of the
   opening (``open`` is scaled by
   ``1 - LOUDNESS_DEPTH + LOUDNESS_DEPTH * loudness``; after DTW's coarser alignment,
   :data:`AUDIO_OPEN_SHARE` of it is the audio-only frame model's), and where the alignment is poor
   (:func:`confidence`) the audio-only track is used instead, with one warning that says where.
4. the same articulation recipe, muscle dynamics and offline anticipation as the audio-only
   mapping (:func:`lipmotion.mapping.articulation.control_targets`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..audio import Audio, load, resample
from ..audio import info as audio_info
from ..controls import N_MUSCLES, ControlTrack
from ..errors import LipmotionError, LipmotionWarning
from ..mapping.articulation import control_targets
from ..mapping.dynamics import DynamicsParams, MuscleDynamics
from ..mapping.mapper import anticipation_frames, frame_outputs
from ..mapping.model import model_or_default
from .align import (
    PIECES_ABOVE_S,
    PS_RATE,
    Alignment,
    PocketsphinxAligner,
    align_in_pieces,
    close_gaps,
    cue_anchors,
    dtw_align,
    known_ends,
    loudness,
    plan_pieces,
    sentence_ends,
    snap_to_sentences,
    synthesis_ahead,
    word_anchors,
    words_of,
)
from .coarticulation import articulate
from .espeak import VOICES_HINT, Espeak

__all__ = [
    "DEFAULT_LANGUAGE",
    "Alignment",
    "align_transcript",
    "TranscriptAlignment",
    "check_language",
    "confidence",
    "read_cues",
    "read_transcript",
    "speech_ahead",
    "subtitle_cues",
    "subtitle_text",
    "transcript_track",
]

#: The language of a transcript when none is given (pocketsphinx's model).
DEFAULT_LANGUAGE = "en-us"
#: Languages aligned by pocketsphinx (its bundled US English model); all others by DTW.
POCKETSPHINX_LANGUAGES = frozenset({"en-us", "en_us"})
#: Largest transcript file read, bytes.
MAX_TRANSCRIPT_BYTES = 10_000_000

#: Pauses without sound (the mapping's loudness 0) at least this long (s) are rests here too.
REST_GAP_S = 0.10
#: Alignments that give every frame with sound a phone (DTW: breaths, clicks and room noise in
#: the pauses too): where the audio-only mapping holds the mouth at rest for REST_GAP_S or
#: more, so does theirs (dev-so with ``en-gb``: pauses at rest 0.949 -> 0.983; pocketsphinx,
#: which aligns the pauses itself, lost 0.005 of r_open with it).
AUDIO_REST_METHODS = ("dtw",)
#: How much of the opening the loudness (0..1 from the mapping's level tracker) sets.
LOUDNESS_DEPTH = 0.3
#: Per alignment method, the share of the opening taken from the audio-only frame model's own
#: (the phones keep the rest): DTW's timing is coarser than pocketsphinx's (Italian dev set
#: r_open 0.909 at 0, 0.933 at 0.5; speechocean762 with pocketsphinx 0.925 at 0, 0.921 at
#: 0.25; docs/experiments.md).
AUDIO_OPEN_SHARE = {"pocketsphinx": 0.0, "dtw": 0.5}

#: Confidence window, seconds (centred on each frame).
CONFIDENCE_WINDOW_S = 2.0
#: Poor where the window's mean alignment cost (:attr:`Alignment.frame_cost`, over its speech
#: frames) exceeds this, per method. DTW's: the loosest that keeps another file's transcript
#: within 0.02 of the audio-only mapping on dev-so's natural English through ``en-gb`` (1.7 let
#: its r_round and closures 0.020-0.021 below) and on the Italian dev set.
MAX_COST: dict[str, float] = {"pocketsphinx": 27.0, "dtw": 1.6}
#: Poor where, within the window, more than this share of the frames disagree on speech/silence.
MAX_MISMATCH = 0.35
#: Poor where the window's correlation of the transcript track's jaw with the audio-only
#: track's jaw is below this (both moving: the audio-only jaw's spread is at least 0.3 degrees).
MIN_AGREEMENT = 0.2
#: Poor stretches shorter than this (s) are not reported or used; the switch ramps over RAMP_S.
MIN_POOR_S = 0.3
RAMP_S = 0.1


@dataclass(frozen=True)
class TranscriptAlignment:
    """How a transcript was put on a recording (``LipSyncResult.alignment``).

    Attributes
    ----------
    method : {"pocketsphinx", "dtw"}
        The aligner used.
    language : str
        The espeak-ng voice (language) name.
    words : int
        Words in the transcript.
    unknown_words : tuple of str
        Words the dictionary lacked (spelt by espeak-ng; never fatal).
    phones : list of (start_s, end_s, label)
        The aligned phones, contiguous over the recording (``sil`` for pauses).
    labels : {"arpabet", "espeak"}
        The label set of ``phones``.
    fallback : tuple of (start_s, end_s)
        Where the alignment looked poor and the audio-only mapping was used.
    weight : ndarray (T,)
        Per track frame, 1 where the transcript drives the mouth, 0 where the audio-only
        mapping does (ramps between).
    pieces : int
        Pieces the recording was aligned in (1: whole; pocketsphinx cuts long ones in pauses).
    placed_by : str
        What put each piece's words: ``"subtitles"`` (their cue times) or ``"espeak-ng"``
        (its speech matched by DTW); "" for one piece.
    instead : str
        Why US English was aligned by DTW rather than pocketsphinx (not installed, or it could
        not place the words); "" otherwise.
    """

    method: str
    language: str
    words: int
    unknown_words: tuple
    phones: list
    labels: str
    fallback: tuple
    weight: np.ndarray
    pieces: int = 1
    placed_by: str = ""
    instead: str = ""

    @property
    def coverage(self) -> float:
        """Share of the frames the transcript drives (0..1)."""
        return float(np.mean(self.weight)) if self.weight.size else 0.0

    def describe(self) -> str:
        """One line for the CLI."""
        unk = f", {len(self.unknown_words)} spelt by espeak-ng" if self.unknown_words else ""
        fb = (f"; audio-only at {format_regions(self.fallback)}" if self.fallback else "")
        words = f"{self.words} word{'s' if self.words != 1 else ''}"
        pieces = f" in {self.pieces} pieces" if self.pieces > 1 else ""
        if pieces and self.placed_by == "subtitles":
            pieces += " placed by the subtitles' times"
        why = f" ({self.instead})" if self.instead else ""
        return (f"transcript: {words} ({self.language}{unk}) aligned by {self.method}{why}{pieces}, "
                f"{100 * self.coverage:.0f} % of the frames{fb}")


def format_regions(regions) -> str:
    """``((0.5, 1.25), ...)`` -> ``"0.50-1.25 s, ..."`` (at most 5, then how many more)."""
    parts = [f"{s:.2f}-{e:.2f} s" for s, e in regions[:5]]
    if len(regions) > 5:
        parts.append(f"and {len(regions) - 5} more")
    return ", ".join(parts)


#: Transcript files read as subtitles (:func:`subtitle_cues`): SubRip and WebVTT.
SUBTITLE_SUFFIXES: tuple[str, ...] = (".srt", ".vtt")
_STAMP = r"(?:(\d+):)?(\d{1,2}):(\d{2})[,.](\d{1,3})"  # [hh:]mm:ss,mmm (SubRip) or .mmm (WebVTT)
_TIMING = re.compile(_STAMP + r"\s*-->\s*" + _STAMP)
_MARKUP = re.compile(r"<[^>]*>|\{[^}]*\}")  # <i>, <v Roger>, <00:01.000>, {\an8}
_SOUNDS = re.compile(r"\[[^\]]*\]|\([^)]*\)|[♪♫]")  # [laughs], (door closes), music notes
_SPEAKER = re.compile(r"^\s*[-–—]?\s*(?:[A-Z][A-Z0-9 .'-]*:\s+)?")  # "- JOHN: " before a line


def _seconds(h, m, s, ms) -> float:
    return int(h or 0) * 3600 + int(m) * 60 + int(s) + int(ms.ljust(3, "0")) / 1000


def subtitle_cues(text: str) -> list[tuple[float, float, str]]:
    """The cues of a SubRip (``.srt``) or WebVTT (``.vtt``) file: (start_s, end_s, the words
    spoken), in file order. Left out: the cue numbers and identifiers, the WebVTT header,
    NOTE, STYLE and REGION blocks, markup (``<i>``, ``<v Speaker>``, ``{\\an8}``), sound
    descriptions in brackets or parentheses, music notes, dialogue dashes, capitalised speaker
    labels (``JOHN:``), and cues with no words left."""
    cues = []
    for block in re.split(r"\n[ \t]*\n", text.replace("\r\n", "\n").replace("\r", "\n")):
        rows = [r for r in block.strip().split("\n") if r.strip()]
        timing = next((i for i, r in enumerate(rows) if _TIMING.search(r)), None)
        if timing is None or rows[0].startswith(("NOTE", "STYLE", "REGION")):
            continue  # the WEBVTT header, a comment, a style block: no cue
        m = _TIMING.search(rows[timing])
        lines = [_SPEAKER.sub("", _SOUNDS.sub(" ", _MARKUP.sub("", r)), count=1).strip()
                 for r in rows[timing + 1:]]
        said = "\n".join(line for line in lines if line)
        if words_of(said):
            cues.append((_seconds(*m.groups()[:4]), _seconds(*m.groups()[4:]), said))
    return cues


def subtitle_text(text: str) -> str:
    """The spoken words of a SubRip or WebVTT file: its cues' (:func:`subtitle_cues`), one cue a
    line; an empty string when it holds none."""
    return "\n".join(said for _, _, said in subtitle_cues(text))


def _subtitle_file_text(path: Path) -> str:
    """A subtitle file's text: UTF-8 (with or without a byte-order mark), else Windows-1252,
    in which SubRip files made on Windows often come (a UnicodeDecodeError if neither)."""
    raw = path.read_bytes()
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("cp1252")


def read_cues(transcript) -> list[tuple[float, float, str]] | None:
    """The timed cues of a subtitle file (a path with a :data:`SUBTITLE_SUFFIXES` suffix), as
    :func:`subtitle_cues` gives them; None for a text, another file or an unreadable one."""
    if not isinstance(transcript, os.PathLike) or \
            Path(transcript).suffix.lower() not in SUBTITLE_SUFFIXES:
        return None
    try:
        return subtitle_cues(_subtitle_file_text(Path(transcript))) or None
    except (OSError, UnicodeDecodeError):
        return None


def read_transcript(transcript: str | os.PathLike) -> str:
    """The words of a transcript: a ``str`` is the text itself; a path (``pathlib.Path`` or any
    ``os.PathLike``) is a UTF-8 text file to read (``.txt``, ``.lab``), or subtitles (``.srt``,
    ``.vtt``, UTF-8 or Windows-1252: their spoken text, :func:`subtitle_text`). One-line
    LipmotionError for an unreadable or empty transcript (no words)."""
    if isinstance(transcript, os.PathLike):
        path = Path(transcript)
        try:
            if path.stat().st_size > MAX_TRANSCRIPT_BYTES:
                raise LipmotionError(f"{path}: a transcript of over {MAX_TRANSCRIPT_BYTES // 10**6} MB; "
                                     "give the words of this recording")
            subtitles = path.suffix.lower() in SUBTITLE_SUFFIXES
            text = _subtitle_file_text(path) if subtitles else path.read_text(encoding="utf-8-sig")
            if subtitles:
                text = subtitle_text(text)
                if not words_of(text):
                    raise LipmotionError(f"{path}: no subtitle cue with words in it; give the "
                                         "recording's SubRip or WebVTT subtitles, or its words")
        except UnicodeDecodeError as exc:
            raise LipmotionError(f"{path}: the transcript is not UTF-8 text (byte {exc.start}); "
                                 "save it as UTF-8") from None
        except OSError as exc:
            raise LipmotionError(f"{path}: cannot read the transcript ({exc.strerror or exc})") from None
        where = str(path)
    elif isinstance(transcript, str):
        text, where = transcript, "the transcript"
    else:
        raise LipmotionError(f"transcript must be text or a file path, got {type(transcript).__name__}")
    if not words_of(text):
        raise LipmotionError(f"{where}: the transcript has no words" if where != "the transcript"
                             else "the transcript has no words")
    return text


def check_language(language: str) -> str:
    """``language`` if espeak-ng has it (a voice name such as en-us, de, es); a one-line
    LipmotionError saying how to list them otherwise."""
    name = str(language or "").strip()
    if not name or not Espeak().has_voice(name):
        raise LipmotionError(f"unknown language {language!r}; use an espeak-ng voice name: {VOICES_HINT}")
    return name


def _windowed_mean(x: np.ndarray, half: int) -> np.ndarray:
    c = np.concatenate([[0.0], np.cumsum(x, dtype=np.float64)])
    i = np.arange(x.size)
    lo, hi = np.clip(i - half, 0, x.size), np.clip(i + half + 1, 0, x.size)
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)


def confidence(aligned_speech: np.ndarray, speaking: np.ndarray, jaw_transcript: np.ndarray,
               jaw_audio: np.ndarray, frame_cost: np.ndarray | None = None,
               max_cost: float = np.inf, frame_rate: float = 100.0) -> np.ndarray:
    """Per frame, whether the alignment looks right there (bool), from three signs of a poor one.

    The thresholds were chosen on the dev sets (speechocean762's dev speakers through
    pocketsphinx, Festival's Italian speakers through DTW; 40 files each) with each file's own
    transcript and with another file's: in 2-s windows, 7 % (pocketsphinx) and 0-4 % (DTW) of
    the speech of the right transcripts is taken for poor, and 97 % and 91-98 % of the wrong ones.

    * speech/silence mismatch: within :data:`CONFIDENCE_WINDOW_S`, the share of frames where
      the alignment says speech and the audio silence (or the reverse; short gaps such as stop
      closures closed first) exceeds :data:`MAX_MISMATCH`;
    * disagreement with the audio-only mapping: the window's Pearson r of the two jaw tracks
      (degrees) is below :data:`MIN_AGREEMENT` where the audio-only jaw moves;
    * the aligner's own cost: the window's mean ``frame_cost`` over its frames with a cost
      exceeds ``max_cost`` (:data:`MAX_COST` of the method).

    Parameters
    ----------
    aligned_speech, speaking : ndarray bool (T,)
        Speech by the alignment; sound by the audio (the mapping's loudness > 0).
    jaw_transcript, jaw_audio : ndarray (T,)
        Jaw angles of the transcript and the audio-only tracks, degrees.
    frame_cost : ndarray, optional
        :attr:`Alignment.frame_cost` (0 where it has none); cut or padded to T.
    max_cost : float
        The most a window's mean cost may be.
    frame_rate : float
        Frames per second.
    """
    half = max(int(round(CONFIDENCE_WINDOW_S * frame_rate / 2)), 1)
    gap = int(round(0.15 * frame_rate))
    a = close_gaps(np.asarray(aligned_speech, bool), gap)
    s = close_gaps(np.asarray(speaking, bool), gap)
    mismatch = _windowed_mean((a != s).astype(float), half)
    x, y = np.asarray(jaw_transcript, float), np.asarray(jaw_audio, float)
    mx, my = _windowed_mean(x, half), _windowed_mean(y, half)
    vx = np.maximum(_windowed_mean(x * x, half) - mx * mx, 0.0)
    vy = np.maximum(_windowed_mean(y * y, half) - my * my, 0.0)
    cxy = _windowed_mean(x * y, half) - mx * my
    r = cxy / np.sqrt(np.maximum(vx * vy, 1e-12))
    moving = np.sqrt(vy) >= 0.3
    agree = ~moving | (r >= MIN_AGREEMENT)
    fits = np.ones(x.size, bool)
    if frame_cost is not None and np.isfinite(max_cost):
        c = np.zeros(x.size)
        n = min(x.size, len(frame_cost))
        c[:n] = np.asarray(frame_cost[:n], float)
        has = (c > 0).astype(float)
        fits = _windowed_mean(c, half) <= max_cost * np.maximum(_windowed_mean(has, half), 1e-9)
    return (mismatch <= MAX_MISMATCH) & agree & fits


def _regions(mask: np.ndarray, times: np.ndarray, min_frames: int) -> list[tuple[int, int]]:
    """Runs of True in ``mask`` at least ``min_frames`` long, as (first, last + 1) indices."""
    out = []
    idx = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for a, b in zip(idx[::2], idx[1::2], strict=True):
        if b - a >= min_frames:
            out.append((int(a), int(b)))
    return out


def _controls(art: np.ndarray, times: np.ndarray, duration: float, model, profile,
              mode: str) -> ControlTrack:
    """Articulatory targets -> the mapping's articulation, muscle dynamics and anticipation."""

    v = control_targets(art, profile.jaw_max_deg, profile.gains)
    dyn = MuscleDynamics(DynamicsParams.default(float(model.dynamics.get("time_scale", 1.0))),
                         model.frame_rate)
    out = dyn.process(v)
    if mode == "offline" and out.shape[0]:
        lead = anticipation_frames(model.dynamics)
        k = int(lead.max())
        if k:
            out = np.vstack([out, dyn.process(np.repeat(v[-1:], k, axis=0))])
        out = out[np.arange(times.size)[:, None] + lead, np.arange(lead.size)]
    return ControlTrack(times, out[:, :N_MUSCLES], out[:, N_MUSCLES], duration)


_ALIGNER: PocketsphinxAligner | None = None


def _pocketsphinx() -> PocketsphinxAligner:
    global _ALIGNER
    if _ALIGNER is None:
        _ALIGNER = PocketsphinxAligner()
    return _ALIGNER


def _align_english(aligner: PocketsphinxAligner, samples16: np.ndarray, features,
                   speaking: np.ndarray, text: str, outputs: np.ndarray | None = None,
                   cues: list | None = None) -> Alignment | None:
    """pocketsphinx on the whole recording, or past :data:`~.align.PIECES_ABOVE_S` in pieces
    cut in its pauses, each with the words that subtitles' cues put there
    (:func:`~.align.cue_anchors`) or else espeak-ng's speech, matched to the recording by DTW
    (:func:`~.align.word_anchors`; :func:`~.align.plan_pieces`), the cuts then moved to the
    text's sentence ends nearby (:func:`~.align.snap_to_sentences`)."""
    words = words_of(text)
    if samples16.size / PS_RATE > PIECES_ABOVE_S:
        anchors, placed_by = (cue_anchors(cues, speaking) if cues else None), "subtitles"
        if anchors is None or anchors.size != len(words):
            anchors = word_anchors(features, speaking, text, "en-us", outputs=outputs)
            placed_by = "espeak-ng"
        pieces = plan_pieces(speaking, anchors) if anchors is not None else []
        if len(pieces) > 1:
            if placed_by == "subtitles":
                known = known_ends(cues, pieces)
            else:
                pieces, known = snap_to_sentences(pieces, sentence_ends(text))
            got = align_in_pieces(aligner, samples16, words, pieces, known=known)
            if got is not None:
                return dataclasses.replace(got, placed_by=placed_by)
    return aligner.align(samples16, words)


def speech_ahead(source, transcript, language: str, cues: list | None = None):
    """A context for the recording's analysis in which espeak-ng says the transcript ahead
    (:func:`~.align.synthesis_ahead`) where its alignment will need that speech: DTW, and a
    long US English recording's word anchors from a text (subtitles place those by their
    times); else a context that does nothing. ``transcript`` as for :func:`read_transcript`."""
    text, language = read_transcript(transcript), check_language(language)
    if language.lower() in POCKETSPHINX_LANGUAGES:
        if cues:
            return contextlib.nullcontext()
        if isinstance(source, Audio):
            seconds = source.samples.shape[0] / source.rate
        else:
            try:
                rate, _, frames = audio_info(source)
            except LipmotionError:  # the analysis says what is wrong with it
                return contextlib.nullcontext()
            seconds = frames / rate
        if seconds <= PIECES_ABOVE_S:
            return contextlib.nullcontext()
    return synthesis_ahead(text, language)


def align_transcript(source, features, speaking: np.ndarray, text: str, language: str,
                     outputs: np.ndarray | None = None, cues: list | None = None) -> Alignment:
    """Align ``text`` to the recording (pocketsphinx for US English, else DTW).

    ``source`` is the recording (a path or an Audio, for pocketsphinx's 16-kHz samples);
    ``features`` its analysis; ``speaking`` the frames with sound; ``outputs`` the shipped
    offline frame model's outputs on it (:func:`~lipmotion.mapping.mapper.frame_outputs`), if
    already computed; ``cues``: the subtitles' timed cues whose words ``text`` is
    (:func:`read_cues`), the pieces' word guesses on a long English recording. A
    LipmotionError when neither aligner can place the words (no speech in the recording).
    """

    got, instead = None, ""
    if language.lower() in POCKETSPHINX_LANGUAGES:
        try:
            aligner = _pocketsphinx()
        except LipmotionError:
            aligner = None  # not installed: DTW with the en-us voice
            instead = 'pocketsphinx is not installed: pip install "lipmotion[transcript]"'

        if aligner is not None:
            if isinstance(source, Audio):
                x = resample(source.samples, source.rate, PS_RATE) if source.rate != PS_RATE \
                    else source.samples
            else:
                x = load(source, rate=PS_RATE).samples
            # dither: pocketsphinx's front end fails on digital silence
            x = np.asarray(x, np.float32) + np.random.default_rng(0).standard_normal(
                len(x)).astype(np.float32) * 3e-5
            got = _align_english(aligner, x, features, speaking, text, outputs, cues)
            if got is None:
                instead = "pocketsphinx could not place the words"
    if got is None:
        got = dtw_align(features, speaking, text, language, outputs=outputs)
    if got is None:
        raise LipmotionError("the transcript could not be aligned: the recording has no speech")
    return dataclasses.replace(got, instead=instead) if instead else got


def transcript_track(source, features, audio_track: ControlTrack, transcript, language: str,
                     model, profile, mode: str = "offline", heard: np.ndarray | None = None,
                     cues: list | None = None) -> tuple[ControlTrack, TranscriptAlignment]:
    """The control track of a recording whose words are known.

    Parameters
    ----------
    source : path or Audio
        The recording (pocketsphinx reads it at 16,000 Hz).
    features : Features
        Its analysis at 11,025 Hz, 100 frames/s.
    audio_track : ControlTrack
        The audio-only mapping of the same features (same frames): the fallback.
    transcript : str or path
        The words (:func:`read_transcript`).
    language : str
        An espeak-ng voice name; ``en-us`` is aligned by pocketsphinx, others by DTW.
    model : FrameModel
        The mapping's model (its level tracking, dynamics and anticipation are used).
    profile : Profile
        Speaker profile (jaw range, gains, speech level).
    mode : {"offline", "causal"}
        ``offline`` takes each control ahead as the audio-only mapping does.
    heard : ndarray (T, 5), optional
        The shipped offline frame model's outputs on ``features``
        (:func:`~lipmotion.mapping.mapper.frame_outputs`), if already computed
        (:func:`~lipmotion.mapping.mapper.map_features` with ``return_outputs``).
    cues : list of (start_s, end_s, text), optional
        The subtitles' timed cues (:func:`read_cues`) whose words ``transcript`` is; read from
        ``transcript`` itself when it is a subtitle file.

    Returns
    -------
    (ControlTrack, TranscriptAlignment)
        The track on ``audio_track``'s frames, and how it was aligned. Warns once
        (:class:`~lipmotion.errors.LipmotionWarning`) with the times where the audio-only
        mapping had to be used.
    """
    text = read_transcript(transcript)
    language = check_language(language)
    loud = loudness(features, model, profile)
    speaking = loud > 0
    # the shipped offline frame model on the recording, once: the DTW's features and anchors,
    # and the opening's audio share
    if heard is None:
        heard = frame_outputs(features, model_or_default(None, "offline"))
    got = align_transcript(source, features, speaking, text, language, heard,
                           cues=cues if cues is not None else read_cues(transcript))
    times = np.asarray(audio_track.times)
    fr = float(model.frame_rate)
    a = articulate(got.phones, times, got.labels)
    art = a.art.copy()
    share = AUDIO_OPEN_SHARE.get(got.method, 0.0)
    if share > 0:
        art[:, 0] = (1.0 - share) * art[:, 0] + share * heard[: times.size, 0]
    rest = ~close_gaps(speaking, int(round(REST_GAP_S * fr)))
    art[:, 0] *= (1.0 - LOUDNESS_DEPTH) + LOUDNESS_DEPTH * loud[: times.size]
    art[rest[: times.size] | a.pause] = 0.0
    if got.method in AUDIO_REST_METHODS:
        for i, j in _regions(audio_track.at_rest()[: times.size], times, int(round(REST_GAP_S * fr))):
            art[i:j] = 0.0
    track = _controls(art, times, audio_track.duration, model, profile, mode)
    good = confidence(~a.pause, speaking[: times.size], track.jaw_angle, audio_track.jaw_angle,
                      got.frame_cost, MAX_COST.get(got.method, np.inf), fr)
    poor = _regions(~good, times, int(round(MIN_POOR_S * fr)))
    bad = np.zeros(times.size, bool)
    for i, j in poor:
        bad[i:j] = True
    ramp = max(int(round(RAMP_S * fr)), 1)
    k = np.ones(2 * ramp + 1) / (2 * ramp + 1)
    w = np.clip(1.0 - np.convolve(bad.astype(float), k, mode="same") * (bad.any()), 0.0, 1.0)
    w = np.where(bad, 0.0, w)
    c = w[:, None] * track.contractions + (1 - w[:, None]) * audio_track.contractions
    jaw = w * track.jaw_angle + (1 - w) * audio_track.jaw_angle
    out = ControlTrack(times, c, jaw, audio_track.duration)
    regions = tuple((float(times[i]), float(times[j - 1]) + 1.0 / fr) for i, j in poor)
    info = TranscriptAlignment(got.method, language, len(words_of(text)), got.unknown_words,
                               got.phones, got.labels, regions, w, got.pieces, got.placed_by,
                               got.instead)
    if regions:
        warnings.warn(LipmotionWarning(
            f"the transcript did not fit the speech at {format_regions(regions)}; the audio-only "
            "mapping is used there"), stacklevel=2)
    return out, info
