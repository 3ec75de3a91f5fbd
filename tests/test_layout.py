"""The packages' import structure, read from the source: a DAG, the planners importable on a
robot without a simulator, and our generic package names guarded against a user's own."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("graspgen", "mjcf", "eval")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _files() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}


def _imports(path: Path, modules: dict[str, Path] | None = None) -> set[str]:
    """Every module a file imports, at the top or inside a function (``from a import b``
    imports module ``a.b`` where there is one, else ``a``)."""
    modules = modules or {}
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                names.add(submodule if submodule in modules else node.module)
    return names


def _graph() -> nx.DiGraph:
    files = _files()
    graph = nx.DiGraph()
    graph.add_nodes_from(files)
    for name, path in files.items():
        for target in _imports(path, files):
            if target in files and target != name:
                graph.add_edge(name, target)
    return graph


def _package(module: str, depth: int = 2) -> str:
    return ".".join(module.split(".")[:depth])


def test_no_module_imports_itself_back_through_others():
    cycles = list(nx.simple_cycles(_graph()))
    assert cycles == []


def test_the_subpackages_of_eval_form_a_dag():
    """cli -> studies/reports -> execution -> trial/backends -> mjcf/graspgen, never back."""
    graph = _graph()
    packages = nx.DiGraph()
    for a, b in graph.edges:
        pa, pb = _package(a), _package(b)
        if pa != pb and pa.startswith("eval.") and pb.startswith("eval."):
            packages.add_edge(pa, pb)
    assert list(nx.simple_cycles(packages)) == []
    above = {"eval.execution", "eval.studies", "eval.reports", "eval.cli"}
    for low in ("eval.trial", "eval.backends", "eval.results"):
        assert low in packages
        assert not set(packages.successors(low)) & above, low


def test_graspgen_needs_no_simulator_and_nothing_of_ours():
    for path in (ROOT / "graspgen").rglob("*.py"):
        tops = {name.split(".")[0] for name in _imports(path)}
        assert not tops & {"mujoco", "jax", "eval", "mjcf", "warp"}, path


def test_a_package_shadowing_ours_is_named_at_import(tmp_path):
    (tmp_path / "mjcf").mkdir()
    (tmp_path / "mjcf" / "__init__.py").write_text("")  # a user's own mjcf package
    done = subprocess.run(
        [sys.executable, "-c", "import eval"], cwd=tmp_path, capture_output=True, text=True
    )
    assert done.returncode != 0
    assert f"'mjcf' package is shadowed by {tmp_path / 'mjcf' / '__init__.py'}" in done.stderr


def test_the_console_script_ignores_an_eval_of_the_users_in_the_current_folder(tmp_path):
    (tmp_path / "eval.py").write_text("raise SystemExit('the user script ran')")
    script = Path(sys.executable).with_name("graspeval")  # installed by pip install -e .
    done = subprocess.run([script, "--version"], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.startswith("graspeval ")


def test_the_built_in_names_known_without_a_mesh_library_are_the_library_s():
    import mjcf
    from mjcf.library import BUILTINS

    assert tuple(BUILTINS) == mjcf.BUILTIN_NAMES
