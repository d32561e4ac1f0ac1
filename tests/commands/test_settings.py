"""The registry of run settings (issue #31, point 2): one row of
``orchestrator.defaults.OPTIONS`` declares a setting, and every place that takes settings is
generated from the rows: the command-line options, make_system's (and simulate's) keywords
and their type checks, the scenario keys and their types, the value checks and the option
table of docs/running.md. Each test below runs for every row, so a new row is covered
without a new line here; the last one adds a row to the source and sees it everywhere."""

import subprocess
import sys
import textwrap

import pytest

from orchestrator.cli import make_parser
from orchestrator.commands.options import system_options
from orchestrator.config import KEYWORDS, make_system
from orchestrator.defaults import FLAG, INTEGER, NUMBER, OPTIONS, markdown_table
from orchestrator.errors import ConfigError
from orchestrator.paths import ROOT

ROWS = pytest.mark.parametrize("o", OPTIONS, ids=lambda o: o.name)
COMMANDS = ("run", "sweep", "export-ssp", "tune")  # the commands of add_system_options


def good_value(o):
    """A value of row ``o`` other than its default, as a keyword (a valid choice, a number
    within the bound, True)."""
    if o.choices:
        return next(c for c in o.choices if c != o.default)
    if o.kind is FLAG:
        return True
    if o.kind in (NUMBER, INTEGER):
        return 0.5 if o.name != "stop" else 2.0  # stop: a whole number of default steps
    return "paper"  # gains: the other built-in file


def bad_values(o):
    """Values of the right type that row ``o`` refuses, with the words of the error."""
    if o.choices:
        wrong = 99 if o.kind is INTEGER else "no-such-name"
        return [(wrong, f"unknown {o.name} {wrong!r}; allowed: ")]
    if o.bound is not None:
        what = o.bound.what or o.name
        return [(-1.0, f"{what} must be"), (0.0, f"{what} must be"),
                (float("nan"), f"{what} must be")]
    return []


def one_line_error(call):
    with pytest.raises(ConfigError) as exc:
        call()
    msg = str(exc.value)
    assert msg and "\n" not in msg, msg
    return msg


@ROWS
@pytest.mark.parametrize("command", COMMANDS)
def test_every_row_is_an_option_of_every_command_that_configures_a_run(o, command):
    """Flag, dest, choices and "not given" (None) as the row says; the help states the
    row's default; the parsed value reaches make_system's keywords unchanged."""
    sub = next(a for a in make_parser()._actions if a.dest == "command").choices[command]
    action = next(a for a in sub._actions if o.option in a.option_strings)
    assert action.dest == o.name and action.default is None
    assert tuple(action.choices or ()) == tuple(o.choices or ())
    assert "(default " in action.help and o.help in action.help
    value = good_value(o)
    argv = [o.option] if o.kind is FLAG else [o.option, str(value)]
    trajectory = [] if command == "tune" else ["circle"]
    args = sub.parse_args([*trajectory, *argv] + (["pid"] if command == "tune" else []))
    assert system_options(args, trajectory=command != "tune")[o.name] == value


@ROWS
def test_every_row_is_a_keyword_with_its_default_and_a_given_value(o):
    """The row's name is a keyword of make_system (and simulate); not given, the resolved
    setting is the row's default; given, it is the value given."""
    assert o.name in KEYWORDS
    settings = make_system("circle").settings
    if o.name in ("fmi", "plant"):  # recorded only when chosen (the FMI 2.0 CS records unchanged)
        assert o.name not in settings
    else:
        assert settings[o.name] == o.default
    value = good_value(o)
    assert make_system("circle", **{o.name: value}).settings[o.name] == value


@ROWS
def test_a_value_of_the_wrong_type_is_a_one_line_error_naming_the_setting(o, tmp_path):
    """A keyword, and a scenario value, of the wrong type: refused with the row's kind."""
    msg = one_line_error(lambda: make_system("circle", **{o.name: [1.5]}))
    assert msg == f"{o.name} must be {o.kind.phrase}, got [1.5] (list)"
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'trajectory = "circle"\n{o.name} = [1.5]\n')
    msg = one_line_error(lambda: make_system(scenario=scenario))
    assert msg == f"scenario file {scenario}: {o.name} must be {o.kind.toml}, got [1.5]"


@ROWS
def test_a_value_out_of_the_rows_choices_or_bound_is_a_one_line_error(o, tmp_path):
    """Through the keyword, the scenario file and the command line alike, before anything
    is instantiated (make_system refuses it: no FMU is read)."""
    for value, words in bad_values(o):
        assert words in one_line_error(lambda: make_system("circle", **{o.name: value}))
        scenario = tmp_path / "s.toml"
        scenario.write_text(f'trajectory = "circle"\n{o.name} = {value!r}\n'.replace("'", '"'))
        assert words in one_line_error(lambda: make_system(scenario=scenario))
        if o.choices:  # argparse refuses a name that is not a choice
            words = "invalid choice"
        msg = one_line_error(lambda: make_system(
            "circle", **system_options(make_parser().parse_args(["run", "circle", f"{o.option}={value}"]))))
        assert words in msg


def test_every_row_has_a_bad_value_checked():
    """The row kinds without choices or bound take any value of their type: the gains
    file (a name or a path, checked when read) and the flag."""
    unchecked = [o.name for o in OPTIONS if not bad_values(o)]
    assert unchecked == ["gains", "sensor"]


def test_the_docs_table_is_the_generated_one():
    """docs/running.md's option table is markdown_table() (regenerate it from
    orchestrator/defaults.py when a row changes)."""
    text = (ROOT / "docs" / "running.md").read_text()
    begin = "<!-- generated by orchestrator.defaults.markdown_table(); tests/commands/test_settings.py compares -->\n"
    assert begin in text, "the generated table's start marker is missing"
    table = text.split(begin, 1)[1].split("<!-- end of the generated table -->", 1)[0]
    assert table == markdown_table(), "docs/running.md's option table is stale:\n" + markdown_table()


@ROWS
def test_the_docs_table_has_a_row_per_setting(o):
    rows = [r for r in markdown_table().splitlines() if f"| `{o.name}` |" in r]
    assert len(rows) == 1 and rows[0].startswith(f"| `{o.option}")
    assert o.help in rows[0]


ROW = 'Option("fmi", 2, "the FMI version of the built-in FMUs", (2, 3), kind=INTEGER),'
ADDED = """
import sys, types, pathlib, orchestrator
source = pathlib.Path(orchestrator.__file__).with_name("defaults.py").read_text()
head, sep, tail = source.partition("\\nOPTIONS = (\\n")
assert sep
defaults = types.ModuleType("orchestrator.defaults")
exec(compile(head + sep + "    " + ROW + "\\n" + tail, "defaults.py", "exec"), defaults.__dict__)
sys.modules["orchestrator.defaults"] = defaults
orchestrator.defaults = defaults
from orchestrator.cli import make_parser
from orchestrator.commands.options import system_options
from orchestrator.config import make_system
from orchestrator.errors import ConfigError

def refused(call):
    try:
        call()
    except ConfigError as exc:
        return str(exc)
    raise AssertionError("not refused")

args = make_parser().parse_args(["run", "circle", "--fmi", "3"])
assert system_options(args)["fmi"] == 3
assert make_system("circle", **system_options(args)).settings["fmi"] == 3
assert "fmi" not in make_system("circle").settings  # recorded only when chosen
assert refused(lambda: make_system("circle", fmi=4)) == "unknown fmi 4; allowed: 2, 3"
assert refused(lambda: make_system("circle", fmi="3")).startswith("fmi must be an integer")
assert "invalid choice" in refused(lambda: make_parser().parse_args(["run", "circle", "--fmi", "4"]))
scenario = pathlib.Path(sys.argv[1])
scenario.write_text('trajectory = "circle"\\nfmi = 3\\n')
assert make_system(scenario=scenario).settings["fmi"] == 3
scenario.write_text('trajectory = "circle"\\nfmi = "3"\\n')
assert "fmi must be an integer" in refused(lambda: make_system(scenario=scenario))
assert "| `--fmi INTEGER` | `fmi` | integer | `2`, `3` |" in defaults.markdown_table()
print("ok")
"""


@pytest.mark.subprocess
def test_one_added_row_is_a_setting_everywhere(tmp_path):
    """The row hF's FMI 3.0 work adds (``fmi`` = 2 or 3), added to the source of
    orchestrator/defaults.py and nowhere else: an option of ``run``, a keyword and a scenario
    key with its default, its choices checked on every path, a row of the docs' table."""
    code = textwrap.dedent(ADDED).replace("ROW", repr(ROW))
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "s.toml")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout == "ok\n", proc.stderr[-3000:]
