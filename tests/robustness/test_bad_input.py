"""Hostile and clumsy input (issue 13): nothing outside the project's own results is touched,
no run is lost, nothing hangs, and every bad input is a one-line error with exit code 2 (bad
input) or 1 (fault), never a traceback or a crash. Each test builds its hostile input in
tmp_path."""

import json
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from conftest import cli, one_line

from orchestrator.paths import RESULTS_DIR, ROOT

QUICK = ["--stop", "0.2", "--no-plot"]


def snapshot(d):
    """{relative path: bytes} of every file below ``d``."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(Path(d).rglob("*")) if p.is_file()}


# ------------------------------------------------------------------ writes where it must not

@pytest.fixture(scope="module")
def exported(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("exp") / "lem"
    proc = cli("export-ssp", "lemniscate", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.subprocess
@pytest.mark.parametrize("name", ["/some/dir", "../sources", "..", "a/../../b", ".", ""])
def test_an_ssd_system_name_is_a_label_never_a_path(exported, tmp_path, name):
    from orchestrator.config import make_system
    ssd = (exported / "SystemStructure.ssd").read_text()
    bad = exported / f"named-{abs(hash(name))}.ssd"
    bad.write_text(re.sub(r'(<ssd:SystemStructureDescription[^>]*?) name="[^"]*"',
                          rf'\1 name="{name}"', ssd, count=1))
    label = make_system(system=str(bad)).label
    assert "/" not in label and label not in (".", "..", "") and not label.startswith(".")
    target = (RESULTS_DIR / label).resolve()
    assert target.parent == RESULTS_DIR.resolve()  # the default results directory stays in results/


@pytest.mark.subprocess
def test_run_with_a_path_name_writes_under_results_and_touches_nothing_else(exported):
    import shutil

    from orchestrator.config import make_system
    before = snapshot(ROOT / "sources")
    ssd = (exported / "SystemStructure.ssd").read_text()
    bad = exported / "dotdot.ssd"
    # the run's label is the export's org.agv-cosim label (the SSD's name is an identifier)
    assert ssd.count('label="lemniscate-lpc"') == 1
    bad.write_text(ssd.replace('label="lemniscate-lpc"', 'label="../sources"'))
    label = make_system(system=str(bad)).label
    # the unsafe name made safe, with its own hash so that it names no other result (issue 20)
    assert re.fullmatch(r"sources-[0-9a-f]{8}", label) and not (RESULTS_DIR / label).exists()
    proc = cli("run", "--system", str(bad), *QUICK)
    try:
        assert proc.returncode == 0, proc.stderr
        assert snapshot(ROOT / "sources") == before  # the project's sources/ untouched
        assert (RESULTS_DIR / label / "metrics.json").is_file()  # results/sources/ instead
    finally:
        shutil.rmtree(RESULTS_DIR / label, ignore_errors=True)


@pytest.mark.subprocess
@pytest.mark.parametrize("command", [["run", "circle", *QUICK], ["paper", "--only", "circle"],
                                     ["export-ssp", "circle"]])
def test_out_directory_with_user_files_is_refused_and_kept(fmu_dir, tmp_path, command):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    (mine / "SystemStructure.ssd").write_text("<mine/>")  # what export-ssp used to wipe
    before = snapshot(mine)
    err = one_line(cli(*command, "--out", str(mine)))
    assert "holds files this project did not write" in err
    assert snapshot(mine) == before and sorted(os.listdir(tmp_path)) == ["mine"]


def test_out_holding_only_an_unreadable_marker_is_refused_in_one_line(tmp_path):
    """A directory whose only entry is a marker that is not the project's (garbage, or a
    directory of that name): refused with the one-line error, no example file to name (it
    raised IndexError)."""
    from orchestrator.errors import ConfigError
    from orchestrator.files import MARKER, check_output_dir
    for make in (lambda m: m.write_text("not json"), lambda m: m.mkdir()):
        d = tmp_path / f"d{len(list(tmp_path.iterdir()))}"
        d.mkdir()
        make(d / MARKER)
        with pytest.raises(ConfigError, match="holds files this project did not write "
                                              r"\(a result directory carries the marker"):
            check_output_dir(d)


@pytest.mark.subprocess
def test_out_as_the_current_directory_or_a_file_is_refused(fmu_dir, tmp_path):
    (tmp_path / "notes.txt").write_text("keep me")
    for out in (str(tmp_path) + "/", ".", "./"):
        err = one_line(cli("run", "circle", *QUICK, "--out", out, cwd=tmp_path))
        assert "holds files this project did not write" in err, out
    err = one_line(cli("run", "circle", *QUICK, "--out", "notes.txt", cwd=tmp_path))
    assert "exists and is not a directory" in err
    assert sorted(os.listdir(tmp_path)) == ["notes.txt"]  # no .notes.txt.old-* left behind
    assert (tmp_path / "notes.txt").read_text() == "keep me"


@pytest.mark.subprocess
def test_an_earlier_result_is_replaced_and_an_empty_directory_is_used(fmu_dir, tmp_path):
    out = tmp_path / "r"
    assert cli("run", "circle", *QUICK, "--out", str(out)).returncode == 0
    first = json.loads((out / "metrics.json").read_text())
    assert json.loads((out / ".agv-cosim").read_text())["entries"] == ["metrics.json", "timeseries.csv"]
    assert cli("run", "circle", "--stop", "0.3", "--no-plot", "--out", str(out)).returncode == 0
    assert json.loads((out / "metrics.json").read_text())["t_end"] == 0.3 != first["t_end"]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli("run", "circle", *QUICK, "--out", str(empty)).returncode == 0


@pytest.mark.subprocess
def test_unwritable_and_overlong_out_are_one_line_errors(fmu_dir, tmp_path):
    # /proc refuses new entries even to root: found by a write probe before the run
    t0 = time.monotonic()
    err = one_line(cli("run", "circle", "--stop", "40", "--no-plot", "--out", "/proc/agv-cosim-test"))
    assert "cannot write into /proc" in err and time.monotonic() - t0 < 20
    err = one_line(cli("run", "circle", *QUICK, "--out", str(tmp_path / ("x" * 300))))
    assert "the name is too long" in err


def _tuned_copy(tmp_path):
    gains = tmp_path / "gains.toml"
    gains.write_bytes((ROOT / "gains" / "tuned.toml").read_bytes())
    return gains


@pytest.mark.slow
def test_tune_gains_out_preset_names_the_committed_file(fmu_dir, tmp_path, capsys, monkeypatch):
    """--gains-out tuned means the file --gains tuned reads (here a copy, by patching the
    preset table): compared with it and kept, never a new file ./tuned beside it (it was
    compared with gains/tuned.toml and then written to ./tuned)."""
    from orchestrator.cli import main
    from orchestrator.tuning import gains as gains_files
    copy = _tuned_copy(tmp_path)
    before = copy.read_bytes()
    monkeypatch.setitem(gains_files.GAINS_PRESETS, "tuned", copy)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    bad = ["tune", "pid", "--trajectory", "circle", "--population", "2", "--generations", "0",
           "--stop", "2", "--workers", "0", "--bounds", "Kp=0:0.1", "--bounds", "Ki=0:0.1",
           "--bounds", "Kd=0:0.01"]
    assert main(bad + ["--out", str(tmp_path / "t1"), "--gains-out", "tuned"]) == 0
    assert "kept the gains in" in capsys.readouterr().err
    assert copy.read_bytes() == before and os.listdir(work) == []
    assert main(bad + ["--out", str(tmp_path / "t2"), "--gains-out", "tuned",
                       "--accept-worse"]) == 0, capsys.readouterr().err  # written: into the copy
    assert copy.read_bytes() != before and os.listdir(work) == []


def test_tune_never_replaces_gains_unasked_nor_with_worse_ones(fmu_dir, tmp_path, capsys):
    from orchestrator.cli import main
    gains = _tuned_copy(tmp_path)
    before = gains.read_bytes()
    # bounds far from any good gains: a population of 2, no generation: certainly worse
    bad = ["tune", "pid", "--trajectory", "circle", "--population", "2", "--generations", "0",
           "--stop", "2", "--workers", "0", "--bounds", "Kp=0:0.1", "--bounds", "Ki=0:0.1",
           "--bounds", "Kd=0:0.01"]
    assert main(bad + ["--out", str(tmp_path / "t1")]) == 0  # no --gains-out: no gains file
    assert gains.read_bytes() == before
    assert main(bad + ["--out", str(tmp_path / "t2"), "--gains-out", str(gains)]) == 0
    err = capsys.readouterr().err
    assert "kept the gains" in err and gains.read_bytes() == before
    assert main(bad + ["--out", str(tmp_path / "t3"), "--gains-out", str(gains),
                       "--accept-worse"]) == 0
    err = capsys.readouterr().err
    assert "warning: writing gains worse than those" in err
    text = gains.read_text()
    assert text != before.decode()
    # the provenance comments at the top of the file are kept
    assert text.split("[pi]")[0] == before.decode().split("[pi]")[0]


@pytest.mark.subprocess
def test_tune_checks_every_output_before_the_first_evaluation(fmu_dir, tmp_path):
    t0 = time.monotonic()
    for extra, words in ((["--gains-out", str(tmp_path)], "is a directory"),
                         (["--gains-out", str(tmp_path / "no" / "g.toml")], "does not exist"),
                         (["--out", str(Path(__file__))], "exists and is not a directory")):
        args = ["tune", "pid", "--trajectory", "circle", "--population", "50", "--stop", "40",
                "--workers", "0"]
        if "--out" not in extra:
            args += ["--out", str(tmp_path / "t")]
        assert words in one_line(cli(*args, *extra))
    assert time.monotonic() - t0 < 60  # refused at once: 50 x 40 s would take minutes


@pytest.mark.subprocess
def test_resume_refuses_a_checkpoint_made_with_another_fmu_of_the_same_name(fmu_dir, tmp_path):
    mine = tmp_path / "fmus"
    mine.mkdir()
    fmu = mine / "PidTracker.fmu"
    fmu.write_bytes((fmu_dir / "PidTracker.fmu").read_bytes())
    args = ["tune", "pid", "--trajectory", "circle", "--population", "2", "--generations", "0",
            "--stop", "0.2", "--workers", "0", "--out", str(tmp_path / "t"),
            "--replace", f"tracker={fmu}"]
    assert cli(*args).returncode == 0
    with zipfile.ZipFile(fmu_dir / "PidTracker.fmu") as zin, zipfile.ZipFile(fmu, "w") as zout:
        for item in zin.infolist():  # the same FMU with another description: another file
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'description="', b'description="edited: ', 1)
            zout.writestr(item, data)
    err = one_line(cli(*args, "--resume", "--generations", "1"))
    assert "was made with other settings" in err and "fmus" in err


@pytest.mark.subprocess
def test_a_crafted_checkpoint_cannot_run_code(fmu_dir, tmp_path):
    import pickle
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))
    out = tmp_path / "t"
    out.mkdir()
    (out / ".agv-cosim").write_text('{"entries": ["checkpoint.json"]}')
    (out / "checkpoint.json").write_bytes(pickle.dumps(Evil()))
    err = one_line(cli("tune", "pid", "--trajectory", "circle", "--workers", "0", "--out",
                       str(out), "--resume"))
    assert "checkpoint" in err and "unreadable" in err
    assert not marker.exists()


# ------------------------------------------------------------ runs the wrong model, quietly

def _variant_pi(tmp_path, factor):
    """A pythonfmu FMU whose script has the project PI's module name but other code."""
    src = (ROOT / "sources" / "pi_speed_controller.py").read_text()
    src = src.replace("self.M = self._pi.step(self.v_ref, self.v, step_size)",
                      f"self.M = {factor} * self._pi.step(self.v_ref, self.v, step_size)")
    d = tmp_path / f"variant{factor}"
    d.mkdir()
    (d / "pi_speed_controller.py").write_text(src)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(d / "pi_speed_controller.py"),
                    str(ROOT / "sources" / "agv_laws"), "-d", str(d), "--no-external-tool"],
                   check=True, capture_output=True, cwd=d, env=dict(os.environ, PYTHONPATH=str(ROOT / "sources")))
    return d / "PiSpeedController.fmu"


@pytest.mark.subprocess
def test_two_fmus_with_one_module_name_and_other_code_are_refused(fmu_dir, tmp_path):
    other = _variant_pi(tmp_path, 2.0)
    for comp in ("pi_right", "pi_left"):
        err = one_line(cli("run", "circle", *QUICK, "--replace", f"{comp}={other}",
                           "--out", str(tmp_path / comp)))
        assert "brings Python module 'pi_speed_controller' with other code" in err, err
        assert not (tmp_path / comp).exists()
    # the same code under the same name (a copy of the project's FMU) is no clash
    copy = tmp_path / "copy.fmu"
    copy.write_bytes((fmu_dir / "PiSpeedController.fmu").read_bytes())
    assert cli("run", "circle", *QUICK, "--replace", f"pi_right={copy}",
               "--out", str(tmp_path / "same")).returncode == 0


@pytest.mark.subprocess
def test_the_package_without_its_files_says_so_and_still_runs_an_ssp(exported, tmp_path):
    """The orchestrator package copied alone (no sources/, gains/, neither beside it as in a
    clone nor inside it as in a wheel): what needs them is a one-line error naming the fix,
    not a silent empty build or a missing file deep down; a system of FMU files (--system)
    needs none of them and runs."""
    import shutil
    site = tmp_path / "site"
    shutil.copytree(ROOT / "orchestrator", site / "orchestrator",
                    ignore=shutil.ignore_patterns("__pycache__"))
    env = {"PYTHONPATH": str(site)}
    for args in (("run", "lemniscate", *QUICK), ("build",), ("run", "circle", "--gains", "paper", *QUICK)):
        err = one_line(cli(*args, env=env, cwd=tmp_path))
        assert "needs the project's files" in err and "pip install <clone>" in err, (args, err)
    assert not (site / "fmus").exists() and not (site / "results").exists()
    proc = cli("run", "--system", str(exported), *QUICK, "--out", str(tmp_path / "r"),
               env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["completed"] and metrics["t_end"] == pytest.approx(0.2, abs=1e-9)


# ---------------------------------------------------------------- hangs and cannot be stopped

@pytest.mark.subprocess
def test_a_huge_step_is_refused_by_the_plant_at_once(fmu_dir, tmp_path):
    t0 = time.monotonic()
    proc = cli("run", "circle", "--stop", "1e6", "--step", "1e6", "--no-plot", "--out", str(tmp_path / "o"))
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["reason"] == "fault" and "RK4 sub-steps" in m["message"]
    assert time.monotonic() - t0 < 30


@pytest.fixture(scope="module")
def multirate(fmu_dir, tmp_path_factory):
    """An export whose planner steps every 2 base steps: its SSD carries a StepSizeHint."""
    out = tmp_path_factory.mktemp("mr") / "mr"
    proc = cli("export-ssp", "circle", "--every", "planner=2", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    ssd = (out / "SystemStructure.ssd").read_text()
    assert '<osp:StepSizeHint value="0.002"/>' in ssd
    return out, ssd


@pytest.mark.subprocess
def test_a_slow_rate_must_divide_the_run(fmu_dir, multirate):
    err = one_line(cli("run", "circle", *QUICK, "--every", "planner=1000000"))
    assert "does not divide the run" in err
    out, ssd = multirate
    bad = out / "hint.ssd"
    bad.write_text(ssd.replace('<osp:StepSizeHint value="0.002"/>', '<osp:StepSizeHint value="1e6"/>'))
    t0 = time.monotonic()
    err = one_line(cli("run", "--system", str(bad), *QUICK))
    assert "does not divide the run" in err and time.monotonic() - t0 < 30


@pytest.mark.subprocess
def test_step_timeout_stops_a_slow_python_step_promptly(fmu_dir, tmp_path):
    # dt_max = 1e-8 s: 1e5 RK4 sub-steps per 1 ms step, far longer than the 0.2 s limit
    t0 = time.monotonic()
    proc = cli("run", "circle", "--stop", "5", "--no-plot", "--set", "plant.dt_max=1e-8",
               "--step-timeout", "0.2", "--out", str(tmp_path / "o"))
    wall = time.monotonic() - t0
    assert proc.returncode == 1, proc.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["reason"] == "fault"
    assert m["message"].startswith("plant: fmi2DoStep took longer than the step time limit of 0.2 s")
    assert wall < 20  # the 5000 steps would take minutes


@pytest.mark.subprocess
@pytest.mark.usefixtures("terminal_signals")
def test_two_signals_during_a_long_step_are_an_interruption_not_a_fault(fmu_dir, tmp_path):
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "circle", "--stop", "5",
                             "--no-plot", "--set", "plant.dt_max=1e-9", "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    while line and not line.startswith("simulating"):
        line = proc.stderr.readline()
    # "simulating" comes when every FMU is initialised, before the first step. With
    # dt_max = 1e-9 the plant's first step is 1e6 RK4 sub-steps in Python (about 5 s here,
    # longer on a slower or loaded machine), so both signals land inside it
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)  # the second one breaks into the plant's long step
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["reason"] == "interrupted"
    assert m["t_end"] == 0.0  # no step finished: it was the first step that was broken into


# ------------------------------------------------------------------------- loses finished work

@pytest.mark.usefixtures("terminal_signals")
def test_a_signal_while_the_results_are_written_saves_them(fmu_dir, tmp_path, monkeypatch, capsys):
    from orchestrator.cli import main
    from orchestrator.outputs import results
    real = results.write_csv

    def interrupted_write(*a, **k):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C in the middle of writing, twice: the
        os.kill(os.getpid(), signal.SIGINT)  # second must not break a finished run's files
        return real(*a, **k)
    monkeypatch.setattr(results, "write_csv", interrupted_write)
    out = tmp_path / "o"
    assert main(["run", "circle", *QUICK, "--out", str(out)]) == 130
    assert "the results were completed first" in capsys.readouterr().err
    m = json.loads((out / "metrics.json").read_text())
    assert m["reason"] == "finished" and (out / "timeseries.csv").stat().st_size > 0


# leftovers of a killed process: tests/robustness/test_ownership.py (issue 20: ownership by marker)


def test_a_recording_that_cannot_spill_ends_the_run_as_a_fault(fmu_dir, monkeypatch):
    import errno

    from orchestrator.cosim import recording
    from orchestrator.cosim.figure2 import figure2_system
    from orchestrator.cosim.master import simulate

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(recording.tempfile, "TemporaryFile", full)
    s = figure2_system("circle")
    s.stop = 0.2
    r = simulate(s, chunk_rows=50)  # the first full chunk must spill
    assert r.reason == "fault" and "cannot spill the recording" in r.message
    assert "No space left on device" in r.message


# ------------------------------------------------------------------- crashes instead of errors

def _with_binary(src, dst, transform):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename.startswith("binaries/linux64/"):
                data = transform(data)
            zout.writestr(item, data)
    return dst


@pytest.mark.subprocess
def test_a_truncated_or_foreign_binary_is_a_one_line_error(fmu_dir, tmp_path):
    src = fmu_dir / "PiSpeedController.fmu"
    cut = _with_binary(src, tmp_path / "Cut.fmu", lambda b: b[: len(b) // 2])
    err = one_line(cli("run", "circle", *QUICK, "--replace", f"pi_left={cut}"))
    assert "is truncated" in err and "component pi_left" in err
    so = tmp_path / "empty.so"
    (tmp_path / "empty.c").write_text("int nothing(void) { return 0; }\n")
    subprocess.run(["gcc", "-shared", "-fPIC", str(tmp_path / "empty.c"), "-o", str(so)], check=True)
    foreign = _with_binary(src, tmp_path / "NoFmi.fmu", lambda b: so.read_bytes())
    err = one_line(cli("run", "circle", *QUICK, "--replace", f"pi_left={foreign}"))
    assert "does not export the FMI 2.0 functions" in err
    text = _with_binary(src, tmp_path / "Text.fmu", lambda b: b"#!/bin/sh\necho hi\n")
    assert "is not an ELF shared library" in one_line(
        cli("run", "circle", *QUICK, "--replace", f"pi_left={text}"))


MALFORMED = {
    'baseStepSize="abc"': (('baseStepSize="0.001"', 'baseStepSize="abc"'), "baseStepSize='abc' is not a number"),
    "baseStepSize missing": (('baseStepSize="0.001"', ''), "attribute baseStepSize is missing"),
    'monitorMax="abc"': (('monitorMax="0.4"', 'monitorMax="abc"'), "monitorMax='abc' is not a number"),
    'monitor="nosuch"': (('monitor="planner.e_gui"', 'monitor="nosuch.e"'), "no component 'nosuch'"),
    "monitor without a variable": (('monitor="planner.e_gui"', 'monitor="tracker"'),
                                   "must be written component.variable"),
}


@pytest.mark.subprocess
@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_master_annotations_are_one_line_errors(exported, tmp_path, case):
    (old, new), words = MALFORMED[case]
    ssd = (exported / "SystemStructure.ssd").read_text()
    assert old in ssd
    bad = exported / f"bad-{abs(hash(case))}.ssd"
    bad.write_text(ssd.replace(old, new, 1))
    assert words in one_line(cli("run", "--system", str(bad), *QUICK, "--out", str(tmp_path / "o")))
    assert not (tmp_path / "o").exists()


@pytest.mark.subprocess
@pytest.mark.parametrize("hint,words", [("abc", "is not a number"), ("nan", "must be a finite number > 0"),
                                        ("0", "must be a finite number > 0")])
def test_malformed_step_size_hints_are_one_line_errors(multirate, hint, words):
    out, ssd = multirate
    bad = out / f"hint-{hint}.ssd"
    bad.write_text(ssd.replace('<osp:StepSizeHint value="0.002"/>', f'<osp:StepSizeHint value="{hint}"/>'))
    assert words in one_line(cli("run", "--system", str(bad), *QUICK))


@pytest.mark.subprocess
def test_a_huge_ssp_archive_is_refused_while_extracting(exported, monkeypatch):
    from orchestrator.errors import ConfigError
    from orchestrator.ssp import read as ssp_import
    monkeypatch.setattr(ssp_import, "MAX_EXTRACTED", 1 << 20)  # the FMUs are bigger than 1 MiB
    with pytest.raises(ConfigError, match="extracts to more than 1 MiB"):
        ssp_import.read_system(exported / "lemniscate-lpc.ssp")
    monkeypatch.setattr(ssp_import, "MAX_MEMBERS", 3)
    with pytest.raises(ConfigError, match="archive members, more than 3"):
        ssp_import.read_system(exported / "lemniscate-lpc.ssp")


@pytest.mark.subprocess
@pytest.mark.parametrize("argv,words", [
    (["run", "circle", "--controller", "pid", "--set", "tracker.error_signal=4294967299"],
     "out of the Integer range"),  # planner.curve is the trajectory's (refused first)
    (["tune", "pid", "--scheduler", "ucx://127.0.0.1:8786", "--workers", "0"], "must start with tcp:// or tls://"),
    (["tune", "pid", "--scheduler", "tls://127.0.0.1:8786"], "a tls:// scheduler needs --tls-ca-file"),
    (["tune", "pid", "--scheduler", "tcp://127.0.0.1:8786", "--connect-timeout", "nan"],
     "connect timeout must be a finite"),
    (["studies", "--scheduler", "ucx://x:1", "--samples", "1"], "must start with tcp:// or tls://"),
])
def test_bad_values_are_one_line_errors(fmu_dir, tmp_path, argv, words):
    extra = ["--out", str(tmp_path / "o")]
    assert words in one_line(cli(*argv, *extra))
    assert not (tmp_path / "o").exists()


HOSTILE_SCENARIOS = [
    ("stop = true\n", "stop must be a number, got True"),
    ("step = true\n", "step must be a number, got True"),
    ("e_max = \"far\"\n", "e_max must be a number"),
    ("x = " + "[" * 2000 + "]" * 2000 + "\n", "scenario file"),
    # 100000 items (300 kB: a million is 3 MB, beyond the scenario file's 1 MiB cap, which
    # tests/commands/test_cli.py's BAD rows show)
    ("[parameters.plant]\nm = [" + ", ".join(["1"] * 100_000) + "]\n", "plant.m must be a number"),
]


@pytest.mark.subprocess
@pytest.mark.parametrize("text,words", HOSTILE_SCENARIOS,
                         ids=["stop-bool", "step-bool", "e_max-text", "nested-2000", "million-list"])
def test_hostile_scenario_values_are_short_one_line_errors(fmu_dir, tmp_path, text, words):
    s = tmp_path / "s.toml"
    s.write_text('trajectory = "circle"\n' + text)
    err = one_line(cli("run", "--scenario", str(s), *QUICK))
    assert words in err and len(err) < 500


@pytest.mark.cluster
def test_the_local_dask_cluster_serves_nothing_over_http_and_does_not_profile():
    """The local cluster of tune/paper/studies: Dask starts HTTP servers in the scheduler and
    in each worker anyway; they must serve no route (/health, /metrics, /json/...: 404), so
    nothing of the cluster is readable from the machine's network, and the workers' stack
    profiler (for a dashboard that is off) must be off; the caller's environment is left as
    it was."""
    import os
    import urllib.error
    import urllib.request

    from orchestrator.tuning.evaluators import dask_client
    environ = dict(os.environ)
    client, cluster = dask_client(1, None, 10, None)
    try:
        # nor does it leave Dask's worker variables (OMP_NUM_THREADS=1, ...) in this process
        assert dict(os.environ) == environ
        ports = [cluster.scheduler.http_server.port]
        ports += list(client.run(lambda dask_worker: dask_worker.http_server.port).values())
        assert len(ports) == 2
        for port in ports:
            for route in ("/health", "/metrics", "/json/identity.json", "/status"):
                with pytest.raises(urllib.error.HTTPError) as exc:
                    urllib.request.urlopen(f"http://127.0.0.1:{port}{route}", timeout=5)
                assert exc.value.code == 404, (port, route)
        import dask
        profiled = client.run(lambda: dask.config.get("distributed.worker.profile.enabled"))
        assert list(profiled.values()) == [False]
    finally:
        client.close()
        cluster.close()
