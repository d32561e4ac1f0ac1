"""An interruption at any moment keeps every finished piece (issue 20, "Signals"): the signal
is raised in this process at chosen points of the writers (deterministic, unlike a signal sent
from outside), SIGINT through Python's own handler, which raises KeyboardInterrupt."""

import json
import os
import signal
from pathlib import Path

import pytest

from orchestrator import files
from orchestrator.config import make_system
from orchestrator.reports import studies_partial
from orchestrator.ssp import export as ssp_export

pytestmark = pytest.mark.usefixtures("terminal_signals")  # signals sent: as in a terminal


def tree(d):
    """{relative path: bytes or None (a directory)} of everything below ``d``."""
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(Path(d).rglob("*"))}


def _signal_at(calls, n, real):
    """A stand-in for ``real`` that raises SIGINT in this process during its ``n``-th call
    (after the call itself), counting in ``calls``."""
    def wrapper(*args, **kwargs):
        result = real(*args, **kwargs)
        calls.append(args)
        if len(calls) == n:
            signal.raise_signal(signal.SIGINT)
        return result
    return wrapper


@pytest.fixture
def earlier_export(fmu_dir, tmp_path):
    """An export of the circle system (native set: small files) to be replaced."""
    system = make_system("circle", fmus="native", fmu_dir=fmu_dir)
    out = tmp_path / "ssp"
    ssp_export.export_ssp(system, out)
    return system, out, tree(out)


def test_export_interrupted_while_it_copies_keeps_the_earlier_export(earlier_export, tmp_path,
                                                                     monkeypatch):
    """A signal while the new export is written (its second FMU being copied): the earlier
    export stays byte for byte, and no staging directory is left."""
    system, out, before = earlier_export
    system.components["tracker"].parameters["K"] = 1.0  # the new export would differ
    monkeypatch.setattr(ssp_export.shutil, "copy2",
                        _signal_at([], 2, ssp_export.shutil.copy2))
    with pytest.raises(KeyboardInterrupt):
        ssp_export.export_ssp(system, out)
    assert tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ssp"]


def test_a_signal_between_the_renames_of_the_swap_waits_for_the_second(earlier_export, tmp_path,
                                                                        monkeypatch):
    """The swap is two renames (the old result aside, the new one in): a signal after the first
    is held until the second is done, then raised. Without the hold both results are gone
    from ``out`` (the old one sits in a staging directory the next command removes)."""
    system, out, before = earlier_export
    system.components["tracker"].parameters["K"] = 1.0
    calls = []
    real = os.replace

    def replace(src, dst):  # count only the swap's renames of directories
        real(src, dst)
        if Path(dst).name == "ssp":
            calls.append((src, dst))
            if len(calls) == 1:
                signal.raise_signal(signal.SIGINT)
    monkeypatch.setattr(files.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt):
        ssp_export.export_ssp(system, out)
    assert len(calls) == 2  # the signal came after the first rename and waited for the second
    after = tree(out)
    assert after != before and 'name="K"' in "".join(
        b.decode("utf-8", "replace") for k, b in after.items() if k.endswith(".ssv") and b)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ssp"]


def _pieces():
    return {"coupling": [{"trajectory": "circle", "MAE_cm": 0.5}], "friction": []}


@pytest.mark.parametrize("signals", [1, 2])
def test_studies_interrupted_while_writing(tmp_path, signals, capsys):
    """``studies`` writing its result: one signal waits until ``out`` is complete (then
    KeyboardInterrupt, ``out`` holds everything, no ``.partial``); a second one interrupts the
    writing, and the finished pieces go to ``<out>.partial/`` with ``out`` untouched."""
    out, partial = tmp_path / "studies", tmp_path / "studies.partial"

    def writer():
        with files.atomic_dir(out, "studies") as tmp:
            (tmp / "a.txt").write_text("a")
            for _ in range(signals):
                signal.raise_signal(signal.SIGINT)
            (tmp / "b.txt").write_text("b")

    with pytest.raises(KeyboardInterrupt):
        with studies_partial.keeping_finished(out, partial, _pieces(), 10,
                                              "python -m orchestrator studies") as keeper:
            keeper.write(writer)
    err = capsys.readouterr().err
    if signals == 1:
        assert sorted(p.name for p in out.iterdir()) == [".agv-cosim", "a.txt", "b.txt"]
        assert not partial.exists() and "was completed first" in err
    else:
        assert not out.exists()
        kept = json.loads((partial / "rows.json").read_text())
        assert kept["rows"] == _pieces() and kept["finished_runs"] == 1 and kept["of"] == 10
        assert err.count("\n") == 1 and "1 of 10 studies runs finished" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["studies"] if signals == 1 else ["studies.partial"])


@pytest.mark.parametrize("signals", [1, 2])
def test_tune_interrupted_while_writing_its_outputs(fmu_dir, tmp_path, monkeypatch, signals):
    """``tune`` after its last generation, writing history.csv: one signal waits until every
    output is complete (then KeyboardInterrupt); a second one interrupts the writing, and the
    checkpoint (complete, the last generation's) lets ``resume`` write the same outputs."""
    from orchestrator.tuning import ga, tune
    out = tmp_path / "tune"
    settings = dict(out=out, population=4, generations=1, stop=0.5, workers=0, progress=False,
                    fmus="native", fmu_dir=fmu_dir, log=lambda m: None)
    real = ga.history_csv

    def history_csv(state):
        for _ in range(signals):
            signal.raise_signal(signal.SIGINT)
        return real(state)
    monkeypatch.setattr(ga, "history_csv", history_csv)
    with pytest.raises(KeyboardInterrupt):
        tune.tune("pid", "circle", **settings)
    written = {p.name for p in out.iterdir()}
    if signals == 1:
        assert written == {".agv-cosim", *tune.OUTPUTS}
        return
    assert "tune.json" not in written and "checkpoint.json" in written
    assert not [p for p in written if p.startswith(".") and p != ".agv-cosim"]  # no temporary
    assert ga.load_checkpoint(out / "checkpoint.json")["generation"] == 1
    monkeypatch.setattr(ga, "history_csv", real)
    result = tune.tune("pid", "circle", resume=True, **settings)
    assert {p.name for p in out.iterdir()} == {".agv-cosim", *tune.OUTPUTS}
    assert result["best"] and (out / "history.csv").read_text().count("\n") == 1 + 2


@pytest.mark.subprocess
def test_studies_refuse_a_partial_directory_that_is_not_theirs_before_running(tmp_path):
    """Where an interruption would keep the pieces is checked before anything runs: a
    ``<out>.partial`` holding the user's file is a one-line error, exit 2, and is left alone."""
    from conftest import cli
    user = tmp_path / "s.partial"
    user.mkdir()
    (user / "notes.txt").write_text("the user's")
    proc = cli("studies", "--only", "circle", "--samples", "1", "--workers", "0",
               "--out", str(tmp_path / "s"), "--no-progress")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "s.partial" in lines[0] and "notes.txt" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.partial"]
    assert (user / "notes.txt").read_text() == "the user's"
