"""`python -m orchestrator paper` regenerates the committed results/paper/ (lemniscate rows)."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
COMMITTED = ROOT / "results" / "paper"


def rows(path):
    with open(path, newline="") as f:
        return {(r["trajectory"], r["error"]): r for r in csv.DictReader(f)}


@pytest.mark.slow
def test_paper_regenerates_the_committed_lemniscate_rows(fmu_dir, tmp_path):
    out = tmp_path / "paper"
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "paper", "--only", "lemniscate",
                           "--out", str(out), "--no-progress"], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    new, old = rows(out / "table3.csv"), rows(COMMITTED / "table3.csv")
    for key in (("lemniscate", "guidance"), ("lemniscate", "tracking")):  # both error definitions
        assert set(new[key]) == set(old[key])
        for name, value in old[key].items():
            if name in ("trajectory", "error") or value in ("True", "False"):
                assert new[key][name] == value, name
                continue
            # the table prints 6 significant digits; the runs are deterministic, so beyond the
            # printing only a different libm could move a value (far below 1e-5 relative)
            assert float(new[key][name]) == pytest.approx(float(value), rel=1e-5, abs=1e-12), name
    for name in ("REPORT.md", "table3.md", "readings.md", "readings.csv", "tricycle.md",
                 "fig12_lemniscate_path_errors.png", "fig12t_lemniscate_tricycle.png",
                 "fig15_lemniscate_dynamics.png", "fig18_lemniscate_k_sensitivity.png",
                 "fig9_lemniscate_poor_pid.png", "lyapunov.png", "steering_limit.png"):
        assert (out / name).is_file(), name
    # the lemniscate's claim-2 line is not computed from one curve; claim 1's lemniscate row is
    # the same text as in the committed report (same numbers, same verdict)
    line = next(ln for ln in (out / "REPORT.md").read_text().splitlines()
                if ln.strip().startswith("- lemniscate: MAE"))
    assert line in (COMMITTED / "REPORT.md").read_text()
