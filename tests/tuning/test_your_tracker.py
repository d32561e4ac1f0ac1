"""A tracker of the user's own inside the comparison (#29, point 6): ``trackers --add``
(with a scenario, seeds and ``--tune``) and the sweep's ``controller`` and ``tracker`` axes.

The tracker (tests/tuning/user_tracker_fmu/user_tracker.py) is built by plain pythonfmu, no project
code; every number the commands write is compared with runs made here by ``simulate``.
"""

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator import ConfigError, simulate, sweep
from orchestrator.reports.trackers import run_trackers
from orchestrator.tuning import ga
from orchestrator.tuning.tune import TRACKER, tune

ROOT = Path(__file__).resolve().parents[2]
SRC = Path(__file__).resolve().parent / "user_tracker_fmu" / "user_tracker.py"
STOP = 2.0  # [s] short runs: the rows differ already


@pytest.fixture(scope="session")
def mine(tmp_path_factory):
    """UserTracker.fmu, built by plain pythonfmu in a subprocess."""
    out = tmp_path_factory.mktemp("user_tracker")
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(SRC), "-d", str(out),
                    "--no-external-tool"], check=True, capture_output=True, cwd=out)
    return out / "UserTracker.fmu"


@pytest.fixture
def scenario(tmp_path):
    """A short run with a noisy pose sensor (its seed set per run by --seeds)."""
    path = tmp_path / "short.toml"
    path.write_text(f"stop = {STOP}\nfmus = \"native\"\n\n[parameters.sensor]\n"
                    "sigma_xy = 0.002\nseed = 1\n")
    return path


def cli(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)


def rows_of(path):
    with open(path, newline="") as f:
        return {(r["trajectory"], r["controller"]): r for r in csv.DictReader(f)}


@pytest.mark.subprocess
def test_trackers_add_gives_your_row_the_mean_over_the_seeds(fmu_dir, mine, scenario, tmp_path):
    out = tmp_path / "cmp"
    proc = cli("trackers", "--add", f"mine={mine}", "--curves", "circle", "--scenario", scenario,
               "--seeds", "1", "2", "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = rows_of(out / "trackers.csv")
    assert {c for _, c in rows} >= {"lpc", "pid", "pure-pursuit", "stanley", "mine"}
    assert "mine (yours)" in (out / "TRACKERS.md").read_text()
    for key, replace in (("mine", {"tracker": str(mine)}), ("lpc", {})):
        runs = [simulate("circle", scenario=scenario, controller="lpc", replace=replace,
                         parameters={"sensor.seed": seed}) for seed in (1, 2)]
        mean = math.fsum(r.errors["guidance"]["MAE"] for r in runs) / 2
        assert float(rows[("circle", key)]["guidance.MAE"]) == pytest.approx(mean, rel=1e-9), key
        assert rows[("circle", key)]["seeds"] == "2"
    # the user's row is the user's tracker (K = 3), not the LPC (K = 1.5)
    assert rows[("circle", "mine")]["gains"] == "K=3 a=0.08"
    assert rows[("circle", "mine")]["guidance.MAE"] != rows[("circle", "lpc")]["guidance.MAE"]


def test_trackers_tune_uses_the_built_in_rows_budget_and_fitness(fmu_dir, mine, scenario,
                                                                  tmp_path, monkeypatch):
    """--tune LABEL.K=LOW:HIGH: the user's K is what tune() finds with ga.DEFAULTS (made
    small here to stay quick), and the row runs with it."""
    monkeypatch.setitem(ga.DEFAULTS, "population", 4)
    monkeypatch.setitem(ga.DEFAULTS, "generations", 1)
    said = []
    rows = run_trackers(curves=("circle",), out=tmp_path / "cmp", add={"mine": mine},
                        tune={"mine": {"K": (0.5, 6.0)}}, scenario=scenario, workers=0,
                        log=said.append)
    assert any("K in [0.5, 6]; population 4, 1 generations, seed 1;" in m for m in said), said
    alone = tune(TRACKER, "circle", out=tmp_path / "alone", bounds={"K": (0.5, 6.0)}, workers=0,
                 progress=False, log=lambda m: None, scenario=scenario,
                 replace={"tracker": str(mine)})
    assert alone["evaluations"] <= 4 * 2 and alone["config"]["population"] == 4
    row = next(r for r in rows if r["controller"] == "mine")
    assert row["gains"]["K"] == alone["best"]["K"] != 3.0
    run = simulate("circle", scenario=scenario, replace={"tracker": str(mine)},
                   parameters={"tracker.K": alone["best"]["K"]})
    assert row["guidance.MAE"] == run.errors["guidance"]["MAE"]


def test_tune_tracker_needs_bounds_and_names_parameters_of_the_fmu(fmu_dir, mine, tmp_path):
    with pytest.raises(ConfigError, match="needs the bounds of every parameter"):
        tune(TRACKER, "circle", out=tmp_path / "t", workers=0, replace={"tracker": str(mine)})
    with pytest.raises(ConfigError, match="has no parameter 'nope'"):
        tune(TRACKER, "circle", out=tmp_path / "t", workers=0, bounds={"nope": (0, 1)},
             replace={"tracker": str(mine)}, progress=False)


def test_sweep_tracker_and_controller_axes_in_the_api(fmu_dir, mine):
    points = [{"tracker": str(mine), "tracker.K": 2.0}, {"controller": "pid"},
              {"controller": "lpc", "tracker.K": 2.0}]
    table = sweep("circle", grid=points, workers=0, stop=STOP, fmus="native", progress=False)
    expect = [simulate("circle", fmus="native", stop=STOP, replace={"tracker": str(mine)},
                       parameters={"tracker.K": 2.0}),
              simulate("circle", fmus="native", stop=STOP, controller="pid"),
              simulate("circle", fmus="native", stop=STOP, parameters={"tracker.K": 2.0})]
    assert list(table["guidance.MAE"]) == [r.errors["guidance"]["MAE"] for r in expect]
    assert table["tracker"][0] == str(mine) and table["controller"][1] == "pid"
    grid = sweep("circle", grid={"controller": ["lpc", "pid"], "plant.m": [250.0]}, workers=0,
                 stop=STOP, fmus="native", progress=False)
    assert list(grid["controller"]) == ["lpc", "pid"] and grid["completed"].all()


@pytest.mark.subprocess
def test_sweep_grid_of_trackers_on_the_command_line(fmu_dir, mine, tmp_path):
    """--grid tracker=A.fmu,B.fmu --grid controller=lpc: a row per tracker, each the run of
    that tracker (B is A under another name, K set by the FMU's own default)."""
    other = tmp_path / "copy.fmu"
    other.write_bytes(mine.read_bytes())
    out = tmp_path / "sw"
    proc = cli("sweep", "circle", "--grid", f"tracker={mine},{other}", "--grid", "controller=lpc",
               "--grid", "tracker.K=1,3", "--stop", STOP, "--fmus", "native", "--workers", "0",
               "--no-progress", "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["tracker"], r["controller"], r["tracker.K"]) for r in rows] == [
        (str(p), "lpc", k) for p in (mine, other) for k in ("1", "3")]
    for row in rows:
        run = simulate("circle", fmus="native", stop=STOP, replace={"tracker": row["tracker"]},
                       parameters={"tracker.K": float(row["tracker.K"])})
        assert float(row["guidance.MAE"]) == pytest.approx(run.errors["guidance"]["MAE"], rel=1e-9)
    assert rows[0]["guidance.MAE"] != rows[1]["guidance.MAE"]


@pytest.mark.parametrize("point, message", [
    ({"controller": "nope"}, "sweep setting controller = 'nope': expected a controller name"),
    ({"controller": 1.5}, "sweep setting controller = 1.5: expected a controller name"),
    ({"tracker": "/nonexistent/t.fmu"}, "sweep setting tracker = '/nonexistent/t.fmu': no such"),
    ({"tracker": "t.py"}, "expected the path of a tracker FMU"),
])
def test_sweep_axis_values_are_checked_before_anything_runs(fmu_dir, point, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.").replace("(", r"\(")):
        sweep("circle", grid=[point], workers=0, stop=STOP, fmus="native", progress=False)
