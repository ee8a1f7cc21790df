# SPDX-License-Identifier: BSD-3-Clause
"""The float core on an emulated Cortex-M4F: runs examples/firmware_emulated.cpp under QEMU
(mps2-an386, semihosting, -icount shift=0 so that virtual nanoseconds count instructions) and on
the host (float and double), and prints the tables of docs/guide/firmware.md.

    make test        (builds build/cortex-m4f and build/release, and checks docs/guide/firmware.md with this)
    .venv/bin/python examples/firmware_report.py
"""
from __future__ import annotations

import shutil
import struct
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "build" / "cortex-m4f"
HOST = ROOT / "build" / "release" / "examples"
COLUMNS = ("x_m", "y_m", "heading_rad", "wheel_right_rad_s", "wheel_left_rad_s", "theta1_rad", "theta2_rad",
           "theta3_rad", "tool_x_m", "tool_y_m", "tool_z_m")
CLOCK_HZ = 168e6
STEP_S = 1e-4
# Cycles per instruction on a Cortex-M4F at 168 MHz: most instructions take 1 cycle, loads 2,
# VDIV/VSQRT 14, taken branches 2-4, and flash wait states are mostly hidden by a prefetch
# accelerator (an STM32F4's ART).  The estimate below is 1.25, with a range of 1.0 to 1.6.
CPI, CPI_RANGE = 1.25, (1.0, 1.6)
QEMU_TIMEOUT_S = 900


@dataclass
class Run:
    scalar: str
    trace: np.ndarray
    ticks: np.ndarray
    switch_tick: int
    targets: list[float]
    checksum: int
    values: dict[str, float] = field(default_factory=dict)

    def recomputed_checksum(self) -> int:
        h = 0xCBF29CE484222325
        for row in self.trace.astype("<f4" if self.scalar == "float" else "<f8"):
            for byte in row.tobytes():
                h = ((h ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
        return h


def _decode(word: str) -> float:
    return struct.unpack(">f" if len(word) == 8 else ">d", bytes.fromhex(word))[0]


def parse(text: str) -> Run:
    rows, ticks, targets, values = [], [], [], {}
    scalar, switch, checksum = "", -1, -1
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        key = parts[0]
        if key == "scalar":
            scalar = parts[1]
        elif key == "trace":
            ticks.append(int(parts[1]))
            rows.append([_decode(w) for w in parts[2:]])
        elif key == "switch_tick":
            switch = int(parts[1])
        elif key == "target":
            targets.append(_decode(parts[2]))
        elif key == "checksum":
            checksum = int(parts[1], 16)
        elif key == "insn_per_tick":
            values[key] = _decode(parts[1])
        elif key == "insn":
            values[parts[1]] = _decode(parts[2])
        elif key in ("worst_window_end_tick", "stack_bytes_startup", "stack_bytes_loop", "ram_bytes", "robot_bytes", "heap_calls_in_loop"):
            values[key] = int(parts[1])
    if not rows or switch < 0:
        raise RuntimeError(f"no trace or switch in the output:\n{text[-2000:]}")
    return Run(scalar, np.array(rows), np.array(ticks), switch, targets, checksum, values)


def qemu_command(elf: Path) -> list[str]:
    return ["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none",
            "-serial", "none", "-semihosting-config", "enable=on,target=native",
            "-icount", "shift=0,align=off,sleep=off", "-kernel", str(elf)]


def run_target(name: str = "firmware_emulated") -> Run:
    elf = TARGET / f"{name}.elf"
    if not elf.exists():
        raise FileNotFoundError(f"{elf}: build it first (make firmware)")
    if shutil.which("qemu-system-arm") is None:
        raise FileNotFoundError("qemu-system-arm is not installed (Debian qemu-system-arm; make test installs it)")
    done = subprocess.run(qemu_command(elf), capture_output=True, text=True, timeout=QEMU_TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError(f"{elf.name} under QEMU exited with {done.returncode}: {done.stderr[-2000:]}")
    return parse(done.stdout)


def run_host(name: str = "firmware_trace") -> Run:
    exe = HOST / name
    if not exe.exists():
        raise FileNotFoundError(f"{exe}: build it first (make build)")
    done = subprocess.run([str(exe)], capture_output=True, text=True, timeout=QEMU_TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError(f"{exe.name} exited with {done.returncode}: {done.stderr[-2000:]}")
    return parse(done.stdout)


def runs() -> dict[str, Run]:
    return {"target": run_target("firmware_emulated"), "target_nofma": run_target("firmware_emulated_nofma"),
            "host": run_host("firmware_trace"), "host_double": run_host("firmware_trace_double")}


def max_difference(a: Run, b: Run) -> np.ndarray:
    return np.max(np.abs(a.trace - b.trace), axis=0)


def size_table() -> list[str]:
    """The sizes `arm-none-eabi-size` wrote when the cortex-m4f preset was built."""
    labels = {"firmware_loop_m4f.elf": "`firmware_loop_m4f.elf` (newlib-nano, printf, the paper scenario, expm at "
                                       "start-up)",
              "firmware_step.cpp.obj": "`MobileManipulator<float>::step()` alone (`examples/firmware_step.cpp`)",
              "firmware_link.cpp.obj": "the link's controller end alone (`examples/firmware_link.cpp`: receiver, "
                                       "COBS, CRC table, frames; the step apart)"}
    lines = ["| object | text | data | bss |", "|---|---|---|---|"]
    for row in (TARGET / "size.txt").read_text().splitlines()[1:]:
        text, data, bss, _, _, name = row.split()
        label = next(v for k, v in labels.items() if name.endswith(k))
        lines.append(f"| {label} | {int(text):,} B | {int(data):,} B | {int(bss):,} B |")
    return lines


def tables(r: dict[str, Run]) -> list[str]:
    t = r["target"].values
    budget = CLOCK_HZ * STEP_S
    lines = ["| step on the emulated Cortex-M4F (float, -O2) | instructions | est. cycles at 168 MHz | share of 0.1 ms |",
             "|---|---|---|---|"]
    for label, key in (("closed loop, mean over the paper scenario", "closed_loop"),
                       (f"closed loop, worst 1000-step window (ending at {t['worst_window_end_tick'] * STEP_S:.1f} s)",
                        "closed_loop_worst"),
                       ("closed loop, first 2 s (driving)", "closed_loop_first_2s"),
                       ("closed loop on an arm path (a line at 50 mm/s: one IK per step)", "closed_loop_on_path"),
                       ("plant only (`RobotPlant<float>`)", "plant"),
                       ("the two wheel encoders' updates (inside the closed loop's figure)", "encoders"),
                       ("the link on the board per tick: a sensor frame received, an actuator frame encoded "
                        "(`docs/guide/hil.md`)", "link_frame"),
                       ("closed loop in double (software), first 2 s", "double_closed_loop_first_2s")):
        insn = t[key]
        lo, hi = (insn * c / budget * 100 for c in CPI_RANGE)
        lines.append(f"| {label} | {insn:,.0f} | {insn * CPI:,.0f} | {insn * CPI / budget * 100:.1f} % "
                     f"({lo:.1f} to {hi:.1f} %) |")
    lines += ["", "| memory on the target | bytes |", "|---|---|",
              f"| `MobileManipulator<float>` (static) | {t['robot_bytes']:,} |",
              f"| stack of the loop (below its caller's frame) | {t['stack_bytes_loop']:,} |",
              f"| stack at start-up (`create_in()`: the robot built in place) | {t['stack_bytes_startup']:,} |",
              f"| .data + .bss of the whole program (robot, 1200-row trace, the double robot and plant and the link frames it also measures) "
              f"| {t['ram_bytes']:,} |",
              f"| heap allocations once the loop runs | {t['heap_calls_in_loop']} |",
              "", "| trace (every 0.1 s) against the host float build | switch tick | worst target error [m] "
              "| max difference of x [m] | max difference of the heading [rad] | checksum equal |", "|---|---|---|---|---|---|"]
    host = r["host"]
    for label, key in (("Cortex-M4F, as built (FMA contraction on)", "target"),
                       ("Cortex-M4F, `-ffp-contract=off`", "target_nofma"),
                       ("host float (the reference)", "host"),
                       ("host double", "host_double")):
        run = r[key]
        d = max_difference(run, host)
        lines.append(f"| {label} | {run.switch_tick} | {max(run.targets):.3e} | {d[0]:.2e} | {d[2]:.2e} | "
                     f"{'yes' if run.checksum == host.checksum else 'no'} |")
    return lines


def main() -> int:
    for line in size_table() + [""] + tables(runs()):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
