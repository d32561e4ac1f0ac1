"""Table 3 with every controller (orchestrator/reports/trackers.py): its verdicts are computed
from its numbers, by hand on made-up rows and on the committed results/trackers files; the
fairness rules (gains on a bound marked, no tracking verdict without along-track feedback)."""

import csv
from pathlib import Path

from orchestrator.reports.trackers import (CONTROLLERS, DEFINITIONS, at_bound, best_of,
                                           better_pairs, markdown, tuned_gains)

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "results" / "trackers"


def row(curve, ctl, mae, rmse, mx, completed=True, late=None):
    r = {"trajectory": curve, "controller": ctl, "completed": completed,
         "reason": "finished" if completed else "track_lost", "t_end": 40.0 if completed else 3.0,
         "gains": {}, "at_bound": [], "steered": "point a", "along_feedback": None}
    for d in DEFINITIONS:
        r.update({f"{d}.MAE": mae, f"{d}.RMSE": rmse, f"{d}.ME": mae, f"{d}.STD": 0.0,
                  f"{d}.MAX": mx, f"{d}.YAR": 0.5})
        lm = mae if late is None else late
        r.update({f"{d}.late.MAE": lm, f"{d}.late.RMSE": lm, f"{d}.late.ME": lm,
                  f"{d}.late.STD": 0.0, f"{d}.late.MAX": lm})
    return r


def test_pairs_and_best_by_hand():
    rows = [row("circle", "lpc", 1.0, 2.0, 3.0), row("circle", "stanley", 0.5, 2.5, 3.0),
            row("circle", "pid", 9.0, 9.0, 9.0, completed=False)]
    # MAE: stanley lower; RMSE: lpc lower; MAX: a tie is not a win
    assert better_pairs(rows, "lpc", "stanley", "guidance", ["circle"]) == (1, 3)
    assert better_pairs(rows, "stanley", "lpc", "guidance", ["circle"]) == (1, 3)
    assert better_pairs(rows, "lpc", "pid", "guidance", ["circle"]) == (3, 3)  # pid lost
    assert better_pairs(rows, "pid", "lpc", "guidance", ["circle"]) == (0, 3)
    assert best_of(rows, "circle", "guidance", "MAE") == "stanley"  # pid's 9 did not complete
    # after the start-up: lpc's late values 0.1 beat stanley's 0.5 on all three
    rows[0] = row("circle", "lpc", 1.0, 2.0, 3.0, late=0.1)
    assert better_pairs(rows, "lpc", "stanley", "guidance", ["circle"], late=True) == (3, 3)


def test_a_gain_within_one_percent_of_a_bound_is_marked():
    """Bounds 0:200: 1 % of the width is 2, so 198 and 2 are at a bound, 197.9 and 2.1 not."""
    assert at_bound(198.0, (0.0, 200.0)) and at_bound(2.0, (0.0, 200.0))
    assert not at_bound(197.9, (0.0, 200.0)) and not at_bound(2.1, (0.0, 200.0))
    assert tuned_gains("tuned", "lpc", "circle")["K"][1] == (0.1, 50.0)  # its recorded bounds


def test_no_tracking_verdict_for_a_controller_without_along_track_feedback():
    """The path followers set u = v_refd: their tracking error is drift, so TRACKERS.md
    draws no tracking verdict against them and says why; one with feedback gets one."""
    curves = ["circle"]
    rows = [row("circle", k, 1.0, 1.0, 1.0) for k in ("lpc", "lpc-tuned", "pid", "stanley")]
    text = markdown(rows, curves, "tuned", "native", 0.0, {})
    verdicts = text[text.index("## Verdicts"):]
    assert "tracking error: no verdict for PID (43), Stanley" in verdicts
    assert "better than LPC (26), paper K on every curve in MAE, RMSE and MAX of the tracking" in verdicts
    assert "better than PID (43) on every curve in MAE, RMSE and MAX of the tracking" not in verdicts
    rows[2]["at_bound"] = ["Ki"]
    rows[2]["gains"] = {"Kp": 1.0, "Ki": 9999.0}
    text = markdown(rows, curves, "tuned", "native", 0.0, {})
    assert "Ki 9999 †" in text and "tuned gains at a bound: PID (43) Ki on the circle" in text


def test_committed_verdicts_follow_from_the_committed_numbers():
    with open(COMMITTED / "trackers.csv") as f:
        rows = []
        for r in csv.DictReader(f):
            r["completed"] = r["completed"] == "True"
            r["t_end"] = float(r["t_end"])
            for k in list(r):
                if k.startswith(tuple(f"{d}." for d in DEFINITIONS)):
                    r[k] = float(r[k])
            r["gains"] = {g.split("=")[0]: float(g.split("=")[1]) for g in r["gains"].split()}
            r["at_bound"] = r["at_bound"].split()
            r["along_feedback"] = {"True": True, "False": False}.get(r["along_feedback"])
            rows.append(r)
    curves = list(dict.fromkeys(r["trajectory"] for r in rows))
    assert curves == ["circle", "ellipse", "lemniscate"]
    assert {r["controller"] for r in rows} == set(CONTROLLERS)
    text = (COMMITTED / "TRACKERS.md").read_text()
    fresh = markdown(rows, curves, "tuned", "native", 0.0, {})
    verdicts = lambda t: t[t.index("## Verdicts"):t.index("Wall time")]  # noqa: E731
    assert verdicts(fresh) == verdicts(text)
    tables = lambda t: t[t.index("## Guidance"):t.index("## Verdicts")]  # noqa: E731
    assert tables(fresh) == tables(text)  # the tables print the CSV's numbers
