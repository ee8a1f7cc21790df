# SPDX-License-Identifier: BSD-3-Clause
"""What the Python benchmarks share: the results log (the JSON lines the performance page is made
from) and repeated timing."""
from __future__ import annotations

import json
import os
import statistics
import time

STEPS = 1_200_000
DT = 1e-4
# ctest sets MOBARM_BENCH_JSON to the build tree; run by hand, the results go there too, not to the
# repository's top level.
LOG = os.environ.get("MOBARM_BENCH_JSON",
                     os.path.join(os.path.dirname(__file__), "..", "build", "bench_results.jsonl"))


def log(name: str, values: list[float], unit: str, ratio: float | None = None, ratio_to: str = "") -> None:
    v = sorted(values)
    row = {"bench": "python", "name": name, "unit": unit, "median": statistics.median(v),
           "p99": v[min(len(v) - 1, int(0.99 * len(v)))], "max": v[-1], "min": v[0], "samples": len(v),
           "ratio": -1 if ratio is None else ratio, "ratio_to": ratio_to}
    os.makedirs(os.path.dirname(os.path.abspath(LOG)), exist_ok=True)
    with open(LOG, "a") as f:
        f.write(json.dumps(row) + "\n")
    extra = f"   ratio {ratio:.3f} x {ratio_to}" if ratio is not None else ""
    print(f"{name:58} median {row['median']:12.2f}  max {row['max']:12.2f} {unit}{extra}")


def timed(f, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return out
