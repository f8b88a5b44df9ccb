"""The layout holds: imports point one way between the rooms, no private attribute is
reached across packages, every room says what it holds, and the light commands stay light."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: What each room of descent_env may import (besides itself); ocp and baselines above.
ALLOWED = {
    "errors": set(),
    "solvers": set(),
    "paths": set(),
    "files": set(),
    "physics": {"errors", "paths", "files"},
    "road": {"errors", "paths", "files"},
    "figures": {"road", "errors", "files"},
    "envelope": {"physics", "errors", "paths", "files", "solvers"},
    "planning": {"physics", "road", "envelope", "errors", "solvers"},
    "env": {"physics", "road", "envelope", "planning", "figures", "errors", "files"},
    "controllers": {"physics", "road", "envelope", "planning", "env", "errors"},
    "bench": {
        "physics",
        "road",
        "envelope",
        "planning",
        "env",
        "controllers",
        "figures",
        "errors",
        "files",
        "paths",
    },  # fmt: skip
    "rides": {"physics", "road", "errors", "files"},
    "cli": {
        "physics",
        "road",
        "envelope",
        "planning",
        "env",
        "controllers",
        "rides",
        "bench",
        "figures",
        "errors",
        "paths",
    },  # fmt: skip
}
PACKAGES = ("descent_env", "ocp", "baselines")
LAYER = {"descent_env": 0, "ocp": 1, "baselines": 2}


def _modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _room(path: Path) -> tuple[str, str]:
    """(package, room) of a source file: descent_env's first level, or the package."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[0] != "descent_env" or len(parts) == 1:
        return parts[0], parts[0]
    return "descent_env", parts[1] if parts[1] != "__init__" else "__init__"


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module)
            out += [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            out += [a.name for a in node.names]
    return out


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_one_way(path: Path) -> None:
    package, room = _room(path)
    for name in _imports(path):
        top = name.split(".")[0]
        if top not in PACKAGES:
            continue
        assert LAYER[top] <= LAYER[package], f"{path.name} imports {name}: {top} sits above {package}"
        if package == "descent_env" and top == "descent_env" and room != "__init__":
            parts = name.split(".")
            if len(parts) < 2:
                continue
            target = parts[1]
            if target in ALLOWED and target != room:
                assert target in ALLOWED[room], f"descent_env.{room} may not import {name}"


def _private_reach(path: Path) -> list[str]:
    """``x._name`` where x is not self/cls/super() or another library's module (dunders aside)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    foreign = {a.asname or a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names
               if a.name.split(".")[0] not in PACKAGES}  # fmt: skip
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            if isinstance(base, ast.Name) and (base.id in ("self", "cls") or base.id in foreign):
                continue
            if isinstance(base, ast.Call) and isinstance(base.func, ast.Name) and base.func.id == "super":
                continue  # a method of the class's own bases (an SB3 callback overrides `_on_step`)
            found.append(f"{ast.unparse(node)} (line {node.lineno})")
    return found


def _defined_privates(paths: list[Path]) -> set[str]:
    names = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.ClassDef) and node.name.startswith("_"):
                names.add(node.name)
            elif isinstance(node, ast.Attribute) and node.attr.startswith("_"):
                if isinstance(node.ctx, ast.Store) and ast.unparse(node.value) == "self":
                    names.add(node.attr)
            elif isinstance(node, ast.Assign):
                names |= {t.id for t in node.targets if isinstance(t, ast.Name) and t.id.startswith("_")}
    return names


def test_no_private_attribute_is_used_across_packages() -> None:
    """A private name (``obj._x``, ``module._f``) may be used only inside the room that
    defines it (descent_env's subpackages, ocp, baselines are rooms; tests use public names)."""
    rooms: dict[tuple[str, str], list[Path]] = {}
    for path in _modules():
        rooms.setdefault(_room(path), []).append(path)
    offences = []
    for paths in rooms.values():
        own = _defined_privates(paths)
        for path in paths:
            for use in _private_reach(path):
                if use.split("(")[0].rsplit(".", 1)[-1].strip() not in own:
                    offences.append(f"{path.relative_to(ROOT)}: {use}")
    assert not offences, "private names reached across rooms:\n" + "\n".join(offences)


def test_every_room_says_what_it_holds_and_may_import() -> None:
    for init in sorted((ROOT / "descent_env").glob("*/__init__.py")):
        if init.parent.name == "data":
            continue
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        assert "May import" in doc, f"{init.relative_to(ROOT)}: say in its docstring what the room may import"


def test_the_road_commands_load_neither_torch_nor_casadi(tmp_path) -> None:
    probe = (
        "import sys; from descent_env.cli import main; "
        "main(['road', 'info', 'l218-like', '--json']); main(['road', 'list']); "
        "print('HEAVY', sorted(m for m in ('torch', 'casadi', 'stable_baselines3') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         cwd=tmp_path)  # fmt: skip
    assert "HEAVY []" in out.stdout, out.stdout[-300:]


def test_every_option_of_every_command_says_what_it_is() -> None:
    """Each option of each ``descent`` command has help text (so its default shows)."""
    import argparse

    from descent_env.cli import build_parser

    def walk(parser: argparse.ArgumentParser, name: str):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub_name, sub in action.choices.items():
                    yield from walk(sub, f"{name} {sub_name}")
            elif not isinstance(action, argparse._HelpAction | argparse._VersionAction):
                yield name, action

    missing = [f"{name} {'/'.join(a.option_strings) or a.dest}" for name, a in walk(build_parser(), "descent")
               if not a.help]  # fmt: skip
    assert not missing, f"options without help: {missing}"
