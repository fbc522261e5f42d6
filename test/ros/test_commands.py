"""Command checks (no ROS): every kind of bad command is rejected naming field and value."""
import math

import pytest

from pgbox_sim.ros.commands import CommandError, clutch_pressures, torque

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
    from pgbox_sim.ros.commands import CommandTally
    tally = CommandTally()
    for seq in (3, 4, 7, 8, 20):        # 1, 2 lost before the first; 5, 6; 9..19
        tally.take(seq)
    assert (tally.taken, tally.dropped) == (5, 2 + 2 + 11)
    for seq in (1, 2, 4):               # the publisher started again: from its first message
        tally.take(seq)
    assert (tally.taken, tally.dropped) == (8, 15 + 0 + 0 + 1)
    tally.take(None)                    # no sequence from the middleware: counted, no drops
    assert (tally.taken, tally.dropped) == (9, 16)
