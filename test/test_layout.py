"""The package's layout keeps its promise: the model core and the control logic run without ROS,
and each subpackage imports only what lies below it."""
import ast
import importlib.machinery
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pgbox_sim"
#: The floors of the house, lowest first: a module imports from its own subpackage and from
#: the floors below; two rooms on one floor do not import each other (the test bench and the
#: sweeps stand side by side, each on the model and the control logic).
FLOORS = (("model",), ("control", "analysis"), ("node",), ("recording", "controller_node"),
          ("testbench", "sweeps"), ("falsification",), ("cli", "api"))
SUBPACKAGES = tuple(sub for floor in FLOORS for sub in floor)
FLOOR = {sub: level for level, floor in enumerate(FLOORS) for sub in floor}
#: What each subpackage may import of pgbox_sim (itself included).
ALLOWED = {sub: {sub} | {other for other in SUBPACKAGES if FLOOR[other] < FLOOR[sub]}
           for sub in SUBPACKAGES}
#: Files at the package's top: its __init__ and the old import paths' finder.
TOP_LEVEL = ["__init__.py", "_moved.py"]
ROS_MODULES = ("rclpy", "rosbags", "pgbox_msgs", "rcl_interfaces", "std_msgs", "std_srvs",
               "diagnostic_msgs", "rosgraph_msgs", "builtin_interfaces", "launch", "launch_ros")

BLOCKED_IMPORT = """
import importlib, pkgutil, sys
for name in {ros!r}:
    sys.modules[name] = None   # any import of it raises ImportError
import pgbox_sim.model, pgbox_sim.control
done = []
for pkg in (pgbox_sim.model, pgbox_sim.control):
    for info in pkgutil.iter_modules(pkg.__path__):
        importlib.import_module(f"{{pkg.__name__}}.{{info.name}}")
        done.append(info.name)
print(len(done))
"""


def test_model_and_control_import_with_ros_unimportable():
    """Every module of model/ and control/ imports in a fresh interpreter where rclpy and the
    other ROS packages cannot be imported."""
    proc = subprocess.run([sys.executable, "-c", BLOCKED_IMPORT.format(ros=ROS_MODULES)],
                          capture_output=True, text=True, cwd=PACKAGE.parent)
    assert proc.returncode == 0, proc.stderr[-3000:]
    folders = (PACKAGE / "model", PACKAGE / "control")
    n_modules = sum(len(list(f.glob("*.py"))) for f in folders) - 2   # not the __init__.py
    # and the compiled ones (the step kernel, where it is built)
    n_modules += sum(1 for f in folders for p in f.iterdir()
                     if p.name.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES)))
    assert int(proc.stdout.strip()) == n_modules


def test_the_blocked_import_check_does_catch_a_ros_import(tmp_path):
    """The check above is not vacuous: a copy of the package with one model module that
    imports rclpy (inside a function's reach: at import time) fails it."""
    shutil.copytree(PACKAGE, tmp_path / "pgbox_sim",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "pgbox_sim" / "model" / "leak.py").write_text('"""A leak."""\nimport rclpy\n')
    proc = subprocess.run([sys.executable, "-c", BLOCKED_IMPORT.format(ros=ROS_MODULES)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode != 0 and "rclpy" in proc.stderr, proc.stderr[-2000:]


def _module_imports(path):
    """The pgbox_sim modules (dotted, ``model.gearbox``) that module `path` imports, anywhere
    in it (inside functions too): ``from . import x`` and ``from .x import y`` alike."""
    sub = path.parent.name
    here = f"{sub}.{path.stem}"
    found = set()

    def add(dotted):
        parts = dotted.split(".")
        if parts[0] in SUBPACKAGES and len(parts) > 1:
            found.add(".".join(parts[:2]))

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:
                base = (node.module or "").split(".")
                if base[0] != "pgbox_sim":
                    continue
                base = base[1:]
            elif node.level == 1:
                base = [sub] + (node.module.split(".") if node.module else [])
            else:
                base = node.module.split(".") if node.module else []
            if len(base) >= 2:
                add(".".join(base))
            else:   # from . import a, b / from ..model import a
                for alias in node.names:
                    add(".".join(base + [alias.name]))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("pgbox_sim."):
                    add(alias.name[len("pgbox_sim."):])
    found.discard(here)
    return found


def import_graph(package=PACKAGE):
    """Module -> the package's modules it imports, over every subpackage of `package`."""
    return {f"{sub}.{p.stem}": _module_imports(p)
            for sub in SUBPACKAGES for p in sorted((package / sub).glob("*.py"))
            if p.stem != "__init__"}


def import_circles(graph):
    """The circles of `graph`: each a sorted list of modules that import each other, directly
    or through others (strongly connected components of more than one module)."""
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(v):   # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                circles.append(sorted(part))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return circles


def test_no_two_modules_import_each_other():
    """No circle in the import graph, however long, and whether the imports are at the top
    or inside functions: each module imports only what lies below it."""
    graph = import_graph()
    assert len(graph) > 50 and graph["node.gearbox_node"] >= {"node.realtime_loop",
                                                              "model.powertrain_sim"}
    assert import_circles(graph) == []


def test_the_circle_check_finds_a_circle_of_two_and_of_three():
    graph = {"model.a": {"model.b"}, "model.b": {"model.a"}, "model.c": {"model.a"},
             "node.x": {"node.y"}, "node.y": {"node.z"}, "node.z": {"node.x", "model.c"}}
    assert import_circles(graph) == [["model.a", "model.b"], ["node.x", "node.y", "node.z"]]


def test_the_circle_check_reads_function_level_and_relative_imports(tmp_path):
    for sub in SUBPACKAGES:
        (tmp_path / sub).mkdir()
    (tmp_path / "model" / "first.py").write_text("def f():\n    from .second import g\n")
    (tmp_path / "model" / "second.py").write_text("from . import first\n")
    (tmp_path / "node" / "tick.py").write_text("from ..model import first\n"
                                              "import pgbox_sim.model.second\n")
    graph = import_graph(tmp_path)
    assert graph["node.tick"] == {"model.first", "model.second"}
    assert import_circles(graph) == [["model.first", "model.second"]]


def _imports(path):
    """(pgbox_sim subpackages, top-level external modules) imported by module `path`,
    anywhere in it (also inside functions)."""
    sub = path.parent.name
    tree = ast.parse(path.read_text())
    internal, external = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:
                parts = (node.module or "").split(".")
                if parts[0] == "pgbox_sim":
                    internal.add(parts[1] if len(parts) > 1 else "")
                else:
                    external.add(parts[0])
            elif node.level == 1:
                internal.add(sub)
            else:   # from ..x import y
                internal.add((node.module or "").split(".")[0])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "pgbox_sim":
                    internal.add(parts[1] if len(parts) > 1 else "")
                else:
                    external.add(parts[0])
    return internal, external


def upward_imports(package=PACKAGE):
    """(module, subpackage) for every import of `package`'s subpackages that reaches above the
    module's floor or sideways into another room of its floor; and ROS imported by model/ or
    control/."""
    found = []
    for sub in SUBPACKAGES:
        for path in sorted((package / sub).glob("*.py")):
            internal, external = _imports(path)
            found += [(f"{sub}.{path.stem}", other) for other in sorted(internal - ALLOWED[sub])]
            if sub in ("model", "control"):
                found += [(f"{sub}.{path.stem}", ros) for ros in sorted(external & set(ROS_MODULES))]
    return found


def test_each_subpackage_imports_only_what_lies_below_it():
    assert upward_imports() == []


def test_the_floor_check_finds_an_upward_and_a_sideways_import(tmp_path):
    """The check above is not vacuous: the model importing the node, the test bench importing
    the sweeps (the same floor) and control importing rclpy are each caught."""
    for sub in SUBPACKAGES:
        (tmp_path / sub).mkdir()
    (tmp_path / "model" / "up.py").write_text("from ..node import gearbox_node\n")
    (tmp_path / "testbench" / "side.py").write_text("from ..sweeps.sweep_case import run_case\n")
    (tmp_path / "control" / "leak.py").write_text("def f():\n    import rclpy\n")
    (tmp_path / "cli" / "fine.py").write_text("from ..testbench import suite_run\n"
                                              "from ..model.gearbox import Gearbox\n")
    assert upward_imports(tmp_path) == [("model.up", "node"), ("control.leak", "rclpy"),
                                        ("testbench.side", "sweeps")]


def test_the_package_imports_nothing_of_the_benchmarks():
    """benchmarks/ lies outside the package: an installed pgbox_sim runs without it."""
    for path in PACKAGE.rglob("*.py"):
        _, external = _imports(path)
        assert "benchmarks" not in external, path


BAG_READING = """
import sys
for name in ("rclpy", "pgbox_msgs", "rcl_interfaces", "std_msgs", "diagnostic_msgs"):
    sys.modules[name] = None   # any import of it raises ImportError
from pgbox_sim.recording import bag, bag_repair, bag_rows, bag_types
print("ok")
"""


def test_bag_reading_imports_no_rclpy():
    """Reading a bag back (recording/bag*.py) needs rosbags only: with rclpy and the generated
    messages unimportable, its modules import (read_run itself is run so in the tests of
    recording/)."""
    proc = subprocess.run([sys.executable, "-c", BAG_READING], capture_output=True, text=True,
                          cwd=PACKAGE.parent)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]


def test_every_module_lives_in_a_subpackage_with_a_docstring():
    assert sorted(p.name for p in PACKAGE.glob("*.py")) == TOP_LEVEL
    assert sorted(p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"
                  and not p.name.endswith(".egg-info")) == sorted(SUBPACKAGES)
    for sub in SUBPACKAGES:
        doc = ast.get_docstring(ast.parse((PACKAGE / sub / "__init__.py").read_text()))
        assert doc and "\n" not in doc.strip(), f"{sub}/__init__.py: a one-line docstring"
        for path in (PACKAGE / sub).glob("*.py"):
            assert ast.get_docstring(ast.parse(path.read_text())), f"{sub}/{path.name}: docstring"


def test_no_two_test_modules_share_a_name():
    """pytest imports test modules by their base name (rootdir conftest, no packages): two
    files of one name in different folders stop the whole collection."""
    names = {}
    for path in sorted((Path(__file__).resolve().parent).rglob("test_*.py")):
        names.setdefault(path.name, []).append(str(path))
    assert {n: p for n, p in names.items() if len(p) > 1} == {}
