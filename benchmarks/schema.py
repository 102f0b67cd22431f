"""Load time of a validated --model file: pydantic (used) against jsonschema, and no checks.

Each variant runs in a fresh process (imports included, as a user's command
pays them) and reads the shipped offline model; the figure is the median
wall-clock time of the load over ``--repeats`` processes. The jsonschema
variant checks the JSON Schema that pydantic generates from the same schema
(types, ranges, finite numbers; not the shape rules), so it does no more work.

    python benchmarks/schema.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

MODEL = "from importlib import resources; p = resources.files('lipmotion.mapping') / 'data' / 'offline_model.json'"

VARIANTS = {
    "json only (no checks)": MODEL + """
import json, time
from lipmotion.mapping.model import FrameModel
t = time.perf_counter()
FrameModel.from_dict(json.loads(p.read_text()))
print(time.perf_counter() - t)""",
    "pydantic (lipmotion.io.read_json)": MODEL + """
import time
from lipmotion.mapping.model import load_model
t = time.perf_counter()
load_model(str(p))
print(time.perf_counter() - t)""",
    "jsonschema": MODEL + """
import json, sys, time
from lipmotion.mapping.model import FrameModel
schema = json.loads(sys.argv[1])
t = time.perf_counter()
import jsonschema
d = json.loads(p.read_text())
jsonschema.Draft202012Validator(schema).validate(d)
FrameModel.from_dict(d)
print(time.perf_counter() - t)""",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    from lipmotion.mapping.schema import FrameModelSchema

    schema = json.dumps(FrameModelSchema.model_json_schema())
    for name, code in VARIANTS.items():
        # every variant has lipmotion.mapping.model imported before its clock starts
        times = [float(subprocess.run([sys.executable, "-c", code, schema], check=True,
                                      capture_output=True, text=True).stdout.split()[-1])
                 for _ in range(args.repeats)]
        print(f"{name:36s} median {statistics.median(times) * 1000:7.1f} ms "
              f"(min {min(times) * 1000:.1f}, max {max(times) * 1000:.1f}; {args.repeats} processes)")


if __name__ == "__main__":
    main()
