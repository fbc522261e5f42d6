"""The check that two checkouts give the same results (benchmarks/testbench/same_results.py):
a change of one ulp in one column, of one field of a message, or a case missing is found; the
same values are not."""
from dataclasses import dataclass

import numpy as np

from benchmarks.testbench.same_results import _digest, _fields, differences


@dataclass
class Stamp:
    sec: int
    nanosec: int


@dataclass
class Status:
    stamp: Stamp
    kind: str
    speeds: np.ndarray


def _hash(message):
    import hashlib
    h = hashlib.sha256()
    _fields(message, h)
    return h.hexdigest()


def test_one_ulp_in_a_column_differs_and_the_same_values_do_not():
    a = np.linspace(0.0, 1.0, 1001)
    b = a.copy()
    assert _digest(a) == _digest(b)
    b[500] = np.nextafter(b[500], 2.0)
    assert _digest(a) != _digest(b)
    assert _digest(a) != _digest(a.astype(np.float32).astype(np.float64)[:1000])


def test_a_message_is_hashed_by_its_fields_not_its_padding():
    one = Status(Stamp(3, 500), "accepted", np.array([1.0, 2.0]))
    same = Status(Stamp(3, 500), "accepted", np.array([1.0, 2.0]))
    later = Status(Stamp(3, 501), "accepted", np.array([1.0, 2.0]))
    faster = Status(Stamp(3, 500), "accepted", np.array([1.0, np.nextafter(2.0, 3.0)]))
    assert _hash(one) == _hash(same)
    assert len({_hash(one), _hash(later), _hash(faster)}) == 3


def test_differences_name_where():
    before = {"records": {"suite.yaml": {"launch": {"speeds": "aa", "events": "bb"},
                                         "gone": {"speeds": "cc"}}}}
    after = {"records": {"suite.yaml": {"launch": {"speeds": "aa", "events": "bx"}}}}
    assert differences(before, after) == [
        "/records/suite.yaml/gone: only in before",
        "/records/suite.yaml/launch/events: bb != bx"]
    assert differences(before, before) == []
