"""`python -m orchestrator paper` regenerates the committed results/paper/ (lemniscate rows)."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

ROOT = Path(__file__).resolve().parents[2]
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
    _check_claims(out)


def _check_claims(out):
    """claims.json (issue 22, point 3): every claim of REPORT.md as a record, strict JSON;
    each verdict follows from the record's own numbers by the rule it names (recomputed
    here), and REPORT.md prints that verdict."""
    import json
    data = json.loads((out / "claims.json").read_text(),
                      parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    report = (out / "REPORT.md").read_text()
    by_key = {c["key"]: c for c in data["claims"]}
    # one curve: no claim 2 (needs all three) or 3 (the ellipse), the others in REPORT.md's order
    assert [c["key"] for c in data["claims"]] == ["1", "4", "5", "6", "7", "8", "9", "10"]
    assert all(set(c) == {"key", "verdict", "rule", "comparison", "thresholds", "numbers"}
               for c in data["claims"])
    word = {True: "**confirmed**", False: "**not confirmed**"}
    c1 = by_key["1"]
    assert c1["verdict"] == all(m["improvement_pct"] > 0 for r in c1["numbers"]["curves"]
                                for m in r["metrics"].values())
    assert f"metric and curve* ({c1['numbers']['error']} error): {word[c1['verdict']]}." in report
    c4 = by_key["4"]
    for curve in c4["numbers"]["curves"].values():
        settle = [float(k["settle_s"]) for k in curve["K"]]  # "inf": never settled
        late = [k["late_cm"] for k in curve["K"]]
        assert curve["verdict"] == (settle == sorted(settle, reverse=True)
                                    and late == sorted(late, reverse=True))
    assert c4["verdict"] == all(c["verdict"] for c in c4["numbers"]["curves"].values())
    assert by_key["6"]["verdict"] == all(r["completed"] for r in by_key["6"]["numbers"]["runs"].values())
    yaw = by_key["7"]["numbers"]["yaw_rad_s"].values()
    assert by_key["7"]["verdict"] == all(y["start"] > y["later"] for y in yaw)
    assert f"Verdict: **{by_key['5']['verdict']}**:" in report
    later = by_key["8"]["thresholds"]["LATER"]
    assert all(t["start_up"] == (t["t_s"] <= later) for t in by_key["8"]["numbers"]["timing"])
