"""``lipmotion batch`` and ``lipmotion.batch()``: many inputs, one output each, locally or on a
real Dask cluster (a scheduler and two workers started here on 127.0.0.1)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import lipmotion
from lipmotion.audio import sample_path
from lipmotion.errors import LipmotionError

SRC = str(Path(lipmotion.__file__).resolve().parents[1])


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "lipmotion", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture()
def inputs(tmp_path):
    """A folder with two recordings (one in a subfolder) and a file that is not audio."""
    folder = tmp_path / "in"
    (folder / "sub").mkdir(parents=True)
    shutil.copy(sample_path(), folder / "a.wav")
    shutil.copy(sample_path(), folder / "sub" / "b.wav")
    (folder / "broken.wav").write_bytes(b"RIFF this is not a wave file")
    return folder


def test_cli_batch_folder_reports_and_skips_a_bad_file(inputs, tmp_path):
    out = tmp_path / "out"
    proc = cli("batch", inputs, "-o", out, "-f", "rhubarb-tsv", "--jobs", "2")
    assert proc.returncode == 1, proc.stderr  # one input failed
    assert "Traceback" not in proc.stderr
    assert [line for line in proc.stderr.splitlines() if "broken.wav" in line]
    report = json.loads((out / "batch-report.json").read_text())
    status = {Path(r["input"]).name: r["status"] for r in report["results"]}
    assert status == {"a.wav": "ok", "broken.wav": "failed", "b.wav": "ok"}
    assert report["succeeded"] == 2 and report["failed"] == 1 and report["jobs"] == 2
    failed = next(r for r in report["results"] if r["status"] == "failed")
    assert "not a readable audio file" in failed["error"] and failed["seconds"] >= 0
    # the folder structure is kept; the bad file left nothing behind, not even a temporary
    assert (out / "a.rhubarb.tsv").is_file() and (out / "sub" / "b.rhubarb.tsv").is_file()
    assert sorted(p.name for p in out.rglob("*") if p.is_file()) == [
        "a.rhubarb.tsv", "b.rhubarb.tsv", "batch-report.json"]
    # the same output as `lipmotion analyze`
    single = tmp_path / "single.tsv"
    assert cli("analyze", inputs / "a.wav", "-o", single, "-f", "rhubarb-tsv").returncode == 0
    assert (out / "a.rhubarb.tsv").read_text() == single.read_text()


@pytest.mark.parametrize("format, suffix", [("arkit-csv", ".arkit.csv"), ("gltf", ".glb")])
def test_batch_writes_what_analyze_writes_blinks_included(tmp_path, format, suffix):
    """The formats with blinks and head motion get them in a batch too, seeded the same way."""
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(sample_path(), folder / "a.wav")
    for extra in ([], ["--seed", "5"], ["--still"]):
        out, single = tmp_path / f"out{len(extra)}", tmp_path / f"single{len(extra)}{suffix}"
        assert lipmotion.batch(folder, out, format, jobs=1, fps=30, still=extra == ["--still"],
                               seed=int(extra[1]) if len(extra) == 2 else 0).ok
        proc = cli("analyze", folder / "a.wav", "-o", single, "-f", format, *extra)
        assert proc.returncode == 0, proc.stderr
        assert (out / f"a{suffix}").read_bytes() == single.read_bytes(), extra
    # the command line's defaults are analyze's (30 frames/s)
    proc = cli("batch", folder, "-o", tmp_path / "cli", "-f", format, "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "cli" / f"a{suffix}").read_bytes() == (tmp_path / f"single0{suffix}").read_bytes()


def test_batch_resumes_and_force_redoes(inputs, tmp_path):
    (inputs / "broken.wav").unlink()
    out = tmp_path / "out"
    first = lipmotion.batch(inputs, out, "track-csv", jobs=1)
    assert first.ok and first.count("ok") == 2
    written = (out / "a.track.csv").stat().st_mtime_ns
    again = lipmotion.batch(inputs, out, "track-csv", jobs=1)
    assert again.ok and again.count("skipped") == 2
    assert (out / "a.track.csv").stat().st_mtime_ns == written
    # an input changed after its output: redone; --force redoes everything
    future = time.time() + 5
    os.utime(inputs / "a.wav", (future, future))
    changed = lipmotion.batch(inputs, out, "track-csv", jobs=1)
    assert [r.status for r in changed.results] == ["ok", "skipped"]
    forced = lipmotion.batch(inputs, out, "track-csv", jobs=1, force=True, fps=25)
    assert forced.count("ok") == 2
    assert (out / "a.track.csv").read_text().splitlines()[2].startswith("0.040000,")


def test_a_killed_workers_temporaries_are_removed_and_nothing_else(inputs, tmp_path):
    """atomic_output's ``.NAME.*`` beside an output is what a killed worker leaves; the batch
    removes those of its own outputs at the end, in every output folder, and keeps other files."""
    (inputs / "broken.wav").unlink()
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    left = [out / ".a.track.csv.k2j9x.csv", out / "sub" / ".b.track.csv.0q1w.csv"]
    kept = [out / ".a.track.csv", out / ".other.track.csv.k2j9x.csv", out / "notes.txt"]
    for path in left + kept:
        path.write_text("x")
    report = lipmotion.batch(inputs, out, "track-csv", jobs=2)
    assert report.ok and report.count("ok") == 2
    assert not any(p.exists() for p in left)
    assert all(p.exists() for p in kept)


def test_local_groups_cover_every_input_once_in_order(tmp_path):
    """The local pool gets a few short inputs per task (each round trip costs the parent CPU),
    every worker still gets several tasks, and a long input or a video is a task of its own."""
    from lipmotion.jobs import LOCAL_GROUP_BYTES, LOCAL_MAX_GROUP, Task, _local_groups

    short, long = tmp_path / "short.wav", tmp_path / "long.wav"
    short.write_bytes(b"x" * 128_000)  # 4 s at 16 kHz
    long.write_bytes(b"x" * LOCAL_GROUP_BYTES)
    items = [(i, Task(str(short), f"o{i}")) for i in range(1000)]
    groups = _local_groups(items, jobs=2)
    assert [i for g in groups for i, _ in g] == list(range(1000))
    assert max(map(len, groups)) == LOCAL_MAX_GROUP
    assert [len(g) for g in _local_groups(items[:12], jobs=2)] == [1] * 12
    assert len(_local_groups(items[:40], jobs=2)) >= 8
    mixed = items[:3] + [(3, Task(str(long), "o3"))] + items[4:100]
    assert [len(g) for g in _local_groups(mixed, jobs=2)][:3] == [3, 1, 8]
    assert all(len(g) == 1 for g in _local_groups(items[:100], jobs=2, format="video"))


def test_globs_and_list_files(inputs, tmp_path, capsys):
    (inputs / "broken.wav").unlink()
    listing = tmp_path / "lines.txt"
    listing.write_text("# dialogue\nin/a.wav\n\nin/sub/b.wav\n")
    out = tmp_path / "out"
    report = lipmotion.batch([listing], out, "arkit-csv", jobs=1, progress=True)
    assert report.ok and [Path(r.output).name for r in report.results] == ["a.arkit.csv", "b.arkit.csv"]
    assert "2/2" in capsys.readouterr().err  # the progress bar (rate and ETA) on stderr
    report = lipmotion.batch([str(inputs / "**" / "*.wav")], tmp_path / "globbed", "visemes-json", jobs=2)
    assert report.ok and sorted(Path(r.output).name for r in report.results) == [
        "a.visemes.json", "b.visemes.json"]


def test_bad_batches_are_one_line_errors(inputs, tmp_path):
    (inputs / "broken.wav").unlink()
    same = tmp_path / "other"
    same.mkdir()
    shutil.copy(sample_path(), same / "a.wav")
    with pytest.raises(LipmotionError, match="would both write"):
        lipmotion.batch([inputs / "a.wav", same / "a.wav"], tmp_path / "out")
    with pytest.raises(LipmotionError, match="no file matches"):
        lipmotion.batch([str(tmp_path / "*.flac")], tmp_path / "out")
    with pytest.raises(LipmotionError, match="unknown output format 'mp5'.*gltf, video$"):
        lipmotion.batch(inputs, tmp_path / "out", "mp5")
    for extra in ([], ["--fps", "25"]):  # the formats batch takes, video too, with or without fps
        proc = cli("batch", inputs, "-o", tmp_path / "out", "-f", "mp5", *extra)
        assert proc.returncode == 2 and proc.stderr.strip().endswith("gltf, video"), proc.stderr
    with pytest.raises(LipmotionError, match="has no option extended_shapes"):
        lipmotion.batch(inputs, tmp_path / "out", "track-csv", extended_shapes="G")
    with pytest.raises(LipmotionError, match="video has no option"):
        lipmotion.batch(inputs, tmp_path / "out", "video", extended_shapes="G")
    proc = cli("batch", inputs, "-o", tmp_path / "out", "--jobs", "0")
    assert proc.returncode == 1 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "out" / "batch-report.json").exists()


# ---------------------------------------------------------------------------------------------
# Dask: a real scheduler and two real workers on 127.0.0.1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def cluster(tmp_path):
    pytest.importorskip("distributed", reason="Dask is not installed (pip install \"lipmotion[dask]\")")
    dask = shutil.which("dask") or pytest.skip("the `dask` command is not on PATH")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")]),
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    log = open(tmp_path / "dask.log", "w")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=log, stderr=log)]
    try:
        for name in ("w1", "w2"):
            procs.append(subprocess.Popen(
                [dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                 "--name", name, "--local-directory", str(tmp_path / name)],
                env=env, stdout=log, stderr=log))
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address, procs[1:]
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


def _many(folder: Path, n: int) -> Path:
    folder.mkdir()
    for i in range(n):
        shutil.copy(sample_path(), folder / f"line{i:02d}.wav")
    return folder


def _outputs(out: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(out.glob("*.tsv"))}


def test_dask_cluster_gives_the_local_results_and_survives_a_killed_worker(cluster, tmp_path):
    address, workers = cluster
    folder = _many(tmp_path / "in", 8)
    local = lipmotion.batch(folder, tmp_path / "local", "rhubarb-tsv", jobs=1)
    assert local.ok
    on_dask = lipmotion.batch(folder, tmp_path / "dask", "rhubarb-tsv", scheduler=address)
    assert on_dask.ok and on_dask.scheduler == address and on_dask.count("ok") == 8
    assert _outputs(tmp_path / "dask") == _outputs(tmp_path / "local")
    report = json.loads((tmp_path / "dask" / "batch-report.json").read_text())
    assert report["scheduler"] == address and report["succeeded"] == 8

    # kill one worker while the batch runs: its tasks rerun on the other, every output is whole
    out = tmp_path / "killed"
    done: dict = {}
    job = threading.Thread(target=lambda: done.setdefault(
        "report", lipmotion.batch(folder, out, "rhubarb-tsv", scheduler=address, force=True)))
    job.start()
    deadline = time.time() + 300
    while time.time() < deadline and len(list(out.glob("*.tsv"))) < 1:
        time.sleep(0.05)
    assert len(list(out.glob("*.tsv"))) < 8, "the batch finished before a worker could be killed"
    os.kill(workers[0].pid, signal.SIGKILL)
    job.join(timeout=600)
    assert not job.is_alive()
    report = done["report"]
    assert report.ok, [r.error for r in report.results if r.error]
    assert _outputs(out) == _outputs(tmp_path / "local")
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"line{i:02d}.rhubarb.tsv" for i in range(8)] + ["batch-report.json"])


def test_unreachable_scheduler_is_a_one_line_error(tmp_path):
    pytest.importorskip("distributed", reason="Dask is not installed (pip install \"lipmotion[dask]\")")
    proc = cli("batch", sample_path(), "-o", tmp_path / "out",
               "--scheduler", f"tcp://127.0.0.1:{_free_port()}")
    assert proc.returncode == 1, proc.stderr
    assert "cannot reach the Dask scheduler" in proc.stderr and "Traceback" not in proc.stderr


def test_dask_groups_cover_every_input_once_in_order():
    """A Dask task holds several inputs (the scheduler's per-task cost is paid per group)."""
    from lipmotion.jobs import DASK_MAX_GROUP, _groups

    items = list(range(1000))
    groups = _groups(items, threads=2)
    assert [i for g in groups for i in g] == items
    assert max(map(len, groups)) == DASK_MAX_GROUP and len(groups) >= 16
    assert [len(g) for g in _groups(items[:10], threads=2)] == [1] * 10  # a small batch: one each


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_dask_nannys_malloc_setting_is_undone_in_the_worker():
    """A nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536 (glibc's dynamic mmap threshold
    off: the tasks ran 1.7x as long); the batch task sets glibc's thresholds back."""
    code = "from lipmotion.jobs import _restore_malloc; print(_restore_malloc())"
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    for extra, expected in (({}, "False"), ({"MALLOC_TRIM_THRESHOLD_": "65536"}, "True")):
        out = subprocess.run([sys.executable, "-c", code], env={**env, **extra},
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and out.stdout.strip() == expected, out.stderr
