"""A user's FMU built as docs/extending.md says survives changes of the project's helper
package (issue #29, point 7): orchestrator.building.user bundles the package under a name of
the FMU's own, so a later agv_laws beside it is no clash. The old recipe (bundling the
package as agv_laws) is refused as soon as the project's agv_laws differs."""

import shutil
import subprocess
import sys
import textwrap

import pytest

from orchestrator import simulate
from orchestrator.building.user import build_user_fmu, renamed
from orchestrator.errors import ConfigError, FmuFileError
from orchestrator.paths import SOURCES_DIR

TRACKER = textwrap.dedent('''
    """UpgradeTracker.fmu: the LPC's laws through the helper package."""
    import math

    from pythonfmu import Fmi2Slave

    import agv_laws.control
    from agv_laws.control import TrackerInputs, lpc_step
    from agv_laws.fmi_adapter import PARAMETER, Var, register
    from agv_laws.tracker_interface import TRACKER_SIGNALS

    INTERFACE = (Var("K", PARAMETER, "1/s", "gain"), Var("a", PARAMETER, "m", "offset")) + TRACKER_SIGNALS


    class UpgradeTracker(Fmi2Slave):
        author = "a user"
        description = "the LPC, written by a user on the project's helpers"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.K = 1.5
            self.a = 0.08
            for v in TRACKER_SIGNALS:
                setattr(self, v.name, 0.0)
            register(self, INTERFACE)

        def do_step(self, current_time, step_size):
            s = TrackerInputs(*(getattr(self, n) for n in TrackerInputs._fields))
            (self.u, self.w, self.e, self.e_x, self.e_y, self.e_lat,
             self.V) = lpc_step(s, self.K, self.a)
            return True
''')


def _changed_helpers(tmp_path):
    """A copy of the helper package as a later version of the project might have it."""
    laws = tmp_path / "later" / "agv_laws"
    shutil.copytree(SOURCES_DIR / "agv_laws", laws, ignore=shutil.ignore_patterns("__pycache__"))
    with open(laws / "control.py", "a") as f:
        f.write("\n\ndef a_later_helper():\n    return 42\n")
    return laws


@pytest.fixture(scope="module")
def script(tmp_path_factory):
    d = tmp_path_factory.mktemp("user")
    p = d / "upgrade_tracker.py"
    p.write_text(TRACKER)
    return p


def test_the_rename_touches_import_statements_only():
    text = "import agv_laws.control\nfrom agv_laws import params\n  from agv_laws.x import y\n" \
           "s = 'agv_laws'  # agv_laws stays here\nimport agv_lawsuit\n"
    assert renamed(text, "mine_laws") == (
        "import mine_laws.control\nfrom mine_laws import params\n  from mine_laws.x import y\n"
        "s = 'agv_laws'  # agv_laws stays here\nimport agv_lawsuit\n")


@pytest.mark.subprocess
@pytest.mark.parametrize("fmus", ["python", "native"])
def test_a_user_fmu_on_a_changed_helper_package_runs_beside_the_projects(fmu_dir, tmp_path, script, fmus):
    fmu = build_user_fmu(script, tmp_path, helpers=_changed_helpers(tmp_path))
    run = simulate("lemniscate", replace={"tracker": str(fmu)}, fmus=fmus, stop=2.0, build=False)
    assert run.completed
    # it is the LPC: the project's LPC gives the same guidance error to rounding (the same laws)
    lpc = simulate("lemniscate", fmus=fmus, stop=2.0, build=False)
    assert run.errors["guidance"]["MAE"] == pytest.approx(lpc.errors["guidance"]["MAE"], rel=1e-12)


@pytest.mark.subprocess
def test_the_old_recipe_clashes_once_the_helpers_change(fmu_dir, tmp_path, script):
    """Bundling the changed package under its own name agv_laws (the recipe before 0.2.0)."""
    laws = _changed_helpers(tmp_path)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), str(laws),
                    "-d", str(tmp_path), "--no-external-tool"], check=True, capture_output=True,
                   cwd=tmp_path, env={"PYTHONPATH": str(laws.parent), "PATH": "/usr/bin:/bin"})
    with pytest.raises(FmuFileError, match="brings Python module 'agv_laws' with other code"):
        simulate("lemniscate", replace={"tracker": str(tmp_path / "UpgradeTracker.fmu")},
                 stop=0.1, build=False)


def test_bad_scripts_are_one_line_errors(tmp_path):
    for name, message in (("nope.txt", "not a Python script"), ("my-tracker.py", "Python identifier"),
                          ("agv_laws.py", "Python identifier")):
        (tmp_path / name).write_text("")
        with pytest.raises(ConfigError, match=message):
            build_user_fmu(tmp_path / name, tmp_path)
