# SPDX-License-Identifier: BSD-3-Clause
"""The arm draws on a sheet in front of the robot: a square and the letters "MO", the pen lifted
between strokes; and a 100 mm line at 50 mm/s with and without the dead-time preview.  Prints the
tracking table of docs/guide/paths.md and writes the figure of the commanded path beside the
tool's.

    .venv/bin/python examples/draw_on_paper.py [--out results/draw]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import mobarm
from mobarm.paths import path_tracking

SHEET_Z = 0.03  # the sheet's height in the arm frame [m]
LIFT = 0.012  # the pen's lift between strokes [m]


def robot(**overrides):
    """The paper robot with a 0.3 m drive (the arm starts after about 3 s), no pushes."""
    s = mobarm.load_scenario("paper")
    s.update({"waypoints": [[0.0, 0.0], [0.3, 0.0]], "pushes": [], "arm_targets": []})
    s.update(overrides)
    return s


def stroke(points, z=SHEET_Z):
    """Pen up to above the first point, down, along the points, up again."""
    x0, y0 = points[0][:2]
    rows = [["move", x0, y0, z + LIFT], ["line", x0, y0, z]]
    for p in points[1:]:
        rows.append(["arc", p[0], p[1], z, p[2], p[3], z] if len(p) == 4 else ["line", p[0], p[1], z])
    rows.append(["line", *rows[-1][-3:-1], z + LIFT])
    return rows


def drawing():
    """A 40 mm square, an M and an O (two half circles) on the sheet, left to right."""
    x0 = 0.10  # the sheet's near edge of the letters [m]
    square = [(x0, 0.075), (x0 + 0.04, 0.075), (x0 + 0.04, 0.035), (x0, 0.035), (x0, 0.075)]
    m = [(x0, 0.025), (x0 + 0.04, 0.025), (x0 + 0.02, 0.01), (x0 + 0.04, -0.005), (x0, -0.005)]
    r, cy = 0.018, -0.035
    o = [(x0 + 0.02 - r, cy), (x0 + 0.02, cy - r, x0 + 0.02 + r, cy), (x0 + 0.02, cy + r, x0 + 0.02 - r, cy)]
    path = stroke(square) + stroke(m) + stroke(o) + [["dwell", 0.2]]
    return robot(arm_path=path, duration_s=40.0)


def line_run(preview: bool):
    s = robot(arm_targets=[[0.100, 0.050, 0.100]], arm_path=[["line", 0.100, -0.050, 0.100]], duration_s=8.0)
    s["path.preview"] = preview
    return s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/draw")
    out = Path(parser.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for label, scenario in (("100 mm line at 50 mm/s, no preview", line_run(False)),
                            ("100 mm line at 50 mm/s, preview", line_run(True)),
                            ("square and \"MO\", preview: the strokes (pen down)", drawing())):
        tracking = path_tracking(mobarm.run(scenario))
        rows.append((label, tracking))
    drawn = rows[2][1]
    pen_down = drawn.reference[:, 2] < SHEET_Z + 1e-6
    print("| run | path time [s] | lead [ms] | peak deviation from the path [mm] | peak distance from the reference point [mm] |")
    print("|---|---|---|---|---|")
    for label, t, keep in ((*rows[0], slice(None)), (*rows[1], slice(None)), (*rows[2], pen_down),
                           ("square and \"MO\", preview: the pen's moves between strokes", drawn, ~pen_down)):
        print(f"| {label} | {t.duration_s:.3f} | {t.lead_s * 1e3:.1f} | {t.deviation[keep].max() * 1e3:.4f} | "
              f"{t.behind[keep].max() * 1e3:.4f} |")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = drawn
    fig, ax = plt.subplots(figsize=(7, 4.5))
    commanded = np.where(pen_down[:, None], t.reference, np.nan)
    moves = np.where(pen_down[:, None], np.nan, t.reference)
    tool = np.where((t.tool[:, 2] < SHEET_Z + 5e-4)[:, None], t.tool, np.nan)
    ax.plot(commanded[:, 1] * 1e3, commanded[:, 0] * 1e3, color="0.75", lw=4, label="commanded, pen down")
    ax.plot(tool[:, 1] * 1e3, tool[:, 0] * 1e3, color="C0", lw=1, label="tool on the sheet")
    ax.plot(moves[:, 1] * 1e3, moves[:, 0] * 1e3, color="C1", lw=0.6, ls=":", label="pen up (moves)")
    ax.invert_xaxis()  # Y_a points left: seen from above and behind the robot
    ax.set_xlabel("y_a [mm]")
    ax.set_ylabel("x_a [mm]")
    ax.set_aspect("equal")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=3, fontsize=8)
    ax.set_title(f"drawing on the sheet (z = {SHEET_Z * 1e3:.0f} mm): peak deviation "
                 f"{t.deviation[pen_down].max() * 1e3:.3f} mm while the pen is down")
    fig.savefig(out / "drawing.png", dpi=120, bbox_inches="tight")
    print(f"\nwrote {out / 'drawing.png'}")


if __name__ == "__main__":
    main()
