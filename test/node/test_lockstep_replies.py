"""The lockstep reply gate: a reply to state k is put in force at tick k + delay, an early one
is held, and what comes with the pressures (a torque reduction) does not let a tick go."""
from pgbox_sim.node.lockstep_replies import ReplyGate


def test_a_reply_is_applied_delay_ticks_after_its_state_and_not_before():
    applied = []
    gate = ReplyGate(2)
    assert gate.ready() and gate.due() is None and gate.release() == 0   # ticks 1, 2: none due
    gate.published(0.001)
    assert gate.ready()
    gate.published(0.002)
    assert gate.due() == 0.001 and not gate.ready()      # tick 3 needs the reply to 1 ms
    gate.offer(0.001, lambda: applied.append(1))
    gate.offer(0.002, lambda: applied.append(2))         # already here: held for tick 4
    assert gate.ready() and gate.release() == 1 and applied == [1]
    gate.published(0.003)
    assert gate.due() == 0.002 and gate.ready() and gate.release() == 1 and applied == [1, 2]
    gate.published(0.004)
    assert not gate.ready()                              # the reply to 3 ms has not come


def test_replies_in_order_and_a_torque_reduction_does_not_release_a_tick():
    applied = []
    gate = ReplyGate(1)
    gate.published(0.001)
    assert not gate.ready()
    gate.offer(0.001, lambda: applied.append("reduction"), answers=False)
    assert not gate.ready()                              # the pressures have not come
    gate.offer(0.001, lambda: applied.append("pressures"))
    assert gate.ready() and gate.release() == 2
    assert applied == ["reduction", "pressures"]
    gate.published(0.002)
    gate.offer(0.002, lambda: applied.append("p2"))
    gate.offer(0.003, lambda: applied.append("p3"))     # a reply ahead of its state: held
    assert gate.release() == 1 and applied[-1] == "p2"
    gate.reset()
    assert gate.due() is None and gate.release() == 0
