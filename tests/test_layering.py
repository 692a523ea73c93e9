"""The layering of docs/architecture.md ("Layout"): a module imports only modules of its own layer or of the
layers below it.

Every ``import`` and ``from … import`` in ``src/uvms`` counts, including the lazy ones inside functions and those
under ``TYPE_CHECKING``: a lower layer that reaches up, even lazily, ties the layers into one.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "uvms"

# lowest first; a module belongs to the first entry that is a prefix of its dotted name (below "uvms.")
LAYERS = (
    ("conventions", "errors", "spatial", "records", "configfile", "atomic", "interrupts", "_numba_cache",
     "_refcounts", "_linkonly"),
    ("linalg",),
    ("model",),
    ("dynamics",),
    ("geometry",),
    ("actuators",),
    ("control",),
    ("vision",),
    ("analysis",),
    ("sim",),
    ("viz", "export"),
    ("scenarios",),
    ("envs",),
    ("batch",),
    ("warmup",),
    ("cli",),
)


def layer_of(module: str) -> int | None:
    """The layer index of a dotted module name inside uvms (None for ``uvms`` itself and outside modules)."""
    parts = module.split(".")
    if parts[0] != "uvms" or len(parts) < 2:
        return None
    for index, names in enumerate(LAYERS):
        if parts[1] in names:
            return index
    raise AssertionError(f"module {module} is in no layer of docs/architecture.md: add it to LAYERS")


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) of every import statement in a file, relative imports resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.append((node.lineno, base))
            # ``from uvms import dynamics`` imports the submodule uvms.dynamics
            if base == "uvms":
                found += [(node.lineno, f"uvms.{alias.name}") for alias in node.names]
    return found


def violations() -> list[str]:
    bad = []
    for path in sorted(SRC.rglob("*.py")):
        here = module_name(path)
        mine = layer_of(here)
        if mine is None:
            continue
        for line, target in imports_of(path):
            theirs = layer_of(target)
            if theirs is not None and theirs > mine:
                bad.append(f"{path.relative_to(SRC.parent)}:{line}: {here} (layer {mine}) imports {target} "
                           f"(layer {theirs})")
    return bad


def test_no_module_imports_a_higher_layer():
    assert violations() == []


def test_the_check_sees_lazy_and_relative_imports(tmp_path, monkeypatch):
    """The checker itself: a lazy import inside a function and a relative import are both found."""
    pkg = tmp_path / "uvms"
    (pkg / "model").mkdir(parents=True)
    (pkg / "model" / "__init__.py").write_text("")
    (pkg / "model" / "bad.py").write_text("def f():\n    from uvms.scenarios import docking\n"
                                          "from ..viz import figures\n")
    monkeypatch.setattr(sys.modules[__name__], "SRC", pkg)
    found = violations()
    assert len(found) == 2
    assert any("bad.py:2" in v and "uvms.scenarios" in v for v in found)
    assert any("bad.py:3" in v and "uvms.viz" in v for v in found)


@pytest.mark.parametrize("module, layer", [("uvms.model.vehicle", 2), ("uvms.cli", 15), ("uvms", None)])
def test_layer_of(module, layer):
    assert layer_of(module) == layer
