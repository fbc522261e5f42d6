"""Command checks (no ROS): every kind of bad command is rejected naming field and value."""
import math

import pytest

from pgbox_sim.node.commands import CommandError, PressureCommands, clutch_pressures, torque

NAMES = ("F1", "F2", "F3")


def test_subset_changes_only_named_clutches():
    assert clutch_pressures(NAMES, ["F2"], [5.0], [1.0, 2.0, 3.0]) == [1.0, 5.0, 3.0]
    assert clutch_pressures(NAMES, [], [4.0, 5.0, 6.0], [1.0, 2.0, 3.0]) == [4.0, 5.0, 6.0]


@pytest.mark.parametrize("names, values, kind, text", [
    (["F1"], [math.nan], "non_finite", "nan"),
    (["F1"], [math.inf], "non_finite", "inf"),
    (["F3"], [-2.0], "negative_pressure", "-2.0"),
    (["F7"], [1.0], "unknown_clutch", "F7"),
    (["F1", "F1"], [1.0, 2.0], "repeated_clutch", "F1"),
    (["F1", "F2"], [1.0], "length", "2 names but 1"),
    ([], [1.0], "length", "expected 3"),
])
def test_bad_pressure_commands(names, values, kind, text):
    with pytest.raises(CommandError, match="clutch_pressures") as err:
        clutch_pressures(NAMES, names, values, [0.0, 0.0, 0.0])
    assert err.value.kind == kind and text in str(err.value)


def test_torque_must_be_finite():
    assert torque("load_torque", 12.5) == 12.5
    with pytest.raises(CommandError, match="load_torque.torque: nan"):
        torque("load_torque", math.nan)


def test_a_one_way_clutch_takes_no_pressure():
    names = ["FWD", "DIR", "B2", "LR", "OWC"]
    with pytest.raises(CommandError, match="one-way") as err:
        clutch_pressures(names, ["B2", "OWC"], [1e5, 0.0], [0.0] * 5, one_way={"OWC"})
    assert err.value.kind == "one_way_clutch" and "'OWC'" in str(err.value)
    # the empty name list means every friction element, in config order
    new = clutch_pressures(names, [], [1e6, 0.0, 2e5, 0.0], [0.0] * 5, one_way={"OWC"})
    assert new == [1e6, 0.0, 2e5, 0.0, 0.0]
    with pytest.raises(CommandError, match="one per friction element: FWD, DIR, B2, LR"):
        clutch_pressures(names, [], [0.0] * 5, [0.0] * 5, one_way={"OWC"})


def test_command_tally_counts_the_gaps_of_a_publisher_and_follows_a_restart():
    from pgbox_sim.node.commands import CommandTally
    tally = CommandTally()
    for seq in (3, 4, 7, 8, 20):        # 1, 2 lost before the first; 5, 6; 9..19
        tally.take(seq)
    assert (tally.taken, tally.dropped) == (5, 2 + 2 + 11)
    for seq in (1, 2, 4):               # the publisher started again: from its first message
        tally.take(seq)
    assert (tally.taken, tally.dropped) == (8, 15 + 0 + 0 + 1)
    tally.take(None)                    # no sequence from the middleware: counted, no drops
    assert (tally.taken, tally.dropped) == (9, 16)


def test_pressure_commands_of_a_stream_are_those_of_the_function_command_by_command():
    """The names checked once and kept: every command of a stream (the same names again,
    the empty list, bad pressures among good names, bad names after good ones) gives what
    clutch_pressures gives, or the same first error."""
    names = ["FWD", "DIR", "B2", "LR", "OWC", "BRAKE"]
    one_way, brake = {"OWC"}, {"BRAKE": "is the service brake"}
    stream = [(["B2", "FWD"], [1e5, 2e5]), (["B2", "FWD"], [3e5, 0.0]), ([], [1.0, 2.0, 3.0, 4.0]),
              (["B2", "FWD"], [math.nan, 1.0]), (["B2", "FWD"], [1.0, -0.5]),
              (["B2", "FWD"], [1.0, math.inf]), (["B2", "FWD"], [1.0]), ([], [5.0, 6.0, 7.0, 8.0]),
              (["B2", "FWD"], [-0.0, 7.0]), (["B2", "OWC"], [1.0, 0.0]), (["BRAKE"], [1.0]),
              (["B2", "B2"], [1.0, 1.0]), (["X"], [math.nan]), (["B2", "FWD"], [9.0, 9.0])]
    checked = PressureCommands(names, one_way, brake)
    current = [0.0] * 6
    for cmd_names, values in stream:
        try:
            want = clutch_pressures(names, cmd_names, values, current, one_way, brake)
        except CommandError as exc:
            with pytest.raises(CommandError) as err:
                checked.apply(cmd_names, values, current)
            assert (err.value.kind, str(err.value)) == (exc.kind, str(exc)), cmd_names
            continue
        got = checked.apply(cmd_names, values, current)
        assert got == want and [math.copysign(1, v) for v in got] == \
            [math.copysign(1, v) for v in want]
        current = got
    assert current == [9.0, 6.0, 9.0, 8.0, 0.0, 0.0]
