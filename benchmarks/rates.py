"""Benchmark: exact joint rates of 8 legs over 40 000 samples (issue 3). Prints JSON."""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import octopod  # noqa: E402
from helpers import SmoothMotion  # noqa: E402


def main(samples=40_000, repeat=5):
    robot = octopod.load_robot()
    motion = SmoothMotion(robot, np.random.default_rng(0), 1, tilt=np.radians(10), foot_amp=0.01)
    t = np.linspace(0, 40, samples)[None]
    p, pd, pdd, f, fd, fdd = motion.at(t)
    q = octopod.inverse_kinematics(robot, p, f)
    best_ik, best_rates = np.inf, np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        octopod.inverse_kinematics(robot, p, f)
        t1 = time.perf_counter()
        octopod.joint_rates(robot, p, pd, pdd, f, fd, fdd, q=q)
        t2 = time.perf_counter()
        best_ik, best_rates = min(best_ik, t1 - t0), min(best_rates, t2 - t1)
    print(json.dumps({
        "benchmark": "joint_rates", "samples": samples, "legs": 8,
        "inverse_kinematics_s": round(best_ik, 4), "joint_rates_s": round(best_rates, 4),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "python": platform.python_version(), "numpy": np.__version__,
    }))


if __name__ == "__main__":
    main()
