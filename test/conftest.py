"""Shared fixtures: paths, the bundled gearbox, scenario files written on the fly.

DDS of the whole test session: this machine's loopback and one domain of its own (from the
process id, so that two sessions at once do not hear each other; each xdist worker of a
session its own), and the test bench's Fast DDS profile, set before any test module imports
rclpy; the processes the tests start inherit them.
"""
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from pgbox_sim.model.gearbox_file import load_gearbox

ROOT = Path(__file__).resolve().parent.parent
# the benchmarks (benchmarks/ at the repository's root, outside the package) for their tests
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
DATA = ROOT / "test" / "data"
CONFIG = ROOT / "config"
SHARED_REFERENCE = ROOT.parent / "shared" / "reference"
REFERENCE_SCENARIOS = sorted(p.stem for p in DATA.glob("*.yaml"))
# a block of 6 domains a session, 3 a worker: the bench's --jobs 2 takes the next two
_WORKER = os.environ.get("PYTEST_XDIST_WORKER")   # gw0, gw1: xdist's workers share a parent
_SESSION = os.getppid() if _WORKER else os.getpid()
_DOMAIN = 20 + (_SESSION % 13) * 6 + (3 * (int(_WORKER[2:]) % 2) if _WORKER else 0)
os.environ.update(ROS_DOMAIN_ID=str(_DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
# the test bench's Fast DDS profile for every process of the session, unless one is set:
# announcements every 0.25 s, the reliable writers' heartbeat every 0.1 s, so that a reader
# that fell behind a burst (a recorder starved of CPU beside the other worker) has the rest
# resent within a heartbeat, not up to 3 s later (python -m benchmarks.node.bench_resend)
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(CONFIG / "dds" / "fastdds_bench.xml"))


# Tests that start ROS processes or depend on the machine's timing: `make test` runs them in
# one xdist worker, one after another as before (the demos look for their processes
# machine-wide, the realtime ones want a core), and the offline tests on the other core, with
# the colcon build (a cmake build; its node runs in that worker's own DDS domain).
ROS_GROUP = ("node/", "recording/", "controller_node/", "testbench/test_suite_ros.py", "testbench/test_preloaded_nodes.py",
             "test_tutorial.py",
             "benchmarks/test_bench_state_queue.py")
COLCON_GROUP = ("test_colcon.py",)


def pytest_collection_modifyitems(config, items):
    tests = Path(__file__).resolve().parent
    for item in items:
        try:
            rel = item.path.resolve().relative_to(tests).as_posix()
        except ValueError:   # a suite file collected by the pgbox_sim plugin
            continue
        if rel.startswith(ROS_GROUP):
            item.add_marker(pytest.mark.xdist_group("ros"))
        elif rel.startswith(COLCON_GROUP):
            item.add_marker(pytest.mark.xdist_group("colcon"))


def spin_until(executor, predicate, timeout):
    """Spin `executor` in 5 ms slices until `predicate()` holds (True) or `timeout` [s] has
    passed (False): how the ROS tests wait for messages."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)
        if predicate():
            return True
    return False


def settle_replies(node, client, spin_once, timeout=20.0):
    """Until the server of `client` (a service client of `node`) answers `node`, so that its
    answers to `client` are not dropped (:mod:`pgbox_sim.node.service_replies`: a query of the
    server node's parameters from a client made after `client`, sent again each second);
    `spin_once()` spins the node's executor a little."""
    from pgbox_sim.node.service_replies import probe_answered, reply_probe
    server = client.srv_name.rsplit("/", 1)[0]   # the node's name
    assert client.wait_for_service(timeout_sec=timeout), f"no service {client.srv_name}"
    probe = reply_probe(node, server)
    try:
        assert probe_answered(probe, spin_once, timeout, 1.0), \
            f"{server} answered no query in {timeout:g} s"
    finally:
        node.destroy_client(probe)


def call_service(node, client, request, spin_once, timeout=20.0):
    """The answer of `client`'s service (a client of `node`) to `request`, spinning with
    `spin_once()`; None if none came within `timeout` [s]. The client's first call waits for
    its reply path to be settled (:func:`settle_replies`)."""
    if not getattr(client, "_replies_settled", False):
        settle_replies(node, client, spin_once, timeout)
        client._replies_settled = True
    future = client.call_async(request)
    end = time.monotonic() + timeout
    while not future.done() and time.monotonic() < end:
        spin_once()
    return future.result() if future.done() else None


@pytest.fixture
def context():
    """An rclpy context of the test's own, shut down after it."""
    import rclpy
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture(scope="session")
def six_speed():
    return load_gearbox(CONFIG / "gearboxes" / "six_speed.yaml")


@pytest.fixture(scope="session")
def six_speed_dict():
    return yaml.safe_load((CONFIG / "gearboxes" / "six_speed.yaml").read_text())


@pytest.fixture
def write_yaml(tmp_path):
    """Write a mapping (or raw text) to a YAML file in tmp_path; return its path."""
    def write(content, name="scenario.yaml"):
        path = tmp_path / name
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        return path
    return write


def upshift_dict():
    """The 3->4 upshift scenario as a mapping (to modify in tests)."""
    return yaml.safe_load((DATA / "upshift_3_4.yaml").read_text())


def energy_terms(result):
    """Integrals over the run [J]: input work, load work, clutch dissipation, damper loss, and
    the changes of kinetic and spring energy (trapezoid on the 1 ms samples)."""
    gb = result.gearbox
    t = result.column("t")
    w = np.column_stack([result.column(f"omega_{i + 1}") for i in range(len(gb.inertia_names))])
    integrate = lambda y: np.trapezoid(y, t)  # noqa: E731
    w_in, w_out = w[:, gb.input_index], w[:, gb.output_index]
    input_work = integrate(result.column("input_torque") * w_in)
    load_work = integrate(result.column("load_torque") * w_out)
    dissipated = sum(integrate(result.column(f"torque_{c}") * result.column(f"slip_{c}"))
                     for c in gb.clutch_names)
    kinetic = 0.5 * (w ** 2) @ gb.inertia
    terms = dict(input=input_work, load=load_work, clutch=dissipated, kinetic=kinetic[-1] - kinetic[0])
    if gb.shaft_names:
        a, b = (gb.inertia_names.index(n) for n in gb.shaft_names)
        rel = w[:, a] - w[:, b]
        terms["damper"] = integrate(gb.damping * rel ** 2)
        # Mc = My - mu*rel; spring energy Mc^2 / (2c)
        mc = result.column("shaft_torque") - gb.damping * rel
        terms["spring"] = (mc[-1] ** 2 - mc[0] ** 2) / (2 * gb.stiffness)
    return terms


def energy_balance(result):
    """Input work minus load work, kinetic and spring energy change, clutch and damper losses [J]
    (0 for a run that conserves energy), and the input work for scale."""
    e = energy_terms(result)
    balance = e["input"] - e["load"] - (e["kinetic"] + e.get("spring", 0.0)
                                        + e.get("damper", 0.0) + e["clutch"])
    return balance, e
