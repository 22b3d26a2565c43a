"""No import runs upward against the layers drawn in docs/architecture.md.

The layer list is read from the doc itself (between its ``<!-- layers -->`` markers), so the picture a reader
sees and the order this test enforces are one list. A module may import modules of its own layer and of the
layers below it. Imports are read with ``ast`` as ``tests/test_imports.py`` reads them: module level and inside
functions, relative ones resolved, ``if TYPE_CHECKING:`` left out.
"""

from __future__ import annotations

import re
from pathlib import Path

from tests.test_imports import ROOT, imports_with_lines, module_names

DOC = ROOT.parent / "docs" / "architecture.md"

# Upward imports that stay for now, each (importer, imported) with the reason. An entry that no longer occurs
# fails the test too, so that this list only shrinks.
EXCEPTIONS: dict[tuple[str, str], str] = {}


def read_layers(text: str) -> list[tuple[str, tuple[str, ...]]]:
    """(layer name, its modules/packages) bottom first, from the numbered list between the layer markers."""
    match = re.search(r"<!-- layers.*?-->(.*?)<!-- /layers -->", text, re.S)
    assert match, f"{DOC} has no <!-- layers --> ... <!-- /layers --> section"
    layers = []
    for line in match.group(1).splitlines():
        item = re.match(r"\s*\d+\.\s+\*\*(.+?)\*\*(.*)", line)
        if item:
            names = tuple(re.findall(r"`(xr1cli(?:\.\w+)*)`", item.group(2)))
            layers.append((item.group(1), names))
    return layers


LAYERS = read_layers(DOC.read_text())


def layer_of(module: str, layers: list[tuple[str, tuple[str, ...]]] = LAYERS) -> int | None:
    """The index of the layer that holds ``module``: the one naming its longest prefix."""
    best, depth = None, -1
    for i, (_, names) in enumerate(layers):
        for name in names:
            if (module == name or module.startswith(name + ".")) and name.count(".") > depth:
                best, depth = i, name.count(".")
    return best


def upward(edges: list[tuple[Path, int, str, str]], layers: list[tuple[str, tuple[str, ...]]]) -> list[str]:
    """One line per import of a higher layer: ``file:line: importer (layer) imports target (layer)``."""
    out = []
    for path, line, a, b in edges:
        la, lb = layer_of(a, layers), layer_of(b, layers)
        if la is not None and lb is not None and lb > la and (a, b) not in EXCEPTIONS:
            rel = path.relative_to(ROOT.parent)
            out.append(f"{rel}:{line}: {a} ({layers[la][0]}) imports {b} ({layers[lb][0]})")
    return out


def test_the_doc_draws_layers():
    assert len(LAYERS) >= 5
    assert LAYERS[0][1][0] == "xr1cli"  # the package root is the bottom: it imports nothing eagerly
    names = [n for _, ns in LAYERS for n in ns]
    assert len(names) == len(set(names)), "a module is drawn in two layers"


def test_every_module_has_a_layer():
    missing = sorted(m for m in module_names().values() if layer_of(m) is None)
    assert not missing, f"modules in no layer of {DOC.name} (add them to its layer list): {missing}"


def test_an_upward_import_is_named_with_its_file_and_line():
    layers = [("low", ("xr1cli.a",)), ("high", ("xr1cli.b",))]
    edges = [(ROOT / "a.py", 7, "xr1cli.a", "xr1cli.b"), (ROOT / "b.py", 3, "xr1cli.b", "xr1cli.a")]
    assert upward(edges, layers) == ["xr1cli/a.py:7: xr1cli.a (low) imports xr1cli.b (high)"]


def test_function_level_imports_count():
    edges = {(a, b) for _, _, a, b in imports_with_lines()}
    assert ("xr1cli.cli.main", "xr1cli.cli.registry") in edges  # inside _register()


def test_no_import_runs_upward():
    wrong = upward(imports_with_lines(), LAYERS)
    assert not wrong, "imports of a higher layer (docs/architecture.md, 'Layers'):\n" + "\n".join(wrong)


def test_every_exception_still_occurs():
    edges = {(a, b) for _, _, a, b in imports_with_lines()}
    gone = sorted(pair for pair in EXCEPTIONS if pair not in edges)
    assert not gone, f"exceptions that no longer occur (remove them from EXCEPTIONS): {gone}"


def test_moved_modules_keep_their_old_names():
    """The scripted experts, the IK and the poses moved below deploy and teleop; scripts using the old names get
    the moved modules themselves (one registry, one class of each), not copies."""
    import xr1cli.teleop.experts.base
    import xr1cli.teleop.experts.policy

    import xr1cli.experts
    import xr1cli.experts.base
    import xr1cli.experts.ik
    import xr1cli.experts.poses
    import xr1cli.teleop.experts
    import xr1cli.teleop.ik
    import xr1cli.teleop.poses
    from xr1cli.teleop.experts import ExpertPolicy, make_expert

    assert xr1cli.teleop.experts is xr1cli.experts
    assert xr1cli.teleop.experts.base is xr1cli.experts.base
    assert xr1cli.teleop.experts.policy.ExpertPolicy is ExpertPolicy is xr1cli.experts.ExpertPolicy
    assert xr1cli.teleop.ik is xr1cli.experts.ik and xr1cli.teleop.poses is xr1cli.experts.poses
    assert type(make_expert("stack")).__module__ == "xr1cli.experts.stack"
