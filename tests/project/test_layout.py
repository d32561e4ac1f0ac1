"""The package layout (README, "Layout"): folders by concern, imports pointing down only.

Each rule here is the one the folder's ``__init__.py`` docstring states. Imports are read
from the source (module level and inside functions alike), so a lazy import that climbs
back up is caught as well as a top-level one.
"""

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "orchestrator"
BASE = {"errors", "paths", "files", "defaults", "signals", "toolchain", "bounds"}
# folder -> the folders it may import (besides the base layer); "top" is the API/config/CLI row
MAY_IMPORT = {
    "base": set(),
    "cosim": set(),
    "outputs": {"cosim"},
    "building": {"cosim"},
    "ssp": {"cosim"},
    "tuning": {"top", "cosim", "building", "outputs"},
    "reports": {"top", "cosim", "building", "outputs", "tuning"},
    "benchmarking": {"top", "cosim", "building", "outputs", "ssp", "tuning"},
    "top": {"top", "cosim", "building", "outputs", "ssp", "tuning", "reports", "benchmarking",
            "commands"},
    "commands": {"top", "cosim", "building", "outputs", "ssp", "tuning", "reports", "benchmarking"},
}


def module_name(path):
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def group(module):
    parts = module.split(".")
    if len(parts) == 1:
        return "top"
    if parts[1] in BASE:  # a module of the base layer, or of its package (files/)
        return "base"
    if len(parts) == 2:
        if (PACKAGE / parts[1]).is_dir():
            return parts[1]
        return "base" if parts[1] in BASE else "top"
    return parts[1]


def imports(path):
    """``(module imported, at module level?)`` for every orchestrator import of ``path``."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("orchestrator"):
            assert node.level == 0, f"{path.name}: relative import (the package imports absolutely)"
            names = [node.module]
            # ``from orchestrator.x import y`` may name a module y
            names += [f"{node.module}.{a.name}" for a in node.names
                      if (PACKAGE.parent / f"{node.module}.{a.name}".replace(".", "/")).with_suffix(".py").exists()]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.startswith("orchestrator")]
        for name in names:
            yield name, id(node) in top


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py") if "_project" not in p.parts}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    """A module imports only its own folder, the base layer and the folders its folder's
    docstring allows (``pytest_plugin`` and ``__main__`` are entry points of the top row)."""
    mine = group(module)
    allowed = MAY_IMPORT[mine] | {mine, "base"}
    bad = sorted({name for name, _ in imports(MODULES[module])
                  if group(name) not in allowed and name != "orchestrator"})
    assert not bad, f"{module} ({mine}) imports {bad}; {mine} may import {sorted(allowed)}"


def import_cycle(graph):
    """The first import cycle of ``graph`` (``{module: {modules it imports}}``) as a list
    ``[a, b, ..., a]``, or None."""
    state = {}

    def visit(m, trail):
        if state.get(m) == "done":
            return None
        if state.get(m) == "open":
            return trail[trail.index(m):] + [m]
        state[m] = "open"
        for n in sorted(graph[m]):
            found = visit(n, trail + [m])
            if found:
                return found
        state[m] = "done"
        return None

    for m in sorted(graph):
        found = visit(m, [])
        if found:
            return found
    return None


def import_graph(modules=None):
    """Every orchestrator import of every module, at module level and inside functions."""
    modules = MODULES if modules is None else modules
    return {m: {n for n, _ in imports(p) if n in modules and n != m} for m, p in modules.items()}


def test_no_import_cycle():
    """No import cycle, counting imports inside functions (a lazy import that climbs back to
    a module importing this one is a cycle all the same: the two cannot be read apart)."""
    cycle = import_cycle(import_graph())
    assert cycle is None, f"import cycle: {' -> '.join(cycle)}"


def test_a_cycle_through_a_function_level_import_is_seen(tmp_path):
    """The check itself: a cycle closed only by an import inside a function is found."""
    pkg = tmp_path / "orchestrator"
    pkg.mkdir()
    (pkg / "a.py").write_text("import orchestrator.b\n")
    (pkg / "b.py").write_text("def f():\n    from orchestrator.a import x\n")
    modules = {"orchestrator.a": pkg / "a.py", "orchestrator.b": pkg / "b.py"}
    assert import_cycle(import_graph(modules)) == ["orchestrator.a", "orchestrator.b",
                                                   "orchestrator.a"]


def test_sizes():
    """No module exceeds 500 lines (a long module says why in its docstring; none needs to
    today)."""
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > 500}
    assert not long, f"modules over 500 lines: {long}"


# Calls that cannot name their arguments: ctypes foreign functions take positional ones only.
POSITIONAL_CALLS = {("orchestrator/cosim/stepping.py", "run"): "lib.agv_run, the C kernel's entry point",
                    ("orchestrator/cosim/fmi.py", "ctypes.PYFUNCTYPE"): "fmi3DoStep's prototype",
                    ("orchestrator/cosim/fmi.py", "f.fmi3InstantiateCoSimulation"):
                        "fmpy's fmi3InstantiateCoSimulation, a C function",
                    ("orchestrator/cosim/model_exchange.py", "f.fmi3InstantiateModelExchange"):
                        "fmpy's fmi3InstantiateModelExchange, a C function"}


def folder_problems(roots, base, max_modules=15):
    """Each folder under ``roots`` holding more than ``max_modules`` modules (``*.py``,
    ``__init__.py`` included), one line each, its path relative to ``base``."""
    problems = []
    for root in roots:
        for folder in sorted({root, *(d for d in root.rglob("*") if d.is_dir())}):
            if "__pycache__" in folder.parts or "_project" in folder.parts:
                continue
            count = len(list(folder.glob("*.py")))
            if count > max_modules:
                problems.append(f"{folder.relative_to(base)}/: {count} modules (at most {max_modules})")
    return problems


def size_problems(roots, base=None, max_lines=100, max_positional=6, max_modules=15,
                  allowed_calls=POSITIONAL_CALLS):
    """Every breach of the size rules (issue #31) under the folders ``roots``, one line each.

    - a function (or method) over ``max_lines`` lines, decorators excluded;
    - a signature with more than ``max_positional`` positional parameters (``self`` and
      ``cls`` not counted; what follows ``*`` or ``*args`` is keyword-only);
    - a call passing more than ``max_positional`` positional arguments (a ``*iterable``
      counts as one), unless ``allowed_calls`` names it (``(path, callee)`` -> reason);
    - a folder holding more than ``max_modules`` modules (``*.py``, ``__init__.py`` included).

    Paths in the messages (and in ``allowed_calls``) are relative to ``base`` (default: the
    parent of the first root).
    """
    roots = [Path(r) for r in roots]
    base = Path(base) if base is not None else roots[0].parent
    problems = folder_problems(roots, base, max_modules)
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            if "_project" in path.parts:
                continue
            where = path.relative_to(base).as_posix()
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    lines = node.end_lineno - node.lineno + 1
                    if lines > max_lines:
                        problems.append(f"{where}:{node.lineno}: {node.name} is {lines} lines "
                                        f"(at most {max_lines})")
                    names = [a.arg for a in node.args.posonlyargs + node.args.args]
                    if names and names[0] in ("self", "cls"):
                        names = names[1:]
                    if len(names) > max_positional:
                        problems.append(f"{where}:{node.lineno}: {node.name} has {len(names)} "
                                        f"positional parameters (at most {max_positional}: make "
                                        f"the rest keyword-only, or pass one object)")
                elif isinstance(node, ast.Call) and len(node.args) > max_positional:
                    callee = ast.unparse(node.func)
                    if (where, callee) not in allowed_calls:
                        problems.append(f"{where}:{node.lineno}: {callee}(...) passes "
                                        f"{len(node.args)} positional arguments (at most "
                                        f"{max_positional})")
    return problems


def test_functions_signatures_calls_and_folders_are_small():
    """Issue #31: no function over 100 lines, no signature with more than 6 positional
    parameters, no call with more than 6 positional arguments, no folder with more than 15
    modules, in orchestrator/ and sources/ (the FMUs and their laws)."""
    problems = size_problems([PACKAGE, PACKAGE.parent / "sources"])
    assert not problems, "\n".join(problems)


def test_test_folders_are_small_named_once_and_described():
    """Issue #31, point 6, in tests/ too: no folder with more than 15 modules (only that rule:
    pytest fixtures are parameters and ``cli(...)`` takes argv words, so the positional
    rules do not apply). pytest imports the test modules in its default ``prepend`` mode
    with no ``__init__.py`` under tests/ (docs/testing.md, "Where the tests are"): each
    module under its bare name, so no two share one, and ``from conftest import ...``
    finds tests/conftest.py. Every folder of test modules is a row of that page's table."""
    tests = PACKAGE.parent / "tests"
    problems = folder_problems([tests], tests.parent)
    modules = [p for p in tests.rglob("*.py") if "__pycache__" not in p.parts]
    problems += [f"{p.relative_to(tests.parent)}: pytest's prepend mode needs none" for p in modules
                 if p.name == "__init__.py"]
    by_name = {}
    for p in modules:
        by_name.setdefault(p.name, []).append(p.relative_to(tests.parent).as_posix())
    problems += [f"{' and '.join(paths)}: one module name twice" for paths in by_name.values()
                 if len(paths) > 1]
    folders = {p.parent.relative_to(tests).as_posix() for p in tests.rglob("test_*.py")}
    page = (PACKAGE.parent / "docs" / "testing.md").read_text()
    described = set(re.findall(r"^\| `tests/([a-z0-9_]+)/` \|", page, re.M))
    problems += [f"tests/{f}/: not in docs/testing.md's table of test folders" if f != "." else
                 "tests/: holds a test module; each belongs in the folder of its concern"
                 for f in sorted(folders - described)]
    problems += [f"docs/testing.md describes tests/{f}/, which holds no test module"
                 for f in sorted(described - folders)]
    assert not problems, "\n".join(problems)


def test_the_size_check_sees_each_breach(tmp_path):
    """The check itself, on a package made to break each rule once (and keep to it once)."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    lines = [f"    x{i} = {i}\n" for i in range(100)]
    (pkg / "long.py").write_text(f"@decorated\ndef long():\n{''.join(lines)}    return x0\n\n\n"
                                 f"def at_most():\n{''.join(lines[:99])}")
    (pkg / "params.py").write_text(
        "def seven(a, b, c, d, e, f, g):\n    pass\n\n\n"
        "def six_and_keywords(a, b, c, d, e, f, *, g, h):\n    pass\n\n\n"
        "class K:\n    def method(self, a, b, c, d, e, f):\n        pass\n")
    (pkg / "calls.py").write_text("f(1, 2, 3, 4, 5, 6, 7)\nf(1, 2, 3, 4, 5, 6, g=7)\n"
                                  "lib.run(1, 2, 3, 4, 5, 6, 7)\n")
    many = pkg / "many"
    many.mkdir()
    for i in range(16):
        (many / f"m{i}.py").write_text("")
    found = size_problems([pkg], allowed_calls={("pkg/calls.py", "lib.run"): "a C function"})
    assert len(found) == 4, found
    text = "\n".join(found)
    assert "pkg/many/: 16 modules" in text
    assert "pkg/long.py:2: long is 102 lines" in text  # def, 100 lines, return; at_most: 100
    assert "pkg/params.py:1: seven has 7 positional parameters" in text  # not K.method (self)
    assert "pkg/calls.py:1: f(...) passes 7 positional arguments" in text  # not lib.run (allowed)
    (many / "m15.py").unlink()
    assert len(size_problems([pkg], allowed_calls={})) == 4  # 15 modules: fine; lib.run: not


def test_every_package_goes_into_the_wheel():
    """Each package folder of orchestrator/ is in pyproject's [tool.setuptools] packages, or
    a wheel would lack it (a folder moved into a subpackage must be added there)."""
    import tomllib
    listed = set(tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {module_name(p) for p in PACKAGE.rglob("__init__.py") if "_project" not in p.parts}
    assert folders <= listed, f"not in pyproject's packages: {sorted(folders - listed)}"


def test_every_folder_says_what_it_owns_and_may_import():
    for d in PACKAGE.iterdir():
        if (d / "__init__.py").exists():
            doc = ast.get_docstring(ast.parse((d / "__init__.py").read_text())) or ""
            assert "Owns" in doc and "May import" in doc, f"{d.name}/__init__.py"


def test_commands_live_in_commands_and_cli_only_registers_them():
    """cli.py defines only the parser, the entry point and the error mapping; every module of
    commands/ but options.py is one command with ``register(sub)``; no library module
    defines a ``cmd_*`` function (they take an argparse namespace)."""
    cli = ast.parse((PACKAGE / "cli.py").read_text())
    defined = {n.name for n in cli.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    assert defined <= {"_Parser", "make_parser", "main", "_on_sigterm", "_one_line"}, defined
    for path in (PACKAGE / "commands").glob("*.py"):
        if path.name in ("__init__.py", "options.py", "fmi_check.py"):  # fmi_check: under dev
            continue
        names = {n.name for n in ast.parse(path.read_text()).body if isinstance(n, ast.FunctionDef)}
        assert "register" in names, path.name
    for module, path in MODULES.items():
        if group(module) == "commands" or module == "orchestrator.cli":
            continue
        cmds = [n.name for n in ast.walk(ast.parse(path.read_text()))
                if isinstance(n, ast.FunctionDef) and n.name.startswith("cmd_")]
        assert not cmds, f"{module} defines {cmds}: commands live in orchestrator/commands/"
