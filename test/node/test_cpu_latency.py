"""The CPU latency request (PM QoS) the realtime node holds: what it writes, when it is refused."""
import os
import struct

from pgbox_sim.node.cpu_latency import CpuLatencyRequest


def test_the_bound_is_written_as_one_native_int32_and_held_until_released(tmp_path):
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    request = CpuLatencyRequest(0, path=str(device))
    assert request.status() == "0 us not held (not asked yet)"
    with request:
        assert request.held and request.status() == "0 us held"
        assert struct.unpack("=i", device.read_bytes()) == (0,)
        fd = request._fd
        os.fstat(fd)   # open while held: closing the device is what ends the request
    assert not request.held
    try:
        os.fstat(fd)
        raise AssertionError("the device is still open after release")
    except OSError:
        pass
    with CpuLatencyRequest(25, path=str(device)):
        assert struct.unpack("=i", device.read_bytes()) == (25,)


def test_a_refused_request_says_why_and_raises_nothing(tmp_path):
    missing = tmp_path / "no" / "cpu_dma_latency"
    request = CpuLatencyRequest(0, path=str(missing))
    assert request.hold() is False
    assert not request.held
    assert str(missing) in request.status() and "No such file" in request.status()
    request.release()   # nothing held: nothing to do


def test_off_asks_nothing(tmp_path):
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"untouched")
    request = CpuLatencyRequest(-1, path=str(device))
    assert request.hold() is False and request.status() == "off"
    assert device.read_bytes() == b"untouched"
