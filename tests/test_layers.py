"""The package's imports follow the layers of docs/DESIGN.md: none points to a higher layer, none
of the forbidden pairs occurs, and there is no import cycle. Function-level imports count."""

import ast
import fnmatch
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "pinch_drake"
DESIGN = ROOT / "docs" / "DESIGN.md"


def _patterns(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def layer_table() -> dict[str, int]:
    """pattern -> layer number, from the table after the ``layers`` marker in DESIGN.md."""
    text = DESIGN.read_text()
    table = text[text.index("<!-- layers:"):].split("\n\n")[0]
    layers = {}
    for row in table.splitlines():
        match = re.match(r"\|\s*(\d+)\s+[^|]*\|(.*)\|\s*$", row)
        if match:
            for pattern in _patterns(match.group(2)):
                layers[pattern] = int(match.group(1))
    return layers


def forbidden_pairs() -> list[tuple[str, str]]:
    text = DESIGN.read_text()
    block = text[text.index("<!-- forbidden:"):].split("\n\n")[0]
    return [tuple(_patterns(line)) for line in block.splitlines() if line.startswith("- ")]


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        name = ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        out[name.removesuffix(".__init__").removesuffix("__init__")] = path
    return out


def imports(path: Path, name: str, known) -> set[str]:
    """The package modules ``name`` imports anywhere in its file (relative to pinch_drake)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            # ``from package import module`` imports the module; ``from module import name`` the
            # module.
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                targets.append(submodule if submodule.removeprefix("pinch_drake.") in known
                               else node.module)
        for target in targets:
            if target.startswith("pinch_drake."):
                module = target.removeprefix("pinch_drake.")
                if module in known and module != name:
                    found.add(module)
    return found


def layer_of(module: str, table: dict[str, int]) -> int:
    """The layer of the longest matching pattern (a package's own module, e.g. ``control``, is
    matched as ``control.__init__``)."""
    matches = [(len(p), layer) for p, layer in table.items()
               if fnmatch.fnmatch(module, p) or fnmatch.fnmatch(f"{module}.__init__", p)]
    assert matches, f"pinch_drake.{module} is in no layer of docs/DESIGN.md"
    return max(matches)[1]


@pytest.fixture(scope="module")
def graph():
    known = modules()
    return {name: imports(path, name, known) for name, path in known.items() if name}


def test_every_module_is_in_a_layer_and_imports_only_downwards(graph):
    table = layer_table()
    assert len(table) > 20
    upward = [f"{m} (layer {layer_of(m, table)}) imports {t} (layer {layer_of(t, table)})"
              for m, targets in graph.items() for t in sorted(targets)
              if layer_of(t, table) > layer_of(m, table)]
    assert upward == []


def test_simulation_does_not_import_the_wire_protocol(graph):
    pairs = forbidden_pairs()
    assert ("control.*", "hardware.*") in pairs
    bad = [f"{m} imports {t}" for m, targets in graph.items() for t in sorted(targets)
           for a, b in pairs if fnmatch.fnmatch(m, a) and fnmatch.fnmatch(t, b)]
    assert bad == []


def test_there_is_no_import_cycle(graph):
    """Depth-first search for a back edge in the module graph."""
    state, cycles = {}, []

    def visit(module, path):
        state[module] = "open"
        for target in sorted(graph.get(module, ())):
            if state.get(target) == "open":
                cycles.append(" -> ".join(path[path.index(target):] + [target]))
            elif target not in state:
                visit(target, path + [target])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert cycles == []


def test_the_checker_sees_an_upward_import(tmp_path):
    """The walk would catch a control module importing the hardware layer."""
    source = tmp_path / "fake.py"
    source.write_text("def f():\n    from pinch_drake.hardware.protocol import Reason\n")
    found = imports(source, "control.fake", {"hardware.protocol"})
    assert found == {"hardware.protocol"}
    table = layer_table()
    assert layer_of("hardware.protocol", table) == layer_of("control.fake", table) == 4
    assert any(fnmatch.fnmatch("control.fake", a) and fnmatch.fnmatch("hardware.protocol", b)
               for a, b in forbidden_pairs())
