"""The bench's ~/step call (testbench/suite_ros.py, _Bench.step) when the answer does not come:
a call whose states have all come has run, and its lost answer is not waited for; a call
that sends neither a state nor an answer is given up after the silence allowed, not after
the call's whole timeout."""
import time
from types import SimpleNamespace

import pytest

pytest.importorskip("pgbox_msgs")
from pgbox_sim.node.lockstep_inputs import SentInputs  # noqa: E402
from pgbox_sim.testbench import suite_ros  # noqa: E402


class _NeverAnswered:
    def done(self):
        return False


def _bench(states_per_take):
    """A bench whose ~/step answer never comes and whose takes bring `states_per_take` states
    each (then none)."""
    bench = object.__new__(suite_ros._Bench)
    bench.step_client = SimpleNamespace(call_async=lambda request: _NeverAnswered())
    bench.sent, bench.states, bench.answers_lost = SentInputs(), 0, 0
    queue = list(states_per_take)
    bench.spin = lambda seconds: time.sleep(0.001)

    def take():
        n = queue.pop(0) if queue else 0
        bench.states += n
        return n
    bench.take = take
    stamp = SimpleNamespace(sec=0, nanosec=30_000_000)
    bench.newest = lambda: SimpleNamespace(header=SimpleNamespace(stamp=stamp))
    return bench


def test_a_call_whose_states_have_all_come_ran_though_its_answer_was_lost(monkeypatch):
    monkeypatch.setattr(suite_ros, "ANSWER_TIMEOUT_S", 0.2)
    bench = _bench([10, 10, 10])
    t0 = time.monotonic()
    resp = bench.step(30, timeout=60.0, silence_s=30.0)
    assert resp is not None and resp.success and resp.sim_time == pytest.approx(0.03)
    assert bench.answers_lost == 1 and time.monotonic() - t0 < 5.0


def test_a_call_short_of_its_states_is_not_taken_for_done(monkeypatch):
    monkeypatch.setattr(suite_ros, "ANSWER_TIMEOUT_S", 0.2)
    bench = _bench([10, 10])
    assert bench.step(30, timeout=60.0, silence_s=0.5) is None   # 20 of 30: silence
    assert bench.answers_lost == 0


def _stopping_bench(states_per_take, vehicle_speed):
    """A bench as :func:`_bench` whose newest state has the car at `vehicle_speed` [m/s]."""
    from pgbox_msgs.msg import GearboxState
    bench = _bench(states_per_take)
    stamp = SimpleNamespace(sec=0, nanosec=20_000_000)
    bench.newest = lambda: SimpleNamespace(header=SimpleNamespace(stamp=stamp),
                                           speed=[100.0, 50.0], vehicle_speed=vehicle_speed,
                                           gear=GearboxState.GEAR_NONE)
    bench.gearbox, bench.has_vehicle = SimpleNamespace(input_index=0, output_index=1), True
    bench.GearboxState = GearboxState
    return bench


def test_a_call_stopped_where_its_condition_holds_ran_though_its_answer_was_lost(monkeypatch):
    """With a stop condition, states that end at a state of the 10-tick grid meeting it are a
    whole call (20 of 1000 ticks ran); ending at one that does not meet it, or off the grid,
    they are not (the silence ends it)."""
    from pgbox_sim.control.demo_script import Step
    monkeypatch.setattr(suite_ros, "ANSWER_TIMEOUT_S", 0.2)
    stop = Step(brake=0.6, until_vehicle_below=2.0)
    resp = _stopping_bench([10, 10], 1.9).step(1000, timeout=60.0, silence_s=30.0, stop=stop)
    assert resp is not None and resp.success and resp.ticks == 20
    assert resp.sim_time == pytest.approx(0.02)
    for takes, speed in (([10, 10], 2.1), ([10, 5], 1.9)):
        bench = _stopping_bench(takes, speed)
        assert bench.step(1000, timeout=60.0, silence_s=0.5, stop=stop) is None
        assert bench.answers_lost == 0


def test_a_call_that_sends_nothing_is_given_up_after_the_silence():
    bench = _bench([])
    t0 = time.monotonic()
    assert bench.step(1000, timeout=10030.0, silence_s=0.3) is None
    assert time.monotonic() - t0 < 5.0 and bench.answers_lost == 0


def _draining_bench(arrivals):
    """A bench whose takes receive one message at each of the wall times `arrivals` [s] from
    now (a controller's last events, some late)."""
    bench = object.__new__(suite_ros._Bench)
    bench.received, t0, pending = 0, time.monotonic(), sorted(arrivals)
    bench.spin = lambda seconds: time.sleep(seconds)

    def take():
        while pending and time.monotonic() - t0 >= pending[0]:
            pending.pop(0)
            bench.received += 1
        return 0
    bench.take = take
    return bench


def test_after_the_last_call_late_messages_are_taken_until_a_quiet_spell():
    bench = _draining_bench([0.0, 0.05, 0.4])   # the last resent at a heartbeat, late
    t0 = time.monotonic()
    bench.drain(quiet_s=0.5, most_s=10.0)
    took = time.monotonic() - t0
    assert bench.received == 3 and 0.9 <= took < 5.0   # the last, then 0.5 s of quiet


def test_a_drain_ends_after_its_longest_wait_while_messages_keep_coming():
    bench = _draining_bench([0.02 * k for k in range(1000)])   # a message every 20 ms
    t0 = time.monotonic()
    bench.drain(quiet_s=0.2, most_s=0.5)
    assert 0.5 <= time.monotonic() - t0 < 3.0 and 5 < bench.received < 1000
