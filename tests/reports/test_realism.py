"""The realism study (issue 23): its verdicts follow the numbers (fed altered cells), and a
small study runs end to end on the native set with the steering rate within its limit."""

import json
import math
from statistics import NormalDist

import pytest

from orchestrator.reports import realism_report as R


def c(mean, std=0.0, n=5, finished=None, lost_at=None, by_seed=None):
    finished = n if finished is None else finished
    return {"n": n, "finished": finished, "mean": mean, "std": std, "worst": mean,
            "lost_at": lost_at, "ci95": (mean - std, mean + std), "modes": [],
            "by_seed": by_seed if by_seed is not None else {}}


def test_cell_ignores_lost_runs_and_says_when():
    rows = [{"MAE_cm": 1.0, "reason": "finished", "t_end": 40.0},
            {"MAE_cm": 3.0, "reason": "finished", "t_end": 40.0},
            {"MAE_cm": 99.0, "reason": "track_lost", "t_end": 6.5}]
    x = R.cell(rows)
    # the sample standard deviation of (1, 3): sqrt(((1-2)^2 + (3-2)^2)/(2-1)) = sqrt(2)
    assert (x["n"], x["finished"], x["mean"], x["lost_at"]) == (3, 2, 2.0, 6.5)
    assert x["std"] == math.sqrt(2.0)
    # 95 % CI of the mean, Student's t with 1 degree of freedom: t = 12.7062047...,
    # half-width t * sqrt(2)/sqrt(2) = 12.706 (hand: tables give 12.706)
    assert x["ci95"][1] - 2.0 == pytest.approx(12.7062047, rel=1e-7)


def test_statistics_of_twenty_seeds_by_hand():
    """mean 0.5, sample std of 0..1 in 20 equal steps: sqrt(sum((k/19 - 0.5)^2)/19) =
    sqrt(20*21/(12*19*19)) ... computed here by the defining sums (another route than numpy's),
    and t(0.975, 19) = 2.0930241 (tables: 2.093)."""
    values = [k / 19 for k in range(20)]
    x = R.cell([{"MAE_cm": v, "reason": "finished", "t_end": 40.0, "sensor.seed": 100 + k}
                for k, v in enumerate(values)])
    mean = sum(values) / 20
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / 19)
    assert x["mean"] == pytest.approx(mean, abs=1e-15) and x["std"] == pytest.approx(std, rel=1e-14)
    assert x["ci95"][1] - x["mean"] == pytest.approx(2.0930241 * std / math.sqrt(20), rel=1e-7)
    assert x["modes"] == []  # uniform: the best split explains 75 %, under MODE_SHARE
    assert x["by_seed"][105] == values[5]


def test_two_modes_are_found_with_their_shares():
    """The issue's case: 13 of 20 seeds at 0.23-0.25 cm and 7 at 0.29-0.36 cm."""
    low = [0.23 + 0.02 * k / 12 for k in range(13)]
    high = [0.29 + 0.07 * k / 6 for k in range(7)]
    m = R.modes(low + high)
    assert [round(share, 2) for share, _ in m] == [0.65, 0.35]
    assert m[0][1] == pytest.approx(sum(low) / 13) and m[1][1] == pytest.approx(sum(high) / 7)
    normal = [0.25 + 0.01 * NormalDist().inv_cdf((k + 0.5) / 20) for k in range(20)]
    assert R.modes(normal) == []  # a normal sample: about 64 % explained


def test_a_lead_is_decided_seed_by_seed_with_a_sign_test():
    """a better on 15 of 16 seeds: two-sided exact sign test p = 2 * 17 / 2^16 = 5.19e-4
    (hand: P(X <= 1) = (1 + 16)/65536 for X ~ Bin(16, 1/2)); on 9 of 16: p = 0.80."""
    a = c(1.0, 0.1, n=16, by_seed={s: 1.0 for s in range(16)})
    b = c(1.1, 0.1, n=16, by_seed={s: (1.1 if s else 0.5) for s in range(16)})
    wins, pairs, p = R.paired(a, b)
    assert (wins, pairs) == (15, 16) and p == pytest.approx(2 * 17 / 2 ** 16, rel=1e-12)
    v = R.leader_verdict({"a": a, "b": b})
    assert "better on 15 of 16 paired seeds" in v and "significant at 0.05" in v and "not" not in v
    b9 = c(1.1, 0.1, n=16, by_seed={s: (1.1 if s < 9 else 0.5) for s in range(16)})
    assert R.paired(a, b9)[2] == pytest.approx(0.8036, abs=1e-4)
    assert "not significant" in R.leader_verdict({"a": a, "b": b9})


def test_the_leader_and_its_paired_lead():
    v = R.leader_verdict({"lpc": c(1.0, 0.1, by_seed={1: 1.0, 2: 1.0}),
                          "pid": c(2.0, 0.1, by_seed={1: 2.0, 2: 2.0})})
    assert v.startswith("lpc (1 cm) leads pid (2 cm) by 50 %, better on 2 of 2 paired seeds")
    v = R.leader_verdict({"lpc": c(1.9, 0.3), "pid": c(2.0, 0.3)})
    assert v.startswith("lpc (1.9 cm) leads pid") and "no seed differs" in v
    v = R.leader_verdict({"lpc": c(1.0, 0.1, finished=4, lost_at=3.0), "pid": c(2.0, 0.1)})
    assert v.startswith("only pid") and "lost the track on 1 run(s): lpc" in v
    assert R.leader_verdict({"lpc": c(1.0, finished=0)}).startswith("no controller finished")
    assert "one deterministic run each" in R.leader_verdict({"a": c(1.0, n=1), "b": c(2.0, n=1)})


def test_a_ranking_flip_is_found_and_named():
    nominal = {"lpc": c(1.0, n=1), "pid": c(2.0, n=1), "stanley": c(3.0, n=1)}
    same = {"lpc": c(1.0), "pid": c(2.0), "stanley": c(3.0)}
    assert "unchanged" in R.flip_verdict(same, nominal)
    flipped = {"lpc": c(2.5), "pid": c(2.0), "stanley": c(3.0)}
    assert R.flip_verdict(flipped, nominal) == "the order flips for lpc and pid (now pid first)"
    one = {"lpc": c(1.0), "pid": c(2.0, finished=1), "stanley": c(3.0, finished=0)}
    assert R.flip_verdict(one, nominal).startswith("1 controller finished both: no order to compare")
    lost = {"lpc": c(1.0), "pid": c(2.0, finished=1), "stanley": c(3.0)}
    assert R.flip_verdict(lost, nominal).endswith("no longer finishing every seed: pid")


def test_the_best_gain_moves_or_stays():
    nominal = {0.5: c(3.0, n=1), 1.5: c(1.0, n=1)}
    assert R.best_value_verdict({0.5: c(2.0), 1.5: c(2.5)}, nominal, "K").startswith(
        "the best K moves from 1.5")
    assert R.best_value_verdict({0.5: c(3.0), 1.5: c(2.5)}, nominal, "K").startswith(
        "the best K stays at 1.5")
    inner = {0.5: c(3.0), 1.0: c(2.0), 1.5: c(2.5)}
    assert "edge" not in R.best_value_verdict(inner, nominal, "K")
    assert R.best_value_verdict({0.5: c(3.0), 1.5: c(2.5)}, nominal, "K").endswith("may lie beyond)")


def test_claim_9_survives_only_when_a_larger_pid_beats_the_lpc():
    lpc = c(1.0)
    assert R.claim9_verdict({1.0: c(2.0), 2.0: c(0.9), 4.0: c(1.2)}, lpc).startswith(
        "survives: the PID x2")
    assert R.claim9_verdict({1.0: c(0.5), 2.0: c(1.1), 4.0: c(1.2)}, lpc).startswith(
        "does not survive")  # the x1 PID does not count: claim 9 is about larger gains


def test_the_rate_check_is_computed():
    text, ok = R.rate_verdict([{"gamma_rate_max": 2.9}, {"gamma_rate_max": 3.0}], 3.0)
    assert ok and "3 rad/s, within" in text
    text, ok = R.rate_verdict([{"gamma_rate_max": 3.01}], 3.0)
    assert not ok and "beyond" in text


@pytest.mark.slow
def test_a_small_study_runs_end_to_end(fmu_dir, tmp_path):
    from orchestrator.reports.realism import run_realism
    out = tmp_path / "realism"
    meta = run_realism(curves=("lemniscate",), seeds=2, workers=0, out=out, progress=False,
                       tune_ga={"population": 4, "generations": 1, "seed": 1})
    md = (out / "REALISM.md").read_text()
    assert "## lemniscate" in md and "Claim 9 (realistic): " in md and "within the limit" in md
    saved = json.loads((out / "realism.json").read_text())
    assert saved["seeds"] == [101, 102] and set(saved["retuned"]["lemniscate"]["pid"]) >= {"Kp", "Ki", "Kd"}
    assert set(saved["retuned"]["lemniscate"]) == {"lpc", "lpc-tricycle", "pid", "pure-pursuit", "stanley"}
    assert saved["tune_ga"] == {"population": 4, "generations": 1, "seed": 1}
    lines = (out / "realism.csv").read_text().splitlines()
    # one row a run: 6 controllers x (2 seeds + 1 nominal), 6 K x (2 + 1), 3 PID scales x 2,
    # 4 K_gamma x 2, 2 LPC forms x 7 ablation parts x 2 (K: 6 values)
    assert len(lines) - 1 == 6 * 3 + 6 * 3 + 3 * 2 + 4 * 2 + 2 * 7 * 2
    assert "| curve | controller | peak wheel speed | peak yaw rate |" in md
    assert "| lemniscate | lpc-tuned |" in md
    assert "| part of the scenario | lpc | lpc-tricycle |" in md
    assert math.isfinite(meta["wall_s"])


def test_the_ablation_names_the_costliest_part():
    parts = {"none": c(1.0), "pose sensor": c(1.5), "torque limit": c(4.0), "all": c(5.0)}
    assert R.ablation_verdict(parts).startswith("torque limit costs the most: MAE 1 -> 4 cm (x4)")
    parts["pose sensor"] = c(9.0)
    assert R.ablation_verdict(parts).startswith("pose sensor costs the most")
    parts["torque limit"] = c(1.0, finished=3)
    assert R.ablation_verdict(parts).startswith("alone, torque limit loses the track")
    assert R.ablation_verdict({"none": c(1.0, finished=0), "all": c(2.0)}).startswith("the track is lost")


@pytest.mark.slow
def test_an_interrupted_study_keeps_its_finished_runs(fmu_dir, tmp_path, monkeypatch, capsys):
    # Ctrl-C in the third batch of runs (after the GA and two finished batches): the rows
    # of the two are in <out>.partial/rows.json, <out> is not written, one line says so
    import pytest

    from orchestrator.reports import realism
    real, calls = realism._runs, []

    def interrupted(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*a, **k)
    monkeypatch.setattr(realism, "_runs", interrupted)
    out = tmp_path / "realism"
    with pytest.raises(KeyboardInterrupt):
        realism.run_realism(curves=("lemniscate",), seeds=2, workers=0, out=out, progress=False)
    kept = json.loads((tmp_path / "realism.partial" / "rows.json").read_text())
    assert kept["finished_runs"] == 2 + 1  # lpc: 2 seeds realistic + 1 nominal
    assert [r["controller"] for r in kept["rows"]["compare"]] == ["lpc"] * 3
    assert not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "3 of" in err[0] and "realism/ is unchanged" in err[0]


@pytest.mark.slow
def test_an_interrupted_rerun_never_replaces_a_fuller_partial(fmu_dir, tmp_path, monkeypatch,
                                                              capsys):
    """Issue 30, item 7: a rerun interrupted earlier than the first keeps the first's
    ``.partial/`` (more finished runs), says so, and PARTIAL.md advises the command that runs
    this same study (``studies --study realism`` with its options), not the other studies. A
    rerun that gets further replaces it. (The GA re-tunes once: its gains are kept.)"""
    import pytest

    from orchestrator.reports import realism
    tuned, retune = {}, realism.retune

    def once(kind, curve, ctx, out_dir):
        if (kind, curve) not in tuned:
            tuned[kind, curve] = retune(kind, curve, ctx, out_dir)
        return tuned[kind, curve]
    monkeypatch.setattr(realism, "retune", once)
    real = realism._runs
    out, partial = tmp_path / "realism", tmp_path / "realism.partial"

    def interrupted_at(n):
        calls = []

        def runs(*a, **k):
            calls.append(1)
            if len(calls) == n:
                raise KeyboardInterrupt
            return real(*a, **k)
        monkeypatch.setattr(realism, "_runs", runs)
        with pytest.raises(KeyboardInterrupt):
            realism.run_realism(curves=("lemniscate",), seeds=2, workers=0, out=out,
                                progress=False)
        capsys.readouterr()
        return json.loads((partial / "rows.json").read_text())["finished_runs"]

    assert interrupted_at(3) == 3  # lpc: 2 seeds + 1 nominal
    first = {p.name: p.read_bytes() for p in partial.iterdir()}
    md = (partial / "PARTIAL.md").read_text()
    assert f"`python -m orchestrator studies --study realism --only lemniscate --seeds 2 --out {out}`" in md
    calls = []

    def runs(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **k)
    monkeypatch.setattr(realism, "_runs", runs)
    with pytest.raises(KeyboardInterrupt):
        realism.run_realism(curves=("lemniscate",), seeds=2, workers=0, out=out, progress=False)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "2 of" in err[0] and "keeps the 3 an earlier run finished" in err[0]
    assert {p.name: p.read_bytes() for p in partial.iterdir()} == first  # the fuller one kept
    assert interrupted_at(4) == 5  # a rerun that gets further replaces it


def test_a_path_tighter_than_the_stop_allows_is_marked_infeasible():
    """The circle (kappa = 1/0.7 1/m) against the ±90° stop with L_b = 1 m: the drive unit
    follows at most sin(90°)/L_b = 1 1/m for long, so every step is too tight; with L_b =
    0.5 m (2 1/m) none is, and without a stop gamma may wind up: none."""
    from orchestrator.reports.realism import tight_share
    stop = {"gamma_min": -math.pi / 2, "gamma_max": math.pi / 2, "L_b": 1.0}
    kappa = [1 / 0.7] * 10
    assert tight_share(kappa, stop) == 1.0
    assert tight_share(kappa, {**stop, "L_b": 0.5}) == 0.0
    assert tight_share(kappa, {**stop, "gamma_min": -1.7976931348623157e308,
                               "gamma_max": 1.7976931348623157e308}) == 0.0
    # ±30°: sin(30°)/1 = 0.5 1/m; half of these steps are tighter
    assert tight_share([0.4, 0.6, -0.6, 0.1], {**stop, "gamma_min": -math.pi / 6,
                                               "gamma_max": math.pi / 6}) == 0.5
    rows = [{"controller": "lpc", "tight_share": 1.0}, {"controller": "pid", "tight_share": 0.25}]
    assert R.feasibility("lpc", rows).startswith("**infeasible**")
    assert R.feasibility("pid", rows) == "feasible: tighter on 25 % of the steps"
    assert R.feasibility("lpc-tricycle", rows) == "body point: not bound"


def test_the_actuator_figures_count_each_step_once():
    """The peak steering rate and the share of steps at the rate limit use one finite
    difference per step (realism.steering_rate): gamma ramps at 3 rad/s for 4 of 8 steps
    of 1 ms, then holds; the first sample (gamma = 0.2 rad at t = 0) is no step at all."""
    import numpy as np

    from orchestrator.cosim.master import RunResult
    from orchestrator.reports.realism import actuator_figures, steering_rate
    t = np.arange(9) * 1e-3
    gamma = 0.2 + np.minimum(np.arange(9), 4) * 3e-3
    zero = np.zeros(9)
    cols = {"time": t, "plant.gamma": gamma, "plant.v_L": zero + 0.5, "plant.v_R": zero - 0.7,
            "plant.phi_h_dot": zero + 1.5, "pi_left.M": zero + 15.0, "pi_right.M": zero}
    big = 1.7976931348623157e308
    r = RunResult(columns=list(cols), data=np.column_stack(list(cols.values())), completed=True,
                  reason="finished", t_end=8e-3, monitor=("planner", "e_gui", 0.4),
                  parameters={"plant": {"gamma_rate_max": 3.0, "gamma_min": -big, "gamma_max": big},
                              "pi_left": {"M_max": 15.0}})
    assert steering_rate(r) == pytest.approx([3.0] * 4 + [0.0] * 4, abs=1e-9)
    fig = actuator_figures(r)
    assert fig["bind"]["steering rate"] == 0.5  # 4 of the 8 steps, not 5 of 9 with a 0/0
    assert fig["bind"]["torque"] == 1.0 and fig["bind"]["steering stop"] is None
    assert fig["wheel_speed_max"] == 0.7 and fig["yaw_rate_max"] == 1.5
