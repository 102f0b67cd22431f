"""MP4 output: frames to H.264 (+ AAC audio) with imageio-ffmpeg, and a face driven by a track.

:func:`write_video` encodes any stream of RGB frames; the encoder runs in
ffmpeg's own process and the frames are fed to it from a thread, so rendering
the next frame overlaps with piping and encoding the last ones. The file is
written atomically: a temporary ``.mp4`` beside the output, renamed at the end,
removed on any failure.

:func:`render_track` is the whole "talking head" path: resample the control
track to the video's frames (frame k shows time k / fps), deform the face in
chunks (memory stays bounded for long clips), render with
:class:`~lipmotion.render.gl.Renderer` and encode.
"""

from __future__ import annotations

import contextlib
import errno
import os
import queue
import re
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controls import MAX_VIDEO_FPS, ControlTrack, check_fps, frame_times
from ..errors import LipmotionError
from ..face.life import LifeApplier
from ..io import atomic_output, require_file, write_error
from .gl import Renderer
from .options import RenderOptions

#: x264 speed preset: "veryfast" encodes about twice as fast as the default
#: "medium" at this content's sizes, with no visible loss at CRF 20.
DEFAULT_PRESET = "veryfast"

#: x264 constant rate factor (lower is better; 18-23 is visually transparent to good).
DEFAULT_CRF = 20

#: AAC bit rate of the muxed audio.
AUDIO_BITRATE = "160k"

_QUEUE_FRAMES = 6

#: Colour tags of the H.264 stream: the BT.601 matrix that ffmpeg converts RGB
#: with, limited range, and sRGB's BT.709 primaries and transfer, so players
#: decode the colours as rendered at every size (untagged HD video is read as
#: BT.709).
COLOR_TAGS = ("-colorspace", "smpte170m", "-color_primaries", "bt709", "-color_trc", "bt709",
              "-color_range", "tv")


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`write_video` wrote.

    Attributes
    ----------
    path : Path
        The output file.
    n_frames : int
        Number of video frames.
    fps : float
        Frame rate, frames per second.
    duration : float
        Video duration, seconds (n_frames / fps).
    audio_duration : float or None
        Duration of the muxed audio, seconds (None without audio).
    alignment : TranscriptAlignment or None
        How the transcript was aligned, where :func:`lipmotion.animate` had one.
    """

    path: Path
    n_frames: int
    fps: float
    duration: float
    audio_duration: float | None
    alignment: object | None = None


def media_duration(path: str | os.PathLike) -> float:
    """Duration of an audio (or video) file in seconds.

    Read exactly with soundfile where it can open the file, otherwise from
    ffmpeg's ``Duration:`` line (10 ms resolution).
    """
    p = require_file(path, "audio file")
    try:
        import soundfile

        info = soundfile.info(str(p))
        if info.samplerate > 0 and info.frames > 0:
            return info.frames / info.samplerate
    except Exception:
        pass
    import imageio_ffmpeg

    proc = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(p)],
        capture_output=True, text=True, errors="replace",
    )
    m = re.search(r"Duration:\s*(\d+):(\d+):(\d+(?:\.\d+)?)", proc.stderr)
    if not m or "Audio:" not in proc.stderr:
        raise LipmotionError(f"{p}: not an audio file ffmpeg can read; use a WAV file")
    return int(m.group(1)) * 3600 + int(m.group(2)) * 60 + float(m.group(3))


def _check_frame(frame, size: tuple[int, int], index: int) -> np.ndarray:
    a = np.asarray(frame)
    w, h = size
    if a.shape != (h, w, 3) or a.dtype != np.uint8:
        raise LipmotionError(
            f"video frame {index} has shape {a.shape} and type {a.dtype}; "
            f"expected uint8 of shape ({h}, {w}, 3) for a {w}x{h} video"
        )
    return np.ascontiguousarray(a)


class _EncoderThread(threading.Thread):
    """Owns the imageio-ffmpeg writer; takes frames from a bounded queue."""

    _STOP = object()

    def __init__(self, path: Path, size, fps: float, audio_path, crf: int, preset: str):
        super().__init__(name="lipmotion-encoder", daemon=True)
        self.frames: queue.Queue = queue.Queue(maxsize=_QUEUE_FRAMES)
        self.error: BaseException | None = None
        self.written = 0
        self._args = (path, size, fps, audio_path, crf, preset)

    def run(self) -> None:
        import imageio_ffmpeg

        path, size, fps, audio_path, crf, preset = self._args
        output_params = ["-preset", preset, "-crf", str(crf), *COLOR_TAGS,
                         "-movflags", "+faststart", "-f", "mp4"]
        if audio_path is not None:
            output_params += ["-b:a", AUDIO_BITRATE]
        gen = None
        try:
            gen = imageio_ffmpeg.write_frames(
                str(path), size, fps=fps, codec="libx264", pix_fmt_in="rgb24",
                pix_fmt_out="yuv420p", quality=None, macro_block_size=1,
                # quiet: a failure is reported as one line by write_video, not ffmpeg's own lines
                ffmpeg_log_level="quiet", output_params=output_params,
                audio_path=None if audio_path is None else str(audio_path),
                audio_codec=None if audio_path is None else "aac",
            )
            gen.send(None)
            while True:
                frame = self.frames.get()
                if frame is self._STOP:
                    break
                gen.send(frame)
                self.written += 1
        except BaseException as exc:  # reported to the caller's thread
            self.error = exc
            # drain so a producer blocked on put() wakes up
            while True:
                try:
                    if self.frames.get_nowait() is self._STOP:
                        break
                except queue.Empty:
                    break
        finally:
            if gen is not None:
                try:
                    gen.close()  # closes ffmpeg's stdin and waits for it to finish the file
                except BaseException as exc:
                    self.error = self.error or exc

    def put(self, item) -> None:
        while True:
            if self.error is not None or not self.is_alive():
                return
            try:
                self.frames.put(item, timeout=0.2)
                return
            except queue.Full:
                continue


def _complete_mp4(path: Path) -> bool:
    """True when the MP4's top-level boxes fill the file exactly and one is the index (moov).

    A file whose end ffmpeg could not write (a full disk) has no moov or a cut box.
    """
    size = path.stat().st_size
    at, found = 0, False
    with open(path, "rb") as fh:
        while at < size:
            fh.seek(at)
            head = fh.read(16)
            if len(head) < 8:
                return False
            n, kind = int.from_bytes(head[:4], "big"), head[4:8]
            if n == 1:
                n = int.from_bytes(head[8:16], "big") if len(head) == 16 else 0
            elif n == 0:
                n = size - at
            if n < 8 or at + n > size:
                return False
            found |= kind == b"moov"
            at += n
    return found


#: ffmpeg's words for a failed write (in imageio-ffmpeg's error text), as errno values.
_FFMPEG_WRITE_ERRORS = {"No space left on device": errno.ENOSPC, "Disk quota exceeded": errno.EDQUOT,
                        "Permission denied": errno.EACCES, "Read-only file system": errno.EROFS}


def _encoder_failed(path: Path, exc: BaseException) -> LipmotionError:
    """One line for a failed encode; a full disk says so (ffmpeg's death reads "Broken pipe")."""
    text = str(exc)
    for words, code in _FFMPEG_WRITE_ERRORS.items():
        if words in text:
            return write_error(path, OSError(code, words))
    try:
        parent = Path(os.path.realpath(path)).parent
        st = os.statvfs(parent)
        if st.f_bavail * st.f_frsize < 1 << 20:  # under 1 MB left where the video was written
            return write_error(path, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))
    except OSError:
        pass
    first = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
    return LipmotionError(f"{path}: ffmpeg failed while encoding the video ({first})")


#: Most channels ffmpeg's AAC encoder takes; more are downmixed to mono for the sound track.
MAX_AAC_CHANNELS = 8


@contextlib.contextmanager
def _aac_input(audio_path):
    """The audio to mux: the file itself, or a mono downmix (a temporary WAV) of a file with
    more channels than AAC takes (the analysis averages the channels the same way)."""
    if audio_path is None:
        yield None
        return
    try:
        import soundfile

        channels = soundfile.info(str(audio_path)).channels
    except Exception:  # not a file soundfile reads: ffmpeg gets it as it is
        channels = 0
    if channels <= MAX_AAC_CHANNELS:
        yield audio_path
        return
    with tempfile.TemporaryDirectory(prefix="lipmotion-") as folder:
        mono = Path(folder) / "downmix.wav"
        with soundfile.SoundFile(str(audio_path)) as src, soundfile.SoundFile(
                str(mono), "w", samplerate=src.samplerate, channels=1, subtype="FLOAT") as dst:
            for block in src.blocks(blocksize=1 << 16, dtype="float32", always_2d=True):
                dst.write(block.mean(axis=1))
        yield mono


def write_video(
    frames: Iterable[np.ndarray],
    path: str | os.PathLike,
    fps: float,
    size: tuple[int, int],
    audio_path: str | os.PathLike | None = None,
    progress: Callable[[int], None] | None = None,
    crf: int = DEFAULT_CRF,
    preset: str = DEFAULT_PRESET,
) -> VideoInfo:
    """Encode RGB frames to an MP4 file (H.264 yuv420p; AAC audio if given), atomically.

    Parameters
    ----------
    frames : iterable of ndarray, uint8 (H, W, 3)
        Frames, top row first, consumed lazily.
    path : path-like
        Output file; always an MP4 container. Nothing is left there on failure.
    fps : float
        Frame rate, frames per second.
    size : (int, int)
        Width and height in pixels (even numbers, as yuv420p needs).
    audio_path : path-like, optional
        Audio to mux (anything ffmpeg reads; WAV is safe). The video then
        covers the audio: when the frames run out early, the last frame is
        held until the audio's end (within one frame); extra frames are kept.
    progress : callable, optional
        Called with the number of frames taken so far, after each frame.
    crf, preset : int, str
        x264 quality and speed settings.

    Returns
    -------
    VideoInfo
    """
    final = Path(path)
    fps = check_fps(fps, MAX_VIDEO_FPS)
    w, h = int(size[0]), int(size[1])
    if w <= 0 or h <= 0 or w % 2 or h % 2:
        raise LipmotionError(f"video size {size[0]}x{size[1]} must be positive and even (H.264 yuv420p)")
    parent = final.parent if str(final.parent) else Path(".")
    if parent.is_dir() and not os.access(parent, os.W_OK):
        raise LipmotionError(f"{final}: the folder {parent} is not writable; choose another output")
    audio_duration = None
    if audio_path is not None:
        audio_duration = media_duration(audio_path)
    need = 0 if audio_duration is None else frame_times(audio_duration, fps, span=True).size

    n = 0
    with atomic_output(final, suffix=".mp4") as tmp, _aac_input(audio_path) as mux_audio:
        enc = _EncoderThread(tmp, (w, h), fps, mux_audio, int(crf), str(preset))
        enc.start()
        try:
            last = None
            for frame in frames:
                last = _check_frame(frame, (w, h), n)
                enc.put(last)
                if enc.error is not None:
                    break
                n += 1
                if progress is not None:
                    progress(n)
            while enc.error is None and last is not None and n < need:
                enc.put(last)  # hold the last frame to the end of the audio
                n += 1
                if progress is not None:
                    progress(n)
        except BaseException:
            enc.put(_EncoderThread._STOP)
            enc.join()
            raise
        enc.put(_EncoderThread._STOP)
        enc.join()
        if enc.error is not None:
            raise _encoder_failed(final, enc.error)
        if n == 0:
            raise LipmotionError(f"{final}: no frames to write; the video would be empty")
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise LipmotionError(f"{final}: ffmpeg wrote nothing; check the disk and the audio file")
        if not _complete_mp4(tmp):
            # ffmpeg exits without an error to us when it cannot write the file's end (moov)
            raise _encoder_failed(final, RuntimeError("ffmpeg did not finish the file"))
    return VideoInfo(final, n, fps, n / fps, audio_duration)


# --------------------------------------------------------------------------- face + track


def _unpack_face(face):
    """(mesh, landmarks, rig) from a Face-like object or a 3-tuple."""
    if isinstance(face, tuple | list):
        if len(face) != 3:
            raise LipmotionError("render_track needs a Face or a (mesh, landmarks, rig) tuple")
        return face[0], face[1], face[2]
    try:
        return face.mesh, face.landmarks, face.rig
    except AttributeError:
        raise LipmotionError("render_track needs a Face or a (mesh, landmarks, rig) tuple") from None


#: Frames deformed and drawn as one chunk (one BLAS product, one batch of normals): 16 renders
#: as fast as 64 and halves the peak (60 s on the ICT head: 278 against 540 MB).
DEFAULT_CHUNK = 16
#: Memory one chunk may take, bytes; a frame of a chunk costs about BYTES_PER_VERTEX_FRAME
#: bytes a vertex (positions, normals and their face-level temporaries; measured on the ICT
#: head, 5.5 MB a frame for 24,419 vertices), so a mesh of millions of vertices goes a frame
#: at a time.
DEFORM_MEMORY_BUDGET = 100_000_000
BYTES_PER_VERTEX_FRAME = 230


def chunk_frames(n_vertices: int, chunk: int = DEFAULT_CHUNK,
                 budget: int = DEFORM_MEMORY_BUDGET) -> int:
    """Frames to deform at once: at most ``chunk``, within ``budget`` bytes whatever V is."""
    per_frame = max(int(n_vertices), 1) * BYTES_PER_VERTEX_FRAME
    return int(max(1, min(int(chunk), budget // per_frame)))


def deformed_chunks(rig, track: ControlTrack, chunk: int = DEFAULT_CHUNK, life=None,
                    face=None, rotate: bool = True) -> Iterator[np.ndarray]:
    """Deform the face frame by frame in chunks: yields vertices [T<=chunk, V, 3] float32.

    ``life`` (a :class:`~lipmotion.face.life.LifeTrack` at the track's times) adds the
    blinks and head motion of ``face`` on top (``rotate`` False: the blinks only).
    """
    applier = None
    if life is not None and face is not None:

        applier = LifeApplier(face)
    for i in range(0, track.n_frames, chunk):
        j = min(i + chunk, track.n_frames)
        sub = ControlTrack(track.times[i:j], track.contractions[i:j], track.jaw_angle[i:j], track.duration)
        frames = np.asarray(rig.deform(sub), dtype=np.float32)
        if applier is not None:
            applier.apply(frames, life.at(sub.times), rotate=rotate)
        yield frames


class _Bar:
    """A progress bar on stderr when it is a terminal (tqdm), silent otherwise."""

    def __init__(self, total: int, desc: str, enabled: bool):
        self._bar = None
        if enabled and sys.stderr is not None and sys.stderr.isatty():
            try:
                from tqdm import tqdm

                self._bar = tqdm(total=total, desc=desc, unit="frame", leave=False, file=sys.stderr)
            except ImportError:  # pragma: no cover - tqdm is a dependency
                self._bar = None
        self._n = 0

    def __call__(self, n: int) -> None:
        if self._bar is not None:
            self._bar.update(n - self._n)
        self._n = n

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def render_track(
    face,
    track: ControlTrack,
    path: str | os.PathLike,
    fps: float = 30,
    size: tuple[int, int] = (640, 480),
    audio_path: str | os.PathLike | None = None,
    quiet: bool = False,
    chunk: int = DEFAULT_CHUNK,
    crf: int = DEFAULT_CRF,
    preset: str = DEFAULT_PRESET,
    life=None,
    options: RenderOptions | None = None,
) -> VideoInfo:
    """Render a face driven by a control track to an MP4 file.

    Parameters
    ----------
    face : Face or (Mesh, Landmarks, Rig)
        Anything with ``mesh``, ``landmarks`` and ``rig`` (``rig.deform(track)``
        gives vertices [T, V, 3]).
    track : ControlTrack
        The controls over time; resampled so that frame k shows time k / fps,
        with ceil(duration * fps) frames, where the duration is the audio's
        (or the track's, without audio).
    path : path-like
        Output MP4 (written atomically).
    fps : float
        Frames per second.
    size : (int, int)
        Width, height in pixels.
    audio_path : path-like, optional
        The speech to mux as AAC.
    quiet : bool
        No progress bar (there is one only when stderr is a terminal).
    chunk : int
        Frames deformed at once, at most (fewer when they would take more than
        :data:`DEFORM_MEMORY_BUDGET`, :func:`chunk_frames`).
    crf, preset : int, str
        x264 quality and speed (see :func:`write_video`).
    life : LifeTrack, optional
        Blinks and head motion (:func:`lipmotion.face.life.life_track`); None: a still head.
    options : RenderOptions, optional
        How the :class:`~lipmotion.render.gl.Renderer` draws (view, zoom,
        anti-aliasing, ...); default ``RenderOptions()``. With
        ``cull_back_faces`` None the track's extreme poses decide the culling.
    """
    mesh, landmarks, rig = _unpack_face(face)
    chunk = chunk_frames(mesh.n_vertices, chunk)
    # the audio, when there is one, decides the clip's length (the track is held at its ends)
    duration = media_duration(audio_path) if audio_path is not None else track.duration
    times = frame_times(duration, check_fps(fps, MAX_VIDEO_FPS), span=True)
    frames_track = track.at(times)
    bar = _Bar(len(times), Path(path).name, not quiet)
    # A multi-threaded BLAS spinning beside llvmpipe's and x264's threads on a
    # small machine can stall the deformation (minutes instead of
    # milliseconds); one BLAS thread is also the fastest at these sizes.
    with _single_threaded_blas():
        options = RenderOptions() if options is None else options
        probes = _extreme_poses(rig, frames_track) if options.cull_back_faces is None else None
        try:
            with Renderer(mesh, landmarks, size, options, probe_vertices=probes) as renderer:
                models = None
                if life is not None:  # the head turns rigidly in the renderer (cheap)

                    models = LifeApplier(face).model_matrices(life.at(times))
                chunks = deformed_chunks(rig, frames_track, chunk, life, face, rotate=False)
                frames = renderer.render_many(chunks, models)
                return write_video(
                    frames, path, fps, size, audio_path=audio_path, progress=bar, crf=crf, preset=preset
                )
        finally:
            bar.close()


def _single_threaded_blas():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a declared dependency
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _extreme_poses(rig, track: ControlTrack, n_even: int = 4) -> np.ndarray:
    """Deformed vertices of the track's widest jaw opening, strongest contraction and a few others.

    The renderer looks at them to decide whether culling back faces is safe.
    """
    if track.n_frames == 0:
        return np.zeros((0, 0, 3), np.float32)
    picks = {int(np.argmax(track.jaw_angle)), int(np.argmax(track.contractions.sum(axis=1)))}
    picks |= {int(i) for i in np.linspace(0, track.n_frames - 1, n_even).round()}
    idx = np.array(sorted(picks))
    sub = ControlTrack(track.times[idx], track.contractions[idx], track.jaw_angle[idx], track.duration)
    return np.asarray(rig.deform(sub), dtype=np.float32)
