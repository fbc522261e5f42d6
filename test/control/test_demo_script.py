"""The demo script (no ROS): its file format and the runner's pacing."""
import pytest

from pgbox_sim.control.demo_script import RETRY_INTERVAL_S, ScriptRunner, Step, load_demo
from pgbox_sim.model.validate import ConfigError


def test_the_bundled_script_is_the_issue_sequence():
    script = load_demo()
    params, dwell, steps = script.gearbox_sim, script.dwell, script.steps
    assert script.gearbox == "six_speed"
    assert params["initial_gear"] == 1 and dwell > 0
    gears = [s.gear for s in steps if s.gear is not None]
    assert gears == [2, 3, 4, 5, 6, 3, 4]
    assert any(s.load_torque for s in steps)


@pytest.mark.parametrize("text,needle", [
    ("steps: [{gear: 2, load_torque: 5.0}]", "exactly one of gear, load_torque, input_torque"),
    ("steps: [{input_torque: hard}]", "steps[0].input_torque: expected a number, got 'hard'"),
    ("steps: []\ncontroller: {}", "unknown key 'controller'"),
    ("steps: [{gear: 2, speed: 5.0}]", "unknown field 'speed'"),
    ("steps: [{gear: two}]", "steps[0].gear: expected an integer, got 'two'"),
    ("steps: [{gear: 2, at_input_speed: fast}]", "steps[0].at_input_speed: expected a number"),
    ("gearbox_sim: {}", "expected a mapping with a list `steps`"),
    ("steps: [", "demo.yaml"),
])
def test_bad_scripts_name_the_step_and_field(tmp_path, text, needle):
    path = tmp_path / "demo.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_demo(path)
    assert needle in str(exc.value)


def test_runner_waits_for_the_shift_point_the_shift_and_the_dwell():
    r = ScriptRunner([Step(gear=2, at_input_speed=200.0), Step(load_torque=10.0)], dwell=0.5)
    assert r.tick(0.0, 150.0) == []                 # below the shift point
    assert r.tick(0.1, 201.0) == [("request", 2)]
    assert r.tick(0.2, 201.0) == []                 # waiting for the controller's answer
    r.on_status("accepted", 2, "shift 1->2")
    assert r.tick(0.3, 190.0) == []                 # the shift runs
    r.on_status("done", 2, "done")
    assert r.tick(0.6, 190.0) == []                 # dwell
    assert r.tick(0.81, 190.0) == [("load", 10.0)]
    assert r.finished and [o[1] for o in r.outcomes] == ["done", "load"]


def test_runner_retries_a_refused_request_for_its_time_then_moves_on():
    r = ScriptRunner([Step(gear=3, retry_for=1.0), Step(gear=4)], dwell=0.0)
    assert r.tick(0.0) == [("request", 3)]
    r.on_status("refused", 3, "too fast")
    assert r.tick(0.1) == []
    assert r.tick(RETRY_INTERVAL_S + 0.01) == [("request", 3)]
    t = RETRY_INTERVAL_S + 0.01
    while t < 2.0:   # refused again and again: after retry_for it gives up on this step
        r.on_status("refused", 3, "too fast")
        t += RETRY_INTERVAL_S + 0.01
        actions = r.tick(t)
        if ("request", 4) in actions:
            break
    assert ("request", 4) in actions and t < 1.0 + 2 * RETRY_INTERVAL_S + 0.1


def test_bundled_8hp70_script_drives_the_whole_range():
    from pgbox_sim.control.demo_script import demo_boxes, demo_path
    assert {"six_speed", "zf_8hp70"} <= set(demo_boxes())
    script = load_demo(demo_path("zf_8hp70"))
    assert script.gearbox == "zf_8hp70" == script.shift_controller["gearbox_config"]
    gears = [s.gear for s in script.steps if s.gear is not None]
    assert gears[:7] == [2, 3, 4, 5, 6, 7, 8]          # 1 -> 8
    assert -1 in gears and 0 in gears                   # a stop, neutral and reverse
    assert any(g < p for p, g in zip(gears, gears[1:]) if g > 0)   # a kick-down


def test_runner_waits_for_speed_conditions_and_sends_torques():
    r = ScriptRunner([Step(input_torque=-30.0, until_input_below=200.0),
                      Step(load_torque=0.0, until_output_below=2.0)], dwell=0.5)
    assert r.tick(0.0, 250.0, 100.0) == []
    assert r.tick(0.1, 199.0, 100.0) == [("input_torque", -30.0)]
    assert r.tick(0.2, 150.0, 3.0) == []
    assert r.tick(0.3, 150.0, -1.5) == [("load", 0.0)] and r.finished


def test_quiet_until_is_the_first_time_the_runner_can_act():
    """What the test bench skips to: before quiet_until() the runner returns nothing for any
    state, at it the next action; a step waiting on a speed, or on the controller's answer,
    allows no skip (the time of the last tick); a finished script is quiet for ever."""
    steps = [Step(pedal=0.3), Step(pedal=0.6, wait=2.0), Step(gear=3),
             Step(brake=1.0, at_vehicle_speed=5.0), Step(pedal=0.0, wait=1.0)]
    r = ScriptRunner(steps, dwell=0.5)
    assert r.quiet_until() <= 0.0
    assert r.tick(0.0) == [("pedal", 0.3)]
    assert r.quiet_until() == pytest.approx(2.0, abs=1e-6) and r.quiet_until() < 2.0
    for t in (0.01, 1.0, 1.999):
        assert r.tick(t) == [] and r.quiet_until() == pytest.approx(2.0, abs=1e-6)
    assert r.tick(2.0) == [("pedal", 0.6), ("request", 3)]
    assert r.quiet_until() == 2.0   # the answer may come with the next state
    r.on_status("accepted", 3, "shift 2->3")
    r.tick(2.2)
    assert r.quiet_until() == 2.2   # the shift's end too
    r.on_status("done", 3, "done")
    assert r.quiet_until() == pytest.approx(2.7)   # the dwell
    assert r.tick(2.69) == [] and r.tick(2.7) == []
    assert r.quiet_until() == 2.7   # the brake waits on the car's speed
    assert r.tick(3.0, vehicle_speed=4.0) == [] and r.quiet_until() == 3.0
    assert r.tick(3.1, vehicle_speed=5.0) == [("brake", 1.0)]
    assert r.quiet_until() == pytest.approx(4.1, abs=1e-6)
    assert r.tick(4.1) == [("pedal", 0.0)] and r.finished
    assert r.quiet_until() == float("inf")


def test_awaited_step_is_the_step_a_speed_or_the_gear_alone_holds_back():
    """What the ROS bench has gearbox_sim stop a ~/step call on (stop_when): a step waiting
    on its conditions alone, once its time has come; not one whose time is still to come,
    not while an answer or a shift is awaited, not a step without conditions."""
    steps = [Step(gear=2), Step(brake=0.6, wait=1.0, until_vehicle_below=2.0, until_gear=1),
             Step(pedal=0.0)]
    r = ScriptRunner(steps, dwell=0.5)
    assert r.awaited_step() is None   # a request without conditions
    assert r.tick(0.0, vehicle_speed=10.0) == [("request", 2)]
    assert r.awaited_step() is None   # its answer is awaited
    r.on_status("accepted", 2, "shift")
    assert r.tick(0.1, vehicle_speed=10.0) == [] and r.awaited_step() is None   # the shift
    r.on_status("done", 2, "done")
    assert r.tick(0.6, vehicle_speed=10.0) == [] and r.awaited_step() is None   # its time
    assert r.tick(1.59, vehicle_speed=10.0) == [] and r.awaited_step() is None
    assert r.tick(1.6, vehicle_speed=10.0, gear=1) == []
    step = r.awaited_step()
    assert step is steps[1] and step.conditions == {"until_vehicle_below": 2.0, "until_gear": 1}
    # a status event then changes nothing; the first state meeting both conditions acts
    r.on_status("done", 3, "another shift")
    assert r.tick(1.7, vehicle_speed=1.9, gear=2) == [] and r.awaited_step() is step
    assert r.tick(1.8, vehicle_speed=1.9, gear=1) == [("brake", 0.6), ("pedal", 0.0)]
    assert r.finished and r.awaited_step() is None


def test_a_runner_ticked_only_from_quiet_until_acts_as_one_ticked_every_state():
    """The offline bench ticks the script only at states from quiet_until() on (and at the
    next state after a status event): the actions, the states they come at, the retries
    after a refusal and the dwell after a shift are those of a runner ticked at every
    state."""
    steps = [Step(pedal=0.3), Step(gear=2, wait=0.5, retry_for=0.6), Step(pedal=0.6, wait=1.0),
             Step(gear=3, at_input_speed=300.0), Step(brake=1.0, wait=0.2)]

    def drive(skip):
        r, quiet, out = ScriptRunner(steps, dwell=0.3), -float("inf"), []
        refusals, done_at = 2, None   # (the state at which the shift is done)
        for k in range(5000):
            t = k * 1e-3
            if not skip or t >= quiet:
                actions = r.tick(t, input_speed=100.0 + 60.0 * t)
                quiet = r.quiet_until()
            else:
                actions = []
            out += [(k, a) for a in actions]
            for kind, gear in actions:
                if kind != "request":
                    continue
                if refusals:   # the controller refuses the first two, then shifts
                    refusals -= 1
                    r.on_status("refused", gear, "busy")
                else:
                    r.on_status("accepted", gear, "shift")
                    done_at = k + 400
                quiet = -float("inf")
            if done_at == k:
                r.on_status("done", r.step.gear, "done")
                quiet = -float("inf")
        return out, [o[1:] for o in r.outcomes]

    every, skipped = drive(False), drive(True)
    assert skipped == every
    assert [a for _, a in every[0]] == [("pedal", 0.3), ("request", 2), ("request", 2),
                                        ("request", 2), ("pedal", 0.6), ("request", 3),
                                        ("brake", 1.0)]
