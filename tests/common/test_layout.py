"""harness/ is layered along the data flow: no import cycle between its modules, each
package imports only the packages below it in the development page's layout map, and that
map lists exactly the packages and modules in the tree."""

import ast
import graphlib
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HARNESS = ROOT / "harness"
MAP_PAGE = ROOT / "docs" / "development.md"


def _modules() -> dict[str, Path]:
    found = {}
    for path in sorted(HARNESS.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__":
            continue
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Every harness module `name` imports, at the top or inside a function."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            # `from package import module` needs the module (its package's __init__ runs
            # first anyway); `from module import name` needs the module itself
            targets = [
                f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, set(modules)) for name, path in modules.items()}


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _layout_map() -> list[tuple[str, list[str]]]:
    """(package, modules) in the map's order: the fenced block after '## Layout'."""
    text = MAP_PAGE.read_text()
    block = text.split("## Layout", 1)[1].split("```", 2)[1]
    rows: list[tuple[str, list[str]]] = []
    for line in block.splitlines():
        found = re.match(r"\s+(\w+)/\s+(.*)$", line)
        if found:
            rows.append((found.group(1), []))
        if rows and line.startswith(" "):  # a package's line and its continuation lines
            rows[-1][1].extend(re.findall(r"\b(\w+)\.py\b", line))
    return rows


def test_no_import_cycle_between_harness_modules():
    graph = _graph()
    sorter = graphlib.TopologicalSorter({m: deps - {m} for m, deps in graph.items()})
    try:
        sorter.prepare()
    except graphlib.CycleError as exc:
        raise AssertionError(f"import cycle: {' -> '.join(exc.args[1])}") from None


def test_each_package_imports_only_the_packages_below_it_in_the_map():
    order = [package for package, _ in _layout_map()]
    rank = {package: i for i, package in enumerate(order)}
    upward = []
    for module, deps in _graph().items():
        mine = _package(module)
        for dep in deps:
            theirs = _package(dep)
            if mine and theirs and theirs != mine and rank[theirs] > rank[mine]:
                upward.append(f"{module} imports {dep}")
    assert not upward, "imports against the layer order:\n" + "\n".join(sorted(upward))


def test_the_layout_map_lists_exactly_the_tree():
    listed = {package: sorted(modules) for package, modules in _layout_map()}
    tree: dict[str, list[str]] = {}
    for module, path in _modules().items():
        package = _package(module)
        if package and path.name != "__init__.py":
            tree.setdefault(package, []).append(path.stem)
        elif package:
            tree.setdefault(package, [])
    assert listed == {package: sorted(modules) for package, modules in tree.items()}


def test_every_harness_module_imports_alone():
    """Imported first, with no other module of ours loaded: an import-order dependence or a
    cycle at import time would fail here even where the static graph misses it."""
    script = (
        "import importlib, sys\n"
        "failed = []\n"
        "for name in sys.argv[1:]:\n"
        "    for loaded in [m for m in sys.modules if m.split('.')[0] in ('harness', 'fmus')]:\n"
        "        del sys.modules[loaded]\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except Exception as exc:\n"
        "        failed.append(f'{name}: {type(exc).__name__}: {exc}')\n"
        "print('\\n'.join(failed))\n"
        "sys.exit(1 if failed else 0)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, *_modules()],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
