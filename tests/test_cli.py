"""The command line as a user runs it: a real subprocess, exit codes, one-line errors."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest
import soundfile as sf

from lipmotion import __version__
from lipmotion.audio import sample_path


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "lipmotion", *map(str, args)],
        capture_output=True, text=True, cwd=cwd, timeout=300,
    )


def assert_one_line_error(proc, *needles, code: int = 1):
    """Exit ``code`` (1: an error, 2: bad usage), one line holding every needle, no traceback."""
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def assert_usage_error(proc, *needles):
    """Bad usage (an unknown name): exit 2, one line, no traceback."""
    assert_one_line_error(proc, *needles, code=2)


def test_version():
    proc = run("--version")
    assert proc.returncode == 0 and __version__ in proc.stdout


def test_help_lists_subcommands():
    proc = run("--help")
    assert proc.returncode == 0
    assert "features" in proc.stdout


def test_help_table_matches_the_commands():
    """cli.COMMANDS (what --help lists without importing the commands) is what they register."""
    from lipmotion import cli

    full = cli.build_parser()
    action = next(a for a in full._actions if a.dest == "command")
    registered = [(c.dest, c.help) for c in action._choices_actions]
    assert registered == [(name, line) for name, _, line in cli.COMMANDS]
    # a command's own help builds only its module's parsers in full
    lazy = cli.build_parser(["--debug", "head", "--help"])
    sub = next(a for a in lazy._actions if a.dest == "command")
    assert [a.dest for a in sub.choices["head"]._actions if a.dest == "resolution"]
    assert not [a for a in sub.choices["pose"]._actions if a.dest == "set"]


@pytest.mark.parametrize("prelude, argvs, unwanted", [
    ("", (["--help"], ["--version"]), ("numpy", "scipy", "soundfile")),
    # the training package (scipy's optimiser, the corpus readers): only `lipmotion train` runs it
    ("import lipmotion; from lipmotion.cli import build_parser; build_parser()",
     (["train", "--help"], ["analyze", "--help"]), ("lipmotion.train",)),
])
def test_help_imports_no_numerics(prelude, argvs, unwanted):
    """--help and --version start fast: they import neither numpy nor scipy (issue 28); no
    command's parser imports the training package."""
    code = (f"import sys; from lipmotion.cli import main\n{prelude}\n"
            f"for argv in {list(argvs)!r}:\n"
            "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
            f"print(sorted(m for m in sys.modules\n"
            f"             if any(m == u or m.startswith(u + '.') for u in {unwanted!r})))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"


def test_no_command_is_usage_error():
    assert run().returncode == 2


def test_bad_option_is_usage_error(tmp_path):
    proc = run("features", sample_path(), "-o", tmp_path / "f.csv", "--order", "twelve")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_features_csv(tmp_path):
    out = tmp_path / "f.csv"
    proc = run("features", sample_path(), "-o", out, "--order", "10", "--frame-rate", "50")
    assert proc.returncode == 0, proc.stderr
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time", "energy", "energy_db"] + [f"lpcc_{i}" for i in range(1, 11)] + ["voicing"]
    table = np.array(rows[1:], dtype=float)
    assert table.shape[1] == 14
    assert 0.0 <= table[:, -1].min() and table[:, -1].max() <= 1.0
    assert np.median(table[table[:, 2] > np.percentile(table[:, 2], 80), -1]) > 0.7  # vowels
    duration = sf.info(sample_path()).duration
    assert abs(table.shape[0] - duration * 50) <= 2
    assert np.all(np.diff(table[:, 0]) > 0) and table[0, 0] == 0.0
    assert np.all(np.isfinite(table))


def test_features_npz(tmp_path):
    out = tmp_path / "f.npz"
    assert run("features", sample_path(), "-o", out).returncode == 0
    data = np.load(out)
    assert data["lpcc"].shape == (data["time"].size, 12)
    assert data["voicing"].shape == data["time"].shape
    assert data["rate"] == 11025


@pytest.mark.parametrize("kind", ["missing", "empty", "not-audio", "short", "nan", "folder"])
def test_features_bad_input(tmp_path, kind):
    path = tmp_path / "in.wav"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "not-audio":
        path.write_text("hello, I am text")
    elif kind == "short":
        sf.write(path, np.full(100, 0.1), 11025)
    elif kind == "nan":
        x = np.full(5000, 0.1)
        x[1000] = np.nan
        sf.write(path, x, 11025, subtype="FLOAT")
    elif kind == "folder":
        path = tmp_path
    out = tmp_path / "f.csv"
    proc = run("features", path, "-o", out)
    assert_one_line_error(proc, str(path))
    assert not out.exists()
    assert not list(tmp_path.glob(".f.csv*")), "a temporary file was left behind"


@pytest.mark.parametrize(
    "args,needle",
    [(["--order", "0"], "LPC order"), (["--frame-rate", "5000"], "frame rate"),
     (["--rate", "3"], "rate"), (["-o", "{tmp}/f.txt"], "use .csv or .npz"),
     (["-o", "{tmp}/nofolder/f.csv"], "does not exist")],
)
def test_features_bad_parameters(tmp_path, args, needle):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if "-o" not in args:
        args += ["-o", str(tmp_path / "f.csv")]
    proc = run("features", sample_path(), *args)
    assert_one_line_error(proc, needle)


def test_debug_shows_traceback(tmp_path):
    proc = run("--debug", "features", tmp_path / "nope.wav", "-o", tmp_path / "f.csv")
    assert proc.returncode != 0 and "Traceback" in proc.stderr


def test_library_errors_speak_of_parameters_and_the_cli_names_its_flags(tmp_path):
    """The library says "jobs 0: ..."; the command line says "--jobs 0: ..." (or adds the flag)."""
    from lipmotion.cli import flag_message
    from lipmotion.errors import LipmotionError

    assert flag_message(LipmotionError("jobs 0: use 1 or more", "jobs"), "--jobs") == "--jobs 0: use 1 or more"
    assert flag_message(LipmotionError("no display; run without the window", "window"),
                        "--no-window") == "no display; run without the window (--no-window)"
    assert flag_message(LipmotionError("plain", None), "--x") == "plain"
    proc = run("batch", sample_path(), "-o", tmp_path / "out", "--jobs", "0")
    assert_one_line_error(proc, "--jobs 0: use a whole number of processes")
    proc = run("live", "--no-window", "--duration", "-1")
    assert_one_line_error(proc, "--duration -1: use a positive number of seconds")
    proc = run("analyze", sample_path(), "-o", tmp_path / "x.unknown")
    assert_one_line_error(proc, "cannot tell the output format", "(-f/--format)")
