"""The example in docs/extending.md works as written: the tracker builds, validates and
replaces the LPC; a parameter it lacks is refused."""

import os
import re
import subprocess
import sys
from pathlib import Path

from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parent.parent


def test_extending_example_builds_and_runs(fmu_dir, tmp_path):
    text = (ROOT / "docs" / "extending.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    script = tmp_path / "my_tracker.py"
    script.write_text(code)
    env = dict(os.environ, PYTHONPATH=str(ROOT / "sources"))
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script),
                    str(ROOT / "sources" / "agv_laws"), "-d", str(tmp_path), "--no-external-tool"],
                   check=True, capture_output=True, env=env, cwd=tmp_path)
    fmu = tmp_path / "MyTracker.fmu"
    assert validate_fmu(str(fmu)) == []
    run = [sys.executable, "-m", "orchestrator", "run", "lemniscate", "--replace", f"tracker={fmu}",
           "--stop", "5", "--no-plot"]
    ok = subprocess.run(run + ["--set", "tracker.k_heading=6", "--out", str(tmp_path / "o")],
                        cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and "finished" in ok.stdout, ok.stderr
    bad = subprocess.run(run + ["--set", "tracker.K=6", "--out", str(tmp_path / "b")],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert ("error: tracker (MyTracker.fmu) has no parameter 'K'; its parameters are: "
            "k_heading, a") in bad.stderr


def test_readme_scenario_example_runs_as_printed(fmu_dir, tmp_path):
    """The README's scenario file, saved beside a fmus/ folder that holds the C PI: it starts
    1 m off the path with the track-loss stop off, and runs its 40 s."""
    import json
    import shutil
    text = (ROOT / "README.md").read_text()
    toml = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    (tmp_path / "fmus").mkdir()
    shutil.copy(fmu_dir / "PiSpeedControllerC.fmu", tmp_path / "fmus")
    (tmp_path / "scen").mkdir()
    scenario = tmp_path / "scen" / "example.toml"
    scenario.write_text(toml)
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "run", "--scenario", str(scenario),
                           "--no-plot", "--out", str(tmp_path / "o")], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["reason"] == "finished" and m["t_end"] == 40.0
    assert m["fmus"]["pi_left"]["path"].endswith("fmus/PiSpeedControllerC.fmu")
    assert m["parameters"]["plant"]["x0"] == 1.2 and m["parameters"]["tracker"]["K"] == 1.0
