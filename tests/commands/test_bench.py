"""Smoke test of ``python -m orchestrator bench --quick`` (about 10 s CPU on the project machine).

Only that the benchmark runs and reports every figure with a sane value: timings are
not asserted (benchmarks are not timed tests; the bench itself checks the targets). The
MAEs it prints are deterministic: they must be those of the same systems simulated here,
in this process, through the master directly (a second route to the same numbers).
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.benchmarking.bench import OUTER
from orchestrator.cosim.master import simulate
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.outputs.metrics import result_metrics

pytestmark = pytest.mark.bench  # tiers.py: not in the fast tier

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def expected_mae_mm(fmu_dir):
    """The MAE [mm] of the bench's default run and of its multi-rate run (outer blocks every
    10 ms), printed to 0.1 um as the bench prints them: simulated here, not copied."""
    default = figure2_system("lemniscate")
    multirate = figure2_system("lemniscate")
    for c in OUTER:
        multirate.components[c].every = 10
    return {name: round(result_metrics(simulate(s, loop="python"))["MAE"] * 1e3, 4)
            for name, s in (("default", default), ("multirate", multirate))}


def number(pattern, text):
    m = re.search(pattern, text)
    assert m, f"no match for {pattern!r} in:\n{text}"
    return float(m.group(1))


def test_bench_quick_reports_every_figure(fmu_dir, tmp_path, expected_mae_mm):
    out_json = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "bench", "--quick", "--json",
                           str(out_json)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    out = proc.stdout
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    loop = number(r"default \(C loop, every 1 ms, FMU default gains\): loop ([\d.]+) s", out)
    rtf = number(r"real-time factor ([\d.]+), [\d.]+ us/step", out)
    assert loop > 0 and abs(rtf - 40.0 / loop) <= 0.01 * rtf + 0.05  # both printed rounded
    # the default run (FMU default gains, the default reading): the MAE of the guidance error
    # of the same system simulated in this process (printed to 0.1 um)
    mae = expected_mae_mm["default"]
    assert number(r"us/step, MAE ([\d.]+) mm", out) == mae
    # the Python loop runs the same FMI calls: the same MAE to the printed digit
    assert number(r"--loop python\): loop [\d.]+ s, [\d.]+ us/step, MAE ([\d.]+) mm", out) == mae
    # one share line per FMU, the shares add up to 100 % (rounding of 6 lines: 0.3 %)
    shares = [float(s) for s in re.findall(r"^\s+\w+\s+[\d.]+ us\s+([\d.]+) %$", out, re.M)]
    assert len(shares) == 6 and abs(sum(shares) - 100.0) <= 0.3
    # the outer loop every 10 ms is a different, deterministic run
    multirate = number(r"outer loop every 10 ms .* MAE ([\d.]+) mm \(finished\)", out)
    assert multirate == expected_mae_mm["multirate"] and multirate != mae
    floor = number(r"FMI floor .*raw calls from C: ([\d.]+) us/step", out)
    ratio = number(r"trivial FMUs: [\d.]+ us/step = ([\d.]+) x floor", out)
    multiple = number(r"real system: [\d.]+ us/step = ([\d.]+) x floor", out)
    assert floor > 0 and 0.3 < ratio < 10 and multiple > ratio * 0.5
    # the same calls from a Python loop cost more than from C (ctypes per call)
    py_floor = number(r"raw ctypes calls from a Python loop ([\d.]+) us/step", out)
    assert py_floor > floor
    assert number(r"peak RSS, 5 s run .*: ([\d.]+) MB", out) > 10
    # the animation render: 4 s at 25 fps are floor((4.000 - 0.001) * 25) + 1 = 100 frames
    frames = number(r"animation: 4 s lemniscate, GIF at 25 fps: (\d+) frames rendered", out)
    render = number(r"frames rendered in ([\d.]+) s", out)
    assert frames == 100 and render > 0
    # --json holds the same figures unrounded, the targets and the versions
    rec = json.loads(out_json.read_text())
    fig = rec["figures"]
    assert round(fig["loop_s"], 3) == loop and round(fig["mae_m"] * 1e3, 4) == mae
    assert round(fig["floor_us"], 1) == floor and round(fig["master_ratio"], 2) == ratio
    assert set(fig["components_us"]) == {"planner", "tracker", "ik", "pi_left", "pi_right", "plant"}
    assert rec["met"]["loop_s"] == (fig["loop_s"] <= rec["targets"]["loop_s"])
    assert fig["animation_frames"] == 100 and round(fig["animation_render_s"], 1) == render
    assert rec["met"]["animation_s"] == (fig["animation_render_s"] * 10 <= 30.0)  # per 1000
    assert rec["versions"]["pythonfmu"] == "0.7.0" and "command" in rec


def test_bench_quick_reports_the_native_figures(fmu_dir, tmp_path):
    """The native lines of the same --quick run: the native run's MAE is the pythonfmu
    system's (bit-identical runs), the monolithic loop gives the same tracking errors, and
    --json holds the figures and the native targets."""
    out_json = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "bench", "--quick", "--no-stock",
                           "--json", str(out_json)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    out = proc.stdout
    assert proc.returncode == 0, proc.stderr
    loop = number(r"native FMUs \(C loop\): loop ([\d.]+) s", out)
    assert "identical to the pythonfmu system's" in out
    # the same MAE as the pythonfmu system's default run printed above (bit-identical runs)
    assert number(r"native FMUs .* MAE ([\d.]+) mm", out) == \
        number(r"FMU default gains\): loop .* MAE ([\d.]+) mm", out)
    assert re.search(r"per FMU \(ns/step, instrumented pass\): (\w+ \d+(, )?){6}$", out, re.M)
    assert "tracking errors identical to the FMU system's" in out
    rec = json.loads(out_json.read_text())
    fig = rec["figures"]
    assert round(fig["native_loop_s"], 4) == loop and fig["monolithic_equal"] is True
    assert rec["met"]["native_loop_s"] == (fig["native_loop_s"] <= rec["targets"]["native_loop_s"])
    assert fig["native_floor_us"] > 0 and fig["native_master_us"] > 0


def test_bench_fmus_picks_the_set_it_measures(fmu_dir, tmp_path, expected_mae_mm):
    """--fmus native measures only the native set (no pythonfmu loop, floor or memory lines,
    no comparison with a run it did not make); --fmus python leaves the native lines out."""
    out_json = tmp_path / "native.json"
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "bench", "--quick", "--fmus",
                           "native", "--json", str(out_json)], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    # the native set runs the same system bit for bit: the pythonfmu system's MAE
    assert number(r"native FMUs .* MAE ([\d.]+) mm", out) == expected_mae_mm["default"]
    assert "FMU default gains" not in out and "FMI floor (trivial" not in out
    assert "pythonfmu system's" not in out and "peak RSS" not in out
    rec = json.loads(out_json.read_text())
    assert "loop_s" not in rec["figures"] and set(rec["met"]) == {"native_loop_s"}
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "bench", "--quick", "--fmus",
                           "python", "--no-stock"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "native FMUs" not in proc.stdout and "FMU default gains" in proc.stdout


def test_fmi_bench_runs_both_versions_and_decides_from_the_digests(fmu_dir):
    """`dev fmi-bench` (#32) on the native set over 0.5 s: both loops and every FMU appear
    with positive times, and the verdict is computed from the bytes of every run: yes here
    (the FMI 3.0 run is the FMI 2.0 run byte for byte), NO and exit 1 when the figures hold
    two different digests."""
    from orchestrator.benchmarking import bench_fmi
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "dev", "fmi-bench", "--fmus",
                           "native", "--repeat", "1", "--stop", "0.5"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "native FMUs, 500 steps" in out and "python FMUs" not in out
    for loop in ("C kernel", "Python loop"):
        a, b = (float(x) for x in re.search(loop + r" *: FMI 2.0 +([\d.]+) s, FMI 3.0 +([\d.]+) s",
                                            out).groups())
        assert a > 0 and b > 0
    rows = re.findall(r"^    (\w+) +([\d.]+) +([\d.]+) +([\d.]+)$", out, re.M)
    assert {r[0] for r in rows} == {"planner", "tracker", "ik", "pi_left", "pi_right", "plant"}
    assert "the same bytes: yes (1 + 1 digests" in out
    figures = {"steps": 10, "2": {"c": [1.0], "python": [2.0], "digests": ["a" * 64],
                                  "components_us": {"plant": 1.0}},
               "3": {"c": [1.5], "python": [2.5], "digests": ["b" * 64],
                     "components_us": {"plant": 2.0}}}
    lines, same = bench_fmi.report("native", figures)
    assert not same and "the same bytes: NO" in lines[-1]
    assert "1.50" in lines[1] and "    plant          1.00     2.00   2.00" in lines
    figures["3"]["digests"] = ["a" * 64]
    assert bench_fmi.report("native", figures)[1]


def test_fmi_bench_times_another_tracker_and_the_sensor_and_refuses_a_bad_one(fmu_dir):
    """--controller and --sensor choose the run (the Stanley tracker and the pose sensor are
    timed per FMU too, and compared bytes again); a controller that does not exist is the
    run setting's one-line error before anything is built or run."""
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "dev", "fmi-bench", "--fmus",
                           "native", "--repeat", "1", "--stop", "0.2", "--controller", "stanley",
                           "--sensor"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "native FMUs, 200 steps of the lemniscate with stanley and the pose sensor:" in proc.stdout
    rows = {r for r in re.findall(r"^    (\w+) +[\d.]+ +[\d.]+ +[\d.]+$", proc.stdout, re.M)}
    assert {"tracker", "sensor"} <= rows, proc.stdout
    assert "the same bytes: yes" in proc.stdout
    bad = subprocess.run([sys.executable, "-m", "orchestrator", "dev", "fmi-bench", "--controller",
                          "lqr"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and "unknown controller 'lqr'" in bad.stderr, bad.stderr
