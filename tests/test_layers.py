"""Layer contracts of the source tree, checked by walking every module's imports (ast).

Layers point one way: the control law and the shared domain at the bottom
(leaf modules such as ``swarmctl.frames`` < ``swarmctl.control`` <
``swarmctl.config`` < ``swarmctl.domain``, each importing only its own layer or
a lower one); link,
bus, simulator, bridge, agent above; the CLI on top. Nothing that flies a real
vehicle imports the simulator (``sitl_bridge``, ``swarmctl.sim``,
``swarmctl.scenario``); only the commands that start the bridge do. The monitor
does not import the live page nor the agent, the agent not the CLI (``BELOW``);
no two modules import each other. No module imports another package's
``_private`` name.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("swarmctl", "sitl_bridge")

# bottom layers, lowest first: a module of one imports only its own layer or lower ones
# (layer 0: leaf modules importing nothing of the project)
LAYERS = (("swarmctl.frames", "swarmctl.signing_key"), ("swarmctl.control",),
          ("swarmctl.config",), ("swarmctl.domain",))
BOTTOM = tuple(p for layer in LAYERS for p in layer)
# what flies a real vehicle (or talks to one): never the simulator
REAL = ("swarmctl.agent", "swarmctl.link", "swarmctl.bus", "swarmctl.cli") + BOTTOM
SIMULATOR = ("sitl_bridge", "swarmctl.sim", "swarmctl.scenario")
# the commands that start the bridge: `swarmctl run` (and `swarmctl sim`, in cli.main, which
# imports swarmctl.sim inside its command)
STARTS_BRIDGE = {"swarmctl.run.swarm": SIMULATOR, "swarmctl.cli.main": ("swarmctl.sim",)}
# packages (or modules) that stand below others they must not import, even inside a
# function: the standalone monitor below the live page, the agent and the bus below the
# CLI (the agent also below `swarmctl run`'s orchestration and the page), the scenario (config -> simulator objects) below the bridge it feeds
BELOW: dict[str, tuple[str, ...]] = {
    "swarmctl.monitor": ("swarmctl.web", "swarmctl.cli", "swarmctl.agent"),
    "swarmctl.agent": ("swarmctl.cli", "swarmctl.run", "swarmctl.web"),
    "swarmctl.bus": ("swarmctl.cli", "swarmctl.agent", "swarmctl.monitor", "swarmctl.web"),
    "swarmctl.link": ("swarmctl.cli", "swarmctl.agent", "swarmctl.bus", "swarmctl.web"),
    "swarmctl.scenario": ("sitl_bridge",),
    "swarmctl.web": ("swarmctl.cli", "swarmctl.agent"),
    # the run report reads recordings: it judges by the domain's rules, not the live monitor's
    "swarmctl.report": ("swarmctl.monitor", "swarmctl.web", "swarmctl.cli", "swarmctl.agent"),
}
# known violations someone is removing: (importer, imported name) -> why. Empty: none today.
ALLOWED: dict[tuple[str, str], str] = {}


@dataclass(frozen=True)
class Import:
    importer: str
    target: str        # the module imported (or the module a name is imported from)
    name: str | None   # the name imported from ``target`` (None: the module itself)
    line: int
    top_level: bool    # at module level (runs at import), not inside a function


def _under(mod: str, prefixes) -> bool:
    return any(mod == p or mod.startswith(p + ".") for p in prefixes)


def modules(root: Path) -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _package_of(mod: str, mods: dict[str, Path]) -> str:
    """The package a module belongs to (a package belongs to itself)."""
    if mod in mods and mods[mod].name == "__init__.py":
        return mod
    return mod.rpartition(".")[0]


def imports(mod: str, path: Path, mods: dict[str, Path]) -> list[Import]:
    tree = ast.parse(path.read_text(), str(path))
    pkg = _package_of(mod, mods)
    found: list[Import] = []
    bound: dict[str, str] = {}   # local name -> project module it is bound to
    top = {id(n) for n in tree.body}
    for stmt in ast.walk(tree):
        at_top = id(stmt) in top
        if isinstance(stmt, ast.Import):
            for a in stmt.names:
                found.append(Import(mod, a.name, None, stmt.lineno, at_top))
                if a.asname:
                    bound[a.asname] = a.name
        elif isinstance(stmt, ast.ImportFrom):
            if stmt.level:
                parts = pkg.split(".")
                base = parts[:len(parts) - (stmt.level - 1)]
                src = ".".join(base + ([stmt.module] if stmt.module else []))
            else:
                src = stmt.module or ""
            for a in stmt.names:
                sub = f"{src}.{a.name}"
                if sub in mods:
                    found.append(Import(mod, sub, None, stmt.lineno, at_top))
                    bound[a.asname or a.name] = sub
                else:
                    found.append(Import(mod, src, a.name, stmt.lineno, at_top))
    # a module's attributes read through it: `from sitl_bridge import dynamics; dynamics._x`
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in bound):
            found.append(Import(mod, bound[node.value.id], node.attr, node.lineno, False))
    return found


def _private(name: str | None) -> bool:
    return bool(name) and name.startswith("_") and not name.startswith("__")


def violations(root: Path) -> list[str]:
    mods = modules(root)
    out = []
    for mod, path in mods.items():
        own_pkg = _package_of(mod, mods)
        for imp in imports(mod, path, mods):
            target, shown = imp.target, imp.target + (f".{imp.name}" if imp.name else "")
            if (mod, shown) in ALLOWED or not _under(target, PACKAGES):
                continue
            where = f"{path.relative_to(root)}:{imp.line}: {mod} imports {shown}"
            layer = next((k for k, ps in enumerate(LAYERS) if _under(mod, ps)), None)
            if layer is not None:
                t_layer = next((k for k, ps in enumerate(LAYERS) if _under(target, ps)), None)
                # `import swarmctl.control.x` names the package swarmctl too: not a dependency
                if target != "swarmctl" and (t_layer is None or t_layer > layer):
                    out.append(f"{where} (a bottom layer imports {target}, above it)")
            if _under(mod, REAL) and _under(target, SIMULATOR) and not _under(
                    target, STARTS_BRIDGE.get(mod, ())):
                out.append(f"{where} (flies real vehicles, imports the simulator)")
            for low, highs in BELOW.items():
                if _under(mod, (low,)) and _under(target, highs):
                    out.append(f"{where} (stands below {target}, imports it)")
            if _private(imp.name) and _package_of(target, mods) != own_pkg:
                out.append(f"{where} (another package's private name)")
            if _private(target.rpartition(".")[2]) and _package_of(target, mods) != own_pkg:
                out.append(f"{where} (another package's private module)")
    return out


def top_level_closure(root: Path, start: str) -> set[str]:
    """Every project module importing ``start`` imports (module-level imports, transitively)."""
    mods = modules(root)
    parts = start.split(".")
    seen, todo = set(), [".".join(parts[:k]) for k in range(1, len(parts) + 1)]
    while todo:
        mod = todo.pop()
        if mod in seen or mod not in mods:
            continue
        seen.add(mod)
        for imp in imports(mod, mods[mod], mods):
            if imp.top_level:
                todo.append(imp.target)
                parts = imp.target.split(".")      # importing a.b.c runs a and a.b too
                todo += [".".join(parts[:k]) for k in range(1, len(parts))]
    return seen


def cycles(root: Path) -> list[list[str]]:
    """Groups of modules that import each other in a loop (any import, also inside a
    function: a loop hidden in a function is still two modules that need each other)."""
    mods = modules(root)
    graph = {m: sorted({i.target for i in imports(m, p, mods) if i.target in mods
                        and i.target != m and mods[i.target].name != "__init__.py"})
             for m, p in mods.items()}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):       # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))
    for m in graph:
        if m not in index:
            visit(m)
    return out


def test_no_two_modules_import_each_other():
    """No circle of imports between modules (a package's face, its __init__, aside)."""
    assert cycles(ROOT) == []


def test_source_tree_keeps_the_layer_contracts():
    """The bottom layers import only downwards, nothing that flies a real vehicle imports
    the simulator, no package imports another's private names (the list names each
    offending import with its file and line)."""
    assert violations(ROOT) == []


@pytest.mark.parametrize("entry", ["swarmctl.agent.agent", "swarmctl.agent.controller",
                                   "swarmctl.link.vehicle", "swarmctl.bus.neighbours"])
def test_what_flies_a_vehicle_loads_no_simulator(entry):
    """Importing the agent of a real vehicle (or its link/bus) loads no simulator module,
    not even through the modules it imports."""
    loaded = top_level_closure(ROOT, entry)
    assert entry in loaded
    assert sorted(m for m in loaded if _under(m, SIMULATOR)) == []


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for pkg in PACKAGES:
        (tmp_path / pkg).mkdir(exist_ok=True)
        (tmp_path / pkg / "__init__.py").touch()
    return tmp_path


@pytest.mark.parametrize("files, expected", [
    ({"swarmctl/control/a.py": "from ..agent import x\n", "swarmctl/agent/__init__.py": ""},
     "bottom layer imports swarmctl.agent"),
    ({"swarmctl/domain/m.py": "from swarmctl import sim\n", "swarmctl/sim.py": ""},
     "bottom layer imports swarmctl.sim"),
    ({"swarmctl/control/a.py": "def f():\n    from ..domain import m\n",
      "swarmctl/domain/m.py": ""}, "bottom layer imports swarmctl.domain.m"),
    ({"swarmctl/agent/c.py": "from ..sim import build_model\n", "swarmctl/sim.py": ""},
     "flies real vehicles, imports the simulator"),
    ({"swarmctl/bus/c.py": "def f():\n    import sitl_bridge.obstacles\n",
      "sitl_bridge/obstacles.py": ""}, "flies real vehicles, imports the simulator"),
    ({"sitl_bridge/d.py": "from swarmctl.control.attitude import _torque\n",
      "swarmctl/control/attitude.py": ""}, "another package's private name"),
    ({"swarmctl/sim.py": "from sitl_bridge import dynamics\nx = dynamics._rk4\n",
      "sitl_bridge/dynamics.py": ""}, "another package's private name"),
    ({"swarmctl/sim.py": "from .control.position import _kernel\n",
      "swarmctl/control/position.py": ""}, "another package's private name"),
    ({"swarmctl/monitor/s.py": "def f():\n    from ..web.server import serve\n",
      "swarmctl/web/server.py": ""}, "stands below swarmctl.web.server"),
    ({"swarmctl/scenario.py": "def f():\n    from sitl_bridge.spec import V\n",
      "sitl_bridge/spec.py": ""}, "stands below sitl_bridge.spec"),
])
def test_checker_reports_each_broken_contract(tmp_path, files, expected):
    """Each kind of import the contracts forbid is reported (so a clean tree means clean)."""
    found = violations(_tree(tmp_path, files))
    assert any(expected in f for f in found), found


def test_cycle_finder_names_a_loop_hidden_in_a_function(tmp_path):
    root = _tree(tmp_path, {"swarmctl/cli/a.py": "from . import b\n",
                            "swarmctl/cli/b.py": "def f():\n    from .a import g\n",
                            "swarmctl/cli/c.py": "from . import a\n",
                            "swarmctl/cli/__init__.py": ""})
    assert cycles(root) == [["swarmctl.cli.a", "swarmctl.cli.b"]]


def test_checker_accepts_allowed_imports(tmp_path):
    """Downward imports, a package's own private names and the bridge-starting command's
    imports of the bridge are not violations."""
    root = _tree(tmp_path, {
        "swarmctl/domain/m.py": "from ..control import graph\nfrom ..config import X\n",
        "swarmctl/control/graph.py": "from ._k import _f\nfrom ..frames import r\n",
        "swarmctl/control/_k.py": "", "swarmctl/frames.py": "", "swarmctl/config.py": "",
        "swarmctl/run/swarm.py": "def f():\n    from sitl_bridge.bridge import Bridge\n",
        "sitl_bridge/bridge.py": "from swarmctl.domain import m\n"})
    assert violations(root) == []
    assert "swarmctl.control.graph" in top_level_closure(root, "swarmctl.domain.m")
