"""Outputs are safe: an input is never overwritten, devices/FIFOs/links are written through,
a signal leaves nothing half-written, and a failed write is one line in every command."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from lipmotion.audio import sample_path

from .test_cli import assert_one_line_error, assert_usage_error


def run(*args, cwd=None, timeout=600):
    return subprocess.run([sys.executable, "-m", "lipmotion", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)


@pytest.fixture(scope="module")
def wav(tmp_path_factory):
    """1.5 s of the bundled sample."""
    x, rate = sf.read(sample_path())
    path = tmp_path_factory.mktemp("speech") / "speech.wav"
    sf.write(path, x[: int(1.5 * rate)], rate)
    return path


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


# ---------------------------------------------------------------- output == input


@pytest.mark.parametrize("command,extra", [
    ("analyze", ["-f", "track-csv"]), ("features", []), ("export", []), ("animate", []),
    ("plot", []),
])
def test_output_equal_to_input_is_refused(tmp_path, wav, command, extra):
    inp = _copy(wav, tmp_path / "x.wav")
    before = inp.read_bytes()
    proc = run(command, inp, *extra, "-o", inp)
    assert_one_line_error(proc, "is also the input")
    assert inp.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.wav"]


def test_output_linked_to_an_input_is_refused(tmp_path, wav):
    """A symlink (or another name) for an input, the --mesh or the --vowel file, is refused too."""
    inp = _copy(wav, tmp_path / "x.wav")
    before = inp.read_bytes()
    (tmp_path / "link.csv").symlink_to(inp)
    assert_one_line_error(run("analyze", inp, "-o", tmp_path / "link.csv"), "is also the input")
    assert_one_line_error(run("calibrate", "--vowel", f"a={inp}", "-o", tmp_path / "link.csv"),
                          "is also the input")
    assert inp.read_bytes() == before and (tmp_path / "link.csv").is_symlink()
    mesh = tmp_path / "head.obj"
    assert run("head", "-o", mesh, "--resolution", "800").returncode == 0
    mesh_bytes = mesh.read_bytes()
    assert_one_line_error(run("pose", "--mesh", mesh, "-o", mesh), "is also the input")
    assert_one_line_error(run("rig", mesh, "-o", mesh.with_suffix(".landmarks.json").resolve(),
                              "--landmarks", mesh.with_suffix(".landmarks.json")), "is also the input")
    assert mesh.read_bytes() == mesh_bytes


# ---------------------------------------------------------------- devices, FIFOs, stdout, links


def test_dash_and_dev_stdout_stream_the_output(tmp_path, wav):
    for name in ("-", "/dev/stdout"):
        proc = run("analyze", wav, "-f", "track-csv", "-o", name, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.startswith("time,orbicularis_oris,"), proc.stdout[:200]
        assert "wrote" in proc.stderr  # the message keeps out of the data's way
        assert not list(tmp_path.iterdir())
    proc = run("features", wav, "-o", "-", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout.startswith("time,energy,energy_db,")


def test_a_character_device_is_written_through_not_replaced(tmp_path, wav):
    """A private /dev/null (the same device): it stays a device after -o."""
    node = tmp_path / "null"
    try:
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except (PermissionError, AttributeError, OSError):
        pytest.skip("cannot make a device node here (not root)")
    for args in (("analyze", wav, "-f", "track-csv"), ("features", wav), ("export", wav)):
        proc = run(*args, "-o", node)
        assert proc.returncode == 0, proc.stderr
        assert stat.S_ISCHR(os.stat(node).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]


def test_dev_null_stays_a_device(wav):
    proc = run("analyze", wav, "-f", "track-csv", "-o", os.devnull)
    assert proc.returncode == 0, proc.stderr
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)


def test_a_fifo_is_written_through(tmp_path, wav):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    proc = run("analyze", wav, "-f", "track-json", "-o", fifo)
    if proc.returncode != 0 or not stat.S_ISFIFO(os.stat(fifo).st_mode):
        with open(fifo, "wb"):  # release a reader still waiting
            pass
    reader.join(30)
    assert proc.returncode == 0, proc.stderr
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert got and got[0].lstrip().startswith(b"{")


def test_a_symlink_writes_its_target(tmp_path, wav):
    target = tmp_path / "real" / "track.csv"
    target.parent.mkdir()
    target.write_text("old\n")
    link = tmp_path / "track.csv"
    link.symlink_to(target)
    proc = run("analyze", wav, "-o", link)
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text().startswith("time,")
    dangling = tmp_path / "new.csv"
    dangling.symlink_to(tmp_path / "real" / "made.csv")
    assert run("features", wav, "-o", dangling).returncode == 0
    assert dangling.is_symlink() and (tmp_path / "real" / "made.csv").read_text().startswith("time,")
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == ["made.csv", "track.csv"]


# ---------------------------------------------------------------- signals


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_during_animate_leaves_nothing_half_written(tmp_path, wav, signum):
    """The hidden .mp4 beside the output is removed; the previous output stays as it was."""
    out = tmp_path / "out.mp4"
    out.write_bytes(b"previous")
    # the signal's default disposition in the child: a test run under nohup or in the background
    # of a non-interactive shell inherits SIGHUP or SIGINT ignored, which lipmotion keeps
    proc = subprocess.Popen([sys.executable, "-m", "lipmotion", "animate", str(wav), "-o", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signum, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        hidden = [p for p in tmp_path.iterdir() if p.name.startswith(".out.mp4")]
        if hidden and hidden[0].stat().st_size > 0:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "animate finished before it could be signalled"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]
    assert out.read_bytes() == b"previous"


# ---------------------------------------------------------------- failed writes, usage errors


def _full(tmp_path: Path, name: str) -> Path:
    """``name`` in tmp_path, a symlink to /dev/full: every write fails with ENOSPC."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    link = tmp_path / name
    link.symlink_to("/dev/full")
    return link


@pytest.mark.parametrize("command,args,name", [
    ("analyze", ["{wav}"], "t.csv"), ("analyze", ["{wav}", "-f", "rhubarb-tsv"], "t.tsv"),
    ("features", ["{wav}"], "f.npz"), ("export", ["{wav}"], "a.glb"),
    ("animate", ["{wav}", "--quiet"], "v.mp4"), ("plot", ["{wav}"], "p.png"),
    ("pose", ["--set", "jaw_angle=10"], "p.png"), ("pose", [], "p.obj"), ("rig", [], "r.json"),
    ("head", ["--resolution", "800"], "h.ply"), ("calibrate", ["--vowel", "a={wav}"], "p.json"),
])
def test_disk_full_is_one_line_in_every_command(tmp_path, wav, command, args, name):
    out = _full(tmp_path, name)
    proc = run(command, *[a.format(wav=wav) for a in args], "-o", out)
    assert_one_line_error(proc, name, "No space left on device")
    assert out.is_symlink()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write a read-only folder")
@pytest.mark.parametrize("command,args,name", [
    ("analyze", ["{wav}"], "t.csv"), ("features", ["{wav}"], "f.csv"), ("export", ["{wav}"], "a.glb"),
    ("animate", ["{wav}", "--quiet"], "v.mp4"), ("plot", ["{wav}"], "p.png"), ("pose", [], "p.png"),
    ("rig", [], "r.json"), ("head", [], "h.obj"), ("calibrate", ["--vowel", "a={wav}"], "p.json"),
])
def test_read_only_folder_is_one_line_in_every_command(tmp_path, wav, command, args, name):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        proc = run(command, *[a.format(wav=wav) for a in args], "-o", folder / name)
        assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and name in proc.stderr
        assert not list(folder.iterdir())
    finally:
        folder.chmod(0o755)


def test_unknown_format_is_a_usage_error(tmp_path, wav):
    assert_usage_error(run("analyze", wav, "-f", "nope", "-o", tmp_path / "t.csv"), "unknown output format")
    assert not list(tmp_path.iterdir())


# compiles lipmotion/__main__.py, says "ready", then runs it: the signal lands in lipmotion's code
# (or, rarely, in the starter's own last two lines, before lipmotion's first: that is exit 130)
_STARTER = ("import sys, lipmotion, pathlib; "
            "p = pathlib.Path(lipmotion.__file__).with_name('__main__.py'); "
            "code = compile(p.read_text(), str(p), 'exec'); "
            "sys.argv = ['lipmotion', 'analyze', '--help']\n"
            "try:\n"
            "    sys.stderr.write('ready\\n'); sys.stderr.flush(); "
            "exec(code, {'__name__': '__main__', '__package__': 'lipmotion'})\n"
            "except KeyboardInterrupt as exc:\n"
            "    if exc.__traceback__.tb_next is not None:\n"  # raised in lipmotion's code
            "        raise\n"
            "    sys.exit(130)")


@pytest.mark.parametrize("delay", [0.0, 0.02, 0.1, 0.3])
def test_ctrl_c_at_start_up_is_not_a_traceback(delay):
    """SIGINT while the CLI is still importing: exit 130 (or done), no traceback."""
    proc = subprocess.Popen([sys.executable, "-c", _STARTER], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stderr.readline() == "ready\n"
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    assert proc.returncode in (0, 130), err


def test_a_ctrl_c_during_shutdown_changes_nothing():
    """A Ctrl-C after the command finished (here from an atexit hook) neither kills the process
    (exit -2) nor prints a KeyboardInterrupt traceback: the command's exit code stands."""
    code = ("import atexit, signal, sys, lipmotion.__main__ as entry; "
            "atexit.register(signal.raise_signal, signal.SIGINT); "
            "sys.argv = ['lipmotion', 'head', '--help']; entry.run()")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr


def test_an_error_that_a_ctrl_c_caused_is_the_interrupt(monkeypatch, capsys, tmp_path):
    """A Ctrl-C that breaks a C extension's import surfaces as an ImportError, not as the
    KeyboardInterrupt: the CLI still says "interrupted" and exits 130, with no traceback."""
    import lipmotion.cli
    import lipmotion.cli.head

    def interrupted_import(args):
        try:
            signal.raise_signal(signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:  # what a C extension's init makes of it
            raise ImportError('PyCapsule_Import could not import module "datetime"') from None

    monkeypatch.setattr(lipmotion.cli.head, "run", interrupted_import)
    assert lipmotion.cli.main(["head", "-o", str(tmp_path / "h.obj")]) == 130
    assert capsys.readouterr().err.strip() == "lipmotion head: interrupted"
    with pytest.raises(ImportError):  # the same error with no signal behind it is a bug: shown
        monkeypatch.setattr(lipmotion.cli.head, "run", lambda args: __import__("no_such_module"))
        lipmotion.cli.main(["head", "-o", str(tmp_path / "h.obj")])


def test_no_leftovers_in_the_temporary_folder_after_streaming(tmp_path, wav):
    env = dict(os.environ, TMPDIR=str(tmp_path))
    proc = subprocess.run([sys.executable, "-m", "lipmotion", "analyze", str(wav), "-f", "track-csv",
                           "-o", "-"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0 and not list(tmp_path.iterdir())
    assert np.loadtxt(proc.stdout.splitlines()[1:], delimiter=",").shape[1] == 16


@pytest.fixture
def tiny_disk(tmp_path):
    """A 16 kB tmpfs (needs root and mount): a real full disk, not /dev/full."""
    folder = tmp_path / "tiny"
    folder.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16k", "tmpfs",
                                            str(folder)], capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)


@pytest.mark.parametrize("command,args,name", [
    ("animate", ["{wav}", "--quiet"], "v.mp4"), ("export", ["{wav}"], "a.glb"),
    ("head", ["--resolution", "5000"], "h.obj"),
])
def test_a_full_disk_is_one_line_and_leaves_nothing(tiny_disk, wav, command, args, name):
    """animate's full disk said "Broken pipe" (ffmpeg died); now it says what happened."""
    proc = run(command, *[a.format(wav=wav) for a in args], "-o", tiny_disk / name)
    assert_one_line_error(proc, name, "No space left on device")
    assert not list(tiny_disk.iterdir())
