"""colcon for real: both packages built from a copy of the sources into a temporary workspace,
the installed node started and heard, and ``colcon test`` passing on a selection.

The venv's own installs of pgbox_msgs and pgbox_sim are kept out of the way in the processes
of the workspace: a ``sitecustomize`` there refuses to import either from anywhere but the
workspace, so that a state received from the installed node proves the colcon install works.
"""
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
SKIP = {".venv", "build", "install", "log", "out", ".git", "bags", ".pytest_cache"}

GUARD = '''
import importlib.machinery, sys
WORKSPACE = {workspace!r}

class OnlyTheWorkspace:
    """pgbox_msgs and pgbox_sim from the workspace (install/, or src/ where colcon test runs
    pytest) or not at all: never the venv's."""
    def find_spec(self, name, path=None, target=None):
        if name not in ("pgbox_msgs", "pgbox_sim"):
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or not str(spec.origin).startswith(WORKSPACE + "/"):
            raise ImportError(f"{{name}} would come from {{spec and spec.origin}}, not the "
                              "colcon install")
        return spec

sys.meta_path.insert(0, OnlyTheWorkspace())
'''


def _env(workspace):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH",
                                                            "CMAKE_PREFIX_PATH")}
    # the wheels' ROS lives in the venv's prefix: without it the pgbox_msgs build fails
    # ("No 'rosidl_typesupport_c' found")
    env.update(PATH=f"{VENV_BIN}:{env['PATH']}", AMENT_PREFIX_PATH=sys.prefix,
               VIRTUAL_ENV=sys.prefix)
    return env


def _in_workspace(workspace, command, env, guard=True, **kw):
    """`command` in bash with install/setup.bash sourced and the import guard on the path."""
    script = "source install/setup.bash && " + (
        f"export PYTHONPATH={workspace}/guard:$PYTHONPATH && " if guard else "") + command
    return subprocess.Popen(["bash", "-c", script], cwd=workspace, env=env, **kw)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    colcon = VENV_BIN / "colcon"
    assert colcon.exists(), "colcon is not in the venv: run make setup"
    ws = tmp_path_factory.mktemp("ws")
    shutil.copytree(ROOT, ws / "src" / "pgbox_sim",
                    ignore=lambda d, names: [n for n in names if n in SKIP or n.endswith(".pyc")
                                             or n == "__pycache__"])
    (ws / "guard").mkdir()
    (ws / "guard" / "sitecustomize.py").write_text(GUARD.format(workspace=str(ws)))
    env = _env(ws)
    build = subprocess.run([str(colcon), "build", "--base-paths", "src/pgbox_sim/msg_defs",
                            "src/pgbox_sim"], cwd=ws, env=env, capture_output=True, text=True,
                           timeout=900)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    return ws, env


def test_the_installed_node_starts_and_publishes_from_the_colcon_install_alone(workspace):
    ws, env = workspace
    where = _in_workspace(ws, "python -c 'import pgbox_msgs.msg, pgbox_sim; "
                              "print(pgbox_msgs.__file__); print(pgbox_sim.__file__)'",
                          env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = where.communicate(timeout=60)[0]
    assert where.returncode == 0, out
    assert all(line.startswith(f"{ws}/install/") for line in out.split()), out
    refused = _in_workspace(ws, f"PYTHONPATH={ws}/guard python -c 'import pgbox_msgs'", env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert "not the colcon install" in refused.communicate(timeout=60)[0]   # the guard bites

    import rclpy
    from pgbox_msgs.msg import GearboxState
    from pgbox_sim.node.qos import STATE_QOS
    node_proc = _in_workspace(ws, "exec install/pgbox_sim/lib/pgbox_sim/gearbox_sim "
                                  "--ros-args -r __ns:=/colcon", env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("colcon_probe", namespace="/colcon", context=ctx)
        states = []
        node.create_subscription(GearboxState, "state", states.append, STATE_QOS)
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        end = time.monotonic() + 30.0
        while len(states) < 100 and time.monotonic() < end and node_proc.poll() is None:
            executor.spin_once(timeout_sec=0.01)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        node_proc.send_signal(2)
        try:
            out = node_proc.communicate(timeout=10)[0]
        except subprocess.TimeoutExpired:
            node_proc.kill()
            out = node_proc.communicate()[0]
    assert len(states) >= 100, out[-3000:]
    assert states[-1].header.frame_id == "six_speed" and states[-1].gear == 3


def test_colcon_test_passes_on_the_tests_that_depend_on_the_install(workspace):
    """Without the guard (the layout test imports copies of the package on purpose); the
    install comes first on the path all the same (setup.bash)."""
    ws, env = workspace
    selection = "recorder_writes or state_wire or test_layout or test_docs"
    run = _in_workspace(ws, f"colcon test --base-paths src/pgbox_sim/msg_defs src/pgbox_sim "
                            f"--packages-select pgbox_sim --pytest-args -q -k '{selection}' "
                            f"&& colcon test-result --all", env, guard=False,
                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = run.communicate(timeout=900)[0]
    assert run.returncode == 0, out[-3000:]
    summary = [line for line in out.splitlines() if line.startswith("Summary:")][-1]
    assert " 0 errors, 0 failures" in summary and not summary.startswith("Summary: 0 tests"), \
        summary
