"""The state's publisher threads (the C one of _state_sender, the Python fallback), with a
stand-in for rcl_publish_serialized_message that can hold a publish as the middleware did:
the loop's side never waits, the states go out in order, a full queue drops its oldest."""
import ctypes
import threading

import pytest

from pgbox_sim.node import state_publisher
from pgbox_sim.node.state_publisher import SLOT_SPARE, _SerializedMessage

class _Received(ctypes.Structure):
    """The message as rcl receives it: the buffer as an address (bytes with NULs read whole)."""

    _fields_ = [("buffer", ctypes.c_void_p), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", ctypes.c_void_p * 5)]


assert ctypes.sizeof(_Received) == ctypes.sizeof(_SerializedMessage)
PUBLISH = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)


class FakeRcl:
    """rcl_publish_serialized_message: records the bytes; holds while `gate` is clear."""

    def __init__(self, result=0):
        self.sent, self.gate, self.result = [], threading.Event(), result
        self.gate.set()
        self.entered = threading.Event()

        def publish(publisher, msg, allocation):
            self.entered.set()
            self.gate.wait(30.0)
            m = ctypes.cast(msg, ctypes.POINTER(_Received)).contents
            self.sent.append((publisher, ctypes.string_at(m.buffer, m.buffer_length)))
            return self.result
        self.fn = PUBLISH(publish)


class FakePublisher:
    class handle:
        pointer = 0xBEEF


def _publisher(kind, rcl, monkeypatch, capacity):
    monkeypatch.setattr(state_publisher, "_librcl", lambda: rcl.fn)
    if kind == "c":
        module = pytest.importorskip("pgbox_sim.node._state_sender")
        return state_publisher.CStatePublisher(module, FakePublisher(), 16, capacity)
    return state_publisher.StatePublisherThread(FakePublisher(), capacity)


@pytest.mark.parametrize("kind", ["c", "python"])
def test_states_go_out_in_order_to_the_publisher_given(kind, monkeypatch):
    rcl = FakeRcl()
    pub = _publisher(kind, rcl, monkeypatch, capacity=100)
    states = [bytes([k, 0, 255 - k]) * (8 + k % 5) for k in range(50)]   # NULs inside
    for s in states:
        pub.publish(s)
    pub.close()   # publishes what is queued first
    assert [b for _, b in rcl.sent] == states and {p for p, _ in rcl.sent} == {0xBEEF}
    st = pub.stats()
    assert (st["published"], st["waited"], st["failed"], st["queued"]) == (50, 0, 0, 0)


@pytest.mark.parametrize("kind", ["c", "python"])
def test_a_held_publish_does_not_hold_the_loop_until_the_queue_is_full_then_it_waits(
        kind, monkeypatch):
    """The middleware holds the first publish: the loop's next 4 states queue at once; the
    5th waits for room (none is dropped), and goes out in order once the middleware lets go."""
    rcl = FakeRcl()
    rcl.gate.clear()
    pub = _publisher(kind, rcl, monkeypatch, capacity=4)
    pub.publish(b"first")
    assert rcl.entered.wait(10.0)
    for k in range(4):   # returns at once although nothing goes out
        pub.publish(f"s{k}".encode())
    st = pub.stats()
    assert st["queued"] == 4 and st["waited"] == 0 and st["max_queued"] == 4
    pushed = threading.Event()
    loop = threading.Thread(target=lambda: (pub.publish(b"s4"), pushed.set()))
    loop.start()
    assert not pushed.wait(0.3)          # the 5th waits (the GIL let go: this thread runs)
    assert pub.stats()["queued"] == 4    # stats while a push waits: no deadlock
    rcl.gate.set()
    assert pushed.wait(10.0)
    loop.join()
    pub.close()
    assert [b for _, b in rcl.sent] == [b"first", b"s0", b"s1", b"s2", b"s3", b"s4"]
    st = pub.stats()
    assert st["waited"] == 1 and st["wait_max_s"] > 0.2 and st["call_max_s"] > 0.2


@pytest.mark.parametrize("kind", ["c", "python"])
def test_a_refused_publish_is_counted(kind, monkeypatch):
    rcl = FakeRcl(result=1)   # RCL_RET_ERROR
    pub = _publisher(kind, rcl, monkeypatch, capacity=10)
    pub.publish(b"x")
    pub.publish(b"y")
    pub.close()
    st = pub.stats()
    assert st["failed"] == 2 and st["published"] == 0


def test_the_c_sender_refuses_a_state_larger_than_its_slot_and_bad_arguments(monkeypatch):
    module = pytest.importorskip("pgbox_sim.node._state_sender")
    rcl = FakeRcl()
    pub = _publisher("c", rcl, monkeypatch, capacity=10)   # slots of 16 + SLOT_SPARE bytes
    pub.publish(b"z" * (16 + SLOT_SPARE + 1))
    pub.publish(b"ok")
    pub.close()
    assert [b for _, b in rcl.sent] == [b"ok"] and pub.stats()["failed"] == 1
    with pytest.raises(ValueError, match="capacity"):
        module.Sender(1, 1, 0, 10)
    with pytest.raises(RuntimeError, match="closed"):
        pub.publish(b"late")
