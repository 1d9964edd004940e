"""The layout rules of the project, checked on the source tree (issue 10 point 1):
no leonid_core module over 600 lines, leonid_core imports neither Prefect nor the top-level
``catalogs`` package, and no import cycle among leonid_core's modules."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "leonid_core"
MAX_LINES = 600


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(CORE.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (module level and inside functions)."""
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)  # "from pkg import module"
    return found


def test_no_leonid_core_module_over_600_lines():
    long = {n: len(p.read_text().splitlines()) for n, p in _modules().items()}
    assert {n: k for n, k in long.items() if k > MAX_LINES} == {}


def test_leonid_core_imports_neither_prefect_nor_catalogs():
    bad = {}
    for name, path in _modules().items():
        hits = sorted(i for i in _imports(name, path) if i.split(".")[0] in ("prefect", "catalogs", "flows", "tasks"))
        if hits:
            bad[name] = hits
    assert bad == {}


def test_no_import_cycle_in_leonid_core():
    mods = _modules()
    graph = {n: sorted(i for i in _imports(n, p) if i in mods and i != n) for n, p in mods.items()}
    # a package's __init__ importing its own submodules lazily is not a cycle risk: skip edges
    # from a package to its children (leonid_core/__init__.py's API names modules in strings only)
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in graph[n]:
            if m.startswith(n + "."):
                continue
            if state.get(m) == 1:
                cycles.append(stack[stack.index(m):] + [m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in graph:
        if n not in state:
            visit(n)
    assert cycles == []


def test_the_checks_see_real_imports():
    """Guard against a checker that finds nothing: known edges are seen."""
    mods = _modules()
    assert "leonid_core.spaceweather.msfc" in _imports("leonid_core.io.msfc_files", mods["leonid_core.io.msfc_files"])
    assert len(mods) > 50


def _layout_rows() -> dict[str, str]:
    import re

    text = (ROOT / "README.md").read_text()
    block = text.split("## Layout", 1)[1].split("\n\n", 2)[1]
    rows = {}
    for line in block.splitlines():
        m = re.match(r"\| `([^`]+)` \| (.*) \|$", line)
        if m:
            rows[m.group(1)] = m.group(2)
    return rows


def test_readme_layout_table_matches_the_tree():
    """Every leonid_core subpackage has a row naming each of its modules, and every module
    named in a row of a Python package exists there."""
    import re

    rows = _layout_rows()
    subpackages = sorted(p.parent.name for p in CORE.glob("*/__init__.py"))
    missing_rows = [s for s in subpackages if f"leonid_core/{s}/" not in rows]
    assert missing_rows == []
    unnamed, unknown = [], []
    for sub in subpackages:
        names = set(re.findall(r"`([a-z_][a-z0-9_]*)`", rows[f"leonid_core/{sub}/"]))
        modules = {p.stem for p in (CORE / sub).glob("*.py") if p.stem != "__init__"}
        unnamed += [f"{sub}/{m}" for m in sorted(modules - names)]
        unknown += [f"{sub}/{n}" for n in sorted(names - modules)]
    for path in ("leonid_core/", "tasks/", "flows/"):
        for n in re.findall(r"`([a-z_][a-z0-9_]*)`", rows[path]):
            if not ((ROOT / path / f"{n}.py").exists() or (ROOT / path / n).is_dir() or (ROOT / n).is_dir()
                    or n == "prefect"):
                unknown.append(f"{path}{n}")
    assert unnamed == [] and unknown == []


def test_the_no_prefect_path_does_not_import_prefect():
    """``leonid backtest --no-prefect`` and its worker processes import the implementation
    (flows.backtest_impl) and the stage steps (tasks.*) only: Prefect is not imported (its import
    is ~1.1 CPU s of every cold process); the flow module and a step's Prefect task still import it."""
    import subprocess
    import sys

    code = ("import sys\n"
            "import flows.backtest_impl, flows.stages, tasks.backtest_tasks as bt, tasks.artefact_tasks as at\n"
            "from flows.runtime import DirectExecutor\n"
            "assert at.run_logger().name == 'leonid' and at.publish_markdown('x', key='k') is None\n"
            "assert not [m for m in sys.modules if m.split('.')[0] in ('prefect', 'prefect_dask')], 'prefect'\n"
            "assert bt.propagate_object.task.name == 'propagate-propagate_object'\n"
            "assert bt.propagate_object.batch.name == 'propagate-propagate_object-batch'\n"
            "assert 'prefect' in sys.modules\n"
            "import flows.backtest\n"
            "assert type(flows.backtest.backtest_flow).__name__ == 'Flow'\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
