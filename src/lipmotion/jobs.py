"""Many recordings at once: ``lipmotion batch`` and :func:`batch`, on local cores or a Dask cluster.

    import lipmotion
    report = lipmotion.batch(["dialogue/", "extra/*.wav"], "out", format="rhubarb-tsv")
    report.ok            # True when every input succeeded (or was already up to date)

Inputs are files, folders (their audio files, recursively), glob patterns (``**`` included)
or list files (``.txt``/``.lst``: one path per line, relative to the list; ``#`` comments).
Each input gives one output under the output folder: its name with the format's suffix
(``line.rhubarb.tsv``; ``line.mp4`` for video), files found in a folder keep their relative
path below it. An output newer than its input is skipped (``force`` redoes it). A bad input is
reported and skipped; outputs are written atomically (:func:`lipmotion.io.atomic_output`), so
a failed or killed job leaves none half-written. The summary goes to ``batch-report.json``
in the output folder: per input, its status (``ok``, ``skipped`` or ``failed``), seconds,
output and error.

Jobs run in a local process pool (``jobs`` processes, default: every core), or, with
``scheduler="tcp://HOST:8786"``, on a Dask distributed cluster (``pip install
"lipmotion[dask]"``; the workers must see the same paths). A worker lost mid-job has its
tasks rerun elsewhere by Dask.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import json
import os
import sys
import time
import uuid
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

from . import threads as frame_threads
from .errors import LipmotionError, UsageError
from .export import format_names, get_writer
from .face.rig import load_face
from .io import atomic_output, require_file
from .mapping import as_model, as_profile
from .pipeline import animate, lipsync
from .transcript import SUBTITLE_SUFFIXES, check_language

#: Suffixes of the files a folder input contributes: what libsndfile reads, and the audio-only
#: containers ffmpeg decodes (:func:`lipmotion.audio.decoded_copy`); videos are named one by one.
AUDIO_SUFFIXES: tuple[str, ...] = (".wav", ".flac", ".ogg", ".oga", ".aiff", ".aif", ".aifc",
                                   ".au", ".caf", ".mp3", ".opus", ".w64", ".rf64", ".m4a", ".aac",
                                   ".wma", ".amr", ".mka")
#: Suffixes of list files (one input per line).
LIST_SUFFIXES: tuple[str, ...] = (".txt", ".lst", ".list")
#: The format name for a talking-head video (``lipmotion animate``) instead of an exporter.
VIDEO_FORMAT = "video"
#: The summary written to the output folder.
REPORT_NAME = "batch-report.json"


@dataclass(frozen=True)
class Task:
    """One input and the output it becomes."""

    input: str
    output: str


@dataclass
class TaskResult:
    """What became of one input: ``status`` is ``ok``, ``skipped`` (up to date) or ``failed``."""

    input: str
    output: str
    status: str
    seconds: float = 0.0
    error: str = ""
    audio_seconds: float = 0.0
    transcript: str = ""


@dataclass
class BatchReport:
    """The whole batch: every result, in input order, and the totals."""

    format: str
    output_dir: str
    results: list[TaskResult] = field(default_factory=list)
    seconds: float = 0.0
    scheduler: str = "local"
    jobs: int = 1

    @property
    def ok(self) -> bool:
        """True when no input failed."""
        return all(r.status != "failed" for r in self.results)

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.results)

    def to_dict(self) -> dict:
        return {
            "format": self.format, "output_dir": self.output_dir, "scheduler": self.scheduler,
            "jobs": self.jobs, "seconds": round(self.seconds, 3), "inputs": len(self.results),
            "succeeded": self.count("ok"), "skipped": self.count("skipped"),
            "failed": self.count("failed"),
            "audio_seconds": round(sum(r.audio_seconds for r in self.results), 3),
            "results": [{k: (round(v, 3) if isinstance(v, float) else v)
                         for k, v in asdict(r).items()} for r in self.results],
        }


# ---------------------------------------------------------------------------------------------
# Inputs -> tasks

def _is_glob(text: str) -> bool:
    return any(c in text for c in "*?[")


def _audio_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in AUDIO_SUFFIXES
                  and not p.name.startswith("."))


def _read_list(path: Path) -> list[str]:
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise LipmotionError(f"{path}: cannot read the list file ({exc})") from None
    entries = []
    for line in lines:
        line = line.strip()
        if line and not line.startswith("#"):
            entries.append(line if os.path.isabs(line) else str(path.parent / line))
    return entries


def expand_inputs(inputs: Iterable[str | os.PathLike]) -> list[tuple[Path, Path]]:
    """Every input file with its output name relative to the output folder (no suffix yet).

    Missing files are kept (the batch reports them as failed); a glob that matches nothing or
    an empty folder is an error, as is an input named twice.
    """
    found: list[tuple[Path, Path]] = []
    for item in inputs:
        text = os.fspath(item)
        path = Path(text)
        if path.is_dir():
            files = _audio_files(path)
            if not files:
                raise LipmotionError(f"{path}: the folder holds no audio files "
                                     f"({', '.join(AUDIO_SUFFIXES[:4])}, ...)")
            found += [(f, f.relative_to(path).with_suffix("")) for f in files]
        elif path.is_file() and path.suffix.lower() in LIST_SUFFIXES:
            found += expand_inputs(_read_list(path))
        elif not path.exists() and _is_glob(text):
            matches = sorted(Path(m) for m in glob.glob(text, recursive=True) if Path(m).is_file())
            if not matches:
                raise LipmotionError(f"{text}: no file matches the pattern")
            found += [(m, Path(m.stem)) for m in matches]
        else:
            found.append((path, Path(path.stem)))
    seen: dict[Path, Path] = {}
    unique = []
    for source, name in found:
        key = source.resolve()
        if key in seen:
            continue
        seen[key] = name
        unique.append((source, name))
    return unique


def batch_writer(format: str, **options):
    """The exporter of a batch ``format`` (None for video), or a one-line error that names every
    format batch takes, video included."""
    key = str(format).strip().lower()
    if key == VIDEO_FORMAT:
        return None
    if key not in format_names():
        raise UsageError(f"unknown output format {format!r}; known formats: "
                         f"{', '.join(format_names() + (VIDEO_FORMAT,))}")
    return get_writer(key, **options)


def output_suffix(format: str) -> str:
    """The suffix of a format's outputs: its most specific one (``.rhubarb.tsv``); ``.mp4``
    for video."""
    if format == VIDEO_FORMAT:
        return ".mp4"

    return get_writer(format).suffixes[0]


def plan(inputs: Iterable[str | os.PathLike], output_dir: str | os.PathLike,
         format: str) -> list[Task]:
    """The tasks of a batch: one per input file, its output under ``output_dir``.

    Raises :class:`LipmotionError` when two inputs would write the same output.
    """
    suffix = output_suffix(format)
    out_dir = Path(output_dir)
    tasks, owner = [], {}
    for source, name in expand_inputs(inputs):
        output = out_dir / name.parent / (name.name + suffix)
        if output in owner:
            raise LipmotionError(
                f"{owner[output]} and {source} would both write {output}; rename one, or pass "
                "their folder as the input to keep the folder structure")
        owner[output] = source
        tasks.append(Task(str(source), str(output)))
    if not tasks:
        raise LipmotionError("no inputs: give audio files, folders, glob patterns or list files")
    return tasks


def up_to_date(task: Task) -> bool:
    """The output exists and is newer than its input."""
    try:
        return os.stat(task.output).st_mtime >= os.stat(task.input).st_mtime
    except OSError:
        return False


# ---------------------------------------------------------------------------------------------
# One task (runs in a worker process: a local pool's or a Dask worker's)

_CACHE: dict = {}


def _cached(key, make):
    if key not in _CACHE:
        _CACHE[key] = make()
    return _CACHE[key]


def run_task(task: Task, format: str, options: dict) -> TaskResult:
    """Analyse one input and write its output; any failure is returned, never raised."""
    t0 = time.perf_counter()
    try:
        _limit_threads()
        duration, how = _run(task, format, dict(options))
        return TaskResult(task.input, task.output, "ok", time.perf_counter() - t0,
                          audio_seconds=duration, transcript=how)
    except LipmotionError as exc:
        error = str(exc)
    except MemoryError:
        error = "out of memory"
    except Exception as exc:  # a bug must not stop the batch either; it is reported
        error = f"{type(exc).__name__}: {exc}"
    return TaskResult(task.input, task.output, "failed", time.perf_counter() - t0, error)


def _run_group(tasks: list[Task], format: str, options: dict) -> list[TaskResult]:
    """:func:`run_task` for each of ``tasks`` in turn (one local pool task for several inputs)."""
    return [run_task(task, format, options) for task in tasks]


def run_tasks(tasks: list[Task], format: str, options: dict) -> list[TaskResult]:
    """:func:`run_task` for each of ``tasks`` in turn (one Dask task for several inputs), in a
    worker whose nanny's malloc setting is undone first (:func:`_restore_malloc`)."""
    if "malloc" not in _CACHE:
        _CACHE["malloc"] = _restore_malloc()
    return _run_group(tasks, format, options)


#: Dask tasks hold several inputs each, so the scheduler's per-task cost (milliseconds) is
#: paid per group; groups are small enough to give every worker thread this many.
DASK_GROUPS_PER_THREAD = 8
DASK_MAX_GROUP = 32


def _groups(items: list, threads: int) -> list[list]:
    """``items`` in consecutive groups, about DASK_GROUPS_PER_THREAD per worker thread."""
    size = int(min(max(len(items) // max(DASK_GROUPS_PER_THREAD * threads, 1), 1), DASK_MAX_GROUP))
    return [items[k: k + size] for k in range(0, len(items), size)]


#: glibc's mallopt parameters, and the thresholds its dynamic rule reaches on 64-bit Linux.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_DYNAMIC_MMAP_MAX, _DYNAMIC_TRIM_MAX = 32 * 2**20, 64 * 2**20


def _restore_malloc() -> bool:
    """Undo the malloc setting a Dask nanny starts its workers with (in Dask workers only).

    The nanny sets ``MALLOC_TRIM_THRESHOLD_=65536``, which also turns glibc's dynamic mmap
    threshold off: every numpy temporary over 128 kB is then a fresh mmap, and a batch task
    ran 1.7 times as long (27 against 16 ms a file). The thresholds go back to where glibc's
    own rule takes them. True when they were changed.
    """
    if not os.environ.get("MALLOC_TRIM_THRESHOLD_") or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc
        return False
    return bool(libc.mallopt(_M_MMAP_THRESHOLD, _DYNAMIC_MMAP_MAX)
                and libc.mallopt(_M_TRIM_THRESHOLD, _DYNAMIC_TRIM_MAX))


def _limit_threads() -> None:
    """One BLAS thread per worker process: the pool already uses every core."""
    if "threads" not in _CACHE:
        from threadpoolctl import threadpool_limits

        _CACHE["threads"] = threadpool_limits(1)
        frame_threads.THREADS = 1


#: The transcripts batch looks for beside each input (``transcripts=True``), in this order:
#: text, then subtitles (their spoken text, :func:`lipmotion.transcript.subtitle_text`).
TRANSCRIPT_SUFFIXES: tuple[str, ...] = (".txt", ".lab") + SUBTITLE_SUFFIXES


def transcript_beside(path: str | os.PathLike) -> Path | None:
    """``<utt>.txt``, ``.lab``, ``.srt`` or ``.vtt`` beside the recording ``<utt>.<ext>``, or None."""
    p = Path(path)
    for suffix in TRANSCRIPT_SUFFIXES:
        candidate = p.with_suffix(suffix)
        if candidate.is_file():
            return candidate
    return None


def _run(task: Task, format: str, options: dict) -> tuple[float, str]:
    """Do one task; returns the audio's seconds and how its transcript was used ("" for none)."""

    require_file(task.input, "audio file")
    language = options.pop("language", "en-us")
    wanted = bool(options.pop("transcripts", False))
    transcript = transcript_beside(task.input) if wanted else None
    Path(task.output).parent.mkdir(parents=True, exist_ok=True)
    mesh, landmarks, rig = (options.pop(k, None) for k in ("mesh", "landmarks", "rig"))
    profile, mode, model = options.pop("profile", None), options.pop("mode", "offline"), \
        options.pop("model", None)
    seed, still = options.pop("seed", 0), options.pop("still", False)
    if format == VIDEO_FORMAT:
        info = animate(task.input, task.output, mesh=mesh, landmarks=landmarks, rig=rig,
                       profile=profile, mode=mode, model=model, quiet=True, seed=seed,
                       still=still, transcript=transcript, language=language, **options)
        return float(info.audio_duration or info.duration), _how(wanted, transcript, info.alignment)

    writer = get_writer(format)
    known = writer.option_names()
    unknown = sorted(k for k, v in options.items() if v is not None and k not in known)
    if unknown:
        raise LipmotionError(f"format {format} has no option {', '.join(unknown)}")
    face = _cached(("face", mesh, landmarks, rig), lambda: load_face(mesh, landmarks, rig))
    model = _cached(("model", model, mode), lambda: as_model(model, mode))
    profile = _cached(("profile", profile), lambda: as_profile(profile))
    result = lipsync(task.input, profile=profile, mode=mode, model=model, face=face,
                     transcript=transcript, language=language,
                     life=writer.carries_life and not still, seed=seed)
    writer.with_options(**options).write(result, task.output)
    return float(result.duration), _how(wanted, transcript, result.alignment)


def _how(wanted: bool, transcript, alignment) -> str:
    """The batch report's ``transcript`` entry of one input ("" without ``transcripts``)."""
    if not wanted:
        return ""
    if transcript is None:
        return "no <utt>.txt, .lab, .srt or .vtt beside it: the audio alone"
    return f"{transcript}: {alignment.describe()}" if alignment is not None else f"{transcript}"


# ---------------------------------------------------------------------------------------------
# The batch

def default_jobs() -> int:
    """Every core this process may use."""
    return frame_threads.available_cores()


def batch(inputs: Iterable[str | os.PathLike] | str | os.PathLike,
          output_dir: str | os.PathLike, format: str = "track-csv", *, jobs: int | None = None,
          force: bool = False, scheduler: str | None = None, progress: bool = False,
          mesh=None, landmarks=None, rig=None, profile=None, mode: str = "offline",
          model=None, transcripts: bool = False, language: str = "en-us", seed: int = 0,
          still: bool = False, **format_options) -> BatchReport:
    """Analyse many recordings; one output per input under ``output_dir`` (see the module doc).

    Parameters
    ----------
    inputs : path, pattern or list of them
        Files, folders, glob patterns, list files.
    output_dir : path
        Created if missing; ``batch-report.json`` is written there.
    format : str
        An exporter name (:func:`lipmotion.export.format_names`, e.g. ``rhubarb-tsv``) or
        ``"video"`` (an MP4 per input, as ``lipmotion animate``).
    jobs : int, optional
        Worker processes (default: every core); ignored with ``scheduler``.
    force : bool
        Redo outputs that are newer than their inputs (skipped otherwise).
    scheduler : str, optional
        A Dask scheduler address (``tcp://HOST:8786``): run on that cluster.
    progress : bool
        A progress bar with ETA on stderr.
    mesh, landmarks, rig, profile, mode, model
        As for ``lipmotion analyze`` / ``animate``.
    transcripts : bool
        Use the transcript beside each input (:func:`transcript_beside`: ``<utt>.txt``, then
        ``.lab``, ``.srt``, ``.vtt``) in the transcript-aided mode; an input without one is analysed from
        the audio alone (its report entry says so).
    language : str
        The transcripts' espeak-ng language (checked before any work).
    seed, still
        The blinks and head motion of the formats that carry them (ARKit, glTF, video), as for
        ``lipmotion analyze``: the same seed, the same motion; ``still``: none.
    **format_options
        The format's options (``fps``, ``extended_shapes``, ...; for video ``fps``, ``size``);
        None values are ignored.

    Returns
    -------
    BatchReport
        ``report.ok`` is True when every input succeeded or was up to date.
    """
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    format = str(format).strip().lower()
    given = sorted(k for k, v in format_options.items() if v is not None)
    if format == VIDEO_FORMAT:
        if set(given) - {"fps", "size"}:
            raise LipmotionError(f"video has no option {', '.join(set(given) - {'fps', 'size'})}; "
                                 "its options: fps, size")
    else:
        batch_writer(format, **{k: format_options[k] for k in given})  # fails before any work
    if transcripts:

        language = check_language(language)
    if jobs is not None and (int(jobs) != jobs or jobs < 1):
        raise LipmotionError(f"jobs {jobs}: use a whole number of processes >= 1", parameter="jobs")
    out_dir = Path(output_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise LipmotionError(f"{out_dir}: is a file; the output must be a folder")
    tasks = plan(inputs, out_dir, format)
    out_dir.mkdir(parents=True, exist_ok=True)
    options = {k: v for k, v in dict(format_options, mesh=mesh, landmarks=landmarks, rig=rig,
                                     profile=profile, mode=mode, model=model,
                                     transcripts=transcripts or None,
                                     language=language if transcripts else None,
                                     seed=int(seed), still=bool(still)).items()
               if v is not None}
    options = {k: (os.fspath(v) if isinstance(v, os.PathLike) else v) for k, v in options.items()}
    t0 = time.perf_counter()
    results: dict[int, TaskResult] = {}
    todo = []
    for i, task in enumerate(tasks):
        if not force and up_to_date(task):
            results[i] = TaskResult(task.input, task.output, "skipped")
        else:
            todo.append(i)
    n_jobs = 1 if scheduler else int(jobs or default_jobs())
    report = BatchReport(format, str(out_dir), scheduler=scheduler or "local", jobs=n_jobs)
    run = _run_dask(scheduler) if scheduler else _run_local(n_jobs)
    with _progress(len(tasks), len(tasks) - len(todo), progress) as bar:
        for i, result in run([(i, tasks[i]) for i in todo], format, options):
            results[i] = result
            bar(result)
    _remove_stale_temporaries(tasks)
    report.results = [results[i] for i in range(len(tasks))]
    report.seconds = time.perf_counter() - t0
    with atomic_output(out_dir / REPORT_NAME) as tmp:
        tmp.write_text(json.dumps(report.to_dict(), indent=1) + "\n", encoding="utf-8")
    return report


#: Local pool tasks hold up to this many short inputs each, of up to LOCAL_GROUP_BYTES in all: a
#: task's round trip to a worker costs the parent CPU that the workers need (a 3-5 s file takes
#: about 15 ms), while a long input, or a video, is a task of its own so the workers finish
#: together.
LOCAL_MAX_GROUP = 8
LOCAL_GROUP_BYTES = 2**20


def _input_bytes(task: Task) -> int:
    try:
        return os.path.getsize(task.input)
    except OSError:  # reported by its task
        return 0


def _local_groups(items: list, jobs: int, format: str = "track-csv") -> list[list]:
    """``(index, Task)`` items in consecutive groups (LOCAL_MAX_GROUP, LOCAL_GROUP_BYTES), with
    at least 4 groups per worker; one item per group for video."""
    most = 1 if format == VIDEO_FORMAT else int(min(max(len(items) // (4 * jobs), 1),
                                                    LOCAL_MAX_GROUP))
    groups: list[list] = []
    size = 0
    for item in items:
        n = _input_bytes(item[1])
        if not groups or len(groups[-1]) >= most or size + n > LOCAL_GROUP_BYTES:
            groups.append([])
            size = 0
        groups[-1].append(item)
        size += n
    return groups


def _run_local(n_jobs: int):
    def run(items, format, options) -> Iterator[tuple[int, TaskResult]]:
        if not items:
            return
        if n_jobs == 1 or len(items) == 1:
            for i, task in items:
                yield i, run_task(task, format, options)
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # fork where there is one: the workers inherit the imported modules (spawn elsewhere)
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        groups = _local_groups(items, n_jobs, format)
        with ProcessPoolExecutor(max_workers=min(n_jobs, len(items)), mp_context=context) as pool:
            futures = {pool.submit(_run_group, [task for _, task in group], format, options): group
                       for group in groups}
            try:
                for future in as_completed(futures):
                    group = futures[future]
                    yield from ((i, result) for (i, _), result
                                in zip(group, future.result(), strict=True))
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
    return run


def _run_dask(address: str):
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise LipmotionError(
            f"scheduler {address}: Dask is not installed; pip install \"lipmotion[dask]\" "
            "(on this machine and on the workers)", parameter="scheduler") from None

    def run(items, format, options) -> Iterator[tuple[int, TaskResult]]:
        if not items:
            return
        try:
            client = Client(address, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise LipmotionError(f"scheduler {address}: cannot reach the Dask scheduler "
                                 f"({exc}); start it with `dask scheduler`",
                                 parameter="scheduler") from None
        batch_id = uuid.uuid4().hex  # task keys unique to this batch on a shared scheduler
        with client:
            threads = max(sum(client.nthreads().values()), 1)
            groups = _groups(list(items), threads)
            futures = {client.submit(run_tasks, [task for _, task in group], format, options,
                                     pure=False, key=f"lipmotion-batch-{batch_id}-{k}"): group
                       for k, group in enumerate(groups)}
            for future in as_completed(futures):
                group = futures[future]
                try:
                    results = future.result()
                except Exception as exc:  # e.g. KilledWorker: the group killed every worker
                    results = [TaskResult(task.input, task.output, "failed", 0.0,
                                          f"{type(exc).__name__}: {exc}") for _, task in group]
                yield from ((i, result) for (i, _), result in zip(group, results, strict=True))
    return run


@contextlib.contextmanager
def _progress(total: int, done: int, enabled: bool):
    """A callback per finished task; with ``enabled``, a tqdm bar (rate, ETA, failures)."""
    if not enabled:
        yield lambda result: None
        return
    from tqdm import tqdm

    failed = 0
    with tqdm(total=total, initial=done, unit="file", dynamic_ncols=True) as bar:
        def update(result: TaskResult) -> None:
            nonlocal failed
            failed += result.status == "failed"
            if failed:
                bar.set_postfix(failed=failed, refresh=False)
            bar.update(1)
        yield update


def _remove_stale_temporaries(tasks: list[Task]) -> None:
    """Temporary files a killed worker left beside its output (``.NAME.*``, atomic_output's);
    each output folder is listed once."""
    names: dict[Path, set[str]] = {}
    for task in tasks:
        out = Path(task.output)
        names.setdefault(out.parent, set()).add(out.name)
    for folder, outputs in names.items():
        try:
            entries = [e.name for e in os.scandir(folder) if e.name.startswith(".")]
        except OSError:
            continue
        for entry in entries:
            # ".NAME.*": some dot after the first ends an output's NAME
            if any(entry[1:k] in outputs for k in range(2, len(entry)) if entry[k] == "."):
                with contextlib.suppress(OSError):
                    (folder / entry).unlink()
