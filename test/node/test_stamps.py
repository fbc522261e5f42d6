"""Stamps <-> seconds: a time just below a whole second must not lose that second."""
from types import SimpleNamespace

import pytest

from pgbox_sim.node.stamps import seconds, set_stamp, split


@pytest.mark.parametrize("t,expected", [(0.001, (0, 1_000_000)), (2.9999999999, (3, 0)),
                                        (1000 * 1e-3, (1, 0)), (12.3456789014, (12, 345_678_901))])
def test_split_rounds_to_the_nearest_nanosecond(t, expected):
    assert split(t) == expected


def test_set_stamp_and_seconds_round_trip():
    header = SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0))
    for k in range(0, 20001, 7):
        set_stamp(header, k * 1e-3)
        assert 0 <= header.stamp.nanosec < 1_000_000_000
        assert seconds(header) == pytest.approx(k * 1e-3, abs=1e-9)
