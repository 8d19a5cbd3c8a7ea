"""The package's layers import only downwards (docs/architecture.md, "Layers").

Every module's imports are read with ``ast``: the top-level ones and those inside functions (the
command line imports its layers lazily), relative ones resolved against the module's package, and
``from . import x`` taken as the submodule ``x`` when there is one. A module may import from its
own layer and the layers below it; an import from a layer above is a violation, reported with the
module, the line and the target. ``LAYERS`` is the one statement of the order: the page's diagram
is checked against it.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "spinewalk"
DOCS = ROOT / "docs" / "architecture.md"

#: The layers, bottom first: each names the top-level modules and folders of ``spinewalk`` in it.
#: ``_version`` (the version string) sits at the bottom beside ``_kernel``; ``_warm`` (the
#: forkserver's warm-up, a run) just above ``simulate``; the package's ``__init__`` on top: it
#: names every layer's public objects and loads them by string on first use (importlib, PEP 562),
#: which is not an import, and imports only ``_version`` itself.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("_kernel", "_version"),
    ("model",),
    ("summary", "metrics"),
    ("simulate",),
    ("_warm",),
    ("plots",),
    ("studies",),
    ("analysis",),
    ("control",),
    ("search",),
    ("explore",),
    ("cli",),
    ("__init__",),
)
LEVEL = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def module_name(path: Path, package: Path = PACKAGE) -> tuple[str, bool]:
    """(dotted name, whether it is a package's ``__init__``) of a file under ``package``."""
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    is_init = parts[-1] == "__init__"
    return ".".join(parts[:-1] if is_init else parts), is_init


def modules(package: Path = PACKAGE) -> dict[str, tuple[Path, bool]]:
    """Every module of the package: dotted name -> (file, is a package's ``__init__``)."""
    out = {}
    for path in sorted(package.rglob("*.py")):
        name, is_init = module_name(path, package)
        out[name] = (path, is_init)
    return out


def imports(source: str, name: str, is_init: bool, known: set[str]) -> list[tuple[int, str]]:
    """(line, imported module) of every import of a spinewalk module in ``source``, anywhere in
    it (inside functions too); ``from X import y`` gives ``X.y`` when that is a module."""
    package = name if is_init else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                found.append((node.lineno, sub if sub in known else target))
    root = PACKAGE.name
    return sorted({(line, t) for line, t in found if t == root or t.startswith(root + ".")})


def layer_of(module: str) -> str:
    """The entry of LAYERS a module belongs to: its first name below the package (``__init__``
    for the package itself)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def violations(name: str, source: str, is_init: bool, known: set[str]) -> list[str]:
    """"module:line imports target (layer a above layer b)" for each import up the layers."""
    own = LEVEL[layer_of(name)]
    out = []
    for line, target in imports(source, name, is_init, known):
        if LEVEL[layer_of(target)] > own:
            out.append(f"{name}:{line} imports {target} (layer '{layer_of(target)}' is above "
                       f"'{layer_of(name)}')")
    return out


def test_every_module_has_a_layer_and_every_layer_a_module():
    """LAYERS places each top-level module and folder of the package, and names none that is
    gone (a stale entry would let the order say nothing)."""
    mods = modules()
    placed = {layer_of(m) for m in mods}
    assert placed - set(LEVEL) == set(), f"modules with no layer in LAYERS: {placed - set(LEVEL)}"
    assert set(LEVEL) - placed == set(), f"LAYERS names modules that do not exist: {set(LEVEL) - placed}"


def test_imports_only_point_down():
    """No module of spinewalk imports from a layer above its own (relative and lazy imports
    included)."""
    mods = modules()
    known = set(mods)
    found = []
    for name, (path, is_init) in mods.items():
        found += violations(name, path.read_text(), is_init, known)
    assert not found, "imports up the layers:\n" + "\n".join(found)


def test_the_check_sees_lazy_relative_and_submodule_imports():
    """The checker on a module written for it: a top-level relative import up (plots -> studies),
    one inside a function (plots -> cli), ``from .. import x`` naming a submodule x (plots ->
    analysis) and one naming the package's own object (plots -> the package's ``__init__``) are
    all reported with their lines; imports of its own layer and below are not."""
    known = {"spinewalk", "spinewalk.model", "spinewalk.model.params", "spinewalk.plots",
             "spinewalk.plots.style", "spinewalk.studies.sweep", "spinewalk.cli",
             "spinewalk.analysis"}
    source = "\n".join([
        "from ..model.params import Config",  # 1: below
        "from . import style",  # 2: own layer
        "from ..studies.sweep import labels",  # 3: up
        "def f():",
        "    from ..cli import app",  # 5: up, lazy
        "    from .. import analysis",  # 6: up, a submodule
        "from .. import __version__",  # 7: up, the package itself
        "import numpy",  # 8: not spinewalk
    ])
    found = violations("spinewalk.plots.fake", source, False, known)
    assert [f.split(" ")[0] for f in found] == ["spinewalk.plots.fake:3", "spinewalk.plots.fake:5",
                                                "spinewalk.plots.fake:6", "spinewalk.plots.fake:7"]
    assert "imports spinewalk.analysis " in found[2] and "imports spinewalk " in found[3]
    # The same names from a package's __init__ resolve one level less far up.
    assert imports("from . import style", "spinewalk.plots", True, known) == [
        (1, "spinewalk.plots.style")]


def documented_layers(text: str) -> list[tuple[str, ...]]:
    """The layers of the page's diagram, bottom first: its nodes ``L<i>["name/, name.py<br/>..."]``
    (``L0`` the bottom), each name without its ``/`` or ``.py``."""
    nodes = dict(re.findall(r'^\s*L(\d+)\["([^"<]+)<br/>', text, flags=re.M))
    assert nodes, "no layer diagram (nodes L0[...], L1[...], ...) in docs/architecture.md"
    assert sorted(map(int, nodes)) == list(range(len(nodes))), "the diagram's layers skip a number"

    def bare(name: str) -> str:
        name = name.strip().removeprefix("spinewalk/").removesuffix("/").removesuffix(".py")
        return name

    return [tuple(bare(n) for n in nodes[str(i)].split(",")) for i in range(len(nodes))]


def test_architecture_page_shows_the_same_order():
    """docs/architecture.md's diagram of the layers lists LAYERS, in order, nothing more or less
    (so the page cannot drift from the check)."""
    assert documented_layers(DOCS.read_text()) == list(LAYERS)
