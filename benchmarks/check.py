"""Benchmark (audit 8): what checking the robot file's [limits] adds to ``octopod check`` — the
default scenario (100 Hz, 4001 samples) checked with the robot file of the tests' limits example
and with the same file without its [limits] tables, alternated in one process. Prints JSON.

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/check.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from octopod.cli import main

ROOT = Path(__file__).resolve().parent.parent


def main_():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    robot = (ROOT / "tests" / "data" / "robot-limits.toml").read_text(encoding="utf-8")
    times = {"limits": [], "none": []}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "robot-limits.toml").write_text(robot, encoding="utf-8")
        (d / "robot-none.toml").write_text(robot[:robot.index("[limits")], encoding="utf-8")
        for n in times:
            (d / f"{n}.toml").write_text(f'name = "{n}"\n[robot]\nfile = "robot-{n}.toml"\n',
                                         encoding="utf-8")
        for _ in range(args.repeat):
            for n in ("none", "limits"):
                t0 = time.perf_counter()
                with contextlib.redirect_stdout(io.StringIO()), \
                        contextlib.redirect_stderr(io.StringIO()):
                    code = main(["check", str(d / f"{n}.toml")])
                times[n].append(time.perf_counter() - t0)
                if code != 0:
                    sys.exit(f"octopod check {n}.toml exited {code}")
    print(json.dumps({
        "benchmark": "octopod check with and without the robot file's [limits]",
        "scenario": "default, 100 Hz, 4001 samples",
        "wall_s": {k: [round(x, 3) for x in sorted(v)] for k, v in times.items()},
        "ratio_of_best": round(min(times["limits"]) / min(times["none"]), 3),
        "machine": f"{platform.machine()}, Python {platform.python_version()}, "
                   f"numpy {np.__version__}"}, indent=1))


if __name__ == "__main__":
    main_()
