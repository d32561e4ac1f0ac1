"""Sweeps (orchestrator/tuning/sweep.py): each row is the run ``simulate`` gives for that
point (two routes: the sweep reuses reset FMU instances, ``simulate`` instantiates fresh
ones, so bitwise equality also checks that a reset instance starts afresh), in the grid's
order, on local processes and Dask alike; a failing point is a row."""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator import ConfigError, simulate, sweep

ROOT = Path(__file__).resolve().parents[2]
STOP = 1.0  # [s] short runs: what is compared is the equality, not the tracking
GRID = {"tracker.K": [1.0, 2.5], "plant.m": [200.0, 300.0]}


def fresh(point, **options):
    return simulate("lemniscate", stop=STOP, parameters=point, **options)


def check_rows(table, points, **options):
    for row, point in zip(table.to_dict("records"), points):
        assert {k: row[k] for k in point} == point  # the order of the points
        run = fresh(point, **options)
        assert row["completed"] == run.completed and row["reason"] == run.reason
        for definition in ("guidance", "tracking"):
            for k, v in run.errors[definition].items():
                assert row[f"{definition}.{k}"] == v, (point, definition, k)  # bitwise


def test_grid_rows_are_the_runs_of_their_points_in_order(fmu_dir):
    table = sweep("lemniscate", GRID, workers=0, fmus="native", stop=STOP, progress=False)
    points = [{"tracker.K": k, "plant.m": m} for k in GRID["tracker.K"] for m in GRID["plant.m"]]
    assert len(table) == 4
    check_rows(table, points, fmus="native")
    assert table["guidance.MAE"].nunique() == 4  # each point really ran with its settings


@pytest.mark.cluster
def test_dask_workers_give_the_same_table(fmu_dir):
    local = sweep("lemniscate", GRID, workers=0, fmus="native", stop=STOP, progress=False)
    dask = sweep("lemniscate", GRID, workers=2, chunk=1, fmus="native", stop=STOP,
                 progress=False)
    assert dask.attrs["where"].startswith("2 Dask worker")
    assert local.equals(dask)


def test_reused_pythonfmu_instances_start_afresh(fmu_dir):
    points = [{"tracker.K": 2.5}, {"tracker.K": 1.0}, {"tracker.K": 2.5}]
    table = sweep("lemniscate", points, workers=0, stop=STOP, progress=False)
    check_rows(table, points)


@pytest.fixture(scope="module")
def stateless_pi(fmu_dir, tmp_path_factory):
    """StatelessPi.fmu built from tests/tuning/stateless_fmu with stock pythonfmu (no state support
    declared, a private integral)."""
    out = tmp_path_factory.mktemp("stateless_fmu")
    src = Path(__file__).resolve().parent / "stateless_fmu" / "stateless_pi.py"
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", str(out),
                    "--no-external-tool"], check=True, capture_output=True, cwd=out)
    return out / "StatelessPi.fmu"


@pytest.mark.subprocess
def test_an_fmu_without_state_support_is_never_restored(stateless_pi):
    """Issue 30, item 2: the warm pool restored the FMU state of a component whose FMU says
    it cannot (canGetAndSetFMUstate="false"); its private integral carried over from point to
    point. Now such a component runs cold: two identical points give the same row, and each
    row is the ``run`` of its point."""
    from orchestrator.cosim import warm
    from orchestrator.cosim.fmi import FmuFile
    assert not warm.poolable(FmuFile(stateless_pi))
    options = {"fmus": "native", "replace": {"pi_left": str(stateless_pi)}}
    points = [{"plant.m": 250.0}, {"plant.m": 300.0}, {"plant.m": 300.0}]
    table = sweep("lemniscate", points, workers=0, stop=STOP, progress=False, **options)
    rows = table.to_dict("records")
    metrics = [c for c in table.columns if c.startswith(("guidance.", "tracking."))]
    assert [rows[1][c] for c in metrics] == [rows[2][c] for c in metrics]  # bitwise
    check_rows(table, points, **options)
    assert "pi_left" not in warm.pool()._entries and "pi_right" in warm.pool()._entries
    warm.pool().close()


def test_a_failing_point_is_a_row(fmu_dir):
    points = [{"plant.m": -1.0}, {"tracker.K": 1.5}, {"tracker.K": 0.2}]
    table = sweep("lemniscate", points, workers=0, fmus="native", stop=STOP, e_max=0.01,
                  progress=False)
    rows = table.to_dict("records")
    assert rows[0]["completed"] is False and rows[0]["reason"] == "rejected"
    assert "m must be" in rows[0]["message"] and math.isnan(rows[0]["guidance.MAE"])
    assert rows[1]["completed"] is True  # K = 1.5 keeps the guidance error under 1 cm
    assert rows[2]["reason"] == "track_lost" and rows[2]["t_end"] < STOP  # K = 0.2 does not


class Unreadable:
    """``n`` grid values that must not be read (their count is enough to refuse them)."""

    def __init__(self, n):
        self.n = n

    def __len__(self):
        return self.n

    def __iter__(self):
        raise AssertionError("the values of a grid beyond the bound were read")


def bounded_values(n):
    """An iterator of ``n`` values that fails once more than the bound have been read."""
    from orchestrator.tuning.sweep import MAX_POINTS
    for i in range(n):
        if i > MAX_POINTS:
            raise AssertionError("an iterator was read past the bound")
        yield float(i)


@pytest.mark.parametrize("grid, match", [
    ({"tracker.k": [1.0]}, "has no parameter 'k'"),
    ({"plant.m": [1.0, "x"]}, "is not a number"),
    ({"plant.m": []}, "at least one value"),
    ({"nobody.m": [1.0]}, "unknown component 'nobody'"),
    ([], "non-empty list"),
    # issue 30, item 8: the curve is the sweep's own (its trajectory), not a setting
    ({"tracker.K": [1.0], "planner.curve": [3, 1]},
     r"sweep setting planner.curve = 1 contradicts the trajectory lemniscate \(planner.curve 3\)"),
    # issue 30, item 11: refused before a point, or a value of an iterator, is made (the
    # values below cannot be read: made, they fail the test at once instead of filling memory)
    ({"tracker.K": Unreadable(10**9)}, r"the grid has 1000000000 points \(tracker.K 1000000000\), "
                                       "more than the bound of 100000"),
    ({"tracker.K": Unreadable(1000), "plant.m": Unreadable(1000)}, "the grid has 1000000 points"),
    ({"tracker.K": bounded_values(10**6)}, r"grid\['tracker.K'\] has more than 100000 values"),
    ([{"nobody.K": 1.0}] * 100_001, "the grid has 100001 points, more than the bound"),
])
def test_bad_settings_are_refused_before_anything_runs(fmu_dir, grid, match):
    with pytest.raises(ConfigError, match=match):
        sweep("lemniscate", grid, workers=0, fmus="native", stop=STOP, progress=False)


@pytest.mark.subprocess
def test_sweep_command_writes_the_table_and_the_plot(fmu_dir, tmp_path):
    out = tmp_path / "sw"
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "sweep", "lemniscate",
                           "--fmus", "native", "--stop", str(STOP), "--workers", "0",
                           "--grid", "tracker.K=1:2:3", "--grid", "plant.m=200,300",
                           "--no-progress", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = (out / "sweep.csv").read_text().splitlines()
    assert lines[0].startswith("tracker.K,plant.m,completed,reason")
    assert [ln.split(",")[:2] for ln in lines[1:]] == [
        [k, m] for k in ("1", "1.5", "2") for m in ("200", "300")]
    assert (out / "sweep.png").stat().st_size > 1000
    assert json.loads((out / "sweep.json").read_text())["points"] == 6


@pytest.mark.bench
def test_sweep_bench_prints_the_rate_and_its_verdict(fmu_dir):
    from orchestrator.tuning.sweep_bench import GOAL, sweep_bench
    lines = []
    row = sweep_bench(points=3, workers=0, out=lines.append)
    assert row["completed"] == 3
    assert row["points_per_s"] == 3 / row["wall_s"]
    assert row["met"] == (row["points_per_s"] >= GOAL)  # the verdict follows from the number
    assert f"{row['points_per_s']:.1f} points/s" in lines[0]
    assert ("met" if row["met"] else "missed") in lines[0]


def test_an_interrupted_sweep_raises_with_the_finished_rows(fmu_dir, monkeypatch):
    """Issue 30, item 3 (the library): SIGINT in the third point's run (which then ends
    ``interrupted``) stops the sweep with SweepInterrupted holding the two finished rows."""
    from orchestrator.cosim import master
    from orchestrator.tuning.sweep import SweepInterrupted
    real, calls = master.simulate, []

    def signalled_third(system, **kw):
        calls.append(system)
        if len(calls) == 3:  # Ctrl-C once every FMU is initialised, before the first step
            kw["progress"] = lambda done, total: signal.raise_signal(signal.SIGINT)
        return real(system, **kw)
    monkeypatch.setattr(master, "simulate", signalled_third)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # whatever the caller's
    try:
        points = [{"tracker.K": k} for k in (1.0, 1.5, 2.0, 2.5)]
        with pytest.raises(SweepInterrupted) as info:
            sweep("lemniscate", points, workers=0, fmus="native", stop=STOP, progress=False)
    finally:
        signal.signal(signal.SIGINT, previous)
    monkeypatch.undo()
    assert info.value.total == 4 and len(calls) == 3
    table = info.value.table
    assert list(table["tracker.K"]) == [1.0, 1.5] and table["completed"].all()
    check_rows(table, points[:2], fmus="native")


def _signal_after_progress(proc, total, at_least, sig):
    """Send ``sig`` once the progress bar on the process's stderr shows ``at_least`` of the
    ``total`` points finished; the number it showed."""
    import re
    seen, shown = "", 0
    while shown < at_least:
        c = proc.stderr.read(1)
        assert c, seen
        seen += c
        counts = re.findall(rf"\| *(\d+)/{total} ", seen)
        shown = int(counts[-1]) if counts else 0
    time.sleep(0.5)  # into the next point's run (in this process: about 1 s)
    proc.send_signal(sig)
    return shown


@pytest.mark.subprocess
@pytest.mark.parametrize("workers, sig, stop, total, at_least", [
    # in this process: each point (native, 200 s: about 1 s) is kept as it finishes, and
    # the signal lands inside a point's run
    ("0", signal.SIGINT, "200", 30, 2),
    ("0", signal.SIGTERM, "200", 30, 2),
    # two Dask workers: batches of up to 4 chunks of 10 points (20 s: about 0.15 s each); the
    # signal lands in the second batch or a later one
    ("2", signal.SIGINT, "20", 120, 10),
])
def test_an_interrupted_sweep_command_keeps_every_finished_point(fmu_dir, tmp_path, workers,
                                                                 sig, stop, total, at_least):
    """Issue 30, items 3 and 4: ``sweep --workers 0`` ran every point through Ctrl-C and
    SIGTERM (exit 0, the interrupted point a row); ``--workers 2`` lost every finished point
    with "Task exception was never retrieved" tracebacks. Now the finished points' rows are
    kept in ``<out>.partial/``, ``<out>`` (an earlier sweep) is unchanged, one line says so,
    exit 130."""
    out = tmp_path / "sw"
    out.mkdir()
    (out / "sweep.csv").write_text("earlier\n")
    (out / ".agv-cosim").write_text('{"written_by": "agv-cosim", "entries": ["sweep.csv"]}')
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "sweep", "lemniscate", "--fmus", "native",
         "--stop", stop, "--e-max", "inf", "--workers", workers,
         "--grid", f"tracker.K=1:2:{total}",
         "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    shown = _signal_after_progress(proc, total, at_least, sig)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "never retrieved" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if "sweep points finished" in ln]
    assert len(lines) == 1 and "sw.partial/ (sw/ is unchanged)" in lines[0], stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    partial = tmp_path / "sw.partial"
    kept = json.loads((partial / "sweep.json").read_text())
    rows = (partial / "sweep.csv").read_text().splitlines()[1:]
    assert kept["interrupted"] is True and kept["of"] == total
    assert kept["points"] == len(rows) and shown <= len(rows) < total
    assert f"interrupted: {len(rows)} of {total} sweep points finished" in lines[0]
    grid = [f"{k:.10g}" for k in kept["grid"]["tracker.K"]]
    ks = [r.split(",")[0] for r in rows]
    assert all(r.split(",")[1:3] == ["True", "finished"] for r in rows)  # no interrupted row
    if workers == "0":
        assert ks == grid[:len(ks)]  # every point before the signal, in order
    else:
        assert ks == [k for k in grid if k in ks]  # whole chunks, in the grid's order


@pytest.mark.cluster
def test_an_interrupted_dask_batch_keeps_what_finished(fmu_dir, capfd):
    """Issue 30, item 4, in the evaluator: Ctrl-C while a batch runs on Dask cancels the rest
    and raises Interrupted with the items that finished (client.gather lost them, and left
    its cancelled waits to print "Task exception was never retrieved")."""
    import gc
    import threading

    from orchestrator.config import make_system
    from orchestrator.tuning.evaluators import Interrupted, evaluator
    from orchestrator.tuning.sweep import run_chunk
    system = make_system("lemniscate", fmus="native", stop=2000.0, e_max=math.inf)
    quick, slow = {"plant.m": -1.0}, {"tracker.K": 1.5}  # rejected at once; about 15 s
    items = [("auto", [(i, p)]) for i, p in enumerate((quick, quick, slow, slow))]
    ev = evaluator(system, run_chunk, workers=2)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(6.0, signal.raise_signal, (signal.SIGINT,))
    caught = None
    try:
        timer.start()
        ev(items)
    except KeyboardInterrupt as exc:  # (a plain one would stop pytest)
        caught = exc
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
        ev.close()
    gc.collect()
    assert isinstance(caught, Interrupted), repr(caught)
    assert sorted(caught.done) == [0, 1]
    assert [r[0][1]["reason"] for r in caught.done.values()] == ["rejected"] * 2
    err = capfd.readouterr().err
    assert "never retrieved" not in err and "Traceback" not in err, err
