"""The master's multi-rate stepping and its bounded recording (orchestrator/cosim/master.py).

A probe FMU (tests/cosim/rate_fmu/rate_probe.py) reports, after each doStep, the end time and
the step size it was given, the input it read and how often it was stepped. A chain
fast -> slow -> after of three probes shows what a block with ``every = N`` sees and
what the blocks around it see.
"""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cosim import stepping
from orchestrator.cosim.master import simulate
from orchestrator.cosim.system import Component, Connection, System
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.outputs.results import run_record, write_csv

# every test here runs with the C kernel and with the Python loop
pytestmark = pytest.mark.usefixtures("both_loops")

PROBE_SRC = Path(__file__).resolve().parent / "rate_fmu" / "rate_probe.py"
H = 1e-3


@pytest.fixture(scope="session")
def probe_fmu(tmp_path_factory):
    """RateProbe.fmu built from tests/cosim/rate_fmu in a subprocess."""
    out = tmp_path_factory.mktemp("rate_fmu")
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(PROBE_SRC),
                    "-d", str(out), "--no-external-tool"], check=True, capture_output=True, cwd=out)
    return out / "RateProbe.fmu"


def probe_system(fmu, every, step=H, stop=0.05, coupling="gs", all_every=None):
    rates = {"fast": 1, "slow": every, "after": 1} if all_every is None else \
        dict.fromkeys(("fast", "slow", "after"), all_every)
    comps = {n: Component(n, str(fmu), every=e) for n, e in rates.items()}
    comps["fast"].parameters["u"] = 0.0  # the head of the chain: its input held (nothing feeds it)
    conns = [Connection("fast", "t_end", "slow", "u"), Connection("slow", "t_end", "after", "u")]
    return System(components=comps, connections=conns, loop_breakers=(), step=step, stop=stop,
                  coupling=coupling, monitor=("none", "none", math.inf), label="probe")


def test_slow_block_steps_every_n_with_n_times_the_step_and_holds_its_outputs(probe_fmu):
    r = simulate(probe_system(probe_fmu, 5))
    assert r.completed and len(r.data) == 50
    n = np.arange(50)  # row n = after base step n, at t = (n + 1) h
    k = n // 5  # the slow block's last step started at base step 5k
    # the step size handed to the slow FMU is every*h, bit for bit as the master computes it
    assert np.all(r.column("slow.h_seen") == 5 * H)
    assert np.all(r.column("fast.h_seen") == H)
    # stepped once per 5 base steps, at n = 0, 5, 10, ...: 10 doStep calls in 50 base steps
    assert np.array_equal(r.column("slow.steps"), k + 1.0)
    assert np.array_equal(r.column("fast.steps"), n + 1.0)
    # its outputs are held between its steps: t_end of its last step, 1e-12 s for round-off
    assert r.column("slow.t_end") == pytest.approx((k + 1) * 5 * H, abs=1e-12)
    # Gauss-Seidel: at base step 5k it reads the fast block's output of that same step
    assert r.column("slow.u_seen") == pytest.approx((5 * k + 1) * H, abs=1e-12)
    # the block after it reads the held value at every base step
    assert np.array_equal(r.column("after.u_seen"), r.column("slow.t_end"))
    assert r.every == {"fast": 1, "slow": 5, "after": 1}
    assert run_record(r, {})["every"] == {"fast": 1, "slow": 5, "after": 1}  # into metrics.json


def test_jacobi_slow_block_reads_the_previous_point_and_publishes_when_its_step_ends(probe_fmu):
    r = simulate(probe_system(probe_fmu, 5, coupling="jacobi"))
    n = np.arange(50)  # row n = after base step n, at t = (n + 1) h
    done = (n + 1) // 5  # slow steps completed by t = (n + 1) h
    # its outputs appear at the communication point where its 5h step ends (as in libcosim)
    # and are held until the next one: 0 (start value) before the first end at 5h
    assert r.column("slow.t_end") == pytest.approx(done * 5 * H, abs=1e-12)
    assert np.array_equal(r.column("slow.steps"), done.astype(float))
    # the step that started at 5j read the fast block's output of the previous point, t = 5j h
    seen = np.where(done > 0, 5 * (done - 1) * H, 0.0)
    assert r.column("slow.u_seen") == pytest.approx(seen, abs=1e-12)
    # the block after it reads, one base step later, what the slow block had published
    assert np.array_equal(r.column("after.u_seen")[1:], r.column("slow.t_end")[:-1])


def test_jacobi_every_n_everywhere_equals_a_base_step_n_times_longer(probe_fmu):
    a = simulate(probe_system(probe_fmu, None, step=H, stop=0.06, coupling="jacobi", all_every=3))
    b = simulate(probe_system(probe_fmu, None, step=3 * H, stop=0.06, coupling="jacobi", all_every=1))
    # at the communication points of b (rows 2, 5, 8, ... of a) both runs agree, up to the
    # rounding of n*h + 3h against m*(3h) + 3h (1e-15 s, tolerance 1e-12)
    assert a.data[2::3] == pytest.approx(b.data, abs=1e-12)


def test_every_n_everywhere_equals_a_base_step_n_times_longer(probe_fmu):
    a = simulate(probe_system(probe_fmu, None, step=H, stop=0.06, all_every=3))
    b = simulate(probe_system(probe_fmu, None, step=3 * H, stop=0.06, all_every=1))
    # rows 2, 5, 8, ... of a are the communication points of b; values agree up to the
    # rounding of n*h + 3h against m*(3h) + 3h (1e-15 s, tolerance 1e-12)
    assert a.data[2::3] == pytest.approx(b.data, abs=1e-12)
    assert np.array_equal(a.column("slow.steps")[2::3], b.column("slow.steps"))


def test_phase_schedule_and_per_step_check_give_the_same_run(probe_fmu, monkeypatch):
    system = probe_system(probe_fmu, 3, stop=0.054)  # 54 steps: whole steps of 3 and 2
    system.components["after"].every = 2
    scheduled = simulate(system.copy())
    monkeypatch.setattr(stepping, "_schedule", lambda plan, everies, jacobi=False, limit=1000: None)
    checked = simulate(system.copy())  # the path taken when lcm(every) > 1000
    assert np.array_equal(scheduled.data, checked.data)
    assert np.array_equal(checked.column("after.steps"), np.arange(54) // 2 + 1.0)


def test_explicit_every_one_is_the_default_run(fmu_dir):
    default = figure2_system("lemniscate")
    default.stop = 0.2
    explicit = default.copy()
    for comp in explicit.components.values():
        comp.every = 1
    a, b = simulate(default), simulate(explicit)
    assert a.completed and b.completed
    assert np.array_equal(a.data, b.data)  # same code path: bit-identical
    assert set(a.every.values()) == {1}


def test_recording_spills_to_a_file_with_identical_rows_and_csv_bytes(probe_fmu, tmp_path):
    system = probe_system(probe_fmu, 4, stop=0.1)
    in_memory = simulate(system.copy())
    spilled = simulate(system.copy(), chunk_rows=7)  # 100 rows: 14 chunks on disk, 2 in memory
    assert not in_memory.recording.spilled and spilled.recording.spilled
    assert [len(c) for c in spilled.chunks()] == [7] * 14 + [2]
    assert np.array_equal(in_memory.data, spilled.data)
    assert np.array_equal(spilled.column("slow.t_end"), in_memory.column("slow.t_end"))
    assert spilled.data[:, 0] == pytest.approx(np.arange(1, 101) * H, abs=1e-15)
    # the CSV written from the chunks is byte for byte what np.savetxt writes for the array
    write_csv(tmp_path / "chunks.csv", spilled.columns, spilled.chunks())
    with open(tmp_path / "savetxt.csv", "w", newline="\n") as f:
        f.write(",".join(spilled.columns) + "\n")
        np.savetxt(f, in_memory.data, fmt="%.10g", delimiter=",")
    assert (tmp_path / "chunks.csv").read_bytes() == (tmp_path / "savetxt.csv").read_bytes()
    spilled.recording.close()


def test_run_that_stops_early_keeps_exactly_the_finished_rows(probe_fmu):
    system = probe_system(probe_fmu, 1, stop=0.1)
    system.monitor = ("fast", "t_end", 0.0305)  # "track lost" once t_end exceeds 30.5 ms
    r = simulate(system, chunk_rows=8)
    assert r.reason == "track_lost" and r.t_end == pytest.approx(0.031, abs=1e-12)
    assert len(r.data) == 31 and r.data[-1, 0] == pytest.approx(0.031, abs=1e-15)
