"""The benchmark of what a reader's queue costs the state's writer (benchmarks/node/bench_state_queue.py):
it publishes through each kind of reader and says so; a bad block count is refused."""
import re

import pytest

pytest.importorskip("rclpy")
from benchmarks.node import bench_state_queue  # noqa: E402


def test_each_reader_is_measured_block_by_block(capsys):
    assert bench_state_queue.main(["--blocks", "2"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3
    for line, words in zip(lines, ("taking each", "none, queue 5000", "none, queue 1")):
        assert words in line
        values = re.findall(r"\d+\.\d", line.split("block by block:")[1])
        assert len(values) == 2 and all(float(v) > 0.0 for v in values), line


def test_a_bad_block_count_exits_2_naming_it(capsys):
    assert bench_state_queue.main(["--blocks", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--blocks: 0" in err
