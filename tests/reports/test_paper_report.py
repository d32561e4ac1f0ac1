"""Every verdict of the generated reports is computed from the numbers beside it: each
verdict function here gets numbers, then altered numbers, and its verdict follows them
(REPORT.md, readings.md, tricycle.md of `paper`; STUDIES.md of `studies`)."""

import math

import numpy as np
import pytest

from orchestrator.reports.paper import claims as paper_claims
from orchestrator.reports.paper import readings as paper_readings
from orchestrator.reports.paper import report as paper_report
from orchestrator.reports.paper import sections as paper_sections
from orchestrator.reports import studies_report


def _row(curve, lpc, pid):
    """A Table-3 row with the same value for every metric of each controller."""
    row = {"trajectory": curve, "pid_completed": True}
    for m in paper_claims.METRICS:
        unit = "rad_s" if m == "YAR" else "cm"
        row[f"{m}_lpc_{unit}"], row[f"{m}_pid_{unit}"] = lpc, pid
        row[f"{m}_improvement_pct"] = paper_claims.improvement(lpc, pid)
        row[f"{m}_improvement_paper_pct"] = 65.0
    return row


def test_all_better_follows_the_numbers():
    rows = [_row(c, 1.0, 2.0) for c in paper_claims.CURVES]
    assert paper_claims.all_better_verdict(rows)[0] is True
    rows[1]["MAX_improvement_pct"] = -3.0
    ok, curves = paper_claims.all_better_verdict(rows)
    assert ok is False and curves[1]["not_better"] == ["MAX"] and curves[0]["not_better"] == []
    assert curves[1]["metrics"]["MAX"] == {"lpc": 1.0, "pid": 2.0, "improvement_pct": -3.0}


def test_lemniscate_smallest_and_ellipse_improvement_follow_the_numbers():
    rows = [_row("circle", 0.3, 0.9), _row("ellipse", 0.35, 1.0), _row("lemniscate", 0.2, 0.5)]
    assert paper_claims.smallest_verdict(rows, "lpc")[0] and paper_claims.smallest_verdict(rows, "pid")[0]
    rows[0]["MAE_lpc_cm"] = 0.1
    assert not paper_claims.smallest_verdict(rows, "lpc")[0]
    assert paper_claims.ellipse_verdict(rows) == (True, pytest.approx(65.0))  # (1 - 0.35) = 65 %
    rows[1]["MAE_improvement_pct"] = 89.0
    assert paper_claims.ellipse_verdict(rows)[0] is False


def test_k_verdict_needs_both_faster_and_smaller_error():
    assert paper_claims.k_verdict([7.0, 3.5, 2.3], [0.06, 0.04, 0.03])[0]
    assert not paper_claims.k_verdict([7.0, 8.0, 2.3], [0.06, 0.04, 0.03])[0]  # K = 1 slower than 0.5
    assert not paper_claims.k_verdict([7.0, 3.5, 2.3], [0.06, 0.04, 0.05])[0]  # K = 1.5 leaves more error


def test_settle_time():
    t = np.arange(1, 11) * 1.0
    assert paper_claims.settle_time(t, np.array([0.5] * 3 + [0.001] * 7)) == 4.0
    assert paper_claims.settle_time(t, np.full(10, 0.5)) == math.inf
    assert paper_claims.settle_time(t, np.full(10, 0.001)) == 0.0


def test_lyapunov_verdict_follows_the_numbers():
    t = np.arange(1, 2001) * 0.01  # 20 s
    v_refd = np.abs(np.sin(t))
    decaying = paper_claims.lyapunov_stats(t, 1e-2 * np.exp(-t), v_refd)
    assert paper_claims.lyapunov_verdict([decaying]) == "confirmed"
    wiggly = paper_claims.lyapunov_stats(t, 1e-2 * np.exp(-t) * (1 + 0.5 * np.sin(20 * t)), v_refd)
    assert wiggly["fraction_increasing"] > 0
    assert paper_claims.lyapunov_verdict([decaying, wiggly]) == "partly confirmed"
    growing = paper_claims.lyapunov_stats(t, 1e-4 * np.exp(0.1 * t), v_refd)
    assert paper_claims.lyapunov_verdict([decaying, growing]) == "not confirmed"


def test_the_papers_table_has_std_above_rmse_in_every_row():
    # (46), (48): RMSE^2 = ME^2 + STD^2 >= STD^2 for one signal; the paper prints STD > RMSE
    assert len(paper_claims.paper_table_consistency()) == 6


def test_closeness_is_zero_on_the_papers_numbers_and_grows_with_the_factor():
    paper = {c: {k: dict(v) for k, v in paper_claims.PAPER_TABLE3[c].items()} for c in paper_claims.CURVES}
    assert paper_readings.closeness(paper) == 0.0
    doubled = {c: {k: {m: 2 * x for m, x in v.items()} for k, v in paper[c].items()} for c in paper_claims.CURVES}
    assert paper_readings.closeness(doubled) == pytest.approx(math.log10(2.0), rel=1e-12)
    doubled["circle"]["pid"] = None  # a lost track: no table
    assert paper_readings.closeness(doubled) == math.inf


def _readings(**better):
    rows = []
    for start in paper_claims.STARTS:
        for error in paper_report.ERRORS:
            for a in paper_report.A_READINGS:
                rows.append({"start": start, "letter": paper_claims.START_LETTERS[start], "error": error,
                             "a_m": a, "cues": 2, "n_cues": 4, "closeness": 0.5,
                             "closeness_lpc": 0.5})
    for r in rows:
        if (r["start"], r["error"], r["a_m"]) == better.get("key"):
            r.update(better["values"])
    return rows


def test_the_default_verdict_names_the_top_reading():
    key = ("axle-tangent", "guidance", 0.08)
    rows = _readings(key=key, values={"closeness_lpc": 0.46})
    assert "is the top-ranked one" in paper_readings.default_verdict(rows, *key)
    other = _readings(key=("point-zero", "guidance", 0.08), values={"closeness_lpc": 0.2})
    text = paper_readings.default_verdict(other, *key)
    assert "is **not** the top-ranked one" in text and "point-zero" in text
    # the LPC cells decide first: more cues do not beat a closer LPC table
    many = _readings(key=("axle-zero", "tracking", 0.08), values={"cues": 4})
    many[0]["closeness_lpc"] = 0.1
    assert paper_readings.rank_readings(many)[0] is many[0]
    # with equal LPC closeness, more cues rank first, then the closeness of all cells
    tie = _readings(key=("axle-zero", "tracking", 0.08), values={"cues": 3})
    assert paper_readings.rank_readings(tie)[0]["start"] == "axle-zero"
    tie = _readings(key=("point-tangent", "tracking", 0.08), values={"closeness": 0.1})
    assert paper_readings.rank_readings(tie)[0]["start"] == "point-tangent"


def _steer(outcomes):
    rows = []
    for (curve, ctrl, form, limit), (reason, mae) in outcomes.items():
        rows.append({"trajectory": curve, "controller": ctrl, "speed_form": form,
                     "limit": limit, "reason": reason, "MAE_cm": mae})
    return rows


def test_steering_claims_follow_the_outcomes():
    rows = _steer({("circle", "lpc", "", "+-90 deg"): ("track_lost", 11.0),
                   ("ellipse", "lpc", "", "+-90 deg"): ("finished", 5.0),
                   ("circle", "lpc-tricycle", 1, "+-90 deg"): ("finished", 0.1),
                   ("circle", "lpc-tricycle", 2, "+-90 deg"): ("finished", 12.0),
                   ("ellipse", "lpc-tricycle", 1, "+-90 deg"): ("finished", 0.5),
                   ("ellipse", "lpc-tricycle", 2, "+-90 deg"): ("finished", 0.4)})
    assert paper_claims.kept_under_limit(rows, "lpc") == ["ellipse"]
    assert paper_claims.kept_under_limit(rows, "lpc-tricycle", 1) == ["circle", "ellipse"]
    assert paper_claims.speed_form_verdict(rows) == (1, 2)  # the printed form wins on the ellipse here


def test_at_bound():
    assert paper_claims.at_bound(99.99, (1.0, 100.0)) and not paper_claims.at_bound(50.0, (1.0, 100.0))
    assert paper_claims.at_bound(0.0, (0.0, 5000.0))


def test_friction_verdict_compares_the_samples_it_prints():
    text = studies_report.friction_verdict([1.0, 1.01, 1.02], [2.0, 2.1, 2.2])
    assert "the worst LPC sample (MAE 1.02 cm) is better than the best PID sample (2 cm)" in text
    assert "LPC MAE spread 2 % of its median: insensitive" in text
    text = studies_report.friction_verdict([1.0, 3.0, 1.5], [2.0, 2.1, 2.2])
    assert "the samples overlap" in text and "LPC is better on 67 %" in text
    assert "LPC MAE spread 1.3e+02 % of its median: sensitive" in text
    text = studies_report.friction_verdict([3.0, 3.1], [1.0, 1.1])
    assert "the worst PID sample" in text


def test_coupling_verdict_checks_each_row_against_the_bound():
    rows = [{"trajectory": "circle", "coupling": "gs", "step_ms": 1.0, "tau_ms": 1.47, "reason": "finished"},
            {"trajectory": "circle", "coupling": "gs", "step_ms": 5.0, "tau_ms": 1.47, "reason": "diverged"},
            {"trajectory": "circle", "coupling": "jacobi", "step_ms": 2.0, "tau_ms": 1.47, "reason": "diverged"}]
    agree, disagree = studies_report.coupling_verdict(rows)
    assert len(agree) == 3 and not disagree
    rows[2]["reason"] = "finished"  # stable beyond h < tau: the bound does not predict it
    agree, disagree = studies_report.coupling_verdict(rows)
    assert disagree == [rows[2]]


def test_gain_scaling_verdict_names_where_the_pid_overtakes():
    scaling = {"circle": ([(1.0, 0.9, True), (4.0, 0.2, True), (16.0, 0.03, True)], 0.044),
               "ellipse": ([(1.0, 0.7, True), (16.0, 0.01, False)], 0.056),
               "lemniscate": ([(1.0, 0.07, True), (4.0, 0.02, True), (16.0, 5.0, True)], 0.035)}
    records, summary = paper_claims.gain_scaling_verdict(scaling)
    # the data: where the MAE falls, what comes after, where the PID beats the LPC
    assert [(r["falls_up_to"], r["beats_at"]) for r in records] == [(16.0, [16.0]), (1.0, []),
                                                                    (4.0, [4.0])]
    assert records[1]["after"] == [{"factor": 16.0, "finished": False}]
    assert summary == {"curves": 3, "lpc_leads": 3, "pid_beats": 2}
    # the renderer's sentences say exactly that
    circle, ellipse, lem = (paper_report._gain_text(r) for r in records)
    assert "falls with the gain up to x16;" in circle and "beats the LPC at x16" in circle
    assert "the LPC stays better at every factor tried" in ellipse  # the x16 run lost the track
    assert "up to x1, then x16 loses the track" in ellipse
    # a gain too high for the sampled loop: the MAE rises again, and the verdict says where
    assert "up to x4, then x16 rises" in lem and "beats the LPC at x4" in lem
    assert "x16" not in lem.split("beats the LPC at")[1]
    from orchestrator.reports.paper.verdicts import Claim
    claim = Claim("9", None, "", numbers={"curves": records, "summary": summary})
    assert paper_report._claim_9(claim, claim.numbers, {}, [], {"path": "g.toml"})[-1] == (
        "   The LPC leads at the run's gains on 3 of 3 curves; a PID with scaled gains beats "
        "it on 2 of 3.")


def test_after_startup_verdict_counts_the_lpc_wins():
    t = {"circle": {"lpc": {"MAE": 0.1, "RMSE": 0.2, "STD": 0.1, "MAX": 0.5},
                    "pid": {"MAE": 0.3, "RMSE": 0.1, "STD": 0.2, "MAX": 0.6}}}
    wins, total, compared = paper_claims.after_startup_verdict(t)
    assert (wins, total) == (3, 4)
    assert compared["circle"]["RMSE"] == {"lpc": 0.2, "pid": 0.1, "lpc_better": False}
    t["circle"]["lpc"]["RMSE"] = 0.05
    assert paper_claims.after_startup_verdict(t)[0] == 4


def test_disagreement_sentence_counts_the_cells():
    """Hand-made rows: one curve, 8 cells; the ratios this/paper are 1 (LPC) and 0.1 (PID)."""
    row = {"trajectory": "circle"}
    for m in paper_claims.TABLE_METRICS:
        row[f"{m}_lpc_cm"], row[f"{m}_lpc_paper_cm"] = 2.0, 2.0
        row[f"{m}_pid_cm"], row[f"{m}_pid_paper_cm"] = 0.1, 1.0
    row["MAX_lpc_cm"] = 8.0  # ratio 4: outside a factor 2
    text = paper_sections.disagreement_sentence([row])
    assert text.startswith("Of the paper's 8 Table-3 cells, 3 are within a factor 2")
    assert "4 are larger than this reproduction's" in text
    assert "from 0.1 (circle PID" in text and "to 4 (circle LPC MAX)" in text


def test_readings_name_the_gains_file_of_the_run():
    """readings.md names the gains the PID rows ran with, not a fixed file: the committed
    readings.csv, rendered for another gains file, names that file."""
    import csv
    from pathlib import Path

    from orchestrator.defaults import DEFAULTS

    def value(v):
        if v in ("True", "False"):
            return v == "True"
        try:
            return float(v)
        except ValueError:
            return v

    path = Path(__file__).resolve().parents[2] / "results" / "paper" / "readings.csv"
    with open(path, newline="") as f:
        rows = [{k: value(v) for k, v in r.items()} for r in csv.DictReader(f)]
    for r in rows:
        r["cues"], r["n_cues"] = int(r["cues"]), int(r["n_cues"])
    default = (DEFAULTS["start"], DEFAULTS["error"], 0.08)
    text = paper_readings.readings_markdown(rows, paper_claims.CURVES, default, "elsewhere/my_gains.toml")
    assert "elsewhere/my_gains.toml" in text and "gains/tuned.toml" not in text
