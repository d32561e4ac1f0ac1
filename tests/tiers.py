"""The suite's tiers (docs/testing.md): ``python -m pytest`` runs the fast tier, every test
without a tier marker; ``--tier rest`` runs the marked tests, ``--tier all`` both.

A test carries a tier marker by criterion, not by choice:

- ``subprocess``: it starts another program (the CLI, another FMI host, Wine, a compiled C
  host, vulture, mkdocs, a C compiler as the thing under test);
- ``cluster``: it starts Dask workers (``sweep``, ``tune``, ``Study``);
- ``bench``: it runs the benchmark (``bench``);
- ``slow``: in-process, it takes more than the fast bound (2 s on the project's machine,
  one quiet core), mostly closed loops of 40 s simulated time and long signals.

Without ``--tier`` and without ``-m``, a run with no paths (the README's command) is the fast
tier; a run given paths or node ids (``python -m pytest tests/commands/test_cli.py``) or ``-m`` runs
every test it names. ``--tier-times`` prints each tier's count and summed time, the slowest
tests and every fast-tier test above the bound or that started a process (a report, never a
failure: the suite has no timed tests). The hooks are imported by conftest.py.
"""

import multiprocessing.util
import subprocess
import sys
import time

import pytest

MARKERS = ("subprocess", "cluster", "bench", "slow")
FAST_BOUND_S = 2.0  # what `slow` means for an in-process test
_TIMES = {}  # nodeid -> seconds, setup + call + teardown
_STARTED = {}  # nodeid -> argv of the processes it started (--tier-times only)
_TIERS = {}  # nodeid -> "fast" or "rest"
_SESSION_FIXTURES = {}  # name -> seconds of its setup (inside its first test's setup time)
_SHARED = {}  # nodeid -> seconds of session fixtures' setup inside its own setup
_START = []  # the session's start (time.monotonic())


def tier_of(item):
    """``"rest"`` for a test with a tier marker, ``"fast"`` otherwise."""
    return "rest" if any(item.get_closest_marker(m) for m in MARKERS) else "fast"


def pytest_addoption(parser):
    group = parser.getgroup("tiers", "test tiers (docs/testing.md)")
    group.addoption("--tier", choices=("fast", "rest", "all"), default=None,
                    help="fast: tests without a tier marker (the default of a run without paths "
                         "or -m); rest: the marked tests (" + ", ".join(MARKERS) + "); all: both")
    group.addoption("--tier-times", action="store_true",
                    help="report each tier's count and summed time, the slowest tests and the "
                         "fast-tier tests above the bound or that started a process")


def chosen_tier(config):
    """The tier to run: ``--tier``, else fast for a run without paths and ``-m``, else all."""
    tier = config.getoption("tier")
    if tier is not None:
        return tier
    no_paths = getattr(config, "args_source", None) == pytest.Config.ArgsSource.TESTPATHS
    return "fast" if no_paths and not config.getoption("markexpr") else "all"


def pytest_collection_modifyitems(config, items):
    tier = chosen_tier(config)
    for item in items:
        _TIERS[item.nodeid] = tier_of(item)
    if tier == "all":
        return
    kept = [it for it in items if _TIERS[it.nodeid] == tier]
    dropped = [it for it in items if _TIERS[it.nodeid] != tier]
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = kept


def pytest_report_header(config):
    tier = chosen_tier(config)
    rest = " or ".join(MARKERS)
    what = {"fast": f"fast (not {rest}; --tier all runs every test)",
            "rest": f"rest ({rest})", "all": "all"}[tier]
    return f"tier: {what}"


def pytest_runtest_logreport(report):
    _TIMES[report.nodeid] = _TIMES.get(report.nodeid, 0.0) + report.duration


def _once_per_process():
    """Whether the caller runs inside a function the project caches per process
    (``functools.lru_cache``: the checkout's git state, the C compiler's version, the C kernel):
    its processes are started once per session, by whichever test comes first."""
    frame = sys._getframe(2)
    while frame is not None:
        fn = frame.f_globals.get(frame.f_code.co_name)
        if hasattr(fn, "cache_info") and getattr(fn, "__wrapped__", None) is not None \
                and getattr(fn.__wrapped__, "__code__", None) is frame.f_code:
            return True
        frame = frame.f_back
    return False


class _Recorder:
    """Records the processes a test starts (not those of session-scoped fixtures, such as the
    one FMU build of a session, nor those started once per process: the tier pays them once
    whatever runs)."""

    def __init__(self):
        self.nodeid = None
        self.paused = 0
        self.originals = (subprocess.Popen._execute_child, multiprocessing.util.spawnv_passfds)

    def record(self, args):
        if self.nodeid is not None and not self.paused and not _once_per_process():
            argv = [args] if isinstance(args, (str, bytes)) else list(args)
            _STARTED.setdefault(self.nodeid, []).append(" ".join(map(str, argv[:3])))

    def install(self):
        execute_child, spawnv_passfds = self.originals

        def recorded_execute_child(popen, args, *rest, **kwargs):
            self.record(args)
            return execute_child(popen, args, *rest, **kwargs)

        def recorded_spawnv_passfds(path, args, passfds):  # multiprocessing's spawn (Dask workers)
            self.record(args)
            return spawnv_passfds(path, args, passfds)
        subprocess.Popen._execute_child = recorded_execute_child
        multiprocessing.util.spawnv_passfds = recorded_spawnv_passfds

    def uninstall(self):
        subprocess.Popen._execute_child, multiprocessing.util.spawnv_passfds = self.originals


_RECORDER = _Recorder()


def pytest_configure(config):
    if config.getoption("tier_times"):
        _RECORDER.install()
        config.add_cleanup(_RECORDER.uninstall)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item):
    _RECORDER.nodeid = item.nodeid
    try:
        return (yield)
    finally:
        _RECORDER.nodeid = None


def pytest_sessionstart():
    _START.append(time.monotonic())


@pytest.hookimpl(wrapper=True)
def pytest_fixture_setup(fixturedef):
    session = fixturedef.scope == "session"
    _RECORDER.paused += session
    t0 = time.monotonic()
    try:
        return (yield)
    finally:
        _RECORDER.paused -= session
        if session:
            took = time.monotonic() - t0
            _SESSION_FIXTURES[fixturedef.argname] = took
            if _RECORDER.nodeid is not None:
                _SHARED[_RECORDER.nodeid] = _SHARED.get(_RECORDER.nodeid, 0.0) + took


def pytest_terminal_summary(terminalreporter, config):
    if not config.getoption("tier_times"):
        return
    write = terminalreporter.write_line
    terminalreporter.section("tier times")
    for tier in ("fast", "rest"):
        ran = {n: t for n, t in _TIMES.items() if _TIERS.get(n) == tier}
        if ran:
            write(f"{tier}: {len(ran)} tests, {sum(ran.values()):.1f} s of test time")
    shared = sorted(_SESSION_FIXTURES.items(), key=lambda kv: -kv[1])
    write(f"of which session-scoped fixtures' setup (in the first test using each): "
          f"{sum(t for _, t in shared):.1f} s (" + ", ".join(f"{n} {t:.1f} s" for n, t in shared[:5]) + ")")
    write(f"session wall time {time.monotonic() - _START[0]:.1f} s")
    own = {n: t - _SHARED.get(n, 0.0) for n, t in _TIMES.items()}
    write("slowest (without the session fixtures' setup):")
    for nodeid, t in sorted(own.items(), key=lambda kv: -kv[1])[:15]:
        write(f"  {t:7.2f} s  {_TIERS.get(nodeid, '?'):4}  {nodeid}")
    over = [(n, t) for n, t in own.items() if _TIERS.get(n) == "fast" and t > FAST_BOUND_S]
    write(f"fast-tier tests above {FAST_BOUND_S:g} s: {len(over)}")
    for nodeid, t in sorted(over, key=lambda kv: -kv[1]):
        write(f"  {t:7.2f} s  {nodeid}")
    started = [n for n in _STARTED if _TIERS.get(n) == "fast"]
    write(f"fast-tier tests that started a process: {len(started)}")
    for nodeid in started:
        write(f"  {nodeid}: {'; '.join(sorted(set(_STARTED[nodeid])))[:200]}")
