"""The project as a wheel (``pip install <clone>``, not editable): the wheel carries the FMU
sources, gains, scenarios and the bench's models in ``orchestrator/_project/``, builds its FMUs
into the user's cache and writes results into the working directory; the main job run from
another directory gives the checkout's numbers."""

import json
import os
import shutil
import subprocess
import sys
import zipfile

import pytest

from orchestrator.paths import ROOT

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier


def project_files():
    """The checkout's files as a clone has them (git's list of tracked files, as they are in
    the working tree; without git, the tree minus what builds and runs leave)."""
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True,
                            text=True).stdout.split()
    if listed:
        return [f for f in listed if (ROOT / f).is_file()]
    skip = {".git", "build", "fmus", "results", "__pycache__", ".pytest_cache", ".hypothesis"}
    return [p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*")
            if p.is_file() and not skip.intersection(p.relative_to(ROOT).parts)]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The wheel built from a copy of the project's files (so no build/ of an earlier build
    is reused, and nothing is written into the checkout)."""
    src, out = tmp_path_factory.mktemp("src"), tmp_path_factory.mktemp("wheel")
    for f in project_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", str(src),
                           "-w", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    [whl] = out.glob("agv_cosim-*.whl")
    return whl


def test_the_wheel_holds_every_file_the_project_reads(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    tracked = [f for f in project_files()
               if f.split("/")[0] in ("sources", "gains", "scenarios", "bench_models")]
    assert tracked
    missing = [t for t in tracked if f"orchestrator/_project/{t}" not in names]
    assert not missing, missing
    kernel = [p.name for p in (ROOT / "orchestrator" / "cosim" / "csrc").iterdir()]
    assert all(f"orchestrator/cosim/csrc/{k}" in names for k in kernel), kernel


@pytest.mark.slow
def test_the_main_job_runs_from_the_wheel_in_another_directory(wheel, fmu_dir, tmp_path):
    site, work, cache = tmp_path / "site", tmp_path / "work", tmp_path / "cache"
    work.mkdir()
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(site), str(wheel)], check=True, capture_output=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if k != "AGV_COSIM_FMU_DIR"}
    env.update(PYTHONPATH=str(site), XDG_CACHE_HOME=str(cache))
    args = ["run", "lemniscate", "--stop", "2", "--no-plot"]
    proc = subprocess.run([sys.executable, "-m", "orchestrator", *args], cwd=work, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    wheel_metrics = json.loads((work / "results" / "lemniscate-lpc" / "metrics.json").read_text())
    # the FMUs were built from the wheel's own sources into the cache, named from there
    assert (cache / "agv-cosim" / "fmus" / "TrajectoryPlanner.fmu").is_file()
    assert wheel_metrics["fmus"]["planner"]["path"] == "<cache>/fmus/TrajectoryPlanner.fmu"
    assert wheel_metrics["versions"]["git_commit"] is None  # a wheel is not a checkout
    assert not (site / "orchestrator" / "_project" / "fmus").exists()
    assert not (site / "orchestrator" / "_project" / "results").exists()
    # the same run from the checkout: the same numbers (same sources, same gains)
    ref = subprocess.run([sys.executable, "-m", "orchestrator", *args, "--out",
                          str(tmp_path / "ref")], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert ref.returncode == 0, ref.stderr[-2000:]
    ref_metrics = json.loads((tmp_path / "ref" / "metrics.json").read_text())
    for key in ("MAE", "RMSE", "MAX", "YAR"):
        assert wheel_metrics[key] == ref_metrics[key], key  # bitwise: the same FMUs' code
    assert wheel_metrics["parameters"] == ref_metrics["parameters"]  # the wheel's gains/tuned.toml
