"""Speed and memory of whole ``lipmotion`` processes, as a user runs them (issue 28).

Prints, each the median of --repeats runs of a fresh process (wall clock; peak RSS of that
process from the kernel):

* start-up: ``lipmotion --version`` and ``--help``; ``analyze`` of a 3-s file;
* a 10-minute file (--minutes): ``analyze`` to a track CSV and to Rhubarb TSV, ``features``;
  real-time factor (audio seconds per wall second) and peak memory; and, in the same run on the
  same file, the peers that are installed (``bash benchmarks/peers/setup_venvs.sh``:
  openfacefx's energy mode, pylipsync; with ``--peers``, Rhubarb Lip Sync 1.13 too), whole
  process too;
* peak memory of ``analyze`` (track CSV) and ``animate`` of a long file (--hours, --animate-minutes);
* ``analyze --transcript`` of a --minutes scene of ../shared/speech's lines with their
  transcripts: US English (pocketsphinx, aligned in pieces) and en-gb (the DTW of other
  languages); real-time factor, peak memory and what it said of the alignment;
* ``batch`` of --batch-files files of 3-5 s to track CSV: aggregate real-time factor with
  --jobs (default every core), with one process and on a local Dask cluster of as many
  one-thread workers (``dask scheduler`` + ``dask worker``; skipped without Dask), in --repeats
  interleaved rounds: medians, and the median of the ratios taken within each round.

    python benchmarks/speed.py                       # everything, the issue's sizes
    python benchmarks/speed.py --only startup,analyze --minutes 10 --repeats 3
    python benchmarks/speed.py --only batch --batch-files 1000
    python benchmarks/speed.py --only analyze --rate 48000   # files at a studio take's rate

Targets (issue 28): --version/--help <= 0.3 s, analyze of 3 s <= 1.0 s; analyze of 10 min >= 400x
and >= 3x the fastest peer, 1 h in <= 300 MB; features >= 600x; batch >= 500x aggregate, >= 1.8x
one process, Dask within 20 % of local; animate of 1 h <= 500 MB. Issue 31: transcript mode
>= 50x (English) and >= 20x (DTW) on 10 min. Speech: ../shared/speech (or
the bundled sample) tiled to length, 16-bit WAV at 16 kHz, in a temporary folder.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf

REPO = Path(__file__).resolve().parents[1]
PEERS_DIR = Path(os.environ.get("LIPMOTION_PEERS", Path.home() / ".cache" / "lipmotion-peers"))
RATE = 16000
ENV = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
           PYTHONPATH=os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")]))
# an installed package has its bytecode (pip compiles it, as it did the peers'): a machine that
# sets PYTHONDONTWRITEBYTECODE would otherwise compile lipmotion's sources in every timed run
ENV.pop("PYTHONDONTWRITEBYTECODE", None)


def speech() -> np.ndarray:
    """Real speech at RATE, all of ../shared/speech joined (or the bundled sample)."""
    from lipmotion.audio import sample_path

    sources = sorted((REPO.parent / "shared" / "speech").glob("*/*.wav")) or [sample_path()]
    return np.concatenate([_mono(src) for src in sources])


def _mono(path: Path) -> np.ndarray:
    """A file's samples, mixed to mono, at RATE."""
    from lipmotion.audio import resample

    x, r = sf.read(path, dtype="float64", always_2d=True)
    return resample(x.mean(axis=1), r, RATE) if r != RATE else x.mean(axis=1)


def write_clip(path: Path, seconds: float, source: np.ndarray, offset: int = 0) -> Path:
    """``seconds`` of ``source`` (tiled, from ``offset``) as 16-bit WAV, block by block."""
    total = int(seconds * RATE)
    with sf.SoundFile(path, "w", RATE, 1, "PCM_16") as f:
        written, pos = 0, offset % source.size
        while written < total:
            n = min(source.size - pos, total - written)
            f.write(source[pos : pos + n])
            written, pos = written + n, 0
    return path


def run(cmd: list[str], cwd: Path | None = None, stdout=None) -> tuple[float, float]:
    """(wall seconds, peak RSS MB) of one process; raises if it fails. ``stdout``: a file
    its output goes to (default: none kept)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=ENV, cwd=cwd, stdout=stdout or subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed ({proc.returncode}): {err.strip()[-500:]}")
    return wall, usage.ru_maxrss / 1024


def lipmotion(*args) -> list[str]:
    return [sys.executable, "-m", "lipmotion", *map(str, args)]


def median_run(cmd: list[str], repeats: int) -> tuple[float, float]:
    runs = [run(cmd) for _ in range(repeats)]
    return float(np.median([w for w, _ in runs])), max(m for _, m in runs)


def peers(wav: Path, tmp: Path, repeats: int, names: list[str]) -> dict[str, tuple[float, float]]:
    """Median wall seconds and peak memory of each installed peer on ``wav`` (whole process)."""
    found = {}
    for name in names:
        if name.startswith("rhubarb"):  # rhubarb (its default pocketSphinx recognizer), rhubarb-phonetic
            exe = PEERS_DIR / "rhubarb" / "rhubarb"
            if not exe.exists():
                print(f"  peer {name}: not installed (bash benchmarks/peers/setup_venvs.sh)")
                continue
            recognizer = "phonetic" if name == "rhubarb-phonetic" else "pocketSphinx"
            cmd = [str(exe), "-q", "-f", "tsv", "-r", recognizer, str(wav), "-o", str(tmp / f"{name}.tsv")]
            found[name] = median_run(cmd, repeats)
            continue
        py = PEERS_DIR / name / "bin" / "python"
        if not py.exists():
            print(f"  peer {name}: not installed (bash benchmarks/peers/setup_venvs.sh)")
            continue
        cmd = [str(py), str(REPO / "benchmarks" / "peers" / f"run_{name}.py"), str(tmp / name), str(wav)]
        found[name] = median_run(cmd, repeats)
    return found


def bench_startup(tmp: Path, src: np.ndarray, repeats: int) -> None:
    print(f"start-up (whole process, median of {repeats})")
    for args, target in ((["--version"], 0.3), (["--help"], 0.3)):
        wall, mem = median_run(lipmotion(*args), repeats)
        print(f"  lipmotion {' '.join(args):10s} {wall:6.2f} s  (target <= {target} s)")
    clip = write_clip(tmp / "3s.wav", 3.0, src)
    wall, mem = median_run(lipmotion("analyze", clip, "-o", tmp / "3s.csv"), repeats)
    print(f"  lipmotion analyze 3-s file  {wall:6.2f} s, {mem:.0f} MB  (target <= 1.0 s)")


def bench_analyze(tmp: Path, src: np.ndarray, repeats: int, minutes: float,
                  peer_names: list[str]) -> None:
    clip = write_clip(tmp / "long.wav", minutes * 60, src)
    seconds = minutes * 60
    print(f"{minutes:g}-min file ({RATE} Hz WAV), whole process, median of {repeats}")
    jobs = {"analyze -> track CSV": lipmotion("analyze", clip, "-o", tmp / "t.csv"),
            "analyze -> Rhubarb TSV": lipmotion("analyze", clip, "-o", tmp / "t.tsv", "-f", "rhubarb-tsv"),
            "features -> CSV": lipmotion("features", clip, "-o", tmp / "f.csv")}
    results = {name: median_run(cmd, repeats) for name, cmd in jobs.items()}
    others = peers(clip, tmp, repeats, peer_names)
    fastest = min((w for w, _ in others.values()), default=None)
    for name, (wall, mem) in list(results.items()) + [(f"peer {k}", v) for k, v in others.items()]:
        vs = f", {fastest / wall:.2f}x the fastest peer" if fastest and not name.startswith("peer") else ""
        print(f"  {name:24s} {wall:7.2f} s  {seconds / wall:6.0f}x real time  {mem:6.0f} MB{vs}")
    print("  targets: analyze >= 400x and >= 3x the fastest peer; features >= 600x")


def lines() -> list[tuple[np.ndarray, str]]:
    """../shared/speech's recordings that have a transcript, at RATE, with their words."""
    from accuracy import real_transcripts

    out = []
    for folder in sorted(p.parent for p in (REPO.parent / "shared" / "speech").glob("*/transcripts.tsv")):
        for name, text in real_transcripts(folder).items():
            if (folder / f"{name}.wav").is_file():
                out.append((_mono(folder / f"{name}.wav"), text))
    return out


def bench_transcript(tmp: Path, repeats: int, minutes: float, peer_names: list[str]) -> None:
    """``analyze --transcript`` of a scene: ../shared/speech's lines, 0.3-0.9 s apart, repeated
    to ``minutes``; US English (pocketsphinx, in pieces) from the text and from SubRip subtitles
    (a cue per line, its file's span), and en-gb (DTW); and Rhubarb's dialog mode
    (``--dialogFile``) where ``rhubarb`` is among the peers."""
    got = lines()
    if not got:
        print("transcript: ../shared/speech has no transcripts; skipped")
        return
    rng = np.random.default_rng(0)
    parts, texts, total, cues = [], [], 0.0, []
    while total < minutes * 60:
        for x, text in got:
            gap = np.zeros(int(rng.uniform(0.3, 0.9) * RATE))
            parts += [x, gap]
            texts.append(text)
            cues.append((total, total + x.size / RATE, text))
            total += (x.size + gap.size) / RATE
    clip, words, subtitles = tmp / "scene.wav", tmp / "scene.txt", tmp / "scene.srt"
    sf.write(clip, np.concatenate(parts), RATE, subtype="PCM_16")
    words.write_text("\n".join(texts) + "\n", encoding="utf-8")

    def stamp(s: float) -> str:
        ms = int(round(s * 1000))
        return f"{ms // 3600000:02d}:{ms // 60000 % 60:02d}:{ms // 1000 % 60:02d},{ms % 1000:03d}"

    subtitles.write_text("".join(f"{k + 1}\n{stamp(a)} --> {stamp(b)}\n{text}\n\n"
                                 for k, (a, b, text) in enumerate(cues)), encoding="utf-8")
    print(f"transcript mode, a {total / 60:.1f}-min scene of {len(texts)} lines, whole process, "
          f"median of {repeats}")
    for label, given, extra, target in (("en-us (pocketsphinx)", words, [], 50),
                                        ("en-us, subtitles", subtitles, [], 50),
                                        ("en-gb (DTW)", words, ["--language", "en-gb"], 20)):
        cmd = lipmotion("analyze", clip, "-o", tmp / "t.csv", "--transcript", given, *extra)
        with open(tmp / "out.txt", "w+") as out:
            runs = [run(cmd, stdout=out)] + [run(cmd) for _ in range(repeats - 1)]
            out.seek(0)
            said = next((line.strip() for line in out if line.startswith("transcript:")), "")
        wall, mem = float(np.median([w for w, _ in runs])), max(m for _, m in runs)
        print(f"  {label:22s} {wall:7.2f} s  {total / wall:6.1f}x real time  {mem:6.0f} MB  "
              f"(target >= {target}x)\n    {said}")
    exe = PEERS_DIR / "rhubarb" / "rhubarb"
    if "rhubarb" in peer_names and exe.exists():
        wall, mem = median_run([str(exe), "-q", "-f", "tsv", "--dialogFile", str(words), str(clip),
                                "-o", str(tmp / "rhubarb.tsv")], repeats)
        print(f"  {'peer rhubarb --dialogFile':22s} {wall:7.2f} s  {total / wall:6.1f}x real time  "
              f"{mem:6.0f} MB")


def bench_memory(tmp: Path, src: np.ndarray, hours: float, animate_minutes: float) -> None:
    clip = write_clip(tmp / "hours.wav", hours * 3600, src)
    wall, mem = run(lipmotion("analyze", clip, "-o", tmp / "h.csv"))
    print(f"peak memory: analyze of {hours:g} h -> track CSV {mem:.0f} MB ({wall:.0f} s, "
          f"{hours * 3600 / wall:.0f}x; target <= 300 MB for 1 h)")
    clip.unlink()
    if animate_minutes > 0:
        clip = write_clip(tmp / "anim.wav", animate_minutes * 60, src)
        wall, mem = run(lipmotion("animate", clip, "-o", tmp / "a.mp4", "--quiet"))
        print(f"peak memory: animate of {animate_minutes:g} min {mem:.0f} MB ({wall:.0f} s; "
              "target <= 500 MB for 1 h)")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def dask_cluster(tmp: Path, workers: int):
    """A local Dask cluster of ``workers`` one-thread workers, started with Dask's own commands:
    its address, or None without Dask."""
    dask = shutil.which("dask")
    try:
        import distributed  # noqa: F401
    except ImportError:
        dask = None
    if not dask:
        yield None
        return
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=ENV, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        for i in range(workers):
            procs.append(subprocess.Popen(
                [dask, "worker", address, "--nthreads", "1", "--no-dashboard", "--name", f"w{i}",
                 "--local-directory", str(tmp / f"w{i}")], env=ENV, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(workers, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def bench_batch(tmp: Path, src: np.ndarray, n_files: int, jobs: int, rounds: int = 3) -> None:
    folder = tmp / "lines"
    folder.mkdir()
    rng = np.random.default_rng(0)
    total = 0.0
    for i in range(n_files):
        seconds = float(rng.uniform(3.0, 5.0))
        write_clip(folder / f"line{i:04d}.wav", seconds, src, offset=int(rng.integers(src.size)))
        total += seconds
    print(f"batch of {n_files} files of 3-5 s ({total / 60:.1f} min of speech) -> track CSV, "
          f"whole process; {rounds} interleaved rounds, medians (this machine's speed drifts "
          "between minutes, so each ratio is taken within a round)")
    many = f"--jobs {jobs}"
    with dask_cluster(tmp, jobs) as address:
        kinds = {many: ["--jobs", str(jobs)], "--jobs 1": ["--jobs", "1"]}
        if address:
            kinds[f"Dask, {jobs} workers"] = ["--scheduler", address]
        runs: dict[str, list[float]] = {name: [] for name in kinds}
        for k in range(rounds):
            for i, (name, extra) in enumerate(kinds.items()):
                out = tmp / f"out-{k}-{i}"
                runs[name].append(run(lipmotion("batch", folder, "-o", out, "--quiet", *extra))[0])
                shutil.rmtree(out)
    for name, w in runs.items():
        wall = float(np.median(w))
        print(f"  {name:22s} {wall:7.1f} s  {total / wall:6.0f}x real time in aggregate "
              f"({', '.join(f'{x:.1f}' for x in w)} s)")
    ratios = [one / par for one, par in zip(runs["--jobs 1"], runs[many], strict=True)]
    print(f"  {many} is {np.median(ratios):.2f}x one process, median of the rounds "
          f"({', '.join(f'{r:.2f}' for r in ratios)}; targets: >= 500x aggregate, >= 1.8x one "
          "process)")
    if not address:
        print("  Dask: not installed (pip install \"lipmotion[dask]\")")
        return
    slower = [d / par - 1 for d, par in zip(runs[f"Dask, {jobs} workers"], runs[many],
                                              strict=True)]
    print(f"  Dask is {np.median(slower):+.0%} against {many}, median of the rounds "
          f"({', '.join(f'{x:+.0%}' for x in slower)}; target within 20 %)")


def main() -> int:
    global RATE
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="startup,analyze,memory,batch,transcript",
                    help="comma-separated parts: startup, analyze, memory, batch, transcript")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--minutes", type=float, default=10.0, help="length of the analyze file")
    ap.add_argument("--hours", type=float, default=1.0, help="length of the memory file")
    ap.add_argument("--animate-minutes", type=float, default=60.0,
                    help="length of the animate memory file (0: skip)")
    ap.add_argument("--peers", default="openfacefx,pylipsync",
                    help="peers to time on the analyze file (comma-separated; '' for none): "
                         "openfacefx, pylipsync, rhubarb-phonetic, rhubarb (its pocketSphinx "
                         "recognizer: about 0.6x real time)")
    ap.add_argument("--rate", type=int, default=RATE,
                    help="sample rate of the files written, Hz (default 16000; 48000: a studio take)")
    ap.add_argument("--batch-files", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=len(os.sched_getaffinity(0)))
    args = ap.parse_args()
    RATE = args.rate
    parts = {p.strip() for p in args.only.split(",")}
    print(f"lipmotion speed, {len(os.sched_getaffinity(0))} cores, load average "
          f"{os.getloadavg()[0]:.1f}")
    src = speech()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "startup" in parts:
            bench_startup(tmp, src, args.repeats)
        if "analyze" in parts:
            bench_analyze(tmp, src, args.repeats, args.minutes,
                          [p.strip() for p in args.peers.split(",") if p.strip()])
        if "memory" in parts:
            bench_memory(tmp, src, args.hours, args.animate_minutes)
        if "batch" in parts:
            bench_batch(tmp, src, args.batch_files, args.jobs, max(args.repeats, 1))
        if "transcript" in parts:
            bench_transcript(tmp, args.repeats, args.minutes,
                             [p.strip() for p in args.peers.split(",") if p.strip()])
    return 0


if __name__ == "__main__":
    sys.exit(main())
