"""
The house's layering, read from the source (``ast``), so that a change that breaks it fails here:

- ``envs/`` (``gae_envs``) imports neither the package nor SB3, sb3-contrib or rl-zoo3;
- ``sb3_gae/common/`` sits below the algorithm, the CLI, the zoo glue and the diagnostics;
- nothing in ``sb3_gae/`` imports ``benchmarks`` or the CLI (the CLI's own entry point, ``__main__``, excepted);
- no file of the package, the envs or ``benchmarks/`` is over 600 lines, no function over 80 (docstring
  included), with no exceptions.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 80


def sources(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


def imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` names, at any depth (relative imports resolved)."""
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*parent, base] if base else parent)
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}  # `from sb3_gae import cli`
    return found


def violations(folder: str, forbidden: tuple[str, ...], allowed_files: tuple[str, ...] = ()) -> list[str]:
    out = []
    for path in sources(folder):
        name = str(path.relative_to(ROOT))
        if name in allowed_files:
            continue
        for module in sorted(imported_modules(path)):
            if any(module == f or module.startswith(f + ".") for f in forbidden):
                out.append(f"{name} imports {module}")
    return out


def long_functions(path: Path) -> dict[str, int]:
    """Qualified name -> length in lines (decorators left out, docstring included) of every function over the limit."""
    out: dict[str, int] = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    length = (child.end_lineno or child.lineno) - child.lineno + 1
                    if length > MAX_FUNCTION_LINES:
                        out[name] = length
                visit(child, name + ".")

    visit(ast.parse(path.read_text(encoding="utf-8")), "")
    return out


def test_sources_found():
    assert len(sources("sb3_gae")) > 20 and len(sources("envs")) > 5  # the checks below see the real trees
    assert "sb3_gae.zoo" in imported_modules(ROOT / "sb3_gae" / "runs.py")


def test_envs_import_neither_the_package_nor_sb3():
    assert violations("envs", ("sb3_gae", "stable_baselines3", "sb3_contrib", "rl_zoo3")) == []


def test_common_sits_below_the_algorithm():
    forbidden = ("sb3_gae.gae_trpo", "sb3_gae.cli", "sb3_gae.zoo", "sb3_gae.diagnostics")
    assert violations("sb3_gae/common", forbidden) == []


def test_package_imports_neither_benchmarks_nor_the_cli():
    assert violations("sb3_gae", ("benchmarks", "sb3_gae.cli"), allowed_files=("sb3_gae/__main__.py",)) == []
    assert "sb3_gae.cli" in imported_modules(ROOT / "sb3_gae" / "__main__.py")  # the check reads the one that does


def test_diagnostics_parse_no_command_line():
    """``sb3-gae gradient-diagnostics`` is parsed in ``sb3_gae/cli.py``; the diagnostics package has no parser."""
    assert violations("sb3_gae/diagnostics", ("argparse",)) == []
    assert not (ROOT / "sb3_gae" / "diagnostics" / "__main__.py").exists()
    assert "argparse" in imported_modules(ROOT / "sb3_gae" / "cli.py")


@pytest.mark.parametrize("folder", ["sb3_gae", "envs", "benchmarks"])
def test_file_length(folder):
    lengths = {str(p.relative_to(ROOT)): len(p.read_text(encoding="utf-8").splitlines()) for p in sources(folder)}
    assert {name: n for name, n in lengths.items() if n > MAX_FILE_LINES} == {}


@pytest.mark.parametrize("folder", ["sb3_gae", "envs", "benchmarks"])
def test_function_length(folder):
    found = {f"{path.relative_to(ROOT)}::{name}": n for path in sources(folder) for name, n in long_functions(path).items()}
    assert found == {}


def test_long_functions_are_measured(tmp_path):
    """The length check sees a long function, nested or a method, from ``def`` to its last line, and no short one."""
    body = "\n".join(f"        x{i} = {i}" for i in range(MAX_FUNCTION_LINES - 1))  # def + 79 lines: exactly the limit
    source = f"class A:\n    def method(self):\n{body}\n\n    def short(self):\n        pass\n\n\n"
    source += f"def outer():\n    def inner():\n{body}\n        x = 0\n"  # inner: 81 lines, outer: 82
    path = tmp_path / "probe.py"
    path.write_text(source, encoding="utf-8")
    assert long_functions(path) == {"outer": MAX_FUNCTION_LINES + 2, "outer.inner": MAX_FUNCTION_LINES + 1}
