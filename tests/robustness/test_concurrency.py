"""Concurrent use of one checkout: two runs at once (same and different scenarios) and a
build while runs read the FMUs. No corrupted FMU, no mixed result files, no failed run."""

import pytest
import json
import subprocess
import sys
from pathlib import Path

from fmpy.validation import validate_fmu

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

ROOT = Path(__file__).resolve().parents[2]


def start(*args):
    return subprocess.Popen([sys.executable, "-m", "orchestrator", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_runs_and_a_build_at_once(fmu_dir, tmp_path):
    same = tmp_path / "same"
    other = tmp_path / "other"
    procs = [
        start("run", "lemniscate", "--stop", "8", "--no-plot", "--out", str(same)),
        start("run", "lemniscate", "--stop", "8", "--no-plot", "--out", str(same)),
        start("run", "circle", "--stop", "8", "--no-plot", "--out", str(other)),
        start("build"),
    ]
    results = [p.communicate(timeout=300) + (p.returncode,) for p in procs]
    for out, err, rc in results:
        assert rc == 0, err
    for d, n_rows in ((same, 8000), (other, 8000)):
        m = json.loads((d / "metrics.json").read_text())
        assert m["completed"] and m["t_end"] == 8.0
        lines = (d / "timeseries.csv").read_text().splitlines()
        assert len(lines) == n_rows + 1
    # the two runs of the same scenario agree with a fresh sequential run byte for byte
    ref = tmp_path / "ref"
    subprocess.run([sys.executable, "-m", "orchestrator", "run", "lemniscate", "--stop", "8",
                    "--no-plot", "--out", str(ref)], cwd=ROOT, check=True, capture_output=True)
    assert (ref / "timeseries.csv").read_bytes() == (same / "timeseries.csv").read_bytes()
    # no leftover temporary or old directories next to the results
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "other", "ref", "same"]
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        assert validate_fmu(str(fmu)) == [], fmu.name
