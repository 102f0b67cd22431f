"""libespeak-ng through ctypes: speech with phoneme events (their times), in any of its voices.

espeak-ng is initialised with ``espeakINITIALIZE_PHONEME_EVENTS``, so every phoneme arrives as
an event with its audio position in milliseconds (good to about 10-20 ms against forced
alignment). Transcript-aided lip sync (:mod:`lipmotion.transcript`) uses it to spell words
(a transcript in any language espeak-ng speaks, and English words CMUdict lacks) and to say a
transcript whose phone times are known, for the DTW alignment; ``tools/espeak_corpus.py`` builds
the synthetic corpora with it.

libespeak-ng's state moves on with every voice it takes and every utterance it says, so each of
those is done in a forked child (:class:`Pending`): the same call gives the same audio
in any process, whatever was said before.

Needs the Debian packages ``espeak-ng`` and ``libespeak-ng1``.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import json
import os
import signal
import threading
import warnings

import numpy as np

from ..errors import LipmotionError

# --- libespeak-ng constants (speak_lib.h) ---------------------------------------------------
AUDIO_OUTPUT_SYNCHRONOUS = 2
INITIALIZE_PHONEME_EVENTS = 0x0001
CHARS_UTF8 = 1
POS_CHARACTER = 1
EVENT_LIST_TERMINATED = 0
EVENT_WORD = 1
EVENT_PHONEME = 7
EVENT_SAMPLERATE = 8
PARAM_RATE = 1
PARAM_PITCH = 3
PARAM_RANGE = 4

#: How to see the voice (language) names espeak-ng knows.
VOICES_HINT = "`espeak-ng --voices` lists them (e.g. en-us, de, es, fr, nl)"


class _EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", _EventId),
    ]


class _Voice(ctypes.Structure):
    _fields_ = [
        ("name", ctypes.c_char_p),
        ("languages", ctypes.c_void_p),  # (priority byte, name, NUL) ..., then a 0 byte
        ("identifier", ctypes.c_char_p),
        ("gender", ctypes.c_ubyte),
        ("age", ctypes.c_ubyte),
        ("variant", ctypes.c_ubyte),
        ("xx1", ctypes.c_ubyte),
        ("score", ctypes.c_int),
        ("spare", ctypes.c_void_p),
    ]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                             ctypes.POINTER(_Event))


class Espeak:
    """The process's libespeak-ng instance (initialised once; reused for every text).

    ``Espeak()`` always returns the same object. Calls are serialised by a lock (libespeak-ng
    keeps global state). Raises :class:`~lipmotion.errors.LipmotionError` when the library is
    not installed.
    """

    _instance: Espeak | None = None
    _lock = threading.Lock()

    def __new__(cls) -> Espeak:
        with cls._lock:
            if cls._instance is None:
                inst = super().__new__(cls)
                inst._init()
                cls._instance = inst
        return cls._instance

    def _init(self) -> None:
        name = ctypes.util.find_library("espeak-ng") or "libespeak-ng.so.1"
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            raise LipmotionError("libespeak-ng not found; install espeak-ng (Debian: apt-get install "
                                 "espeak-ng libespeak-ng1)") from None
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
        lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        lib.espeak_SetVoiceByProperties.argtypes = [ctypes.POINTER(_Voice)]
        lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.espeak_ListVoices.argtypes = [ctypes.c_void_p]
        lib.espeak_ListVoices.restype = ctypes.POINTER(ctypes.POINTER(_Voice))
        lib.espeak_Synth.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int,
                                     ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p,
                                     ctypes.c_void_p]
        rate = lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, None, INITIALIZE_PHONEME_EVENTS)
        if rate <= 0:  # pragma: no cover
            raise LipmotionError("libespeak-ng could not be initialised (espeak_Initialize failed)")
        self.lib = lib
        self.rate = int(rate)
        self._chunks: list[np.ndarray] = []
        self._events: list[tuple[int, str]] = []
        self._words: list[tuple[int, int]] = []
        self._cb = _CALLBACK(self._callback)  # keep a reference: ctypes does not
        lib.espeak_SetSynthCallback(self._cb)
        self._call_lock = threading.Lock()
        self._has_voice: dict[str, bool] = {}  # each answer costs a fork: asked once per voice

    def _callback(self, wav, n, events) -> int:
        if n > 0 and wav:
            self._chunks.append(np.ctypeslib.as_array(wav, shape=(n,)).copy())
        i = 0
        while events[i].type != EVENT_LIST_TERMINATED:
            ev = events[i]
            if ev.type == EVENT_PHONEME:
                self._events.append((int(ev.audio_position), ev.id.string.decode("ascii", "replace")))
            elif ev.type == EVENT_WORD:
                self._words.append((int(ev.audio_position), int(ev.text_position)))
            elif ev.type == EVENT_SAMPLERATE:
                self.rate = int(ev.id.number)
            i += 1
        return 0

    def voices(self) -> frozenset[str]:
        """The names espeak-ng knows its voices by (lower case): each voice's languages
        (``en-us``, ``de``), its file's name (``gmw/en-us`` -> ``en-us``) and its own name."""
        if getattr(self, "_voices", None) is None:
            names: set[str] = set()
            with self._call_lock:
                table = self.lib.espeak_ListVoices(None)
                i = 0
                while table[i]:
                    v = table[i].contents
                    for text in (v.name, v.identifier):
                        if text:
                            names.add(text.decode("utf-8", "replace").lower())
                    if v.identifier:
                        names.add(v.identifier.decode("utf-8", "replace").lower().rsplit("/", 1)[-1])
                    if v.languages:
                        k = v.languages
                        while ctypes.c_ubyte.from_address(k).value != 0:
                            lang = ctypes.string_at(k + 1)
                            names.add(lang.decode("utf-8", "replace").lower())
                            k += len(lang) + 2
                    i += 1
            self._voices = frozenset(names)
        return self._voices

    def has_voice(self, voice: str) -> bool:
        """Whether espeak-ng has the voice (language) ``voice``, e.g. ``de``, ``en-us+f4`` (a
        variant after ``+`` is left to espeak-ng)."""
        base = str(voice).strip().lower().split("+")[0]
        if not base or base not in self.voices():
            return False
        if voice not in self._has_voice:
            got = self._in_child(lambda: ({"ok": self._set_voice(voice)}, b""))[0]["ok"]
            self._has_voice[voice] = bool(got)
        return self._has_voice[voice]

    def _set_voice(self, voice: str) -> bool:
        """Select ``voice`` by its name or file (``de``, ``en-us+f4``), else by a language it
        speaks (``en-gb``: the voice file ``gmw/en``). Called in :meth:`_in_child`'s child."""
        if self.lib.espeak_SetVoiceByName(str(voice).encode()) == 0:
            return True
        spec = _Voice()
        spec.languages = ctypes.cast(ctypes.c_char_p(str(voice).split("+")[0].encode()), ctypes.c_void_p)
        return self.lib.espeak_SetVoiceByProperties(ctypes.byref(spec)) == 0

    def synthesize_events(self, text: str, voice: str = "en-us", rate_wpm: int = 175,
                          pitch: int = 50) -> tuple[np.ndarray, int, list[tuple[int, str]]]:
        """Speak ``text``; returns (samples float32 [n] in -1..1, rate Hz, phoneme events).

        Events are ``(start_ms, mnemonic)`` as libespeak-ng reports them (pauses start with
        ``_``). Raises LipmotionError for a voice espeak-ng does not have.
        """
        samples, rate, events, _ = self._speak(text, voice, rate_wpm, pitch)
        return samples, rate, events

    def synthesize_words(self, text: str, voice: str = "en-us", rate_wpm: int = 175,
                         pitch: int = 50) -> tuple[np.ndarray, int, list, list[tuple[float, int]]]:
        """Speak ``text``; returns (samples float32 [n], rate Hz, phones as :meth:`synthesize`,
        word starts). Each word start is ``(start_s, char)``: where the word's sound begins and
        the index in ``text`` (0-based, in characters) of the word espeak-ng says there."""
        return self.synthesize_words_later(text, voice, rate_wpm, pitch).result()

    def synthesize_words_later(self, text: str, voice: str = "en-us", rate_wpm: int = 175,
                               pitch: int = 50) -> _Then:
        """:meth:`synthesize_words`, started now in a forked child (:meth:`speak_later`); its
        ``result()`` gives what that returns."""

        def words_of(said):
            samples, rate, events, words = said
            starts = [(ms / 1000.0, max(pos - 1, 0)) for ms, pos in words]
            return samples, rate, events_to_phones(events, samples.size / rate), starts

        return self.speak_later(text, voice, rate_wpm, pitch).then(words_of)

    def _speak(self, text: str, voice: str, rate_wpm: int, pitch: int):
        """(samples float32, rate, phoneme events, word events) of ``text``, said in a forked
        child (:meth:`speak_later`, waited for)."""
        return self.speak_later(text, voice, rate_wpm, pitch).result()

    def speak_later(self, text: str, voice: str = "en-us", rate_wpm: int = 175,
                    pitch: int = 50) -> Pending:
        """Start saying ``text`` in a forked child now; its :meth:`Pending.result` gives what
        :meth:`_speak` does. The child speaks while this process goes on; the fork is made
        here, in the calling thread (a fork from another thread can stop a BLAS call running
        meanwhile for good: OpenBLAS shuts its threads down at every fork)."""

        def work():
            samples, rate, events, words = self._speak_here(text, voice, rate_wpm, pitch)
            pcm = np.round(samples * 32768.0).astype("<i2").tobytes()
            return {"rate": rate, "events": events, "words": words}, pcm

        def done(head: dict, pcm: bytes):
            self.rate = int(head["rate"])  # the voice's rate, as the child's events said it
            return (np.frombuffer(pcm, "<i2").astype(np.float32) / 32768.0, self.rate,
                    [(int(t), str(lab)) for t, lab in head["events"]],
                    [(int(t), int(c)) for t, c in head["words"]])

        return Pending(self._call_lock, work, done)

    def _in_child(self, work):
        """``work()`` -> (a JSON-able dict, bytes), run in a forked child of this process where
        fork exists (:class:`Pending`)."""
        return Pending(self._call_lock, work, lambda head, payload: (head, payload)).result()

    def _speak_here(self, text: str, voice: str, rate_wpm: int, pitch: int):
        """:meth:`_speak` in this process (:meth:`_in_child`'s child, or where there is no fork)."""
        lib = self.lib
        if not self._set_voice(voice):
            raise LipmotionError(f"espeak-ng has no voice (language) {voice!r}; {VOICES_HINT}")
        lib.espeak_SetParameter(PARAM_RATE, int(rate_wpm), 0)
        lib.espeak_SetParameter(PARAM_PITCH, int(pitch), 0)
        self._chunks, self._events, self._words = [], [], []
        data = text.encode("utf-8") + b"\0"
        buf = ctypes.create_string_buffer(data)
        err = lib.espeak_Synth(buf, len(data), 0, POS_CHARACTER, 0, CHARS_UTF8, None, None)
        if err != 0:  # pragma: no cover
            raise LipmotionError(f"espeak-ng could not speak the text (espeak_Synth: {err})")
        lib.espeak_Synchronize()
        pcm = np.concatenate(self._chunks) if self._chunks else np.zeros(0, np.int16)
        return pcm.astype(np.float32) / 32768.0, self.rate, list(self._events), list(self._words)

    def synthesize(self, text: str, voice: str = "en-us", rate_wpm: int = 175,
                   pitch: int = 50) -> tuple[np.ndarray, int, list[tuple[float, float, str]]]:
        """Speak ``text``; returns (samples float32 [n], rate Hz, phones).

        ``voice`` is an espeak-ng voice name with an optional variant (``"de+f4"``). Phones are
        ``(start_s, end_s, label)``, contiguous from 0 to the end of the audio, pauses
        labelled ``sil``; labels are espeak-ng's ASCII phoneme mnemonics.
        """
        samples, rate, events = self.synthesize_events(text, voice, rate_wpm, pitch)
        return samples, rate, events_to_phones(events, samples.size / rate)

    def phonemes(self, text: str, voice: str = "en-us") -> list[str]:
        """The phoneme mnemonics espeak-ng says for ``text`` (pauses left out)."""
        _, _, events = self.synthesize_events(text, voice)
        return [lab.strip() for _, lab in events if not is_pause(lab)]


def is_pause(label: str) -> bool:
    """Whether an espeak-ng phoneme event is a pause (``_``, ``_:``, ``|`` ...)."""
    label = label.strip()
    return not label or label.startswith("_") or label in ("|", "||")


def events_to_phones(events: list[tuple[int, str]], duration: float) -> list[tuple[float, float, str]]:
    """Phoneme start events (ms, mnemonic) -> contiguous segments with ``sil`` for pauses.

    Parameters
    ----------
    events : list of (int, str)
        Start of each phoneme in milliseconds and its mnemonic.
    duration : float
        Length of the audio, seconds: the last segment ends there.
    """
    starts: list[tuple[float, str]] = []
    for ms, label in events:
        label = "sil" if is_pause(label) else label.strip()
        starts.append((ms / 1000.0, label))
    starts.sort(key=lambda x: x[0])
    phones: list[tuple[float, float, str]] = []
    if not starts or starts[0][0] > 0.0:
        starts.insert(0, (0.0, "sil"))
    for i, (t, label) in enumerate(starts):
        end = starts[i + 1][0] if i + 1 < len(starts) else duration
        end = min(end, duration)
        if end <= t:
            continue
        if phones and phones[-1][2] == label == "sil":
            phones[-1] = (phones[-1][0], end, "sil")
        else:
            phones.append((t, end, label))
    if phones and phones[-1][1] < duration:
        s, _e, lab = phones[-1]
        if lab == "sil":
            phones[-1] = (s, duration, "sil")
        else:
            phones.append((phones[-1][1], duration, "sil"))
    return phones


class Pending:
    """``work()`` -> (a JSON-able dict, bytes) run in a forked child of this process, started
    when made; :meth:`result` gives ``done(dict, bytes)`` of what it sent back.

    libespeak-ng's state moves on with every voice it takes and every utterance it says (the
    same call, repeated, gave 63,560, 63,323 and 63,563 samples), so this process does neither
    itself: every call finds it as a fresh process would. A LipmotionError in the child is
    raised by :meth:`result`. Where there is no fork, ``work`` runs here, when made.
    """

    def __init__(self, lock: threading.Lock, work, done):
        self._done, self._value, self._pid, self._read = done, None, None, None
        with lock:
            if hasattr(os, "fork"):
                read_end = write_end = pid = None
                try:
                    read_end, write_end = os.pipe()
                    with warnings.catch_warnings():  # Python >= 3.12 warns of fork beside
                        warnings.simplefilter("ignore", DeprecationWarning)  # threads
                        pid = os.fork()
                except OSError:  # pragma: no cover - no memory or processes left for a child
                    for fd in (read_end, write_end):
                        if fd is not None:
                            os.close(fd)
                if pid == 0:  # the child: do it, send it back, leave without any clean-up
                    status = 0
                    try:
                        os.close(read_end)
                        try:
                            head, payload = work()
                        except LipmotionError as e:
                            head, payload, status = {"error": str(e)}, b"", 3
                        blob = json.dumps(head).encode()
                        with os.fdopen(write_end, "wb") as out:
                            out.write(len(blob).to_bytes(8, "little") + blob + payload)
                    except BaseException:  # noqa: BLE001 - the parent reports it
                        status = 4
                    os._exit(status)
                if pid is not None:
                    os.close(write_end)
                    self._pid, self._read = pid, read_end
                    return
            self._value = ("here", work())  # pragma: no cover - not on Linux or macOS

    def result(self):
        """What the child sent back, through ``done``; raises LipmotionError if it failed."""
        if self._value is None:
            with os.fdopen(self._read, "rb") as got:
                data = got.read()
            self._read = None
            _, code = os.waitpid(self._pid, 0)
            self._pid = None
            self._value = ("child", data, os.waitstatus_to_exitcode(code))
        if self._value[0] == "here":  # pragma: no cover - not on Linux or macOS
            return self._done(*self._value[1])
        _, data, code = self._value
        if len(data) < 8 or code not in (0, 3):
            raise LipmotionError(f"espeak-ng failed (its process ended with {code}); "
                                 "check that espeak-ng works: espeak-ng 'hello'")
        size = int.from_bytes(data[:8], "little")
        head = json.loads(data[8: 8 + size])
        if "error" in head:
            raise LipmotionError(head["error"])
        return self._done(head, data[8 + size:])

    @property
    def pid(self) -> int | None:
        """The child's process id while it runs unread (None once read or closed)."""
        return self._pid

    def then(self, fn) -> _Then:
        """The same child, its result passed through ``fn``."""
        return _Then(self, fn)

    def close(self) -> None:
        """Drop a result not wanted: the child is stopped and waited for."""
        if self._pid is not None:
            os.close(self._read)  # its writes fail; it leaves
            with contextlib.suppress(ProcessLookupError):
                os.kill(self._pid, signal.SIGKILL)
            os.waitpid(self._pid, 0)
            self._pid = self._read = None


class _Then:
    """A :class:`Pending` whose result goes through a function (:meth:`Pending.then`)."""

    def __init__(self, pending, fn):
        self._pending, self._fn = pending, fn

    @property
    def pid(self) -> int | None:
        return self._pending.pid

    def result(self):
        return self._fn(self._pending.result())

    def then(self, fn) -> _Then:
        return _Then(self, fn)

    def close(self) -> None:
        self._pending.close()
