"""The fuzz suite at scale: >= 10,000 damaged input files through every reader, and a sample of
them through the CLI with an existing output.

Every reader (audio, OBJ/PLY/STL/OFF/GLB meshes, landmarks, rig, profile, model,
transcript) gets ``--per-reader`` inputs from the strategies of ``benchmarks/fuzzing.py``
(the seed file cut, bit-flipped, spliced, its JSON values replaced by anything, huge
integers and deep nesting included; random bytes). Counted: reads, one-line errors,
tracebacks (any other exception), hangs (a read over 10 s), the slowest read. Then
``--cli`` damaged JSON inputs go through ``lipmotion analyze`` (in process) with an
output file already there: a failed run must leave it byte for byte as it was and no
temporary file beside it.

    python benchmarks/fuzz.py [--per-reader 1000] [--cli 200] [--seed 29]

Exit status 1 when anything broke the property.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
import time
from pathlib import Path

from fuzzing import JSON_READERS, READERS, Context, Failure, check, inputs, make_seeds
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st


def fuzz_reader(kind: str, ctx: Context, n: int, rng_seed: int) -> dict:
    counts = {"inputs": 0, "read": 0, "errors": 0, "failures": [], "slowest": 0.0}

    @seed(rng_seed)
    @settings(max_examples=n, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def run(data):
        blob = data.draw(inputs(kind, ctx.seeds))
        counts["inputs"] += 1
        t0 = time.perf_counter()
        try:
            counts["read"] += check(kind, blob, ctx)
        except Failure as exc:
            counts["failures"].append(str(exc))
        except Exception as exc:  # noqa: BLE001 - check() lets LipmotionError through as Failure
            counts["failures"].append(f"{type(exc).__name__}: {exc}")
        counts["slowest"] = max(counts["slowest"], time.perf_counter() - t0)

    with contextlib.redirect_stderr(io.StringIO()):  # libraries' own chatter
        run()
    counts["errors"] = counts["inputs"] - counts["read"] - len(counts["failures"])
    return counts


def fuzz_cli(ctx: Context, n: int, rng_seed: int) -> dict:
    """Damaged --model/--profile/--rig/--landmarks through analyze, with an output already there."""
    from lipmotion.cli import main

    out = ctx.folder / "cli" / "track.csv"
    out.parent.mkdir(exist_ok=True)
    old = b"previous output\n"
    counts = {"runs": 0, "ok": 0, "refused": 0, "broken": []}
    wav = ctx.folder / "valid.wav"
    wav.write_bytes(ctx.seeds["audio"])
    option = {"model": "--model", "profile": "--profile", "rig": "--rig", "landmarks": "--landmarks"}

    @seed(rng_seed)
    @settings(max_examples=n, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(kind=st.sampled_from(JSON_READERS), data=st.data())
    def run(kind, data):
        blob = data.draw(inputs(kind, ctx.seeds))
        path = ctx.folder / "cli" / f"input{READERS[kind]}"
        path.write_bytes(blob)
        out.write_bytes(old)
        args = ["analyze", str(wav), "-o", str(out), option[kind], str(path)]
        if kind in ("rig", "landmarks"):
            args += ["--mesh", str(ctx.mesh_path)]
            if kind == "rig":
                args += ["--landmarks", str(ctx.landmarks_path)]
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                rc = main(args)
            except BaseException as exc:  # noqa: BLE001 - a traceback is what is counted
                rc = f"raised {type(exc).__name__}: {exc}"
        counts["runs"] += 1
        left = sorted(p.name for p in out.parent.iterdir()) != sorted(["track.csv", path.name])
        if rc == 0:
            counts["ok"] += 1
        elif rc == 1 and out.read_bytes() == old and not left and len(
                err.getvalue().strip().splitlines()) == 1 and "Traceback" not in err.getvalue():
            counts["refused"] += 1
        else:
            counts["broken"].append(f"{kind}: rc {rc}, output kept {out.read_bytes() == old}, "
                                    f"leftovers {left}: {err.getvalue().strip()[:200]}")

    run()
    return counts


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-reader", type=int, default=1000, help="inputs per reader (11 readers)")
    ap.add_argument("--cli", type=int, default=200, help="damaged inputs through the CLI")
    ap.add_argument("--seed", type=int, default=29)
    args = ap.parse_args()
    bad = 0
    total = 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        ctx = Context(Path(tmp), make_seeds(Path(tmp)))
        for kind in READERS:
            c = fuzz_reader(kind, ctx, args.per_reader, args.seed)
            total += c["inputs"]
            bad += len(c["failures"])
            print(f"{kind:11s} {c['inputs']:6d} inputs: {c['read']:5d} read, {c['errors']:5d} one-line "
                  f"errors, {len(c['failures'])} tracebacks/hangs; slowest read {c['slowest']:.2f} s",
                  flush=True)
            for f in sorted(set(c["failures"]))[:5]:
                print(f"    {f}")
        if args.cli:
            c = fuzz_cli(ctx, args.cli, args.seed)
            bad += len(c["broken"])
            print(f"cli analyze {c['runs']:6d} runs: {c['ok']} ran, {c['refused']} refused in one line "
                  f"with the output kept, {len(c['broken'])} broke it", flush=True)
            for f in c["broken"][:5]:
                print(f"    {f}")
    print(json.dumps({"inputs": total, "cli_runs": args.cli, "failures": bad,
                      "seconds": round(time.perf_counter() - t0, 1)}))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
