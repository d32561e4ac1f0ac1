"""``fmi-check``'s verdicts come from the numbers the tools report (issue #19).

The FMU Compliance Checker and fmusim are not part of the project (docs/fmi-notes.md has the
commands that built them and what they reported on every FMU). These tests run the command
on stand-in executables that write what the real tools write (the checker's summary, fmusim's
log and CSV files; the formats are those of the runs recorded in docs/fmi-notes.md), so each
way a run can fail must turn its verdict and the exit code; no real FMU is needed or opened.
"""

import stat

import pytest
from conftest import cli, one_line

from orchestrator.building import fmi_tools

MODEL = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{0}}">
  <CoSimulation modelIdentifier="{name}"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>
"""


SUMMARY = ("FMU check summary:\nFMU reported:\n\t{fmu} warning(s) and error(s)\nChecker reported:\n"
           "\t{warn} Warning(s)\n\t{err} Error(s)\n")


def _tool(path, body):
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def _rows_awk(rows, step, value):
    """Shell: ``rows`` rows "t,value" with t = 0, step, 2 step, ... (increasing, finite)."""
    return (f"awk -v n={rows} -v v=\"{value}\" 'BEGIN {{ for (i = 0; i < n; i++) "
            f"printf \"%.17g,%s\\n\", i * {step}, v }}'")


def fake_checker(tmp_path, fmu=0, warn=0, err=0, rows=fmi_tools.CHECKER_ROWS, rc=0, native_row="1",
                 header='"time","y"'):
    """A checker that writes the summary with these counts and ``rows`` output rows of t
    and y = 1 (the native twins' say y = ``native_row``); arguments as fmuCheck takes them."""
    summary = SUMMARY.format(fmu=fmu, warn=warn, err=err)
    return _tool(tmp_path / "fmuCheck", f"""
while [ $# -gt 1 ]; do case "$1" in -e) log="$2"; shift 2;; -o) csv="$2"; shift 2;; *) shift;; esac; done
printf '{summary}' > "$log"
y=1; case "$1" in *C.fmu) y={native_row};; esac
echo '{header}' > "$csv"; {_rows_awk(rows, 0.08, "$y")} >> "$csv"
exit {rc}
""")


def fake_fmusim(tmp_path, logged="", rows=fmi_tools.FMUSIM_ROWS, rc=0, body=None):
    """An fmusim that logs ``logged`` and writes ``rows`` rows of t and y = 1 (or runs
    ``body`` after logging)."""
    body = body or "echo '\"time\",\"y\"' > \"$csv\"; " + _rows_awk(rows, 0.001, 1) + ' >> "$csv"'
    return _tool(tmp_path / "fmusim", f"""
while [ $# -gt 1 ]; do case "$1" in --log-file) log="$2"; shift 2;; --output-file) csv="$2"; shift 2;; *) shift;; esac; done
printf '{logged}' > "$log"
{body}
exit {rc}
""")


def _fmu(path, name):
    """A file with a model description only (input u, output y): what fmi-check reads."""
    import zipfile
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", MODEL.format(name=name))
    return path


@pytest.fixture
def fmu_dir(tmp_path):
    d = tmp_path / "fmus"
    d.mkdir()
    for name in ("Pi", "PiC"):  # a pythonfmu FMU and its native twin (descriptions only)
        _fmu(d / f"{name}.fmu", name)
    return d


def check(fmu_dir, **tools):
    """check_fmus on the stand-ins: no FMU here can run, so no comparison with the project's
    run (the last tests of this file compare on real FMUs)."""
    return fmi_tools.check_fmus(fmu_dir, reference=None, **tools)


@pytest.mark.subprocess
def test_clean_runs_and_identical_twins_pass(fmu_dir, tmp_path):
    runs = check(fmu_dir, checker=fake_checker(tmp_path), fmusim=fake_fmusim(tmp_path))
    assert [(r.tool, r.fmu, r.passed) for r in runs] == [
        ("checker", "Pi.fmu", True), ("fmusim", "Pi.fmu", True),
        ("checker", "PiC.fmu", True), ("fmusim", "PiC.fmu", True)]
    text, ok = fmi_tools.report(runs)
    assert ok and text.endswith("4 of 4 tool runs passed, 2 of 2 twin pairs identical: all passed")
    assert "| checker | Pi.fmu | 0 | 0 | 0 | 0 | 501 (501) | passed |" in text


@pytest.mark.subprocess
@pytest.mark.parametrize("counts", [dict(fmu=1), dict(warn=1), dict(err=2), dict(rc=1),
                                    dict(rows=fmi_tools.CHECKER_ROWS - 1)])
def test_each_checker_finding_fails_the_run(fmu_dir, tmp_path, counts):
    runs = check(fmu_dir, checker=fake_checker(tmp_path, **counts))
    assert not any(r.passed for r in runs)
    text, ok = fmi_tools.report(runs)
    assert not ok and "0 of 2 tool runs passed" in text and "NOT all passed" in text


@pytest.mark.subprocess
def test_a_log_without_the_summary_is_no_pass(fmu_dir, tmp_path):
    checker = _tool(tmp_path / "fmuCheck", "exit 0\n")  # says nothing, writes nothing
    runs = check(fmu_dir, checker=checker)
    assert [(r.tool_errors, r.rows, r.passed) for r in runs] == [(-1, 0, False)] * 2


@pytest.mark.subprocess
@pytest.mark.parametrize("fake", [dict(logged="[WARNING] something\\n"), dict(rc=139),
                                  dict(rows=fmi_tools.FMUSIM_ROWS - 1)])
def test_each_fmusim_finding_fails_the_run(fmu_dir, tmp_path, fake):
    runs = check(fmu_dir, fmusim=fake_fmusim(tmp_path, **fake))
    assert [r.passed for r in runs] == [False, False]


@pytest.mark.subprocess
def test_a_twin_that_writes_other_numbers_fails(fmu_dir, tmp_path):
    runs = check(fmu_dir, checker=fake_checker(tmp_path, native_row="1.0000001"))
    assert all(r.passed for r in runs)  # each run on its own is clean ...
    assert fmi_tools.twin_pairs(runs) == {("checker", "Pi.fmu", "PiC.fmu"): False}
    text, ok = fmi_tools.report(runs)  # ... but the twins disagree
    assert not ok and "| checker | Pi.fmu | PiC.fmu | NO |" in text


@pytest.mark.subprocess
def test_the_command_exits_1_unless_all_passed(fmu_dir, tmp_path):
    bad = cli("fmi-check", "--fmu-dir", str(fmu_dir), env={"AGV_FMUCHECK": str(fake_checker(tmp_path, err=1))})
    assert bad.returncode == 1 and "NOT all passed" in bad.stdout, bad.stderr


@pytest.mark.subprocess
@pytest.mark.parametrize("args,words", [
    ([], "fmi-check needs --checker PATH (or $AGV_FMUCHECK) or --fmusim PATH"),
    (["--checker", "/nonexistent/fmuCheck"], "--checker /nonexistent/fmuCheck: not an executable file"),
    (["--fmusim", "README.md"], "--fmusim README.md: not an executable file"),
])
def test_bad_tool_paths_are_one_line_errors(fmu_dir, args, words):
    proc = cli("fmi-check", "--fmu-dir", str(fmu_dir), *args, env={"AGV_FMUCHECK": "", "AGV_FMUSIM": ""})
    assert words in one_line(proc)


@pytest.mark.subprocess
def test_an_empty_fmu_directory_is_a_one_line_error(tmp_path):
    empty = tmp_path / "none"
    empty.mkdir()
    proc = cli("fmi-check", "--fmu-dir", str(empty), "--fmusim", str(fake_fmusim(tmp_path)))
    assert f"no .fmu files in {empty}" in one_line(proc)


# ---- --state: the round trip through fmusim (save at 1 s, restore in a new process)



@pytest.fixture
def state_fmus(tmp_path):
    """Two FMU files with a model description only (one input, u): what --state reads."""
    import zipfile
    d = tmp_path / "state_fmus"
    d.mkdir()
    for name in ("Pi", "PiC"):
        with zipfile.ZipFile(d / f"{name}.fmu", "w") as z:
            z.writestr("modelDescription.xml", MODEL.format(name=name))
    return d


def fake_state_fmusim(tmp_path, restored="v", crash_on_save=False):
    """An fmusim whose rows are t (as fmusim prints it) and a value: ``v``, or ``restored``
    in a run started from a state file; it writes 10 bytes of state when asked (or, with
    ``crash_on_save``, crashes there as fmusim c8d4e6d does)."""
    return _tool(tmp_path / "fmusim", f"""
start=0; stop=40; final=""; initial=""
while [ $# -gt 1 ]; do case "$1" in
  --start-time) start="$2"; shift 2;; --stop-time) stop="$2"; shift 2;;
  --final-fmu-state-file) final="$2"; shift 2;; --initial-fmu-state-file) initial="$2"; shift 2;;
  --output-file) csv="$2"; shift 2;; --input-file) grep -q '"u"' "$2" || exit 3; shift 2;; *) shift;; esac; done
v=v; [ -n "$initial" ] && v={restored}
if [ -n "$final" ]; then printf 0123456789 > "$final"; {'exit 139' if crash_on_save else ':'}; fi
echo '"time","y"' > "$csv"
[ "$stop" = 40 ] && {{ {_rows_awk(fmi_tools.FMUSIM_ROWS, 0.001, 1)} >> "$csv"; exit 0; }}  # the plain run
awk -v a="$start" -v b="$stop" -v v="$v" 'BEGIN {{ for (i = a * 1024; i <= b * 1024; i++) printf "%.10g,%s\\n", i / 1024, v }}' >> "$csv"
exit 0
""")


@pytest.mark.subprocess
def test_a_state_round_trip_that_continues_the_run_passes(state_fmus, tmp_path):
    runs = check(state_fmus, fmusim=fake_state_fmusim(tmp_path), state=True)
    states = [r for r in runs if isinstance(r, fmi_tools.StateRun)]
    assert [(r.fmu, r.returncodes, r.state_bytes, r.rows, r.passed) for r in states] == [
        ("Pi.fmu", (0, 0, 0), 10, 1024, True), ("PiC.fmu", (0, 0, 0), 10, 1024, True)]
    text, ok = fmi_tools.report(runs)
    assert ok and "| Pi.fmu | 0/0/0 | 10 | 1024 | yes | passed |" in text
    assert "2 of 2 state round trips passed: all passed" in text


@pytest.mark.subprocess
@pytest.mark.parametrize("fake", [dict(restored="w"), dict(crash_on_save=True)])
def test_a_restore_that_changes_the_run_or_a_crash_fails(state_fmus, tmp_path, fake):
    runs = check(state_fmus, fmusim=fake_state_fmusim(tmp_path, **fake), state=True)
    states = [r for r in runs if isinstance(r, fmi_tools.StateRun)]
    assert not any(r.passed for r in states)
    assert "0 of 2 state round trips passed: NOT all passed" in fmi_tools.report(runs)[0]


@pytest.mark.subprocess
def test_state_needs_fmusim(state_fmus, tmp_path):
    proc = cli("fmi-check", "--fmu-dir", str(state_fmus), "--state", "--checker",
               str(fake_checker(tmp_path)), env={"AGV_FMUSIM": ""})
    assert "fmi-check --state needs --fmusim PATH" in one_line(proc)


@pytest.mark.subprocess
def test_native_fmus_need_no_shared_libpython_but_pythonfmu_ones_do(state_fmus, tmp_path, monkeypatch):
    """Without a shared libpython (simulated) the native FMUs are still checked; a pythonfmu
    FMU in the directory (its generationTool) is a ConfigError naming the interpreter."""
    import zipfile
    from orchestrator.errors import ConfigError

    def no_libpython():
        raise ConfigError("this Python (x) is not a shared-library build (Py_ENABLE_SHARED)")
    monkeypatch.setattr(fmi_tools, "python_host_environment", no_libpython)
    runs = check(state_fmus, fmusim=fake_fmusim(tmp_path))
    assert [r.passed for r in runs] == [True, True]
    with zipfile.ZipFile(state_fmus / "Py.fmu", "w") as z:
        z.writestr("modelDescription.xml", MODEL.format(name="Py").replace(
            'guid="{0}"', 'guid="{0}" generationTool="PythonFMU 0.7.0"'))
    with pytest.raises(ConfigError, match="not a shared-library build"):
        check(state_fmus, fmusim=fake_fmusim(tmp_path))


# ---- issue #30, item 14: a tool that hangs, floods or only prints rows ----------------------

@pytest.mark.subprocess
def test_a_hanging_tool_is_a_one_line_error_and_its_process_group_is_killed(fmu_dir, tmp_path):
    """fmusim that starts a child and hangs: after --timeout the command stops with one
    line naming the tool and the FMU, and the child is gone too (it was left running)."""
    import os
    import time
    pid_file = tmp_path / "child.pid"
    hang = fake_fmusim(tmp_path, body=f"sleep 600 & echo $! > {pid_file}; sleep 600")
    t0 = time.monotonic()
    proc = cli("fmi-check", "--fmu-dir", str(fmu_dir), "--fmusim", str(hang), "--timeout", "1")
    assert time.monotonic() - t0 < 60
    assert one_line(proc, code=1) == ("error: fmi-check: fmusim on Pi.fmu did not finish within 1 s "
                                      "(--timeout); it was killed with its process group")
    child = int(pid_file.read_text())
    for _ in range(50):
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"the hanging tool's child {child} still runs")


@pytest.mark.subprocess
@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "x"])
def test_a_bad_timeout_is_a_one_line_error(fmu_dir, tmp_path, value):
    proc = cli("fmi-check", "--fmu-dir", str(fmu_dir), "--fmusim", str(fake_fmusim(tmp_path)),
               "--timeout", value)
    assert (f"argument --timeout: invalid float value: '{value}'" if value == "x" else
            f"fmi-check --timeout must be a finite number of seconds > 0, got {float(value)!r}") \
        in one_line(proc)


@pytest.mark.subprocess
def test_a_tool_that_floods_its_output_is_killed_and_not_passed(fmu_dir, tmp_path):
    """`yes` as fmusim's output: read up to OUTPUT_CAP, then killed (memory stays bounded),
    and the run is not passed, with the reason."""
    flood = fake_fmusim(tmp_path, body='echo \'"time","y"\' > "$csv"; yes flood')
    runs = check(fmu_dir, fmusim=flood)
    assert [r.passed for r in runs] == [False, False]
    assert all(r.problem == f"it printed more than {fmi_tools.OUTPUT_CAP} bytes (killed)" for r in runs)
    text, ok = fmi_tools.report(runs)
    assert not ok and f"- fmusim on Pi.fmu: it printed more than {fmi_tools.OUTPUT_CAP} bytes" in text


@pytest.mark.subprocess
@pytest.mark.parametrize("body,problem", [
    # the case: only 40001 numbers, one a line, under a header
    ('echo \'"time","y"\' > "$csv"; seq 1 40001 >> "$csv"', "CSV line 2 has 1 fields, the header 2"),
    ('seq 1 40002 > "$csv"', "its CSV's first column is ['1'], not 'time'"),
    ('echo \'"time","z"\' > "$csv"; ' + _rows_awk(40001, 0.001, 1) + ' >> "$csv"',
     "its CSV's columns are ['z'], the FMU's outputs are ['y']"),
    ('echo \'"time","y"\' > "$csv"; ' + _rows_awk(40001, 0.001, "nan") + ' >> "$csv"',
     "CSV line 2 holds a value that is not finite"),
    ('echo \'"time","y"\' > "$csv"; ' + _rows_awk(40001, 0, 1) + ' >> "$csv"', "does not increase"),
    (":", "it wrote no CSV"),
])
def test_rows_alone_do_not_pass(fmu_dir, tmp_path, body, problem):
    runs = check(fmu_dir, fmusim=fake_fmusim(tmp_path, body=body))
    assert not any(r.passed for r in runs)
    assert all(problem in r.problem for r in runs), [r.problem for r in runs]


@pytest.mark.subprocess
def test_values_are_compared_with_the_reference(fmu_dir, tmp_path):
    """Each row against ``reference`` (the project's run by default): y = 1 everywhere
    passes, one value off by 1e-5 relative does not, naming the output and the time."""
    def ones(fmu, times):
        return [{"y": 1.0} for _ in times]
    good = fmi_tools.check_fmus(fmu_dir, fmusim=fake_fmusim(tmp_path), reference=ones)
    assert [r.passed for r in good] == [True, True]
    off = fake_fmusim(tmp_path, body='echo \'"time","y"\' > "$csv"; ' + _rows_awk(40001, 0.001, 1)
                      + ' | sed "3s/,1$/,1.00001/" >> "$csv"')
    bad = fmi_tools.check_fmus(fmu_dir, fmusim=off, reference=ones)
    assert [r.problem for r in bad] == ["at t = 0.002 s y is 1.00001, the project's run gives 1.0"] * 2


FMPY_CHECKER = r"""#!{python}
# fmuCheck as this test needs it, on fmpy: -h H -e LOG -o CSV FMU; 500 output points to 40 s
import os, sys
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
a = sys.argv[1:]
opt = dict(zip(a[:-1:2], a[1:-1:2]))
md = read_model_description(a[-1])
outs = [v for v in md.modelVariables if v.causality == "output"]
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(a[-1]),
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
fmu.instantiate(); fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode(); fmu.exitInitializationMode()
h = float(opt["-h"]); lines = []
for n in range(40001):
    if n % 80 == 0:
        row = fmu.getReal([v.valueReference for v in outs])
        if n == 80 * 250 and os.environ.get("FAKE_OFF"):
            k = [v.name for v in outs].index(os.environ["FAKE_OFF"]); row[k] = row[k] * 1.001 + 1e-6
        lines.append(",".join([repr(n * h)] + [repr(x) for x in row]))
    if n < 40000:
        fmu.doStep(n * h, h)
open(opt["-o"], "w").write(",".join(['"time"'] + ['"%s"' % v.name for v in outs]) + "\n" + "\n".join(lines) + "\n")
open(opt["-e"], "w").write({summary!r})
"""


@pytest.mark.subprocess
def test_a_real_fmu_matches_the_projects_own_run(tmp_path):
    """TrajectoryPlannerC (outputs that move with time) in a stand-in checker on fmpy, another
    process: the CSV has the FMU's outputs and the project's values, the command exits 0; the
    same with x_d off by 1e-3 at t = 20 s exits 1 naming x_d."""
    import shutil
    import sys
    from orchestrator.building import build
    from orchestrator.paths import FMU_DIR
    build.ensure_built()
    d = tmp_path / "real"
    d.mkdir()
    shutil.copy(FMU_DIR / "TrajectoryPlannerC.fmu", d)
    checker = _tool(tmp_path / "fmuCheck", "")
    checker.write_text(FMPY_CHECKER.format(python=sys.executable, summary=SUMMARY.format(fmu=0, warn=0, err=0)))
    alone = {"AGV_FMUSIM": ""}  # the checker only, whatever the environment says
    good = cli("fmi-check", "--fmu-dir", str(d), "--checker", str(checker), env=alone)
    assert good.returncode == 0 and "1 of 1 tool runs passed" in good.stdout, good.stdout + good.stderr
    bad = cli("fmi-check", "--fmu-dir", str(d), "--checker", str(checker), env={"FAKE_OFF": "x_d", **alone})
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert "- checker on TrajectoryPlannerC.fmu: at t = 20 s x_d is " in bad.stdout, bad.stdout


# ---- --fmi 3: the FMI 3.0 FMUs in fmusim, the plant also as Model Exchange (issue #32) -------

MODEL3 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{{0}}">
  {me}<CoSimulation modelIdentifier="{name}"/>
  <ModelVariables>
    <Float64 name="time" valueReference="9" causality="independent" variability="continuous"/>
    <Float64 name="M_L" valueReference="0" causality="input" variability="continuous" start="0"/>
    <Float64 name="M_R" valueReference="1" causality="input" variability="continuous" start="0"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="2"/></ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture
def fmi3_dir(tmp_path):
    """FMI 3.0 descriptions only: Plant declares Model Exchange too, PlantC co-simulation
    only (as the FMI 3.0 AgvPlant.fmu and AgvPlantC.fmu do); inputs M_L, M_R, output y."""
    import zipfile
    d = tmp_path / "fmi3"
    d.mkdir()
    for name, me in (("Plant", '<ModelExchange modelIdentifier="Plant"/>\n  '), ("PlantC", "")):
        with zipfile.ZipFile(d / f"{name}.fmu", "w") as z:
            z.writestr("modelDescription.xml", MODEL3.format(name=name, me=me))
    return d


def fake_fmusim3(tmp_path, me_value="1"):
    """An fmusim that writes its arguments beside its CSV (``CSV.args``, one a line) and
    40 001 rows of t and y: 1 in co-simulation, ``me_value`` with ``--interface-type me``."""
    return _tool(tmp_path / "fmusim", f"""
printf '%s\\n' "$@" > "$PWD/args.tmp"; v=1
while [ $# -gt 1 ]; do case "$1" in --log-file) log="$2"; shift 2;; --output-file) csv="$2"; shift 2;;
  --interface-type) [ "$2" = me ] && v={me_value}; shift 2;; *) shift;; esac; done
mv "$PWD/args.tmp" "$csv.args"; : > "$log"
echo '"time","y"' > "$csv"; {_rows_awk(fmi_tools.FMUSIM_ROWS, 0.001, "$v")} >> "$csv"
""")


def _ones(calls):
    """A reference of y = 1 that records the inputs each call held."""
    def reference(fmu, times, inputs=None):
        calls.append((fmu.name, inputs))
        return [{"y": 1.0} for _ in times]
    return reference


def _args(fmi3_dir, tmp_path, monkeypatch, **kw):
    """check_fmus(fmi=3) on ``fmi3_dir`` with fake_fmusim3 (``kw``), each run's argv kept:
    (runs, {CSV name: argv}, reference calls)."""
    import shutil
    keep = tmp_path / "argv"
    keep.mkdir()
    real = fmi_tools._finish

    def finish(tool, fmu, proc, counts, csv_path, **rest):  # keep the argv before the temp dir goes
        shutil.copy(f"{csv_path}.args", keep / csv_path.name)
        return real(tool, fmu, proc, counts, csv_path, **rest)
    monkeypatch.setattr(fmi_tools, "_finish", finish)
    calls = []
    runs = fmi_tools.check_fmus(fmi3_dir, fmusim=fake_fmusim3(tmp_path, **kw), reference=_ones(calls), fmi=3)
    return runs, {p.name: p.read_text().split("\n")[:-1] for p in keep.iterdir()}, calls


@pytest.mark.subprocess
def test_fmi3_runs_every_fmu_in_cs_and_the_model_exchange_one_in_me_too(fmi3_dir, tmp_path, monkeypatch):
    """The FMU that declares Model Exchange gets a second run: fmusim's CVODE at 1e-10 with
    the torques held at ME_INPUTS, compared with the project's co-simulation run holding the
    same inputs; the co-simulation runs hold none (start values), as for FMI 2.0."""
    runs, argv, calls = _args(fmi3_dir, tmp_path, monkeypatch)
    assert [(r.tool, r.fmu, r.passed, r.deviation) for r in runs] == [
        ("fmusim", "Plant.fmu", True, 0.0), ("fmusim ME", "Plant.fmu", True, 0.0),
        ("fmusim", "PlantC.fmu", True, 0.0)]
    assert argv["Plant.me.csv"][:12] == ["--interface-type", "me", "--solver", "cvode", "--tolerance", "1e-10",
                                         "--start-value", "M_L", "0.2", "--start-value", "M_R", "0.6"]
    assert argv["Plant.sim.csv"][:2] == argv["PlantC.sim.csv"][:2] == ["--interface-type", "cs"]
    assert "--start-value" not in argv["Plant.sim.csv"]
    assert calls == [("Plant.fmu", None), ("Plant.fmu", {"M_L": 0.2, "M_R": 0.6}), ("PlantC.fmu", None)]
    text, ok = fmi_tools.report(runs)
    assert ok and "| fmusim ME | Plant.fmu | 0 | 0 | 0 | 0 | 40001 (40001) | passed | 0 |" in text
    assert text.endswith("3 of 3 tool runs passed, 1 of 1 twin pairs identical: all passed")


@pytest.mark.subprocess
@pytest.mark.parametrize("me_value,passed", [("1.00005", True), ("1.0002", False)])
def test_the_me_run_is_held_to_the_me_tolerance(fmi3_dir, tmp_path, monkeypatch, me_value, passed):
    """CVODE against the plant's RK4: 5e-5 off passes in ME (within ME_ABS_TOL = 1e-4, 50
    000 times the co-simulation tolerance), 2e-4 off does not, with the time and output."""
    assert fmi_tools.ME_ABS_TOL + fmi_tools.ME_REL_TOL < 2e-4 - 1e-12
    runs, _, _ = _args(fmi3_dir, tmp_path, monkeypatch, me_value=me_value)
    me = [r for r in runs if r.tool == "fmusim ME"]
    assert [(r.passed, r.deviation) for r in me] == [(passed, pytest.approx(float(me_value) - 1, rel=1e-9))]
    assert me[0].problem == ("" if passed else f"at t = 0 s y is {float(me_value)!r}, the project's run gives 1.0")
    assert all(r.passed for r in runs if r.tool == "fmusim")


@pytest.mark.subprocess
def test_the_cs_runs_keep_the_cs_tolerance_with_fmi3(fmi3_dir, tmp_path):
    """5e-5 off in co-simulation (ME_ABS_TOL would pass it) fails there."""
    off = fake_fmusim(tmp_path, body='echo \'"time","y"\' > "$csv"; ' + _rows_awk(40001, 0.001, "1.00005")
                      + ' >> "$csv"')
    runs = fmi_tools.check_fmus(fmi3_dir, fmusim=off, reference=_ones([]), fmi=3)
    assert [(r.tool, r.passed) for r in runs] == [("fmusim", False), ("fmusim ME", True), ("fmusim", False)]


@pytest.mark.subprocess
def test_fmi3_skips_the_checker_with_its_reason(fmi3_dir, tmp_path):
    """The FMU Compliance Checker reads FMI 1.0 and 2.0 only: with --fmi 3 it is not run (not
    even started: it would log errors in its own file) and the report says why first."""
    marker = tmp_path / "checker-ran"
    checker = _tool(tmp_path / "fmuCheck", f"touch {marker}\nexit 0\n")
    runs = fmi_tools.check_fmus(fmi3_dir, checker=checker, fmusim=fake_fmusim3(tmp_path),
                                reference=None, fmi=3)
    assert isinstance(runs[0], fmi_tools.Skipped) and [r.tool for r in runs[1:]] == ["fmusim", "fmusim ME", "fmusim"]
    assert not marker.exists()
    text, ok = fmi_tools.report(runs)
    assert ok and text.startswith("checker: not run with --fmi 3: the FMU Compliance Checker (FMI Library "
                                  "2.0.3) reads FMI 1.0 and 2.0 FMUs only\n")


@pytest.mark.subprocess
def test_fmi3_with_the_checker_alone_is_a_one_line_error(fmi3_dir, tmp_path):
    proc = cli("fmi-check", "--fmi", "3", "--fmu-dir", str(fmi3_dir), "--checker", str(fake_checker(tmp_path)),
               env={"AGV_FMUSIM": ""})
    assert one_line(proc) == ("error: fmi-check --fmi 3 needs --fmusim PATH (or $AGV_FMUSIM): the FMU "
                              "Compliance Checker (FMI Library 2.0.3) reads FMI 1.0 and 2.0 FMUs only")


@pytest.mark.subprocess
def test_an_fmu_of_the_other_version_is_a_one_line_error(fmu_dir, fmi3_dir, tmp_path):
    fmusim = str(fake_fmusim(tmp_path))
    proc = cli("fmi-check", "--fmi", "3", "--fmu-dir", str(fmu_dir), "--fmusim", fmusim)
    assert one_line(proc) == (f"error: fmi-check --fmi 3: {fmu_dir / 'Pi.fmu'} is an FMI 2.0 FMU, not 3.0 "
                              "(run fmi-check --fmi 2 on it)")
    proc = cli("fmi-check", "--fmu-dir", str(fmi3_dir), "--fmusim", fmusim)
    assert f"fmi-check --fmi 2: {fmi3_dir / 'Plant.fmu'} is an FMI 3.0 FMU, not 2.0" in one_line(proc)
    proc = cli("fmi-check", "--fmi", "4", "--fmu-dir", str(fmi3_dir), "--fmusim", fmusim)
    assert "argument --fmi: invalid choice: 4 (choose from 2, 3)" in one_line(proc)


@pytest.mark.subprocess
def test_fmi3_checks_fmus_fmi3_by_default(tmp_path):
    """Without --fmu-dir, --fmi 3 reads fmus/fmi3/ (here under AGV_COSIM_FMU_DIR), --fmi 2 fmus/."""
    d = tmp_path / "built"
    (d / "fmi3").mkdir(parents=True)
    fmusim = str(fake_fmusim(tmp_path))
    env = {"AGV_COSIM_FMU_DIR": str(d)}
    assert f"no .fmu files in {d / 'fmi3'} " in one_line(cli("fmi-check", "--fmi", "3", "--fmusim", fmusim, env=env))
    assert f"no .fmu files in {d} " in one_line(cli("fmi-check", "--fmusim", fmusim, env=env))


def test_the_reference_runs_an_fmi3_fmu_with_held_inputs():
    """project_reference on the FMI 3.0 PI twin: inputs at their start values give M = 0;
    v_ref - v = 1 held gives the issue's M(t) = Kp + Ki t = 100 + 1000 t (Kp = 100, Ki =
    1000 at their start values), the FMI 2.0 twin's numbers, to 1e-9."""
    from orchestrator.building import build
    from orchestrator.paths import FMU_DIR
    build.ensure_built()
    fmu = FMU_DIR / "fmi3" / "PiSpeedControllerC.fmu"
    assert fmi_tools.project_reference(fmu, [0.001, 1.0]) == [{"M": 0.0}, {"M": 0.0}]
    got = fmi_tools.project_reference(fmu, [0.001, 1.0], inputs={"v_ref": 1.0})
    assert got == [{"M": pytest.approx(101.0, abs=1e-9)}, {"M": pytest.approx(1100.0, abs=1e-9)}]
    assert fmi_tools.project_reference(FMU_DIR / "PiSpeedControllerC.fmu", [0.001, 1.0], inputs={"v_ref": 1.0}) == got


FMPY_FMUSIM = r"""#!{python}
# fmusim as fmi-check runs it, on fmpy: --interface-type cs|me [--solver cvode --tolerance TOL
# --start-value NAME VALUE ...] --log-file LOG --output-file CSV FMU, over the DefaultExperiment
import os, sys
from fmpy import read_model_description, simulate_fmu
a, opt, start = sys.argv[1:], {{}}, {{}}
i = 0
while i < len(a) - 1:
    if a[i] == "--start-value":
        start[a[i + 1]] = float(a[i + 2]); i += 3
    elif a[i] == "--logging-on":
        i += 1
    else:
        opt[a[i]] = a[i + 1]; i += 2
md = read_model_description(a[-1])
outs = [v.name for v in md.modelVariables if v.causality == "output"]
me = opt["--interface-type"] == "me"
r = simulate_fmu(a[-1], fmi_type="ModelExchange" if me else "CoSimulation", stop_time=40.0,
                 output_interval=0.001, step_size=0.001, start_values=start, solver="CVode",
                 relative_tolerance=float(os.environ.get("FAKE_TOL") or opt.get("--tolerance", "1e-4")))
open(opt["--output-file"], "w").write(",".join(['"time"'] + ['"%s"' % n for n in outs]) + "\n" + "".join(
    ",".join(repr(float(row[k])) for k in ["time"] + outs) + "\n" for row in r))
open(opt["--log-file"], "w").close()
"""


@pytest.mark.subprocess
def test_the_me_tolerance_holds_for_the_real_plant_on_fmpys_cvode(tmp_path):
    """The FMI 3.0 plant (pythonfmu3) in a stand-in fmusim on fmpy, another process: its CVODE
    at fmusim's 1e-10 over 40 s with the torques held is within ME_ABS_TOL of the project's
    RK4 run (as fmusim's CVODE, docs/fmi3.md), and the co-simulation run is the project's;
    CVODE at fmusim's default 1e-4 is not (off by about 0.7 rad at 40 s: the bound tells a
    loose integration from a tight one)."""
    import shutil
    import sys
    from orchestrator.building import build
    from orchestrator.paths import FMU_DIR
    build.ensure_built()
    d = tmp_path / "real"
    d.mkdir()
    shutil.copy(FMU_DIR / "fmi3" / "AgvPlant.fmu", d)
    fmusim = _tool(tmp_path / "fmusim", "")
    fmusim.write_text(FMPY_FMUSIM.format(python=sys.executable))
    good = cli("fmi-check", "--fmi", "3", "--fmu-dir", str(d), "--fmusim", str(fmusim), timeout=600)
    assert good.returncode == 0 and "2 of 2 tool runs passed" in good.stdout, good.stdout + good.stderr
    assert "| fmusim ME | AgvPlant.fmu | 0 | 0 | 0 | 0 | 40001 (40001) | passed |" in good.stdout
    loose = cli("fmi-check", "--fmi", "3", "--fmu-dir", str(d), "--fmusim", str(fmusim), timeout=600,
                env={"FAKE_TOL": "1e-4"})
    assert loose.returncode == 1 and "1 of 2 tool runs passed" in loose.stdout, loose.stdout + loose.stderr
    assert "- fmusim ME on AgvPlant.fmu: at t = " in loose.stdout


def _real_fmusim():
    """$AGV_FMUSIM (fmusim built as docs/fmi-notes.md says, with its state fix), or skip."""
    import os
    path = os.environ.get("AGV_FMUSIM")
    if not path:
        pytest.skip("no real fmusim: set AGV_FMUSIM (docs/fmi-notes.md says how to build it)")
    return path


def _fmi3_copy(tmp_path, names):
    import shutil
    from orchestrator.building import build
    from orchestrator.paths import FMU_DIR
    build.ensure_built()
    d = tmp_path / "fmi3"
    d.mkdir()
    for name in names:
        shutil.copy(FMU_DIR / "fmi3" / name, d)
    return d


@pytest.mark.subprocess
def test_real_fmusim_runs_fmi3_fmus_and_their_state(tmp_path):
    """The real fmusim on the FMI 3.0 PI twins and the native plant, with the state round
    trip: every run passed, the twins' CSVs identical (docs/fmi3.md has all 20 FMUs)."""
    fmusim = _real_fmusim()
    d = _fmi3_copy(tmp_path, ["PiSpeedController.fmu", "PiSpeedControllerC.fmu", "AgvPlantC.fmu"])
    proc = cli("fmi-check", "--fmi", "3", "--fmu-dir", str(d), "--fmusim", fmusim, "--state", timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.rstrip().endswith("3 of 3 tool runs passed, 1 of 1 twin pairs identical, 3 of 3 state "
                                         "round trips passed: all passed"), proc.stdout


@pytest.mark.subprocess
def test_real_fmusim_runs_the_fmi3_plant_as_model_exchange(tmp_path):
    fmusim = _real_fmusim()
    d = _fmi3_copy(tmp_path, ["AgvPlant.fmu"])
    proc = cli("fmi-check", "--fmi", "3", "--fmu-dir", str(d), "--fmusim", fmusim, "--timeout", "60", timeout=600)
    assert proc.returncode == 0 and "| fmusim ME | AgvPlant.fmu |" in proc.stdout, proc.stdout + proc.stderr


@pytest.mark.subprocess
def test_a_relative_fmu_dir_reaches_the_tools(fmu_dir, tmp_path):
    """The tools run in a temporary directory: a relative --fmu-dir is resolved first (an
    fmusim that exits 3 on an FMU path it cannot open, as the real one does)."""
    import os
    from conftest import ROOT
    rows = 'echo \'"time","y"\' > "$csv"; ' + _rows_awk(40001, 0.001, 1) + ' >> "$csv"'
    fmusim = fake_fmusim(tmp_path, body=f'[ -f "$1" ] || exit 3; {rows}')
    proc = cli("fmi-check", "--fmu-dir", os.path.relpath(fmu_dir, ROOT), "--fmusim", str(fmusim))
    # exit 0 and every row (the stand-in FMUs cannot run, so the project's comparison fails)
    assert "| fmusim | Pi.fmu | 0 | 0 | 0 | 0 | 40001 (40001) |" in proc.stdout, proc.stdout + proc.stderr
