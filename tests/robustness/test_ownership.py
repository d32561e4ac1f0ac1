"""Ownership by proof (issue 20, findings 1, 2, 11): the project deletes or replaces only what
it can prove it wrote. A temporary or staging directory carries an owner marker (a random
token that also appears in its name, the boot id, the PID namespace, the PID and the start
time); a name alone, or a PID that looks dead from this PID namespace, proves nothing. Each
hostile layout is built in tmp_path; runs use the native FMUs (fast) and a private TMPDIR."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import cli, one_line

from orchestrator import files
from orchestrator.paths import ROOT

QUICK = ["--stop", "0.2", "--no-plot", "--fmus", "native"]


def tree(d):
    """{relative path: bytes or None (a directory)} of everything below ``d``."""
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(Path(d).rglob("*"))}


def _dead_pid():
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def _marker(path, **changes):
    """An owner marker as a process of this machine and PID namespace would write it, with
    ``changes``; the token's first 12 digits go into the directory name by the caller."""
    me = files.identity()
    m = {**me, "token": "ab" * 16, "pid": _dead_pid(), "start": "1", **changes}
    Path(path).mkdir(parents=True, exist_ok=True)
    (Path(path) / files.OWNER).write_text(json.dumps(m))
    return m


# ------------------------------------------------------------------ finding 1: names prove nothing

@pytest.mark.subprocess
def test_user_entries_named_like_project_temporaries_are_kept(fmu_dir, tmp_path):
    """Finding 1: entries named like the project's temporaries of a dead PID (the old rule)
    but without a marker proving it, or with one that does not match, are the user's."""
    d, tmp = tmp_path / "d", tmp_path / "tmp"
    for p in (d / ".cache.tmp-999999-keep", d / ".res.old-999999-x", tmp / "agv-fmu-999999-abc",
              tmp / "agv-cosim-999999-abc"):
        p.mkdir(parents=True)
        (p / "f").write_text("the user's")
    forged = d / ".res.tmp-0123456789ab-zz"  # a marker whose token is not in the name
    _marker(forged)
    (forged / "f").write_text("the user's")
    before_d, before_tmp = tree(d), tree(tmp)
    proc = cli("run", "circle", *QUICK, "--out", str(d / "res"), env={"TMPDIR": str(tmp)})
    assert proc.returncode == 0, proc.stderr
    after = tree(d)
    assert {k: v for k, v in after.items() if not k.startswith("res")} == before_d
    assert tree(tmp) == before_tmp  # and the run's own private directory is gone


def _owned(parent, name_prefix, **changes):
    token = "ab" * 16
    p = Path(parent) / f"{name_prefix}{token[:12]}-x1"
    _marker(p, **changes)
    (p / "half.csv").write_text("half")
    return p


@pytest.mark.subprocess
def test_only_leftovers_proven_stale_are_removed(tmp_path):
    """The class: a leftover is removed only when its marker proves it is this project's and
    its process gone (dead PID here, or an earlier boot); a live owner, another PID
    namespace, another host, a reused PID with another start time decide as documented."""
    me = files.identity()
    dead = _owned(tmp_path, ".o.tmp-")
    earlier_boot = _owned(tmp_path, ".p.tmp-", boot="00000000-0000-0000-0000-000000000000",
                          pid_ns="pid:[1]")
    reused = _owned(tmp_path, ".q.old-", pid=os.getpid(), start="1")  # our PID, other start
    live = _owned(tmp_path, ".r.tmp-", pid=os.getpid(), start=me["start"])
    other_ns = _owned(tmp_path, ".s.tmp-", pid_ns="pid:[1]")
    other_host = _owned(tmp_path, ".t.tmp-", host=me["host"] + "-other")
    unmarked = tmp_path / f".u.tmp-{'ab' * 6}-x1"
    unmarked.mkdir()
    files.remove_stale(tmp_path)
    assert not dead.exists() and not earlier_boot.exists() and not reused.exists()
    assert live.exists() and other_ns.exists() and other_host.exists() and unmarked.exists()


@pytest.mark.subprocess
def test_leftovers_of_a_killed_process_are_removed_by_the_next_one(fmu_dir, tmp_path):
    """A run killed with SIGKILL leaves its private temporary directory (with its marker);
    the next run proves it stale and removes it, and nothing else."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    (tmpdir / "agv-fmu-1-users").mkdir()  # named like an old temporary: not ours
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "circle", "--stop", "400",
                             "--no-plot", "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, TMPDIR=str(tmpdir)))
    line = proc.stderr.readline()
    while line and not line.startswith("simulating"):
        line = proc.stderr.readline()
    proc.kill()  # SIGKILL: no handler runs
    proc.wait()
    left = [p for p in tmpdir.iterdir() if p.name.startswith("agv-cosim-")]
    assert len(left) == 1 and json.loads((left[0] / files.OWNER).read_text())["pid"] == proc.pid
    stale = _owned(tmp_path, ".o.tmp-")  # a staging sibling of a killed writer
    assert cli("run", "circle", *QUICK, "--out", str(out), env={"TMPDIR": str(tmpdir)}).returncode == 0
    assert sorted(p.name for p in tmpdir.iterdir()) == ["agv-fmu-1-users"]
    assert not stale.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "tmp"]


WRITER = """
import os, sys, time
from orchestrator import files
os.fsync = lambda fd: (print("writing", flush=True), time.sleep(600))  # hold inside the write
files.atomic_write(sys.argv[1], b"half" * 1000)
"""


@pytest.mark.subprocess
def test_a_killed_atomic_write_leaves_a_marked_leftover_that_alone_is_removed(tmp_path):
    """Issue 20: ``atomic_write``'s temporary file lies in a staging directory with the owner
    marker, so the leftover of a writer killed with SIGKILL is provably the project's: the
    next write beside it removes it, and a user's look-alike (the old naming, no marker) and
    the target's earlier content survive."""
    d = tmp_path / "d"
    d.mkdir()
    (d / "f.json").write_bytes(b"earlier")
    lookalike = d / f".f.json.tmp-{'cd' * 6}-keep"  # named like a staging entry, no marker
    lookalike.mkdir()
    (lookalike / "f.json").write_text("the user's")
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(d / "f.json")], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "writing\n"
    proc.kill()  # SIGKILL: no handler, no finally
    proc.wait()
    left = [p for p in d.iterdir() if p.name.startswith(".f.json.tmp-") and p != lookalike]
    assert len(left) == 1 and (left[0] / "f.json").read_bytes().startswith(b"half")
    owner = json.loads((left[0] / files.OWNER).read_text())
    assert owner["pid"] == proc.pid and owner["token"][:12] in left[0].name
    assert (d / "f.json").read_bytes() == b"earlier"  # the target was never half-written
    assert files.owned_stale(left[0]) and not files.owned_stale(lookalike)
    files.atomic_write(d / "g.json", b"next")  # the next writer in that directory
    assert sorted(p.name for p in d.iterdir()) == sorted(["f.json", "g.json", lookalike.name])
    assert (lookalike / "f.json").read_text() == "the user's"


BUILDER = """
import sys, time
from orchestrator.building import build
build.install = lambda *a, **k: (print("built", flush=True), time.sleep(600))
build.build(["PiSpeedController.fmu"], fmu_dir=sys.argv[1])
"""


@pytest.mark.subprocess
def test_a_killed_build_leaves_its_scratch_in_its_marked_private_directory(tmp_path):
    """The build's scratch directory (and the benchmarks', the same helper) lies in the
    process's private, marked temporary directory: a build killed with SIGKILL leaves
    nothing else in TMPDIR, and the next command removes it; a look-alike of the old names
    (``agv-build-<dead pid>-...``) stays."""
    tmpdir = tmp_path / "tmp"
    (tmpdir / f"agv-build-{_dead_pid()}-users").mkdir(parents=True)
    env = dict(os.environ, TMPDIR=str(tmpdir))
    proc = subprocess.Popen([sys.executable, "-c", BUILDER, str(tmp_path / "fmus")], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout.readline() == "built\n"
    proc.kill()
    proc.wait()
    left = sorted(p.name for p in tmpdir.iterdir())
    private = [n for n in left if n.startswith("agv-cosim-")]
    assert len(private) == 1 and len(left) == 2, left
    scratch = [p.name for p in (tmpdir / private[0]).iterdir() if p.name != files.OWNER]
    assert len(scratch) == 1 and scratch[0].startswith("build-")
    assert list((tmpdir / private[0] / scratch[0]).glob("*.fmu"))  # what it had built
    assert subprocess.run([sys.executable, "-c", CLEAN], cwd=ROOT, env=env).returncode == 0
    assert [p.name for p in tmpdir.iterdir()] == [f"agv-build-{left[0].split('-')[2]}-users"]


def test_only_files_makes_temporary_entries():
    """The class: every temporary file or directory of the library is made by
    ``orchestrator/files/`` (marked staging directories, the private directory), none by
    ``tempfile`` elsewhere, so none is judged by its name."""
    # (tempfile.TemporaryFile, the recorder's spill file, has no name: nothing is left of it)
    calls = ("tempfile.mkdtemp", "tempfile.mkstemp", "tempfile.TemporaryDirectory",
             "tempfile.NamedTemporaryFile", "tempfile.mktemp")
    found = [f"{p.relative_to(ROOT)}: {c}" for p in sorted((ROOT / "orchestrator").rglob("*.py"))
             if p.parent.name != "files" or p.parent.parent.name != "orchestrator"
             for c in calls if c in p.read_text()]
    assert not found


# ------------------------------------------------------------------ PID namespaces

HOLD = """
import sys
from orchestrator import files
print(files.private_tmpdir("fmu"), flush=True)
sys.stdin.readline()
"""

CLEAN = "from orchestrator import files; files.private_tmpdir('x')"


def _in_new_pid_namespace(args):
    """``args`` run in a new PID namespace (``unshare --pid --fork``: /proc stays the
    machine's, so from inside, every PID of this namespace looks dead)."""
    return ["unshare", "--pid", "--fork", *args]


@pytest.mark.subprocess
@pytest.mark.parametrize("owner_inside", [False, True])
def test_a_live_process_in_another_pid_namespace_keeps_its_files(tmp_path, owner_inside):
    """Finding 1 across PID namespaces: a live process's private directory survives the
    cleanup of a process in another PID namespace, both ways (the test runs as root)."""
    env = dict(os.environ, TMPDIR=str(tmp_path), PYTHONPATH=str(ROOT))
    hold = [sys.executable, "-c", HOLD]
    owner = subprocess.Popen(_in_new_pid_namespace(hold) if owner_inside else hold, env=env,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        mine = Path(owner.stdout.readline().strip())
        assert mine.is_dir(), mine
        clean = [sys.executable, "-c", CLEAN]
        proc = subprocess.run(clean if owner_inside else _in_new_pid_namespace(clean), env=env,
                              capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert proc.returncode == 0, proc.stderr
        assert mine.is_dir()  # the other namespace's cleanup left the live owner's files alone
    finally:
        owner.stdin.write("\n")
        owner.stdin.close()
        owner.wait(timeout=30)
    assert not mine.parent.exists()  # and the owner removed its own directory at exit


@pytest.mark.subprocess
def test_two_runs_in_separate_pid_namespaces_both_finish(fmu_dir, tmp_path):
    """Two runs sharing one TMPDIR, one in a new PID namespace: both complete, and nothing of
    either is left in TMPDIR."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    env = dict(os.environ, TMPDIR=str(tmpdir))
    run = [sys.executable, "-m", "orchestrator", "run", "lemniscate", "--stop", "5", "--no-plot"]
    a = subprocess.Popen([*run, "--out", str(tmp_path / "a")], env=env, cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    b = subprocess.Popen(_in_new_pid_namespace([*run, "--out", str(tmp_path / "b")]), env=env,
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for p in (a, b):
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    for name in ("a", "b"):
        assert json.loads((tmp_path / name / "metrics.json").read_text())["completed"] is True
    assert list(tmpdir.iterdir()) == []


# ------------------------------------------------------------------ finding 2: the current directory

@pytest.mark.subprocess
@pytest.mark.parametrize("out, earlier", [(".", False), ("./", False), (".", True)])
def test_out_naming_the_current_directory_is_refused(fmu_dir, tmp_path, out, earlier):
    """Finding 2: ``--out .`` in an empty current directory, or in an earlier result of this
    project, is refused before anything runs: the directory keeps its inode and its files
    (replacing it would leave the shell in a deleted directory)."""
    if earlier:
        (tmp_path / "metrics.json").write_text("{}")
        files.mark(tmp_path, ["metrics.json"], "run")
    before, inode = tree(tmp_path), os.stat(tmp_path).st_ino
    err = one_line(cli("run", "circle", *QUICK, "--out", out, cwd=tmp_path))
    assert "is the current directory or holds it" in err
    assert os.stat(tmp_path).st_ino == inode and tree(tmp_path) == before


# ------------------------------------------------------------------ finding 11: one command, one kind

@pytest.fixture(scope="module")
def run_result(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("own") / "run"
    proc = cli("run", "circle", *QUICK, "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.subprocess
@pytest.mark.parametrize("argv", [
    ["tune", "pid", "--trajectory", "circle", "--population", "2", "--generations", "0",
     "--stop", "0.2", "--workers", "0", "--fmus", "native"],
    ["paper", "--only", "circle", "--fmus", "native", "--workers", "0"],
    ["export-ssp", "circle"],
    ["studies", "--only", "circle", "--samples", "1", "--workers", "0"],
])
def test_no_command_adopts_another_commands_result(run_result, argv):
    """Finding 11 and its class: ``tune`` (and paper, export-ssp, studies) refuse a ``run``
    result directory as --out, before anything runs; its marker and files stay, and ``run``
    still accepts it afterwards."""
    before = tree(run_result)
    err = one_line(cli(*argv, "--out", str(run_result)))
    assert "holds the result of another command (run, not" in err
    assert tree(run_result) == before
    assert json.loads((run_result / files.MARKER).read_text())["kind"] == "run"


@pytest.mark.subprocess
def test_run_refuses_a_tuning_directory(fmu_dir, tmp_path):
    out = tmp_path / "t"
    proc = cli("tune", "pid", "--trajectory", "circle", "--population", "2", "--generations", "0",
               "--stop", "0.2", "--workers", "0", "--fmus", "native", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    before = tree(out)
    err = one_line(cli("run", "circle", *QUICK, "--out", str(out)))
    assert "another command (tune, not run)" in err
    assert tree(out) == before
    assert cli("run", "circle", *QUICK, "--out", str(tmp_path / "r")).returncode == 0


@pytest.mark.subprocess
@pytest.mark.parametrize("entries, command", [
    (["best.toml", "checkpoint.json", "history.csv"], "run"),  # an older tune result
    (["REPORT.md", "table3.md"], "run"),  # an older paper result (results/paper/'s marker)
    (["metrics.json", "timeseries.csv"], "tune"),  # an older run result
])
def test_an_older_marker_without_a_command_is_known_by_its_files(fmu_dir, tmp_path, entries,
                                                                  command):
    """Finding 11 for results of an older version, whose marker names no command (such as
    the committed results/paper/): the file only one command writes tells whose it is."""
    out = tmp_path / "old"
    out.mkdir()
    for e in entries:
        (out / e).write_text("earlier")
    (out / files.MARKER).write_text(json.dumps({"written_by": "agv-cosim", "entries": entries}))
    before = tree(out)
    argv = (["run", "circle", *QUICK] if command == "run" else
            ["tune", "pid", "--trajectory", "circle", "--population", "2", "--generations", "0",
             "--stop", "0.2", "--workers", "0", "--fmus", "native"])
    err = one_line(cli(*argv, "--out", str(out)))
    assert f"not {command})" in err
    assert tree(out) == before


# ------------------------------------------------------------------ issue 30: one rule for files

@pytest.mark.subprocess
def test_animate_replaces_only_a_file_its_directory_marker_records(run_result, tmp_path):
    """Issue 30, item 6: the marker text inside a file proves nothing. A user's file that
    carries "written by agv-cosim animate" (head and tail) is refused and kept; the movie this
    project wrote there is recorded in the directory's marker with its SHA-256 and replaced by
    the next render; once the user writes over it (other bytes), it is theirs and refused."""
    from orchestrator.outputs import movie
    theirs, ours = tmp_path / "theirs.gif", tmp_path / "ours.gif"
    theirs.write_bytes(movie.MARKER + b" my own picture " + movie.MARKER)
    args = ["animate", str(run_result), "--fps", "5"]
    err = one_line(cli(*args, "--out", str(theirs)))
    assert "the file exists and was not written by this project" in err
    assert theirs.read_bytes() == movie.MARKER + b" my own picture " + movie.MARKER
    assert cli(*args, "--out", str(ours)).returncode == 0
    marker = json.loads((tmp_path / files.MARKER).read_text())
    assert marker["entries"] == ["ours.gif"] and marker["sha256"]["ours.gif"] == files.sha256(ours)
    assert files.owns_file(ours) and not files.owns_file(theirs)
    assert cli(*args, "--fps", "4", "--out", str(ours)).returncode == 0  # ours: replaced
    ours.write_bytes(ours.read_bytes() + b"the user's edit")
    before = ours.read_bytes()
    assert "was not written by this project" in one_line(cli(*args, "--out", str(ours)))
    assert ours.read_bytes() == before


def _no_marker_copy(src, dst):
    import shutil
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(files.MARKER, ".lock"))
    return dst


@pytest.mark.subprocess
def test_the_fmu_directory_is_the_projects_or_refused(fmu_dir, tmp_path):
    """Issue 30, item 5: the build (and every command, which locks it) writes into
    AGV_COSIM_FMU_DIR only if it is the project's: made and marked by it, empty, or an older
    unmarked one holding only the build's files (adopted and marked then). A directory holding
    a user's file is refused in one line and left as it was, as is a user's file named like an
    FMU inside the project's own directory; nothing is built or replaced."""
    foreign = tmp_path / "etc"
    foreign.mkdir()
    (foreign / "passwd").write_text("root:x:0:0\n")
    before = tree(foreign)
    err = one_line(cli("build", env={"AGV_COSIM_FMU_DIR": str(foreign)}))
    assert f"AGV_COSIM_FMU_DIR {foreign}: the directory holds files this project did not " \
           "write (e.g. 'passwd')" in err
    assert tree(foreign) == before
    err = one_line(cli("run", "circle", *QUICK, "--out", str(tmp_path / "r"),
                       env={"AGV_COSIM_FMU_DIR": str(foreign)}))
    assert "e.g. 'passwd'" in err and tree(foreign) == before
    # the project's own (marked) directory with a user's file of an FMU's name
    ours = tmp_path / "ours"
    from orchestrator.cosim import fmu_store
    fmu_store.claim(ours)
    assert json.loads((ours / files.MARKER).read_text())["kind"] == "fmus"
    (ours / "AgvPlant.fmu").write_text("the user's")
    err = one_line(cli("build", env={"AGV_COSIM_FMU_DIR": str(ours)}))
    assert f"AGV_COSIM_FMU_DIR {ours}: AgvPlant.fmu there was not written by this project" in err
    assert (ours / "AgvPlant.fmu").read_text() == "the user's"
    # an older, unmarked FMU directory of the build's files only: adopted, nothing rebuilt
    old = _no_marker_copy(fmu_dir, tmp_path / "old")
    (old / ".gitkeep").write_text("")
    proc = cli("run", "circle", *QUICK, "--out", str(tmp_path / "r2"),
               env={"AGV_COSIM_FMU_DIR": str(old)})
    assert proc.returncode == 0 and "built" not in proc.stderr, proc.stderr
    marker = json.loads((old / files.MARKER).read_text())
    assert marker["kind"] == "fmus" and "AgvPlant.fmu" in marker["entries"]
    # the same with one file of the user's beside them: refused, as it was
    mixed = _no_marker_copy(fmu_dir, tmp_path / "mixed")
    (mixed / "notes.txt").write_text("mine")
    before = tree(mixed)
    assert "e.g. 'notes.txt'" in one_line(cli("run", "circle", *QUICK, "--out",
                                              str(tmp_path / "r3"),
                                              env={"AGV_COSIM_FMU_DIR": str(mixed)}))
    assert tree(mixed) == before


def test_claim_dir_makes_and_marks_an_absent_directory(tmp_path):
    from orchestrator.cosim.fmu_store import claim_dir
    d = tmp_path / "a" / "b"
    claim_dir(d, "fmus", "the FMU directory")
    assert json.loads((d / files.MARKER).read_text()) == {"written_by": "agv-cosim",
                                                          "kind": "fmus", "entries": []}
    with pytest.raises(files.ConfigError, match="holds the result of another command"):
        claim_dir(d, "animate", "somewhere")


@pytest.mark.subprocess
def test_a_refused_partial_names_the_users_file_not_the_projects(fmu_dir, tmp_path):
    """Issue 30, item 18: a ``.partial/`` of the project to which the user added a file is
    refused naming the user's file (it named PARTIAL.md, the project's, first in order)."""
    partial = tmp_path / "studies.partial"
    partial.mkdir()
    for name in ("PARTIAL.md", "rows.json", "notes.txt"):
        (partial / name).write_text("x")
    files.mark(partial, ["PARTIAL.md", "rows.json"], "studies-partial")
    err = one_line(cli("studies", "--only", "circle", "--samples", "1", "--workers", "0",
                       "--out", str(tmp_path / "studies")))
    assert "e.g. 'notes.txt'" in err and "PARTIAL.md" not in err
