"""Names (issue 20, findings 16 and 12): labels never collide silently, and names that a
CSV header cannot carry bare are quoted per RFC 4180 so that the header matches every row."""

import csv
import io
import math

import pytest

from orchestrator.config import _label, make_system
from orchestrator.cosim.master import simulate
from orchestrator.cosim.system import Component, System
from orchestrator.outputs.results import csv_header, write_run


def test_two_scenario_files_whose_names_sanitise_alike_get_two_labels(fmu_dir, tmp_path):
    """Finding 16: ``my run.toml`` and ``my_run.toml`` both became label ``my_run`` (one
    result replaced the other's); now the name that had to be changed carries its hash."""
    labels = []
    for name in ("my run.toml", "my_run.toml"):
        (tmp_path / name).write_text('trajectory = "circle"\nfmus = "native"\n')
        labels.append(make_system(scenario=str(tmp_path / name)).label)
    assert labels[1] == "my_run" and labels[0].startswith("my_run-") and labels[0] != labels[1]


@pytest.mark.parametrize("names", [
    ("my run", "my_run", "my?run", "my/run"),
    ("x.", "x", ".x", "_x_"),
    ("../sources", "sources", ".._sources"),
    ("é", "ü", "_"),
])
def test_distinct_names_give_distinct_safe_labels(names):
    """The class: distinct names never share a label; a safe name keeps its label; every
    label is a plain directory name."""
    labels = [_label(n) for n in names]
    assert len(set(labels)) == len(names), labels
    for n, lab in zip(names, labels):
        assert "/" not in lab and lab not in ("", ".", "..") and not lab.startswith(".")
        if n == lab:
            continue
        assert lab.rsplit("-", 1)[1].isalnum() and len(lab.rsplit("-", 1)[1]) == 8


@pytest.mark.parametrize("component", ["pi,left", 'pi "left"', "pi\nleft", "pi\rleft"])
def test_a_component_name_csv_cannot_carry_bare_is_quoted(fmu_dir, tmp_path, component):
    """Finding 12: a component name with a comma (or a quote, CR, LF) made a header with more
    fields than its rows, exit 0; the header is now quoted per RFC 4180 and reads back as
    the same names, one per column."""
    fmu = str(fmu_dir / "PiSpeedControllerC.fmu")
    held = {"v_ref": 0.5, "v": 0.0}  # its inputs held constant (nothing else feeds them)
    s = System(components={component: Component(component, fmu, held)}, connections=[],
               loop_breakers=(), step=1e-3, stop=0.01, monitor=("none", "none", math.inf),
               label="names")
    result = simulate(s)
    out = write_run(tmp_path / "o", result, {}, plot=False)
    rows = list(csv.reader(io.StringIO((out / "timeseries.csv").read_bytes().decode(), newline="")))
    assert rows[0] == result.columns == ["time", f"{component}.M"]
    assert len(rows) == 1 + 10 and all(len(r) == len(rows[0]) for r in rows)


def test_a_plain_header_is_unchanged():
    """Names without a comma, quote, CR or LF are written as before (same bytes)."""
    cols = ["time", "plant.x", "tracker.e"]
    assert csv_header(cols) == ",".join(cols) + "\n"
