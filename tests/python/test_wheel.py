# SPDX-License-Identifier: BSD-3-Clause
"""The package as another machine gets it: an sdist and a wheel from `python -m build`, the wheel
installed into a fresh virtual environment outside the source tree, a scenario run there."""
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_wheel_from_the_sdist_installs_and_runs_outside_the_tree(tmp_path):
    dist = tmp_path / "dist"
    # The sdist first, then the wheel built from it: a file missing from the sdist fails here.
    subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist), str(ROOT)],
                   check=True, capture_output=True, text=True, timeout=1500)
    wheels = list(dist.glob("mobarm-*.whl"))
    assert len(wheels) == 1 and list(dist.glob("mobarm-*.tar.gz"))
    with zipfile.ZipFile(wheels[0]) as wheel:  # package data, not only modules
        assert "mobarm/replay.html" in wheel.namelist()
        licences = wheel.read("mobarm/THIRD_PARTY_LICENSES.txt").decode()
        for piece in ("Eigen 3.4 (MPL-2.0)", "pybind11 (BSD-3-Clause)", "toml++ 3.3 (MIT)", "Modelica Association",
                      "GCC Runtime Library Exception"):
            assert piece in licences, piece
        wheel.extractall(tmp_path / "unpacked")
    # What the wheel needs beyond the C and C++ runtimes is exactly what the README says: the
    # system's toml++ and SUNDIALS; auditwheel therefore calls it a plain linux_x86_64 wheel.
    core = next((tmp_path / "unpacked" / "mobarm").glob("_core*.so"))
    dynamic = subprocess.run(["readelf", "-d", str(core)], capture_output=True, text=True, check=True).stdout
    needed = {line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "(NEEDED)" in line}
    runtime = {"libstdc++.so.6", "libm.so.6", "libgcc_s.so.1", "libc.so.6", "ld-linux-x86-64.so.2"}
    assert needed - runtime == {"libtomlplusplus.so.3", "libsundials_cvode.so.6", "libsundials_arkode.so.5"}, needed
    readme = (ROOT / "README.md").read_text()
    for package in ("libtomlplusplus3", "libsundials-cvode6", "libsundials-arkode5"):
        assert package in readme, package
    shown = subprocess.run([sys.executable, "-m", "auditwheel", "show", str(wheels[0])], capture_output=True, text=True,
                           timeout=300)
    assert shown.returncode == 0, shown.stderr
    assert 'platform tag: "linux_x86_64"' in " ".join(shown.stdout.split()), shown.stdout
    env = tmp_path / "venv"
    venv.create(env, with_pip=True)
    python = env / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", str(wheels[0])], check=True, timeout=900)
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = subprocess.run([str(python), "-c", "import mobarm; print(mobarm.__file__, mobarm.__version__)"],
                           cwd=work, capture_output=True, text=True, check=True).stdout
    assert str(env) in where and str(ROOT) not in where
    done = subprocess.run([str(python), "-m", "mobarm", "run", "paper", "--out", "out", "--decimation", "1000"],
                          cwd=work, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "arm switched on: 96.20" in done.stdout
    assert (work / "out" / "paper_signals.csv").stat().st_size > 0
    shown = subprocess.run([str(python), "-m", "pip", "show", "mobarm"], capture_output=True, text=True).stdout
    assert "License: BSD-3-Clause" in shown
