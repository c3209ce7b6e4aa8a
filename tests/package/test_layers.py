"""The package's layers only point down: every import of one ``harv_torchrl`` module by
another, at module level or inside a function, goes to its own layer or one below it (the
order of the package docstring)."""

from __future__ import annotations

import ast
from pathlib import Path

import harv_torchrl

PACKAGE = Path(harv_torchrl.__file__).resolve().parent

#: Bottom up; a module may import from its own layer and the layers before it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("", "checks", "outputs"),  # "" is the package's own __init__ (CONF_DIR)
    ("dynamics", "xp"),
    ("transforms", "envs"),
    ("analysis",),
    ("policies",),
    ("controllers",),
    ("scenario", "plotting"),
    ("evaluation",),
    ("training",),
    ("cli", "bench"),
)
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _dotted(path: Path) -> tuple[str, ...]:
    """``harv_torchrl/training/teacher.py`` -> ``("harv_torchrl", "training", "teacher")``; a
    package's ``__init__.py`` is the package."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return parts[:-1] if parts[-1] == "__init__" else parts


def _layer_name(dotted: tuple[str, ...]) -> str:
    """The top-level module or subpackage under ``harv_torchrl`` (``""``: the package)."""
    return dotted[1] if len(dotted) > 1 else ""


def _imports(path: Path) -> list[tuple[int, tuple[str, ...]]]:
    """``(line, module)`` of every ``harv_torchrl`` import in ``path``, relative ones made
    absolute (``from .. import x`` counts as ``harv_torchrl.x``)."""
    here = _dotted(path)
    package = here if path.name == "__init__.py" else here[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else ()
            module = base + (tuple(node.module.split(".")) if node.module else ())
            if node.module:
                found.append((node.lineno, module))
            else:
                found += [(node.lineno, module + (a.name,)) for a in node.names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, tuple(a.name.split("."))) for a in node.names]
    return [(line, m) for line, m in found if m[0] == "harv_torchrl"]


def test_every_module_belongs_to_a_layer():
    names = {_layer_name(_dotted(p)) for p in _modules()}
    assert names <= set(LAYER), sorted(names - set(LAYER))


def test_no_import_points_up():
    upward = []
    for path in _modules():
        src = LAYER[_layer_name(_dotted(path))]
        for line, module in _imports(path):
            dst = _layer_name(module)
            if dst in LAYER and LAYER[dst] > src:
                where = path.relative_to(PACKAGE.parent)
                upward.append(f"{where}:{line} imports {'.'.join(module)}")
    assert not upward, "\n".join(upward)


def test_the_scan_sees_relative_and_lazy_imports():
    """The scanner is not vacuous: it finds the RL controller's relative import of the policy
    loader and the teacher's import of the throttle procedure inside a function."""
    rl = [m for _, m in _imports(PACKAGE / "controllers" / "rl.py")]
    assert ("harv_torchrl", "policies", "policy_io") in rl
    teacher = [m for _, m in _imports(PACKAGE / "training" / "teacher.py")]
    assert ("harv_torchrl", "controllers", "throttle") in teacher
    bench = [m for _, m in _imports(PACKAGE / "bench" / "ppo.py")]
    assert ("harv_torchrl", "CONF_DIR") in bench  # from .. import CONF_DIR
