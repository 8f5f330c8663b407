"""Layers point one way, and no module imports another in a circle.

Every import of every module is read from its syntax tree, function-local
and conditional ones included (an import inside a function is still an
edge). A module belongs to the unit whose name is the longest prefix of
its own; each unit may import itself and the units listed for it in
:data:`MAY_IMPORT`, nothing else of the project:

- ``ridecomfort_core``: the physics core (shipped inside the FMUs); the
  standard library and numpy only;
- ``orchestrator.engine``: the general FMI 2.0 co-simulation engine (master,
  FMU hosting, the C loop, limits); the standard library, numpy, FMPy and
  tqdm, nothing of ride comfort;
- ``ridecomfort_analysis``: analysis (parameters, targets, identification,
  ISO 2631-1, figures); the core;
- ``orchestrator.fmubuild``: building and checking FMUs; the engine, the
  analysis and the core;
- ``orchestrator.apps``: the ride-comfort applications; all of the above;
- ``orchestrator.cli`` (the commands) and ``ridecomfort`` (the Python API):
  side by side on top, neither importing the other;
- ``orchestrator`` itself (``python -m orchestrator``): the CLI only;
- ``build_fmus.py``: the checkout's thin builder script: the builder and the
  standalone export command only.

The FMU scripts and their glue (``fmus/``, the package ``ridecomfort_fmus``)
sit beside the stack: inside an FMU they have only the core, the glue
``ridecomfort_fmi``, pythonfmu and numpy, so that is all they may import;
nothing imports them (the builder reads them as files).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: top-level package -> its source folder
PACKAGES = {
    "ridecomfort_core": "ridecomfort_core",
    "ridecomfort_analysis": "ridecomfort_analysis",
    "ridecomfort": "ridecomfort",
    "orchestrator": "orchestrator",
    "ridecomfort_fmus": "fmus",
}
_BELOW_APPS = {"orchestrator.engine", "orchestrator.fmubuild", "ridecomfort_analysis", "ridecomfort_core"}
#: unit -> the other units it may import
MAY_IMPORT = {
    "ridecomfort_core": set(),
    "orchestrator.engine": set(),
    "ridecomfort_analysis": {"ridecomfort_core"},
    "orchestrator.fmubuild": {"orchestrator.engine", "ridecomfort_analysis", "ridecomfort_core"},
    "orchestrator.apps": _BELOW_APPS,
    "orchestrator.cli": _BELOW_APPS | {"orchestrator.apps"},
    "ridecomfort": _BELOW_APPS | {"orchestrator.apps"},
    "orchestrator": {"orchestrator.cli"},
    "ridecomfort_fmus": {"ridecomfort_core"},
    "build_fmus": {"orchestrator.fmubuild", "orchestrator.cli"},
}
#: why a unit may not import another, for the message
WHY = {
    "orchestrator.engine": "the engine is a general FMI master and imports nothing of ride comfort",
    "ridecomfort_fmus": "FMU code has only the core and the glue",
    "build_fmus": "build_fmus.py may use only the builder and the export command",
}
#: the installed names of the folders mapped into packages (pyproject.toml package-dir)
MAPPED = {"scenarios": "orchestrator.scenarios", "studies": "orchestrator.studies"}
#: third-party imports each unit may make (the standard library is always allowed; None: any installed dependency)
THIRD_PARTY = {
    "ridecomfort_core": {"numpy"},
    "orchestrator.engine": {"numpy", "fmpy", "tqdm"},
    "ridecomfort_analysis": {"numpy", "scipy", "matplotlib", "tqdm"},
    "ridecomfort_fmus": {"numpy", "pythonfmu", "ridecomfort_fmi"},
}
STDLIB = set(sys.stdlib_module_names) | {"__future__"}


def module_files(root: Path) -> dict:
    """``{module name: file}`` for every project module under ``root``."""
    out = {}
    for pkg, folder in PACKAGES.items():
        for f in sorted((root / folder).rglob("*.py")):
            if "__pycache__" in f.parts:
                continue
            rel = f.relative_to(root / folder).with_suffix("")
            parts = [pkg, *rel.parts]
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = f
    if (root / "build_fmus.py").is_file():
        out["build_fmus"] = root / "build_fmus.py"
    return out


def imports_of(name: str, path: Path) -> list:
    """``[(line, imported module)]`` of every import statement in the file,
    relative imports resolved against the module ``name``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module
            out.append((node.lineno, mod))
            # 'from pkg import submodule' is an edge to the submodule too
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names]
    return out


def unit_of(module: str) -> str | None:
    """The unit ``module`` belongs to (the longest unit name that is a prefix
    of it), or ``None`` for a module outside the project."""
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        name = ".".join(parts[:k])
        if name in MAY_IMPORT:
            return name
    return None


def check_tree(root: Path) -> list:
    """Every forbidden edge between units, forbidden third-party import and
    import cycle in the tree under ``root``, as messages (empty: the layers
    hold)."""
    files = module_files(root)
    problems = []
    graph = {m: set() for m in files}
    for mod, path in files.items():
        src = unit_of(mod)
        where = f"{path.relative_to(root)}"
        for line, imp in imports_of(mod, path):
            if imp in files and imp != mod:
                graph[mod].add(imp)
            top = imp.split(".")[0]
            if top in STDLIB:
                continue
            dst = unit_of(imp) if top in PACKAGES or top == "build_fmus" else None
            if dst is None:
                allowed = THIRD_PARTY.get(src)
                if allowed is not None and top not in allowed:
                    problems.append(f"{where}:{line}: {src} imports {imp}; allowed there: {', '.join(sorted(allowed))}")
                continue
            if dst == src or dst in MAY_IMPORT[src]:
                continue
            if dst == "build_fmus":
                why = "use orchestrator.fmubuild.builder, not the checkout script build_fmus"
            elif dst == "ridecomfort_fmus":
                why = "FMU scripts are built, not imported"
            else:
                why = (
                    WHY.get(src) or f"{src} may import {', '.join(sorted(MAY_IMPORT[src])) or 'nothing of the project'}"
                )
            problems.append(f"{where}:{line}: {src} imports {imp} ({dst}): {why}")
    problems += [f"import cycle: {' -> '.join(c)}" for c in cycles(graph)]
    return problems


def cycles(graph: dict) -> list:
    """One cycle per strongly connected component of more than one module
    (Tarjan), each as a closed path."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(_closed_path(graph, set(comp)))

    sys.setrecursionlimit(max(10_000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _closed_path(graph, comp):
    start = min(comp)
    path, seen, v = [start], {start}, start
    while True:
        nxt = sorted(w for w in graph[v] if w in comp)
        back = [w for w in nxt if w == start]
        if back and len(path) > 1:
            return [*path, start]
        fresh = [w for w in nxt if w not in seen]
        v = fresh[0] if fresh else nxt[0]
        if v in seen:
            return [*path[path.index(v) :], v]
        path.append(v)
        seen.add(v)


def test_layers_point_one_way_and_nothing_imports_in_a_circle():
    problems = check_tree(ROOT)
    assert not problems, "\n".join(problems)


def test_every_package_is_read():
    files = module_files(ROOT)
    for pkg in PACKAGES:
        assert any(m == pkg or m.startswith(pkg + ".") for m in files), pkg
    assert len(files) > 60  # the whole tree, not an empty glob


def _tree(tmp_path, files: dict) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for folder in PACKAGES.values():
        (tmp_path / folder).mkdir(exist_ok=True)
        (tmp_path / folder / "__init__.py").touch()
    return tmp_path


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        # the engine reaching into the ride-comfort applications, inside a function
        (
            {"orchestrator/engine/master.py": "def f():\n    from orchestrator.apps.scenario import Scenario\n"},
            "orchestrator.engine imports orchestrator.apps.scenario (orchestrator.apps): the engine is a general",
        ),
        # ... or into the physics core, or the analysis
        ({"orchestrator/engine/fmuhost.py": "import ridecomfort_core.naming\n"}, "the engine is a general FMI master"),
        (
            {"orchestrator/engine/x.py": "from ridecomfort_analysis import iso2631\n"},
            "orchestrator.engine imports ridecomfort_analysis",
        ),
        # the builders reaching up into the applications
        (
            {"orchestrator/fmubuild/standalone.py": "from orchestrator.apps import scenario\n"},
            "orchestrator.fmubuild imports orchestrator.apps.scenario",
        ),
        # the analysis layer reaching into the orchestrator, the core into the analysis
        (
            {"ridecomfort_analysis/report.py": "def f():\n    from orchestrator.apps.run import simulate\n"},
            "ridecomfort_analysis imports orchestrator.apps.run",
        ),
        (
            {"ridecomfort_core/x.py": "import ridecomfort_analysis.params as p\n"},
            "ridecomfort_core imports ridecomfort_analysis.params",
        ),
        # the two top units side by side: the CLI and the Python API import neither the other
        ({"orchestrator/cli/commands/x.py": "import ridecomfort\n"}, "orchestrator.cli imports ridecomfort "),
        ({"ridecomfort/api.py": "from orchestrator.cli.main import main\n"}, "ridecomfort imports orchestrator.cli"),
        ({"ridecomfort_core/x.py": "import scipy.signal\n"}, "ridecomfort_core imports scipy.signal"),
        ({"orchestrator/engine/x.py": "import scipy.signal\n"}, "orchestrator.engine imports scipy.signal"),
        (
            {"fmus/road/road_fmu.py": "from ridecomfort_analysis.roads import x\n"},
            "FMU code has only the core and the glue",
        ),
        ({"orchestrator/apps/reference.py": "import ridecomfort_fmus.road.road_fmu\n"}, "FMU scripts are built"),
        ({"orchestrator/apps/run.py": "def f():\n    import build_fmus\n"}, "not the checkout script build_fmus"),
        (
            {
                "orchestrator/apps/a.py": "from . import b\n",
                "orchestrator/apps/b.py": "def f():\n    from .a import x\n",
            },
            "import cycle: orchestrator.apps.a -> orchestrator.apps.b -> orchestrator.apps.a",
        ),
    ],
)
def test_the_check_catches_what_it_forbids(tmp_path, files, expected):
    problems = check_tree(_tree(tmp_path, files))
    assert any(expected in p for p in problems), problems


def test_a_clean_small_tree_passes(tmp_path):
    files = {
        "ridecomfort_core/a.py": "import numpy as np\nfrom .b import y\n",
        "ridecomfort_core/b.py": "y = 1\n",
        "ridecomfort_analysis/c.py": "from ridecomfort_core.a import y\n",
        "orchestrator/engine/m.py": "import fmpy\nimport numpy\nfrom .h import z\n",
        "orchestrator/engine/h.py": "z = 2\n",
        "orchestrator/fmubuild/b.py": "from orchestrator.engine.m import z\nfrom ridecomfort_analysis.c import y\n",
        "orchestrator/apps/d.py": "def f():\n    from ridecomfort_analysis.c import y\n    from orchestrator.fmubuild import b\n",
        "orchestrator/cli/e.py": "from orchestrator.apps.d import f\n",
        "ridecomfort/api.py": "from orchestrator.apps.d import f\nimport pandas\n",
        "fmus/road/road_fmu.py": "from pythonfmu import Fmi2Slave\nfrom ridecomfort_fmi import x\nfrom ridecomfort_core import a\n",
    }
    assert check_tree(_tree(tmp_path, files)) == []


def test_one_mapping_of_output_names():
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.naming import evaluation_key, signal_name, variable_name
    from ridecomfort_core.occupant import OccupantModel

    names = OccupantModel(load_parameters()).state_space().output_names
    for n in names:
        if n.startswith(("pos(", "acc(", "force(")):
            assert signal_name(variable_name(n)) == n
    assert variable_name("acc(left_upper_arm.x)") == "left_upper_arm_ax"
    assert variable_name("seat.az") == "seat_az" and variable_name("force(total.z)") == "force_total_z"
    assert evaluation_key("head_az") == "head.z" and evaluation_key("seat_ax") == "seat.x"
    with pytest.raises(ValueError, match="not a core output name"):
        variable_name("head acceleration")


def test_every_package_folder_is_in_the_wheel():
    """Each folder of the tree that is a package (has an ``__init__.py``) is
    listed in pyproject.toml's packages, with its folder where the installed
    name differs: a package left out is missing from the wheel, and only the
    wheel test (slow) would notice (a new FMU folder did once)."""
    import tomllib

    setup = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed, dirs = set(setup["packages"]), setup["package-dir"]
    roots = {folder: pkg for pkg, folder in PACKAGES.items()} | {f: n for f, n in MAPPED.items()}
    want = {}
    for folder, pkg in roots.items():
        for init in sorted((ROOT / folder).rglob("__init__.py")):
            rel = init.parent.relative_to(ROOT / folder)
            want[".".join([pkg, *rel.parts])] = init.parent.relative_to(ROOT).as_posix()
    missing = sorted(set(want) - listed)
    assert not missing, f"packages not in pyproject.toml [tool.setuptools] packages: {missing}"
    for name, folder in want.items():
        if name != folder.replace("/", "."):
            assert dirs.get(name, dirs.get(name.rsplit(".", 1)[0], "") + "/" + name.rsplit(".", 1)[-1]) == folder, (
                f"{name}: pyproject.toml package-dir does not map it to {folder}"
            )
