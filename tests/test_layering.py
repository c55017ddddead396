"""The layers import one way only. Every .py file is parsed (nothing is imported or run)
and every import in it is checked, those inside functions included:

- drivers/ imports nothing from robot_app, sim or behaviors: it is the bottom layer;
- sim/ imports nothing from behaviors or robot_app.process (it stands beside the
  process, which runs it, and below what the robot does);
- robot_app/ imports nothing from sim or behaviors, except the command line
  (robot_app/cli*.py, robot_app/__main__.py), the process (robot_app/process/) and the
  reliability campaign (robot_app/reliability/, which runs the process on the
  simulator), which put the layers together;
- behaviors/ imports nothing from sim, robot_app.process or the command line.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

CLI = r"robot_app\.(cli\w*|__main__)"
#: (package, which of its files the rule spares, forbidden module patterns)
RULES = [
    ("drivers", None, [r"robot_app", r"sim", r"behaviors"]),
    ("sim", None, [r"behaviors", r"robot_app\.process"]),
    ("robot_app", rf"{CLI}|robot_app\.process|robot_app\.reliability", [r"sim", r"behaviors"]),
    ("behaviors", None, [r"sim", r"robot_app\.process", CLI]),
]


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """(line, module) for every import in ``source``, at any depth: ``import a.b`` gives
    a.b; ``from a import b`` gives a and a.b (b may be a module); relative imports are
    resolved against ``module``; ``importlib.import_module("a.b")`` with a literal
    name gives a.b."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod:
                out.append((node.lineno, mod))
            out += [(node.lineno, f"{mod}.{a.name}" if mod else a.name) for a in node.names
                    if a.name != "*"]
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and ((isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
                   or (isinstance(node.func, ast.Name)
                       and node.func.id in ("import_module", "__import__")))):
            out.append((node.lineno, node.args[0].value))
    return out


def matches(name: str, pattern: str) -> bool:
    """``name`` is the module ``pattern`` or inside it."""
    return re.fullmatch(rf"(?:{pattern})(?:\..*)?", name) is not None


def violations(root: Path = ROOT) -> list[str]:
    found = []
    for package, spared, forbidden in RULES:
        for path in sorted((root / package).rglob("*.py")):
            mod = module_name(path, root)
            if spared and matches(mod, spared):
                continue
            source = path.read_text(encoding="utf-8")
            seen: set[tuple[int, str]] = set()       # one report per import and rule
            for line, name in imported(source, mod, path.name == "__init__.py"):
                for pattern in forbidden:
                    if matches(name, pattern) and (line, pattern) not in seen:
                        seen.add((line, pattern))
                        found.append(f"{path.relative_to(root)}:{line} imports {name} "
                                     f"(not allowed from {package}/: {pattern})")
    return found


def test_the_layers_import_one_way():
    assert violations() == []


def test_every_layer_is_checked():
    for package, _, _ in RULES:
        assert list((ROOT / package).rglob("*.py")), f"{package}/ has no modules"


@pytest.mark.parametrize("source, module, expected", [
    ("import sim.world\n", "drivers.x", ["sim.world"]),
    ("def f():\n    from robot_app.log import get_logger\n", "drivers.kobuki.driver",
     ["robot_app.log", "robot_app.log.get_logger"]),
    ("from . import protocol\n", "drivers.kobuki.driver",
     ["drivers.kobuki", "drivers.kobuki.protocol"]),
    ("from ..sim import world\n", "drivers.fakes", ["sim", "sim.world"]),
    ("from .sub import x\n", "drivers.kobuki", ["drivers.kobuki.sub", "drivers.kobuki.sub.x"]),
    ("class A:\n    def m(self):\n        import importlib\n"
     "        importlib.import_module('behaviors.idle')\n", "sim.x",
     ["importlib", "behaviors.idle"]),
])
def test_imports_are_found_at_any_depth_and_resolved(source, module, expected):
    is_package = module == "drivers.kobuki"
    assert [name for _, name in imported(source, module, is_package)] == expected


def test_a_violation_is_reported_with_file_line_and_rule(tmp_path):
    for package in ("drivers", "sim", "robot_app/process", "behaviors"):
        (tmp_path / package).mkdir(parents=True)
    (tmp_path / "drivers" / "factory.py").write_text(
        "import math\n\n\ndef make():\n    from robot_app.config import BaseSection\n")
    (tmp_path / "sim" / "provider.py").write_text("from robot_app.process import reactor\n")
    (tmp_path / "robot_app" / "render.py").write_text("from sim.world import World\n")
    (tmp_path / "robot_app" / "cli_sim.py").write_text("from sim.world import World\n")
    (tmp_path / "robot_app" / "process" / "run.py").write_text("import behaviors\n")
    (tmp_path / "behaviors" / "idle.py").write_text("from robot_app import cli\n")
    assert violations(tmp_path) == [
        "drivers/factory.py:5 imports robot_app.config (not allowed from drivers/: robot_app)",
        "sim/provider.py:1 imports robot_app.process (not allowed from sim/: "
        r"robot_app\.process)",
        "robot_app/render.py:1 imports sim.world (not allowed from robot_app/: sim)",
        "behaviors/idle.py:1 imports robot_app.cli (not allowed from behaviors/: "
        rf"{CLI})",
    ]
