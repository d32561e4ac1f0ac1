"""``python -m orchestrator`` as a user runs it: outputs, reproducibility, bad input."""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
METRIC_KEYS = {"MAE", "RMSE", "ME", "STD", "MAX", "YAR"}


def cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def two_runs(fmu_dir, tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    procs = [cli("run", "lemniscate", "--out", str(base / name), "--no-plot" if name == "b" else "--stop=40")
             for name in ("a", "b")]
    return base, procs


@pytest.mark.subprocess
@pytest.mark.slow
def test_run_writes_timeseries_metrics_and_plots(two_runs):
    base, procs = two_runs
    assert procs[0].returncode == 0, procs[0].stderr
    out = base / "a"
    assert {p.name for p in out.iterdir()} == {"timeseries.csv", "metrics.json", "tracking.png",
                                              "dynamics.png", ".agv-cosim"}
    m = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS <= set(m)
    assert m["completed"] is True and m["reason"] == "finished" and m["t_end"] == 40.0
    assert m["parameters"]["plant"]["L_b"] == 1.0 and m["parameters"]["tracker"]["K"] == 1.5
    assert m["parameters"]["plant"]["x0"] == pytest.approx(2.2627416997969525, abs=1e-12)
    assert m["step"] == 0.001 and m["versions"]["fmpy"] and m["versions"]["pythonfmu"] == "0.7.0"
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time"
    for name in ("tracker.e", "tracker.e_x", "tracker.e_y", "tracker.e_lat", "plant.x_h",
                 "pi_left.M", "planner.v_refd", "ik.v_L_ref"):
        assert name in header
    # the summary line names the outcome and the metrics
    assert "finished" in procs[0].stdout and "MAE" in procs[0].stdout


@pytest.mark.subprocess
@pytest.mark.slow
def test_identical_runs_give_byte_identical_timeseries(two_runs):
    base, procs = two_runs
    assert procs[1].returncode == 0, procs[1].stderr
    a = (base / "a" / "timeseries.csv").read_bytes()
    b = (base / "b" / "timeseries.csv").read_bytes()
    assert len(a) > 1_000_000 and a == b


@pytest.mark.subprocess
def test_help_explains_every_option():
    top = cli("--help")
    assert top.returncode == 0 and "run" in top.stdout and "build" in top.stdout
    run = cli("run", "--help")
    for opt in ("--controller", "--set", "--replace", "--scenario", "--stop", "--step",
                "--coupling", "--no-plot", "--out"):
        assert opt in run.stdout


BAD = [
    (["run", "squircle"], "unknown trajectory 'squircle'; allowed: circle, ellipse, lemniscate"),
    (["build", "--script", "README.md"], "README.md: not a Python script (.py) to build an FMU from"),
    (["build", "--script", "sources/agv_plant.py", "--out", "no/such/dir"],
     "no/such/dir: not a directory to build the FMU into"),
    (["run", "circle", "--set", "plant.mass=1"], "has no parameter 'mass'; its parameters are: L_h"),
    (["run", "circle", "--set", "robot.m=1"], "unknown component 'robot'; components: planner"),
    (["run", "circle", "--set", "plant.m=heavy"], "value must be a number, got 'heavy'"),
    (["run", "circle", "--set", "plant.m=nan"], "plant.m must be a finite number"),
    (["run", "circle", "--set", "plant.L_b=inf"], "plant.L_b must be finite"),
    (["run", "circle", "--set", "plant.m=0"], "plant rejected its parameters: m must be finite and > 0"),
    (["run", "circle", "--set", "tracker.a=0"], "tracker rejected its parameters: a must be finite and > 0"),
    (["run", "circle", "--step", "0"], "step must be finite and > 0"),
    (["run", "circle", "--step=-1e-3"], "step must be finite and > 0"),
    (["run", "circle", "--stop=-5"], "stop time must be finite and > 0"),
    (["run", "circle", "--stop", "0"], "stop time must be finite and > 0"),
    (["run", "circle", "--stop", "1.0005"], "not a whole number of steps"),
    (["run", "circle", "--replace", "pi_left=/nonexistent/pi.fmu"], "FMU file not found"),
    (["run"], "no trajectory given"),
    (["run", "circle", "--coupling", "magic"], "invalid choice: 'magic'"),
    (["run", "circle", "--set", "tracker.x_h=nan"], "tracker.x_h must be a finite number"),
    (["sweep", "circle", "--fmus", "native"], "sweep needs at least one --grid"),
    (["sweep", "circle", "--grid", "tracker.K"], "--grid expects COMP.VAR=V1,V2,..."),
    (["sweep", "circle", "--grid", "tracker.K=1,x"], "value must be a number, got 'x'"),
    (["sweep", "circle", "--grid", "tracker.k=1,2", "--fmus", "native", "--workers", "0"],
     "has no parameter 'k'; its parameters are: K, a"),
    (["sweep", "circle", "--grid", "tracker.K=1,2", "--metric", "MAE"], "unknown metric 'MAE'"),
    (["sweep", "circle", "--grid", "tracker.K=1,2", "--grid", "tracker.K=3"],
     "--grid tracker.K is given twice; give each setting once"),
    (["sweep", "circle", "--grid", "tracker.K=0.5:3:1000000000"],
     "the grid has 1000000000 points (tracker.K 1000000000), more than the bound of 100000"),
    (["sweep", "circle", "--grid", "tracker.K=0.5:3:100000", "--grid", "plant.m=1:2:100000"],
     "the grid has 10000000000 points (tracker.K 100000 x plant.m 100000), more than the bound"),
    (["run", "lemniscate", "--set", "planner.curve=1"],
     "parameter planner.curve = 1 contradicts the trajectory lemniscate (planner.curve 3): the "
     "curve is chosen by the trajectory argument (circle 1, ellipse 2, lemniscate 3)"),
    (["run", "circle", "--fmus", "native", "--set", "sensor.sigma_xy=0", "--set",
      "guidance.curve=3"], "parameter guidance.curve = 3 contradicts the trajectory circle"),
    (["sweep", "lemniscate", "--grid", "planner.curve=1,2,3", "--fmus", "native", "--workers",
      "0"], "sweep setting planner.curve = 1 contradicts the trajectory lemniscate"),
    (["sweep", "circle", "--grid", "tracker.K=1:inf:3"],
     "--grid tracker.K: HIGH of LOW:HIGH:N must be a finite number, got inf"),
    (["sweep", "circle", "--grid", "tracker.K=nan:1:3"],
     "--grid tracker.K: LOW of LOW:HIGH:N must be a finite number, got nan"),
    (["run", "circle", "--fmus", "native", "--set", "sensor.sigma_xy=-0.001"],
     "sensor rejected its parameters: sigma_xy must be finite and >= 0"),
    (["run", "circle", "--fmus", "native", "--set", "sensor.T_s=0.0025"],
     "sensor.T_s = 0.0025 s must be a whole multiple (>= 1) of the sensor's communication step"),
    (["run", "circle", "--fmus", "native", "--set", "plant.gamma_rate_max=-1"],
     "plant rejected its parameters: gamma_rate_max must be >= 0 rad/s"),
    (["sweep", "circle", "--grid", "controller=lpc,nope", "--fmus", "native", "--workers", "0"],
     "sweep setting controller = 'nope': expected a controller name, one of lpc"),
    (["sweep", "circle", "--grid", "tracker=/nonexistent/t.fmu", "--fmus", "native", "--workers",
      "0"], "sweep setting tracker = '/nonexistent/t.fmu': no such FMU file"),
    (["trackers", "--add", "mine=/nonexistent/t.fmu"], "--add mine=/nonexistent/t.fmu: no such FMU"),
    (["trackers", "--add", "pid=/nonexistent/t.fmu"], "the label must be new"),
    (["trackers", "--tune", "mine.K=0:1"], "--tune mine: no tracker added under that label"),
    (["trackers", "--tune", "mine.K"], "--tune expects LABEL.param=LOW:HIGH"),
    (["trackers", "--curves", "squircle"], "invalid choice: 'squircle'"),
    (["studies", "--study", "realism", "--study", "coupling"], "--study realism writes its own"),
    (["studies", "--study", "realism", "--seeds", "1"], "seeds must be an integer >= 2"),
    # issue 30, item 10: one bounded reader, regular files only (no read until the kernel
    # kills the process, no hang on a FIFO)
    (["run", "circle", "--scenario", "/dev/zero"],
     "scenario file /dev/zero is a character device: a scenario file is read from a regular file"),
    (["run", "circle", "--gains", "/dev/zero"], "gains file /dev/zero is a character device"),
    (["run", "circle", "--scenario", "{fifo}"], "is a FIFO: a scenario file is read from a regular"),
    (["run", "circle", "--scenario", "{big}"], "more than the 1 MiB a scenario file may hold"),
    (["tune", "pid", "--trajectory", "circle", "--resume", "--out", "{tune-fifo}"],
     "checkpoint.json is a FIFO: a checkpoint is read from a regular file"),
    # item 17: the recorded output is estimated before the run
    (["run", "lemniscate", "--fmus", "native", "--stop", "1e6", "--e-max", "inf"],
     "GB of timeseries.csv, more than the cap of 20 GB; shorten --stop, lengthen --step or "
     "raise the cap with --max-output GB"),
    (["run", "circle", "--fmus", "native", "--stop", "100", "--max-output", "0.01"],
     "the run would record 1e+05 rows x "),
    # items 12 and 18: the frames and the labels are bounded before anything is allocated
    (["animate", "{run}", "--out", "{out}.gif", "--speed", "1e-9"],
     "frames of the animation: 2.5e+10, more than the 20000 allowed"),
    (["animate", "{run}", "--out", "{out}.gif", "--fps", "50", "--speed", "1e-5"],
     "frames of the animation: 5e+06, more than the 20000 allowed"),
    (["animate", "{run}", "--out", "{out}.gif", "--fps", "1e-300"], "--fps 1e-300 is outside 0.1 to 1000"),
    (["animate", "{time=1e300}", "--out", "{out}.gif"], "time = 1e+300 in row 1000 cannot be drawn"),
    (["animate", "{time=1e11}", "--out", "{out}.gif"], "frames of the animation: 2.5e+12, more than"),
    (["animate", "{label=" + "x" * 2_000 + "}", "--out", "{out}.gif"],
     "has 2000 characters, more than the 80 an animation shows"),
    # item 13: crafted result files
    (["animate", "{parameters=x}", "--out", "{out}.gif"], "metrics.json's parameters must be an object"),
    (["animate", "{wiring=connections5}", "--out", "{out}.gif"],
     "wiring must be an object whose connections are a list of strings"),
    (["animate", "{x_h=1e308}", "--out", "{out}.gif"], "plant.x_h = 1e+308 in row 10 cannot be drawn"),
    (["animate", "{x_h=-inf}", "--out", "{out}.gif"], "plant.x_h = -inf in row 10 cannot be drawn"),
    (["animate", "{x_h=}", "--out", "{out}.gif"], "plant.x_h = nan in row 10 cannot be drawn (an empty"),
    (["animate", "{cut=half}", "--out", "{out}.gif"], "does not end with a complete row"),
    (["animate", "{cut=rows}", "--out", "{out}.gif"],
     "ends at t = 0.5 s but metrics.json records t_end = 1 s"),
    (["animate", "{metrics=fifo}", "--out", "{out}.gif"], "metrics.json is a FIFO"),
]


@pytest.fixture(scope="module")
def short_run(fmu_dir, tmp_path_factory):
    """A 1 s native run of the circle (1000 rows) for the animate rows."""
    out = tmp_path_factory.mktemp("short") / "circle"
    proc = cli("run", "circle", "--fmus", "native", "--stop", "1", "--no-plot", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out


def _craft(src, dst, edit):
    """A copy of result directory ``src`` in ``dst`` with ``edit`` (``key=value`` of a
    placeholder) applied to its metrics.json or timeseries.csv."""
    dst.mkdir()
    record = json.loads((src / "metrics.json").read_text())
    text = (src / "timeseries.csv").read_text()
    lines = text.splitlines()
    key, _, value = edit.partition("=")
    if key in ("label", "parameters"):
        record[key] = value
    elif key == "wiring":
        record["wiring"] = {"connections": 5}
    elif key in ("time", "x_h"):
        j, i = (0, -1) if key == "time" else (lines[0].split(",").index("plant.x_h"), 10)
        row = lines[i].split(",")
        row[j] = value
        lines[i] = ",".join(row)
        text = "\n".join(lines) + "\n"
        if key == "time":  # a consistent record: t_end is that time too
            record["t_end"] = float(value)
    elif key == "cut":
        text = text[: len(text) // 2] if value == "half" else "\n".join(lines[:501]) + "\n"
    (dst / "timeseries.csv").write_text(text)
    if key == "metrics":
        os.mkfifo(dst / "metrics.json")
    else:
        (dst / "metrics.json").write_text(json.dumps(record))
    return dst


def _placeholders(args, tmp_path, request):
    """``args`` with ``{...}`` placeholders made: a FIFO, a 2 MiB scenario, a tuning
    directory whose checkpoint is a FIFO, the short run or a crafted copy of it."""
    out = []
    for a in args:
        if a == "{fifo}":
            a = tmp_path / "fifo.toml"
            os.mkfifo(a)
        elif a == "{big}":
            a = tmp_path / "big.toml"
            a.write_text("# " + "x" * (2 << 20) + "\n")
        elif a == "{tune-fifo}":
            a = tmp_path / "tune"
            a.mkdir()
            os.mkfifo(a / "checkpoint.json")
            (a / ".agv-cosim").write_text('{"written_by": "agv-cosim", "kind": "tune", '
                                          '"entries": ["checkpoint.json"]}')
        elif a == "{out}.gif":
            a = tmp_path / "out.gif"
        elif a == "{run}":
            a = request.getfixturevalue("short_run")
        elif a.startswith("{") and a.endswith("}"):
            a = _craft(request.getfixturevalue("short_run"), tmp_path / "crafted", a[1:-1])
        out.append(str(a))
    return out


@pytest.mark.subprocess
@pytest.mark.parametrize("args,message", BAD, ids=[" ".join(a)[:80] for a, _ in BAD])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(fmu_dir, tmp_path, args, message,
                                                         request):
    out = tmp_path / "out"
    args = _placeholders(args, tmp_path, request)
    proc = cli(*args, *([] if "--out" in args else ["--out", str(out)]), timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert message in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists() and not (tmp_path / "out.gif").exists()
    assert not any(p.name.startswith(".out") for p in tmp_path.iterdir())  # no temp dir left


@pytest.mark.subprocess
def test_corrupt_fmu_is_rejected_and_earlier_results_are_untouched(fmu_dir, tmp_path):
    bad = tmp_path / "Broken.fmu"
    bad.write_bytes(b"not a zip at all")
    notfmu = tmp_path / "NotAnFmu.fmu"
    with zipfile.ZipFile(notfmu, "w") as z:
        z.writestr("hello.txt", "hello")
    out = tmp_path / "earlier"  # an earlier result of this project (its marker lists the file)
    out.mkdir()
    (out / "metrics.json").write_text('{"keep": true}')
    (out / ".agv-cosim").write_text('{"written_by": "agv-cosim", "entries": ["metrics.json"]}')
    for path, message in ((bad, "is not an FMU (not a zip archive)"), (notfmu, "is not a valid FMU")):
        proc = cli("run", "circle", "--replace", f"plant={path}", "--out", str(out))
        assert proc.returncode == 2
        assert len(proc.stderr.strip().splitlines()) == 1 and message in proc.stderr
        assert "component plant" in proc.stderr
    assert (out / "metrics.json").read_text() == '{"keep": true}'
    assert sorted(os.listdir(tmp_path)) == ["Broken.fmu", "NotAnFmu.fmu", "earlier"]


@pytest.mark.subprocess
def test_scenario_file_sets_parameters_and_rejects_unknown_keys(fmu_dir, tmp_path):
    good = tmp_path / "s.toml"
    good.write_text('trajectory = "circle"\nstop = 0.5\n[parameters.tracker]\nK = 1.0\n'
                    '[parameters.plant]\nL_b = 1.2\n')
    proc = cli("run", "--scenario", str(good), "--out", str(tmp_path / "o"), "--no-plot")
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["parameters"]["tracker"]["K"] == 1.0 and m["parameters"]["plant"]["L_b"] == 1.2
    assert m["t_end"] == 0.5
    bad = tmp_path / "b.toml"
    bad.write_text('trajectory = "circle"\nspeed = 3\n')
    proc = cli("run", "--scenario", str(bad))
    assert proc.returncode == 2 and "unknown key 'speed'" in proc.stderr
    bad.write_text('[parameters.plant]\nm = "heavy"\n')
    proc = cli("run", "circle", "--scenario", str(bad))
    assert proc.returncode == 2 and "plant.m must be a number" in proc.stderr
    bad.write_bytes(b"\x00\xff\xfe garbage")
    proc = cli("run", "circle", "--scenario", str(bad))
    assert proc.returncode == 2 and "is not valid TOML" in proc.stderr


def _with_guid(src, dst, guid="{00000000-1111-2222-3333-444444444444}"):
    """A copy of FMU ``src`` whose modelDescription.xml declares another GUID."""
    import re
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb'guid="[^"]*"', f'guid="{guid}"'.encode(), data)
            zout.writestr(item, data)
    return dst


@pytest.mark.subprocess
def test_fmu_whose_guid_does_not_match_its_binary(fmu_dir, tmp_path):
    # the C FMU compiles its GUID in and refuses the mismatch: bad input, exit 2, one line
    bad_c = _with_guid(fmu_dir / "PiSpeedControllerC.fmu", tmp_path / "BadC.fmu")
    proc = cli("run", "circle", "--stop", "0.1", "--replace", f"pi_left={bad_c}",
               "--out", str(tmp_path / "o1"))
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert "component pi_left: BadC.fmu cannot be instantiated" in proc.stderr
    assert "GUID does not match" in proc.stderr
    assert not (tmp_path / "o1").exists()
    # pythonfmu's binary is generic and does not check the GUID: a finite, valid run
    bad_py = _with_guid(fmu_dir / "LpcTracker.fmu", tmp_path / "BadPy.fmu")
    proc = cli("run", "circle", "--stop", "0.1", "--no-plot", "--replace", f"tracker={bad_py}",
               "--out", str(tmp_path / "o2"))
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "o2" / "metrics.json").read_text())
    assert m["completed"] and m["fmus"]["tracker"]["guid"] == "{00000000-1111-2222-3333-444444444444}"


@pytest.mark.subprocess
def test_without_a_c_compiler_run_uses_the_python_loop_and_says_so(fmu_dir, tmp_path):
    # PATH without gcc/cc (and no $CC): the kernel cannot be compiled; the FMUs are built.
    # On a copy of the session's FMUs: without a compiler the run rebuilds them without
    # the C guards, which would leave the session's FMUs unguarded for later tests.
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env["PATH"] = str(tmp_path / "empty")
    env["AGV_COSIM_FMU_DIR"] = str(tmp_path / "fmus")
    shutil.copytree(fmu_dir, tmp_path / "fmus")
    run = lambda *a: subprocess.run([sys.executable, "-m", "orchestrator", "run", "circle",  # noqa: E731
                                     "--stop", "0.2", "--no-plot", *a], cwd=ROOT,
                                    capture_output=True, text=True, timeout=120, env=env)
    proc = run("--out", str(tmp_path / "auto"))
    assert proc.returncode == 0, proc.stderr
    assert "note: stepped with the Python loop (same results, slower): no C compiler found" \
        in proc.stderr
    assert json.loads((tmp_path / "auto" / "metrics.json").read_text())["loop"] == "python"
    proc = run("--loop", "c", "--out", str(tmp_path / "c"))
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith(
        "error: the C stepping kernel is not available: no C compiler found")
    assert "Traceback" not in proc.stderr and not (tmp_path / "c").exists()


@pytest.mark.subprocess
def test_paper_with_gains_lacking_a_curve_is_refused_before_any_run(fmu_dir, tmp_path):
    """A gains file without the [pid.circle] table: one line naming the table, exit 2, no
    output (it ran every job and then raised KeyError in the gain-scaling jobs)."""
    gains = tmp_path / "g.toml"
    gains.write_text("[pi]\nKp = 100.0\nKi = 1000.0\n[pid.lemniscate]\nKp = 1.0\nKi = 0.0\nKd = 0.0\n")
    out = tmp_path / "p"
    proc = cli("paper", "--gains", str(gains), "--out", str(out), "--no-progress")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "has no [pid.circle] table" in lines[0], proc.stderr
    assert not out.exists() and not (tmp_path / "p.partial").exists()


DEV_TOOLS = ("bench", "tune-bench", "bench-warm", "sweep-bench", "fmi-bench", "fmi-check")


@pytest.mark.subprocess
def test_developer_tools_are_dev_subcommands_and_their_old_names_hidden_aliases():
    """`dev TOOL` and the old top-level `TOOL` parse to the same call with the same
    defaults; the help lists `dev` (and its tools under it), not the old names or `wiring`."""
    from orchestrator.cli import make_parser
    parser = make_parser()
    for tool in DEV_TOOLS:
        extra = ["--checker", "x"] if tool == "fmi-check" else []
        new = vars(parser.parse_args(["dev", tool, *extra]))
        old = vars(parser.parse_args([tool, *extra]))
        assert new.pop("tool") == tool and new.pop("command") == "dev"
        assert old.pop("command") == tool
        assert new == old, tool
    top = parser.format_help()
    listed = {line.split()[0] for line in top.split("COMMAND\n", 1)[1].split("\n\n")[0].splitlines()
              if line.startswith("    ") and not line.startswith("      ")}
    assert "dev" in listed and not listed & {*DEV_TOOLS, "wiring"}, listed
    dev = cli("dev", "--help").stdout
    assert all(tool in dev for tool in DEV_TOOLS)


def test_wiring_is_run_dry_run_and_run_help_shows_no_repeated_option():
    from orchestrator.cli import make_parser
    parser = make_parser()
    wiring = parser.parse_args(["wiring", "circle", "--controller", "pid"])
    dry = parser.parse_args(["run", "circle", "--controller", "pid", "--dry-run"])
    assert wiring.func.__module__ == "orchestrator.commands.wiring"
    assert {k: v for k, v in vars(wiring).items() if k not in ("func", "command")} == \
        {k: v for k, v in vars(dry).items()
         if k not in ("func", "command", "dry_run", "out", "no_plot", "loop", "max_output")}
    run_help = [p for p in parser._subparsers._group_actions[0].choices["run"]._actions]
    shown = {o for a in run_help if a.help != "==SUPPRESS==" for o in a.option_strings}
    assert "--dry-run" in shown and not shown & {"--loop", "--animate", "--fps", "--animate-start"}
    assert parser.parse_args(["run", "circle", "--loop", "python"]).loop == "python"  # hidden, kept
