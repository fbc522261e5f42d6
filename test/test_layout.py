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
SUBPACKAGES = ("model", "control", "ros", "tools")
#: What each subpackage may import of pgbox_sim (itself included).
ALLOWED = {"model": {"model"}, "control": {"model", "control"},
           "ros": {"model", "control", "ros", "tools"}, "tools": set(SUBPACKAGES)}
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


@pytest.mark.parametrize("sub", SUBPACKAGES)
def test_each_subpackage_imports_only_what_lies_below_it(sub):
    for path in sorted((PACKAGE / sub).glob("*.py")):
        internal, external = _imports(path)
        assert internal <= ALLOWED[sub], f"{path.name} imports pgbox_sim.{internal - ALLOWED[sub]}"
        if sub in ("model", "control"):
            ros = external & set(ROS_MODULES)
            assert not ros, f"{path.name} imports {ros}: model/ and control/ run without ROS"


def test_every_module_lives_in_a_subpackage_with_a_docstring():
    assert sorted(p.name for p in PACKAGE.glob("*.py")) == ["__init__.py"]
    for sub in SUBPACKAGES:
        doc = ast.get_docstring(ast.parse((PACKAGE / sub / "__init__.py").read_text()))
        assert doc and "\n" not in doc.strip(), f"{sub}/__init__.py: a one-line docstring"
        for path in (PACKAGE / sub).glob("*.py"):
            assert ast.get_docstring(ast.parse(path.read_text())), f"{sub}/{path.name}: docstring"
