"""The README and the docs site's examples are run, not read: their commands run (or, for
long jobs, are parsed by the CLI's own parser), their code runs, and the numbers they quote
are computed here. A quoted number or a command that no longer holds fails, with the text
to write instead.

docs/extending.md: the tracker builds, validates and replaces the LPC, a parameter it lacks
is refused, and its MAEs are the run's. README: a start page of at most 200 lines whose
set-up commands come first, whose first run prints what it shows and whose Python example
runs. docs/: every ``python -m orchestrator`` line parses; the animate example's runs write
the directories it reads; the scenario file and the sweep example run as printed; the API
page names every keyword of ``simulate``. Also the facts that follow from the code: the
version in pyproject.toml, the package and CHANGELOG.md; every FMU and controller named
where the docs and docstrings list them."""

import json
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def my_tracker(fmu_dir, tmp_path_factory):
    """MyTracker.fmu built from docs/extending.md's first code block, as the doc says."""
    tmp_path = tmp_path_factory.mktemp("extending")
    text = (ROOT / "docs" / "extending.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    script = tmp_path / "my_tracker.py"
    script.write_text(code)
    # the doc's own build line, run in the script's directory
    line = next(ln for b in blocks(ROOT / "docs" / "extending.md", "bash") for ln in b.splitlines()
                if ln.startswith("python -m orchestrator build --script"))
    proc = subprocess.run([sys.executable, *line.split()[1:]], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return tmp_path / "MyTracker.fmu"


def mm(x):
    """A length [m] as the docs print it: millimetres, 3 significant digits."""
    return f"{x * 1e3:.3g}"


@pytest.mark.subprocess
def test_extending_numbers_are_what_the_example_gives(my_tracker):
    """The sentence quoting the example's MAEs and the LPC's, recomputed (40 s lemniscate; the
    native set for the rest of the system: bitwise the pythonfmu set's run)."""
    from orchestrator import simulate
    mine = simulate("lemniscate", fmus="native", replace={"tracker": str(my_tracker)},
                    parameters={"tracker.k_heading": 6})
    lpc = simulate("lemniscate", fmus="native")
    assert mine.completed and lpc.completed
    assert mine.system.label == "lemniscate-MyTracker-native"
    g, t = mine.errors["guidance"]["MAE"], mine.errors["tracking"]["MAE"]
    lg, lt = lpc.errors["guidance"]["MAE"], lpc.errors["tracking"]["MAE"]
    expected = (f"guidance MAE of {mm(g)} mm\n(tracking MAE {mm(t)} mm); the LPC gives "
                f"{mm(lg)} mm ({mm(lt)} mm)")
    text = (ROOT / "docs" / "extending.md").read_text()
    assert expected in text, f"docs/extending.md should say: {expected!r}"


@pytest.mark.subprocess
def test_extending_example_builds_and_runs(my_tracker, tmp_path):
    fmu = my_tracker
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



DOCS = ROOT / "docs"
README = ROOT / "README.md"
SETUP = ("python -m pip install -e . && python -m orchestrator run lemniscate",
         "python -m pip install -e '.[test]' && python -m pytest")


def blocks(path, lang):
    """The fenced code blocks of one language in a Markdown file."""
    return re.findall(rf"```{lang}\n(.*?)```", path.read_text(), re.S)


def orchestrator(*args, cwd=ROOT, timeout=300):
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


# --- the README: a start page -------------------------------------------------------------

def test_readme_is_a_start_page_with_the_set_up_commands_first():
    text = README.read_text()
    assert len(text.splitlines()) <= 200, "README.md: at most 200 lines; move the rest to docs/"
    first = blocks(README, "bash")[0]
    assert [ln.split("#")[0].strip() for ln in first.strip().splitlines()] == list(SETUP)
    assert text.index("```bash") < text.index("\n## "), "the set-up commands come first"
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if "://" not in target:
            assert (ROOT / target).exists(), f"README links to {target}, which does not exist"


def test_ci_runs_the_readme_test_command_then_the_other_tiers():
    """.ci/run runs the README's test command (the fast tier) and then ``--tier rest`` (the
    marked tests), each once: so CI runs every test once (docs/testing.md)."""
    lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    pytest_lines = [ln for ln in lines if "-m pytest" in ln and not ln.startswith("#")
                    and "$TWIN_SYSTEM_API" not in ln]
    assert pytest_lines == [SETUP[1], "python -m pytest --tier rest"], pytest_lines


@pytest.mark.subprocess
def test_the_readme_test_command_and_the_other_tiers_are_the_whole_suite_once():
    """The README's test command (no paths) collects the fast tier, ``--tier rest`` the
    marked tests: no test in both, none in neither (``--tier all``)."""
    def collected(*args):
        proc = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                               "-p", "no:cacheprovider", *args], cwd=ROOT, capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        return {ln for ln in proc.stdout.splitlines() if "::" in ln}
    fast, rest, every = collected(), collected("--tier", "rest"), collected("--tier", "all")
    assert fast and rest, "both tiers hold tests"
    assert not fast & rest, sorted(fast & rest)[:5]
    assert fast | rest == every, sorted(every - fast - rest)[:5]


@pytest.mark.subprocess
def test_readme_first_run_prints_what_it_shows(fmu_dir, tmp_path):
    """The README's first command, run (into a scratch directory): its printed summary is the
    README's text block, number for number."""
    proc = orchestrator("run", "lemniscate", "--no-plot", "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    shown = blocks(README, "text")[0].strip().splitlines()
    printed = [ln for ln in proc.stdout.splitlines() if not ln.startswith("simulating")]
    assert printed[:len(shown)] == shown, "README's first-run block should read:\n" + \
        "\n".join(printed[:len(shown)])
    assert "results in" in printed[len(shown)]


@pytest.mark.subprocess
def test_readme_python_example_runs(fmu_dir, tmp_path):
    code = next(c for c in blocks(README, "python") if "def test_" not in c)
    script = tmp_path / "example.py"
    script.write_text(code)
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("True "), proc.stdout


# --- commands in the docs -----------------------------------------------------------------

def documented_commands():
    """(file, argv) of every ``python -m orchestrator`` line in the README's and the docs'
    code blocks and in the scenario files' comments; ``a|b|c`` alternatives give their
    first, ``[...]`` optional parts are kept without brackets, ``[options]`` is dropped."""
    sources = [(p, "\n".join(b for lang in ("bash", "sh", "") for b in blocks(p, lang)))
               for p in [README, *sorted(DOCS.glob("*.md"))]]
    sources += [(p, "\n".join(ln.lstrip("# ") for ln in p.read_text().splitlines()
                              if ln.startswith("#"))) for p in sorted((ROOT / "scenarios").glob("*.toml"))]
    out = []
    for path, text in sources:
        text = text.replace("\\\n", " ")
        for line in text.splitlines():
            line = line.strip()
            if not line.startswith("python -m orchestrator ") or "&&" in line:
                continue
            line = line.split("  #")[0].split(" # ")[0].replace("[options]", "")
            line = re.sub(r"\[([^\]]*)\]", r"\1", line)
            argv = [a.split("|")[0] if re.fullmatch(r"[\w.-]+(\|[\w.-]+)+", a) else a
                    for a in shlex.split(line)[3:]]
            out.append((path.relative_to(ROOT).as_posix(), argv))
    return out


def test_every_documented_command_parses():
    """Each documented command and its options are accepted by the CLI's parser (nothing is
    run): a renamed command or option, or a stale spelling, fails here."""
    from orchestrator.cli import make_parser
    from orchestrator.cosim.system import TRAJECTORIES
    commands = documented_commands()
    assert len(commands) > 30 and any(f == "scenarios/realistic.toml" for f, _ in commands)
    bad = []
    for where, argv in commands:
        if argv in (["--help"],):
            continue
        try:
            args = make_parser().parse_args(argv)
        except SystemExit:
            bad.append(f"{where}: python -m orchestrator {shlex.join(argv)}")
            continue
        # values argparse takes as free text but the command checks later
        if any(t not in TRAJECTORIES for t in getattr(args, "only", None) or ()):
            bad.append(f"{where}: python -m orchestrator {shlex.join(argv)} (--only takes "
                       f"trajectories: {', '.join(TRAJECTORIES)})")
    assert not bad, "commands the CLI refuses:\n" + "\n".join(bad)


@pytest.mark.subprocess
def test_animate_example_reads_what_its_runs_write(fmu_dir, tmp_path):
    """docs/animate.md's first block, run in order (each run cut to 1 s of simulated time and
    written to a scratch results/): every directory an ``animate`` line reads is one that a
    run above it wrote under its label, and every line exits 0."""
    lines = [ln.split("  #")[0].strip() for ln in blocks(DOCS / "animate.md", "bash")[0].splitlines()]
    results = tmp_path / "results"
    written = []
    for line in filter(None, lines):
        argv = shlex.split(line)[3:]
        if argv[0] == "run":
            proc = orchestrator(*argv, "--stop", "1", "--no-plot", "--out", str(tmp_path / "out"),
                                cwd=tmp_path)
            assert proc.returncode == 0, (line, proc.stderr[-2000:])
            label = re.search(r"^(\S+): finished at", proc.stdout, re.M).group(1)
            results.mkdir(exist_ok=True)
            (tmp_path / "out").rename(results / label)
            written.append(f"results/{label}")
        else:
            assert argv[0] == "animate", line
            dirs = [a for a in argv if a.startswith("results/")]
            missing = [d for d in dirs if d not in written]
            assert not missing, f"{line!r} reads {missing}; the runs above write {written}"
            argv = [str(tmp_path / a) if a in dirs else a for a in argv]
            proc = orchestrator(*argv, cwd=tmp_path)
            assert proc.returncode == 0, (line, proc.stderr[-2000:])
    assert written and any(line.split()[3] == "animate" for line in lines if line)


def test_docs_state_the_native_label(fmu_dir):
    """`--fmus native` appends -native to the label: said, with the label the code gives,
    where a user looks first (the README's first run) and where the outputs are described."""
    from orchestrator.config import make_system
    label = make_system("lemniscate", fmus="native", fmu_dir=fmu_dir).label
    assert label == make_system("lemniscate", fmu_dir=fmu_dir).label + "-native"
    for path in (README, DOCS / "getting-started.md", DOCS / "running.md"):
        text = " ".join(path.read_text().split())
        assert "`--fmus native` appends `-native`" in text, path.name
        assert f"results/{label}/" in text, path.name


@pytest.mark.subprocess
def test_readme_scenario_example_runs_as_printed(fmu_dir, tmp_path):
    """docs/running.md's scenario file, saved beside a fmus/ folder that holds the C PI: it
    starts 1 m off the path with the track-loss stop off, and runs its 40 s."""
    toml = blocks(DOCS / "running.md", "toml")[0]
    (tmp_path / "fmus").mkdir()
    shutil.copy(fmu_dir / "PiSpeedControllerC.fmu", tmp_path / "fmus")
    (tmp_path / "scen").mkdir()
    scenario = tmp_path / "scen" / "example.toml"
    scenario.write_text(toml)
    proc = orchestrator("run", "--scenario", str(scenario), "--no-plot", "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["reason"] == "finished" and m["t_end"] == 40.0
    assert m["fmus"]["pi_left"]["path"].endswith("fmus/PiSpeedControllerC.fmu")
    assert m["parameters"]["plant"]["x0"] == 1.2 and m["parameters"]["tracker"]["K"] == 1.0


def api_page():
    return (DOCS / "api.md").read_text()


def test_api_page_names_every_simulate_keyword():
    """Every keyword ``simulate`` takes (its own and make_system's) is named in docs/api.md
    as `name` or `name=`."""
    import inspect

    from orchestrator.api import simulate
    from orchestrator.config import make_system
    names = [n for f in (simulate, make_system) for n, p in inspect.signature(f).parameters.items()
             if p.kind == p.KEYWORD_ONLY or (f is simulate and p.kind == p.POSITIONAL_OR_KEYWORD)]
    section = api_page()
    missing = [n for n in names if f"`{n}`" not in section and f"`{n}=" not in section]
    assert not missing, f"docs/api.md does not name: {missing}"


@pytest.mark.subprocess
def test_api_sweep_example_runs_and_its_numbers_hold(fmu_dir, tmp_path):
    """docs/api.md's sweep example, run as a script; the numbers in its comment are the
    table's (millimetres, 3 significant digits)."""
    code = next(c for c in re.findall(r"```python\n(.*?)```", api_page(), re.S) if "sweep(" in c)
    script = tmp_path / "sweep_example.py"
    script.write_text(code)
    proc = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    quoted = re.search(r"# guidance MAE \[mm\]: (.*)", code).group(1)
    printed = proc.stdout.strip().splitlines()[-1]
    assert printed == quoted, f"docs/api.md's sweep comment should read: {printed!r}"


# --- facts that follow from the code ------------------------------------------------------

def test_version_is_one_in_pyproject_the_package_and_the_changelog():
    import orchestrator
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert orchestrator.__version__ == version
    newest = re.search(r"^## \[(\d+\.\d+\.\d+)\]", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert newest and newest.group(1) == version, "CHANGELOG.md's newest entry is the version"
    assert "MIT" in (ROOT / "LICENSE").read_text().splitlines()[0]


def test_every_fmu_and_controller_is_listed_where_the_docs_list_them():
    """docs/interop.md names every Python FMU and its native twin; the registry's controller
    row (whose help is the docs' table row) and the run options name every controller; the
    tracker interface's docstring every tracker that imports it."""
    from orchestrator.cosim.fmu_store import PYTHON_FMUS
    from orchestrator.defaults import OPTION
    from orchestrator.cosim.system import NATIVE_TWINS
    from orchestrator.cosim.figure2 import CONTROLLERS
    interop = (DOCS / "interop.md").read_text()
    missing = [n for n in [*PYTHON_FMUS, *NATIVE_TWINS.values()] if f"`{n}`" not in interop]
    assert not missing, f"docs/interop.md does not list {missing}"
    running = (DOCS / "running.md").read_text()
    assert OPTION["controller"].choices == tuple(CONTROLLERS)
    for name in CONTROLLERS:
        assert name in OPTION["controller"].help, f"the controller row's help lacks {name}"
        assert name in running.split("--controller", 1)[1].split("\n", 1)[0], name
    interface = (ROOT / "sources" / "agv_laws" / "tracker_interface.py").read_text()
    users = [PYTHON_FMUS_NAME for PYTHON_FMUS_NAME, script in PYTHON_FMUS.items()
             if "tracker_interface" in (ROOT / "sources" / script).read_text()]
    assert len(users) == 5
    for fmu in users:
        assert fmu.removesuffix(".fmu") in interface.split('"""')[1], fmu
