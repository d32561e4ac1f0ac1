"""The Python API (orchestrator.simulate, Run, make_system): it gives what `run` gives, the
README's example test passes as written, and the documented parameters of the public
functions are exactly their signatures (numpydoc "Parameters" sections)."""

import inspect
import json
import re
import subprocess
import sys

import numpy as np
import pytest

import orchestrator
from orchestrator.paths import ROOT


@pytest.mark.subprocess
@pytest.mark.slow
def test_simulate_gives_exactly_what_run_gives(fmu_dir, tmp_path):
    """Same defaults, same gains file, same FMUs: the API's run and the CLI's metrics.json
    agree to the last bit, and Run.save writes what the CLI writes (byte-identical CSV)."""
    cli = subprocess.run([sys.executable, "-m", "orchestrator", "run", "ellipse", "--controller",
                          "pid", "--no-plot", "--out", str(tmp_path / "cli")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert cli.returncode == 0, cli.stderr
    m = json.loads((tmp_path / "cli" / "metrics.json").read_text())
    run = orchestrator.simulate("ellipse", controller="pid")
    assert run.completed and run.reason == "finished"
    for k in ("MAE", "RMSE", "ME", "STD", "MAX", "YAR"):
        assert run.metrics[k] == m[k], k
    # the gains file applied (no silent FMU defaults): the committed PID gains for the ellipse
    import tomllib
    tuned = tomllib.loads((ROOT / "gains" / "tuned.toml").read_text())
    assert run.parameters["tracker"]["Kp"] == tuned["pid"]["ellipse"]["Kp"]
    assert run.parameters["pi_left"]["Kp"] == tuned["pi"]["Kp"]
    run.save(tmp_path / "api", plot=False)
    assert (tmp_path / "api" / "timeseries.csv").read_bytes() == \
        (tmp_path / "cli" / "timeseries.csv").read_bytes()


def test_run_gives_columns_by_name_a_frame_and_provenance(fmu_dir):
    run = orchestrator.simulate("circle", stop=0.5)
    assert run.completed and run.t_end == pytest.approx(0.5)
    e = run["tracker.e"]
    assert isinstance(e, np.ndarray) and len(e) == 500
    assert np.array_equal(run["time"], np.arange(1, 501) * 1e-3)  # t = h .. t_end
    assert "tracker.e" in run and "nothing.here" not in run
    with pytest.raises(KeyError, match="no column 'nothing.here'"):
        run["nothing.here"]
    df = run.frame()
    assert df.index.name == "time" and np.array_equal(df["tracker.e"].to_numpy(), e)
    prov = run.provenance
    assert prov["fmus"]["tracker"]["path"] != "" and len(prov["fmus"]["tracker"]["sha256"]) == 64
    assert {"git_commit", "git_dirty", "fmpy", "pythonfmu"} <= set(prov["versions"])
    assert prov["settings"]["trajectory"] == "circle" and prov["settings"]["stop"] == 0.5
    assert "circle-lpc" in repr(run)


def test_bad_input_raises_config_error_before_anything_runs():
    with pytest.raises(orchestrator.ConfigError, match="unknown trajectory 'square'"):
        orchestrator.simulate("square")
    with pytest.raises(orchestrator.ConfigError, match="unknown component 'robot'"):
        orchestrator.make_system("circle", parameters={"robot.m": 1.0})


def _readme_test():
    """The README's example test (the one that defines a ``test_`` function)."""
    text = (ROOT / "README.md").read_text()
    return next(c for c in re.findall(r"```python\n(.*?)```", text, re.S) if "def test_" in c)


@pytest.mark.subprocess
def test_readme_example_test_passes_as_written(fmu_dir, tmp_path):
    """A newcomer's five-line test from the README, run by pytest in another directory."""
    code = _readme_test()
    assert len([ln for ln in code.splitlines() if ln.strip()]) <= 8
    (tmp_path / "test_mine.py").write_text(code)
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(tmp_path / "test_mine.py")], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "passed" in proc.stdout


def documented_parameters(func):
    """Names in the numpydoc "Parameters" section of ``func``'s docstring (``a, b : type``
    documents both; ``**options`` documents the keyword catch-all)."""
    doc = inspect.getdoc(func) or ""
    m = re.search(r"^Parameters\n-+\n(.*?)(?:^\S[^\n]*\n-+\n|\Z)", doc, re.S | re.M)
    assert m, f"{func.__qualname__} has no Parameters section"
    names = []
    for line in m.group(1).splitlines():
        if line and not line.startswith(" "):
            head = line.split(" : ")[0]
            names += [n.strip() for n in head.split(",")]
    return names


def signature_parameters(func):
    out = []
    for p in inspect.signature(func).parameters.values():
        if p.name == "self":
            continue
        out.append(("**" if p.kind is p.VAR_KEYWORD else "") + p.name)
    return out


def public_functions():
    from orchestrator import config
    from orchestrator.reports import paper, studies
    from orchestrator.ssp import export as ssp_export
    from orchestrator.tuning import tune
    return [orchestrator.simulate, config.make_system, tune.tune, studies.run_studies,
            paper.run_paper, ssp_export.export_ssp]


@pytest.mark.parametrize("func", public_functions(), ids=lambda f: f.__qualname__)
def test_documented_parameters_match_the_signature(func):
    assert documented_parameters(func) == signature_parameters(func)


def test_the_docstring_check_can_fail():
    def f(a, b, **kw):
        """Doc.

        Parameters
        ----------
        a : int
            One.
        """
    assert documented_parameters(f) != signature_parameters(f)


def stated_defaults(func):
    """``{parameter: value}`` for every ````value```` the Parameters section of ``func``
    marks ``(default`` (the first word after "(default" in the same entry otherwise)."""
    doc = inspect.getdoc(func) or ""
    m = re.search(r"^Parameters\n-+\n(.*?)(?:^\S[^\n]*\n-+\n|\Z)", doc, re.S | re.M)
    entries, name = {}, None
    for line in m.group(1).splitlines():
        if line and not line.startswith(" "):
            name = line.split(" : ")[0].strip()
            entries[name] = ""
        elif name:
            entries[name] += " " + line.strip()
    out = {}
    for name, text in entries.items():
        hit = re.search(r"``([^`]+)`` \(default", text)
        if hit:
            out[name] = hit.group(1)
    return out


@pytest.mark.parametrize("func", public_functions(), ids=lambda f: f.__qualname__)
def test_stated_defaults_are_the_defaults_table(func):
    """A docstring that names a default names the one in orchestrator/defaults.py (the
    defaults of start and error changed with #11; a docstring kept the old ones)."""
    from orchestrator.defaults import DEFAULTS
    stated = stated_defaults(func)
    checked = {k: v for k, v in stated.items() if k in DEFAULTS}
    for name, value in checked.items():
        assert value == str(DEFAULTS[name]), (func.__qualname__, name, value, DEFAULTS[name])


def test_make_system_takes_its_named_keywords_and_one_per_registry_row():
    """The run settings are make_system's ``**settings``, one per row of the registry
    (their defaults are stated there and in the generated docs table, tests/commands/test_settings.py);
    ``KEYWORDS``, what simulate accepts besides its own, is the rest of the signature and the
    rows."""
    from orchestrator import config
    from orchestrator.defaults import OPTIONS
    named = [p for p in signature_parameters(config.make_system) if p[0] != "*"]
    assert named[0] == "trajectory" and signature_parameters(config.make_system)[-1] == "**settings"
    assert list(config.KEYWORDS) == named[1:] + [o.name for o in OPTIONS]
    assert "orchestrator.defaults.OPTIONS" in config.make_system.__doc__
