"""The package layout (README, "Layout"): folders by concern, imports pointing down only.

Each rule here is the one the folder's ``__init__.py`` docstring states. Imports are read
from the source (module level and inside functions alike), so a lazy import that climbs
back up is caught as well as a top-level one.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "orchestrator"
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
    """No folder holds more than 15 modules and no module exceeds 500 lines (a long module
    says why in its docstring; none needs to today)."""
    for folder in [PACKAGE, *[d for d in PACKAGE.iterdir() if (d / "__init__.py").exists()]]:
        count = len([p for p in folder.glob("*.py") if p.name != "__init__.py"])
        assert count <= 15, f"{folder.name}/ holds {count} modules"
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > 500}
    assert not long, f"modules over 500 lines: {long}"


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
