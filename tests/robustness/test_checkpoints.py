"""Tuning checkpoints validated field by field before resuming (issue 20, finding 10): an
edited checkpoint (empty or short population, wrong types, negative or huge generation,
fitness -1, genes outside the bounds) is a one-line error naming the field, exit 2; it is
never resumed and never writes best.toml with gains outside the bounds."""

import json
import shutil
import subprocess
import sys

import pytest
from conftest import error_line

from orchestrator.paths import ROOT

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

TUNE = ["tune", "pid", "--trajectory", "circle", "--population", "4", "--stop", "0.2",
        "--workers", "0", "--fmus", "native", "--gains-out", "none"]


def cli(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def tuned(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ck") / "tune"
    proc = cli(*TUNE, "--generations", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out


def _set(path, value):
    def edit(d):
        *head, last = path
        for k in head:
            d = d[k]
        d[last] = value
    return edit


EDITS = {  # name: (edit of the checkpoint's JSON, words of the error)
    "empty population": (_set(["population"], []), "the population must be a list of 4"),
    "short population": (lambda d: d.update(population=d["population"][:2]),
                         "the population must be a list of 4"),
    "population not a list": (_set(["population"], {"a": 1}), "the population must be a list"),
    "string gene": (_set(["population", 0, 0], "1.5"), "is not 3 finite genes"),
    "gene outside bounds": (_set(["population", 0, 1], -1e9), "inside the bounds"),
    "three genes short": (_set(["population", 0], [1.0]), "is not 3 finite genes"),
    "negative generation": (_set(["generation"], -1), "generation must be an integer from 0"),
    "huge generation": (_set(["generation"], 10**12), "generation must be an integer from 0"),
    "float generation": (_set(["generation"], 1.5), "generation must be an integer from 0"),
    "evaluations string": (_set(["evaluations"], "4"), "evaluations must be an integer"),
    "fitness -1": (_set(["cache", 0, 1, 0], -1), "fitness >= 0"),
    "fitness NaN": (_set(["cache", 0, 1, 0], float("nan")), "fitness >= 0"),
    "cache gene outside": (_set(["cache", 0, 0, 1], -1e9), "genes inside the bounds"),
    "cache gene string": (_set(["cache", 0, 0, 0], "x"), "not a tuning checkpoint"),
    "cache not a list": (_set(["cache"], 5), "not a tuning checkpoint"),
    "history short": (_set(["history"], []), "one row per generation"),
    # issue 30, item 18: the random state and the history rows (copied into history.csv)
    "random_state word 2**80": (_set(["random_state", 1, 0], 2**80), "not a tuning checkpoint"),
    "random_state short": (lambda d: d["random_state"][1].pop(), "not a tuning checkpoint"),
    "random_state gauss string": (_set(["random_state", 2], "x"), "not a tuning checkpoint"),
    "history value string": (_set(["history", 0, "best"], '=cmd|"/c calc"!A0\n1'),
                             "history row 0: best must be a number"),
    "history generation": (_set(["history", 1, "generation"], 7),
                           "history row 1: generation must be the generation 1"),
    "history extra column": (lambda d: d["history"][0].update(note="x"),
                             "history row 0 must have the columns generation, evaluations"),
}


@pytest.mark.parametrize("case", sorted(EDITS))
def test_an_edited_checkpoint_is_refused_field_by_field(tuned, tmp_path, case):
    """Finding 10 and its class: each edit is refused before anything is simulated, in one
    line, exit 2; the directory is left as it was (no best.toml with foreign gains)."""
    out = tmp_path / "tune"
    shutil.copytree(tuned, out)
    ck = out / "checkpoint.json"
    data = json.loads(ck.read_text())
    if case == "cache gene outside":  # that cache entry must be one of the population's
        data["population"] = [data["cache"][0][0]] * 4
    EDITS[case][0](data)
    ck.write_text(json.dumps(data))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = cli(*TUNE, "--generations", "2", "--out", str(out), "--resume")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    line = error_line(proc.stderr)
    assert EDITS[case][1] in line and len(line) < 400, line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_an_intact_checkpoint_still_resumes(tuned, tmp_path):
    """No false alarm: the unedited checkpoint resumes and adds a generation."""
    out = tmp_path / "tune"
    shutil.copytree(tuned, out)
    proc = cli(*TUNE, "--generations", "2", "--out", str(out), "--resume")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "checkpoint.json").read_text())["generation"] == 2
