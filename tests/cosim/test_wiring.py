"""Wiring by name (orchestrator/cosim/wiring.py): a tracker written outside the project,
with inputs beyond the LPC's and no parameter ``a``, runs in Figure 2 and in an SSD system
with every input fed; an input nothing can feed is refused by name; ``--set`` holds one.

The tracker (tests/cosim/foreign_fmu/foreign_tracker.py) echoes what it read, so each check
compares what it saw with the output it should have read: the planner's in the same step
(Gauss-Seidel: the planner steps first), the plant's of the previous step (the plant is
the loop breaker). Its law is (26) with a = 0.08 m written out, operation for operation as
LpcTracker's, so its run must be bitwise the LPC's: an independent check that nothing else
changed (the planner keeps its own a, the start pose reads it).
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator import ConfigError, simulate
from tests.conftest import error_line

ROOT = Path(__file__).resolve().parents[2]
SRC = Path(__file__).resolve().parent / "foreign_fmu" / "foreign_tracker.py"
STOP = 2.0  # [s] enough for every signal to move (the lemniscate's curvature changes sign)


@pytest.fixture(scope="session")
def foreign(tmp_path_factory):
    """ForeignTracker.fmu, built by plain pythonfmu in a subprocess (not by the project)."""
    out = tmp_path_factory.mktemp("foreign_fmu")
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(SRC), "-d", str(out),
                    "--no-external-tool"], check=True, capture_output=True, cwd=out)
    # a file name that is not the model name: the run's label must name the model
    return (out / "ForeignTracker.fmu").rename(out / "tracker_v2.fmu")


def run_foreign(foreign, **options):
    return simulate("lemniscate", fmus="native", replace={"tracker": str(foreign)}, stop=STOP,
                    **options)


@pytest.mark.parametrize("start", ["axle-tangent", "point-tangent"])
def test_extra_inputs_are_fed_by_name_and_the_run_is_the_lpcs(fmu_dir, foreign, start):
    run = run_foreign(foreign, parameters={"tracker.look": 0.25}, start=start)
    assert run.completed, run.message
    # planner outputs: the same step's value, exactly (nonzero, so 0 = unwired would fail)
    for name in ("kappa_d", "w_d"):
        assert np.abs(run[f"planner.{name}"]).max() > 0.1
        assert np.array_equal(run[f"tracker.seen_{name}"], run[f"planner.{name}"]), name
    # plant outputs: the previous step's value (the loop breaker), exactly
    for name in ("x_b", "gamma"):
        assert np.array_equal(run[f"tracker.seen_{name}"][1:], run[f"plant.{name}"][:-1]), name
    assert np.all(run["tracker.seen_look"] == 0.25)  # held, never connected
    # no parameter a: the link is skipped, the planner keeps its own (0.08 m), and the start
    # pose (point-tangent reads the controlled point's offset) falls back to it
    assert run.parameters["planner"]["a"] == 0.08
    w = run.result.wiring
    assert "tracker.a -> planner.a" in w["links_skipped"] and not w["links"]
    assert "planner.kappa_d -> tracker.kappa_d (by name)" in w["connections"]
    assert "plant.x_b -> tracker.x_b (by name)" in w["connections"]
    assert w["held"] == {"tracker.look": 0.25}
    assert run.system.label == "lemniscate-ForeignTracker-native"  # what ran, not "lpc"
    lpc = simulate("lemniscate", fmus="native", stop=STOP, start=start)
    for col in ("planner.e_gui", "plant.x_h", "plant.phi_h", "tracker.u", "tracker.w"):
        assert np.array_equal(run[col], lpc[col]), col


def test_an_input_nothing_feeds_is_refused_by_name(fmu_dir, foreign):
    with pytest.raises(ConfigError) as exc:
        run_foreign(foreign)
    text = str(exc.value)
    assert text.startswith("tracker.look is an input nothing feeds (no output named 'look' in "
                           "planner or plant)")
    assert "kappa_d" in text and "x_b" in text and "--set tracker.look=VALUE" in text
    assert "\n" not in text and len(text) < 700


@pytest.mark.subprocess
def test_cli_refuses_it_with_exit_2_and_lists_the_wiring(fmu_dir, foreign):
    base = [sys.executable, "-m", "orchestrator", "run", "lemniscate", "--fmus", "native",
            "--replace", f"tracker={foreign}"]
    bad = subprocess.run(base + ["--out", str(foreign.parent / "never")], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert error_line(bad.stderr).startswith("error: tracker.look is an input nothing feeds")
    assert not (foreign.parent / "never").exists()
    dry = subprocess.run(base + ["--set", "tracker.look=0.5", "--dry-run"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert dry.returncode == 0, dry.stderr
    lines = dry.stdout.splitlines()
    assert "  planner.w_d -> tracker.w_d (by name)" in lines
    assert "  tracker.look = 0.5" in lines
    assert "  tracker.a -> planner.a  (not applied: an end has no such parameter)" in lines
    # every input of every component appears once as a connection's target or held
    targets = [ln.split(" -> ")[1].split(" ")[0] for ln in lines if " -> " in ln
               and "(not applied" not in ln and not ln.startswith("linked")]
    assert len(targets) == len(set(targets))


def test_an_ssd_component_is_wired_by_the_same_rules(fmu_dir, foreign, tmp_path):
    from orchestrator.config import make_system
    from orchestrator.ssp.export import export_ssp
    export_ssp(make_system("lemniscate", fmus="native"), tmp_path / "ssp")
    ssd = next((tmp_path / "ssp").rglob("SystemStructure.ssd"))
    with pytest.raises(ConfigError, match=r"^tracker\.look is an input nothing feeds"):
        simulate(system=str(ssd), replace={"tracker": str(foreign)}, stop=STOP)
    run = simulate(system=str(ssd), replace={"tracker": str(foreign)}, stop=STOP,
                   parameters={"tracker.look": 1.0})
    assert run.completed, run.message
    assert np.array_equal(run["tracker.seen_kappa_d"], run["planner.kappa_d"])
    assert np.array_equal(run["tracker.seen_x_b"][1:], run["plant.x_b"][:-1])


@pytest.mark.subprocess
def test_wiring_command_lists_the_built_in_systems_connections(fmu_dir):
    """The Stanley tracker's extra inputs come from the planner by name; the listing has one
    line per input of the system (20 of Figure 2's LPC, 2 more for Stanley)."""
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "wiring", "ellipse",
                           "--controller", "stanley", "--fmus", "native"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert "  planner.e_gui -> tracker.e_gui (by name)" in lines
    assert "  planner.phi_gui -> tracker.phi_gui (by name)" in lines
    assert "  plant.x_h -> planner.x_h" in lines  # declared: the guidance sensor's pose
    start = next(i for i, ln in enumerate(lines) if ln.startswith("connections (22;"))
    end = next(i for i, ln in enumerate(lines) if ln.startswith("linked parameters"))
    assert end - start - 1 == 22  # every connection listed
    assert "  tracker.L_ahead -> planner.L_ahead  (not applied: an end has no such parameter)" \
        in lines  # Stanley has no look-ahead


def test_an_exported_ssp_keeps_the_wiring_and_the_held_input(fmu_dir, foreign, tmp_path):
    """export-ssp of the foreign tracker's system writes the by-name connections and the held
    input (a value in the tracker's parameter set); read back, it runs bitwise the same."""
    from orchestrator.config import make_system
    from orchestrator.ssp.export import export_ssp
    options = dict(fmus="native", replace={"tracker": str(foreign)},
                   parameters={"tracker.look": 0.25}, stop=STOP)
    export_ssp(make_system("lemniscate", **options), tmp_path / "ssp")
    ssd = next((tmp_path / "ssp").rglob("SystemStructure.ssd"))
    back = simulate(system=str(ssd), stop=STOP)
    direct = simulate("lemniscate", **options)
    assert back.completed and np.all(back["tracker.seen_look"] == 0.25)
    assert back.result.wiring["held"] == {"tracker.look": 0.25}
    assert not any("(by name)" in c for c in back.result.wiring["connections"])  # all declared
    assert np.array_equal(back["planner.e_gui"], direct["planner.e_gui"])
