"""Benchmark helper, never used by octopod itself: ``python benchmarks/without_feasibility.py
run ...`` is ``octopod run ...`` with the feasibility columns (issue 15, owned and sped up
separately) replaced by zeros, so that the other stages' costs can be measured on their own
(issue 12). The results' feasibility columns and verdict are then meaningless; everything else
is as in a normal run."""

import sys

import numpy as np

from octopod import feasibility


def _zeros(robot, feet, joint, contact, normals, x, mu, mode, R1):
    n = len(x)
    out = {k: np.zeros(n) for k in feasibility.feasibility_column_names(mode)}
    for s in {"dynamic": ("",), "static": ("_static",), "both": ("", "_static")}[mode]:
        out[f"_normal_force{s}"] = np.where(contact, 1.0, np.nan)
    return out


feasibility.feasibility_columns = _zeros

if __name__ == "__main__":
    from octopod.cli import main
    sys.exit(main())
