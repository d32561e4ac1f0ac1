"""GA tuning command: bad input, resume after interruption, determinism, a real Dask cluster
(scheduler and worker as separate processes on 127.0.0.1), the gains files, and the
committed gains / poorly tuned scenario in closed loop."""

import os
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

import orchestrator.tuning.fitness as fitness
from orchestrator.cli import main
from orchestrator.paths import ROOT

TINY = ["--population", "4", "--generations", "2", "--stop", "0.5", "--seed", "5"]  # seed 5: every generation simulates


def one_line_error(capsys, code, argv):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == code, err
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("argv,words", [
    (["tune", "pid", "--bounds", "Kp=10:1"], "expected LOW < HIGH, got low 10 and high 1"),
    (["tune", "pid", "--bounds", "Kq=0:1"], "unknown gain 'Kq'"),
    (["tune", "pid", "--population", "1"], "population must be an integer >= 2, got 1"),
    (["tune", "lqr"], "invalid choice: 'lqr'"),
    (["tune", "pid", "--trajectory", "square"], "unknown trajectory 'square'"),
    (["tune", "pid", "--controller", "lpc"], "tune pid tunes the PID tracker"),
    (["tune", "pi", "--gains", "/nonexistent/gains.toml"], "gains file not found: /nonexistent/gains.toml"),
    (["run", "circle", "--controller", "pid", "--gains", "/nonexistent/g.toml"], "gains file not found"),
    (["run", "circle", "--controller", "lqr"], "invalid choice: 'lqr'"),
])
def test_bad_input_is_a_one_line_error_with_exit_2(capsys, tmp_path, argv, words):
    err = one_line_error(capsys, 2, argv + ["--out", str(tmp_path / "o"), "--gains-out", "none"]
                         if argv[0] == "tune" else argv + ["--out", str(tmp_path / "o")])
    assert words in err
    assert not (tmp_path / "o").exists()  # nothing written


def test_unreadable_and_incomplete_gains_files(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[pid.circle\nKp = 1\n")
    assert "is not valid TOML" in one_line_error(capsys, 2, ["run", "circle", "--gains", str(bad)])
    partial = tmp_path / "partial.toml"
    partial.write_text("[pid.circle]\nKp = 1.0\nKi = 2.0\n")
    err = one_line_error(capsys, 2, ["run", "circle", "--controller", "pid", "--gains", str(partial)])
    assert "[pid.circle].Kd must be a finite number, got None" in err
    err = one_line_error(capsys, 2, ["run", "ellipse", "--controller", "pid", "--gains", str(partial)])
    assert "has no [pid.ellipse] table" in err


def test_gains_presets_reach_the_system():
    """--gains paper applies Table 2; the default (tuned) applies gains/tuned.toml; --set wins."""
    import tomllib

    from orchestrator.config import make_system
    tracker = make_system("ellipse", controller="pid", gains="paper").components["tracker"].parameters
    assert tracker == {"Kp": 12.4902, "Ki": 1.4421, "Kd": 2.2661}
    tuned = tomllib.loads((ROOT / "gains" / "tuned.toml").read_text())
    system = make_system("circle", controller="pid", parameters={"tracker.Kd": 0.5})
    assert system.components["tracker"].parameters["Kp"] == tuned["pid"]["circle"]["Kp"]
    assert system.components["tracker"].parameters["Kd"] == 0.5
    if "pi" in tuned:  # the tuned PI gains are the default for every run
        assert system.components["pi_left"].parameters["Kp"] == tuned["pi"]["Kp"]


def tune_argv(out, *extra):
    return ["tune", "pid", "--trajectory", "circle", *TINY, "--out", str(out),
            "--gains-out", str(gains_file(out)), *extra]


def gains_file(out):
    """Where a test tuning writes its gains: beside its output directory."""
    return out.parent / f"{out.name}-gains.toml"


def test_resume_after_interruption_redoes_no_finished_generation(capsys, tmp_path, fmu_dir, monkeypatch):
    """A tuning interrupted after generation 0 resumes from its checkpoint and ends exactly
    where an uninterrupted run with the same seed ends."""
    full = tmp_path / "full"
    assert main(tune_argv(full, "--workers", "0")) == 0
    reference = (full / "history.csv").read_text()
    rows = [r.split(",") for r in reference.splitlines()[1:]]
    new_per_gen = [int(r[1]) for r in rows]  # simulations run in generations 0, 1, 2
    assert len(rows) == 3 and new_per_gen[0] == 4

    calls = []
    real = fitness.evaluate_genes

    def counting(system, item):
        calls.append(item[1])
        if stop_after is not None and len(calls) > stop_after:
            raise KeyboardInterrupt
        return real(system, item)

    monkeypatch.setattr(fitness, "evaluate_genes", counting)
    part = tmp_path / "part"
    assert sum(new_per_gen[1:]) > 0  # later generations simulate something
    stop_after = new_per_gen[0]  # interrupt at the first simulation after generation 0
    assert main(tune_argv(part, "--workers", "0")) == 130
    assert "checkpointed" in capsys.readouterr().err
    assert not (part / "history.csv").exists()  # outputs only at the end
    calls.clear()
    stop_after = None
    assert main(tune_argv(part, "--workers", "0", "--resume")) == 0
    assert len(calls) == sum(new_per_gen[1:])  # generation 0 was not simulated again
    assert (part / "history.csv").read_text() == reference
    # a checkpoint with other settings is refused, not silently mixed
    capsys.readouterr()
    err = one_line_error(capsys, 2, tune_argv(part, "--workers", "0", "--resume", "--seed", "7"))
    assert "seed differ" in err


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_unreachable_scheduler_fails_fast(capsys, tmp_path, fmu_dir):
    port = _free_port()  # nothing listens there
    t0 = time.monotonic()
    rc = main(tune_argv(tmp_path, "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "2"))
    wall = time.monotonic() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert err[-1].startswith(f"error: cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 2 s")
    assert wall < 20.0  # bounded: 2 s connect timeout plus start-up, far below a hang


@contextmanager
def dask_processes(tmp_path, workers=1, nanny=True):
    """A real `dask scheduler` and ``workers`` `dask worker` processes on 127.0.0.1; yields
    ``(address, processes)`` with the scheduler first. Each worker runs in an empty
    directory: the FMUs can reach it only through Dask."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    bindir = Path(sys.executable).parent
    dask = [str(bindir / "dask")] if (bindir / "dask").exists() else [sys.executable, "-m", "distributed.cli.dask_spec"]
    logs = tmp_path / "logs"
    logs.mkdir()
    procs = []
    try:
        procs.append(subprocess.Popen(
            dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=open(logs / "scheduler.log", "w"), stderr=subprocess.STDOUT, env=env))
        for k in range(workers):
            wdir = tmp_path / f"worker-cwd-{k}"
            wdir.mkdir()
            procs.append(subprocess.Popen(
                dask + ["worker", addr, "--nthreads", "1", "--no-dashboard",
                        "--local-directory", str(wdir)] + ([] if nanny else ["--no-nanny"]),
                stdout=open(logs / f"worker{k}.log", "w"), stderr=subprocess.STDOUT, env=env, cwd=wdir))
        from distributed import Client
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(addr, timeout=5, set_as_default=False) as c:
                    c.wait_for_workers(workers, timeout=max(1, deadline - time.monotonic()))
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
                    raise AssertionError("dask scheduler/worker did not start: "
                                         + (logs / "worker0.log").read_text()[-500:])
                time.sleep(0.5)
        yield addr, procs
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def dask_cluster(tmp_path):
    """A real `dask scheduler` and one `dask worker` on 127.0.0.1, separate processes."""
    with dask_processes(tmp_path) as (addr, _):
        yield addr


@pytest.mark.cluster
def test_tuning_through_an_existing_dask_cluster(capsys, tmp_path, fmu_dir, dask_cluster):
    """Tiny tuning (4 individuals, 2 generations, 0.5 s simulated) through --scheduler; the
    result equals the in-process one (same seed, same result on any number of workers)."""
    remote, local = tmp_path / "remote", tmp_path / "local"
    assert main(tune_argv(remote, "--scheduler", dask_cluster)) == 0
    err = capsys.readouterr().err
    assert f"1 Dask worker(s) at {dask_cluster}" in err
    assert "best" in err and "mean" in err  # the per-generation progress bar
    assert main(tune_argv(local, "--workers", "0")) == 0
    assert (remote / "history.csv").read_text() == (local / "history.csv").read_text()
    for name in ("history.csv", "convergence.png", "checkpoint.json", "best.toml"):
        assert (remote / name).stat().st_size > 0, name
    import tomllib
    g = tomllib.loads(gains_file(remote).read_text())["pid"]["circle"]
    from orchestrator.tuning.ga import DEFAULT_BOUNDS
    assert all(lo <= g[k] <= hi for k, (lo, hi) in DEFAULT_BOUNDS["pid"].items())  # inside the bounds
    assert g["fitness"] < 1.0  # the best of the population completed its 0.5 s


def test_shipped_system_names_no_local_path(fmu_dir):
    from orchestrator.cosim.figure2 import figure2_system
    from orchestrator.tuning.evaluators import pack_fmus
    shipped, blobs = pack_fmus(figure2_system("circle", "pid", fmu_dir))
    for comp in shipped.components.values():
        assert os.sep not in comp.fmu and comp.fmu in blobs


@pytest.mark.slow
def test_committed_gains_complete_40_s_and_poor_scenario_loses_the_track(capsys, tmp_path, fmu_dir):
    """Closed loop: the committed tuned PID gains complete the paper's 40 s on each curve
    (reason finished, max error < e_MAX = 0.40 m); the documented poor preset loses the track."""
    import json
    for curve in ("circle", "ellipse", "lemniscate"):
        out = tmp_path / curve
        rc = main(["run", curve, "--controller", "pid", "--no-plot", "--out", str(out)])
        m = json.loads((out / "metrics.json").read_text())
        assert rc == 0 and m["reason"] == "finished" and m["t_end"] == pytest.approx(40.0), (curve, m["reason"])
        assert m["MAX"] < 0.40
    out = tmp_path / "poor"
    rc = main(["run", "--scenario", str(ROOT / "scenarios" / "pid_poor_lemniscate.toml"),
               "--no-plot", "--out", str(out)])
    m = json.loads((out / "metrics.json").read_text())
    assert rc == 1 and m["reason"] == "track_lost" and m["t_end"] < 40.0
    assert m["MAX"] > 0.40  # the error crossed e_MAX: that is what stopped the run


@pytest.mark.cluster
def test_a_worker_dying_mid_tuning_loses_no_generation(tmp_path, fmu_dir):
    """Two `dask worker` processes; one is killed (SIGKILL) after the first checkpoint. The
    tuning resubmits its lost evaluations to the survivor and ends exactly where an in-process
    run with the same seed ends."""
    with dask_processes(tmp_path, workers=2, nanny=False) as (addr, procs):
        remote, local = tmp_path / "remote", tmp_path / "local"
        argv = ["--population", "6", "--generations", "4", "--stop", "2"]
        tune = subprocess.Popen([sys.executable, "-m", "orchestrator", *tune_argv(remote, *argv),
                                 "--scheduler", addr], cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        while not (remote / "checkpoint.json").exists():
            assert tune.poll() is None, tune.stderr.read()
            time.sleep(0.02)
        procs[1].kill()  # a worker dies in the middle of generation 1
        _, err = tune.communicate(timeout=300)
        assert tune.returncode == 0, err
    subprocess.run([sys.executable, "-m", "orchestrator", *tune_argv(local, *argv),
                    "--workers", "0"], cwd=ROOT, check=True, capture_output=True, timeout=300)
    assert (remote / "history.csv").read_text() == (local / "history.csv").read_text()
    assert len((remote / "history.csv").read_text().splitlines()) == 1 + 5
