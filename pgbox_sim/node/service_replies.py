"""Service answers that are not dropped on the way.

rmw_fastrtps drops an answer to a client whose reply reader the server has not matched yet
("client will not receive response" in the server's log), and ``wait_for_service`` sees only
the client's side of the match: on a loaded machine the first call after it can go
unanswered. A node matches another's readers in the order they were announced, so once a
query of the server node's parameters from a client made after the others is answered, their
answers will come too. A query changes nothing, so it is sent again until one is answered.
The test bench waits so before a case's first call (``testbench/suite_ros.py``), the ROS tests
before a client's first call.
"""
import time


def reply_probe(node, server):
    """A client of `node` for the parameter query of `server` (a node's name, absolute or
    relative to `node`'s namespace); made after the clients whose answers it vouches for."""
    from rcl_interfaces.srv import GetParameters
    return node.create_client(GetParameters, f"{server}/get_parameters")


def probe_answered(probe, spin_once, timeout_s, resend_s):
    """Whether the server of `probe` (:func:`reply_probe`) answered its query within
    `timeout_s` [s] of wall time, the query sent again each `resend_s` [s] without an
    answer; `spin_once()` spins the probe's node a little."""
    from rcl_interfaces.srv import GetParameters
    end = time.monotonic() + timeout_s
    while True:
        future, sent = probe.call_async(GetParameters.Request(names=[])), time.monotonic()
        while not future.done() and time.monotonic() < min(end, sent + resend_s):
            spin_once()
        if future.done():
            return True
        if time.monotonic() >= end:
            return False
