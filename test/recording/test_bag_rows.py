"""A bag's states read by their layouts (recording/bag_rows.py) against rosbags' own deserializer:
the same stream from read_run either way, on states whose strings, lengths and faults
change; bytes it does not read left to the deserializer."""
import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402

from pgbox_sim.recording import bag  # noqa: E402
from pgbox_sim.recording.bag_rows import RowReader  # noqa: E402
from pgbox_sim.recording.bag_types import typestore  # noqa: E402

STATE = "pgbox_msgs/msg/GearboxState"
NAMES = ["A", "B", "TCC"]


def _state(store, k, faults=(), command=True, gear=1):
    """State k: every field from its definition, its numbers from k (a NaN among them)."""
    rng = np.random.default_rng(k)
    fields = {}
    for name, (node, spec) in store.fielddefs[STATE][1]:
        if name == "header":
            t = store.types["builtin_interfaces/msg/Time"](sec=k // 1000,
                                                          nanosec=(k % 1000) * 1_000_000)
            fields[name] = store.types["std_msgs/msg/Header"](stamp=t, frame_id="box")
        elif name == "inertia_name":
            fields[name] = ["input", "carrier", "output"]
        elif name == "clutch_name":
            fields[name] = list(NAMES)
        elif name == "active_faults":
            fields[name] = list(faults)
        elif name == "clutch_locked":
            fields[name] = rng.random(3) > 0.5
        elif name == "gear":
            fields[name] = gear
        elif node == 4:   # float64 sequences
            n = 3 if name == "speed" else (0 if name == "clutch_pressure_command" and
                                           not command else 3)
            fields[name] = rng.normal(size=n) * 100.0
        else:
            fields[name] = float(rng.normal()) if name != "tyre_slip" else float("nan")
    return store.types[STATE](**fields)


def _bag(path, store, msgs):
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/box/state", STATE, typestore=store)
        for k, msg in enumerate(msgs):
            writer.write(conn, k * 1_000_000, store.serialize_cdr(msg, STATE))


def test_read_run_by_layouts_gives_the_deserializers_stream(tmp_path, monkeypatch):
    store = typestore()
    msgs = [_state(store, k,
                   faults=("clutch_stuck:A",) if 10 <= k < 20 else
                   ("clutch_stuck:A", "sensor:output") if 20 <= k < 25 else (),
                   command=not 30 <= k < 36, gear=-128 if 40 <= k < 43 else 1 + k // 20)
            for k in range(60)]
    _bag(tmp_path / "b", store, msgs)
    slow_rows = []
    real_row = bag._state_row
    monkeypatch.setattr(bag, "_state_row", lambda *a: slow_rows.append(1) or real_row(*a))
    fast = bag.read_run(tmp_path / "b")
    assert not slow_rows   # every state read by a layout
    monkeypatch.setattr(RowReader, "read", lambda self, data: None)
    slow = bag.read_run(tmp_path / "b")
    assert len(slow_rows) == 60
    assert fast["stream"].keys() == slow["stream"].keys() and fast["states"] == 60
    for k in slow["stream"]:
        assert np.array_equal(fast["stream"][k], slow["stream"][k], equal_nan=True), k
    assert fast["faults"] == slow["faults"] == [
        (0.01, ["clutch_stuck:A"]), (0.02, ["clutch_stuck:A", "sensor:output"]), (0.025, [])]
    assert (fast["gearbox"], fast["topic"]) == ("box", "/box/state")
    # the old states without commands: their pressures stand in, as the deserializer's
    s = fast["stream"]
    assert np.array_equal(s["pressure_command_A"][30:36], s["pressure_A"][30:36])
    assert np.isnan(s["gear"][40:43]).all() and s["gear"][43] == 3.0
    assert np.isnan(s["tyre_slip"]).all()


def test_bytes_it_does_not_read_are_left_to_the_deserializer():
    store = typestore()
    data = bytes(store.serialize_cdr(_state(store, 1), STATE))

    def reader():
        return RowReader(store.fielddefs, STATE, lambda raw: store.deserialize_cdr(raw, STATE))
    r = reader()
    layout, values = r.read(data)
    assert values[layout.index["header.stamp.nanosec"]] == 1_000_000
    assert layout.strings["clutch_name"] == tuple(NAMES)
    assert r.read(data[:-1]) is None and r.read(data[:40]) is None   # cut short
    assert r.read(data + b"\0\0\0\0") is None                       # more than a message
    padded = r.read(data + b"\0\0")   # a serializer's padding of the whole to 4 bytes
    assert padded is not None and np.array_equal(padded[1], values, equal_nan=True)
    assert reader().read(b"\x00\x00" + data[2:]) is None              # big endian
    # a definition read otherwise than the deserializer: the layouts not used at all
    liar = RowReader(store.fielddefs, STATE, lambda raw: _state(store, 2))
    assert liar.read(data) is None and not liar.usable


def test_the_benchmark_reads_each_bag_both_ways_and_finds_them_the_same(tmp_path, capsys):
    from benchmarks.bags import bench_read_run
    store = typestore()
    for name in ("a", "b"):
        _bag(tmp_path / "bags" / name, store,
             [_state(store, k, faults=("x",) if k > 5 else ()) for k in range(12)])
    assert bench_read_run.main([str(tmp_path / "bags")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("2 bags, 24 states:") and "the same results" in out
    assert bench_read_run.main([str(tmp_path / "none")]) == 2


def test_a_layouts_numbers_of_many_messages_are_their_values_and_lengths_are_checked(
        tmp_path, monkeypatch):
    """Layout.numbers reads a block of messages at once: the rows are each message's values
    (NaN, booleans and the gear among them); a message with this layout's size and strings
    but another length is refused (None), and read_run then reads that block by message,
    to the same stream."""
    import struct
    store = typestore()
    datas = [bytes(store.serialize_cdr(_state(store, k, gear=-128 if k == 2 else k), STATE))
             for k in range(5)]
    r = RowReader(store.fielddefs, STATE, lambda raw: store.deserialize_cdr(raw, STATE))
    layout, _ = r.read(datas[0])
    assert all(r.layout_of(d) is layout for d in datas)
    rows = layout.numbers(datas)
    want = np.array([layout.values(d) for d in datas], dtype=float)
    assert rows.shape == want.shape and np.array_equal(rows, want, equal_nan=True)
    # the speed sequence's length (before its first number, 8-aligned after the 4-byte
    # header) patched: the same size and strings
    speed = layout.values(datas[0])[layout.index["speed"].start]

    def first_number(o):
        return o + 4 + (4 if o % 8 == 4 else 0)   # (o + 4 - 4) % 8: the pad before a double
    offset = next(o for o in range(4, len(datas[0]) - 16, 4)
                  if struct.unpack_from("<I", datas[0], o)[0] == 3
                  and struct.unpack_from("<d", datas[0], first_number(o))[0] == speed)
    odd = bytearray(datas[1])
    struct.pack_into("<I", odd, offset, 2)
    assert layout.matches(bytes(odd)) and layout.values(bytes(odd)) is None
    assert layout.numbers([datas[0], bytes(odd)]) is None
    # read_run falls back to the deserializer for a block refused so
    _bag(tmp_path / "b", store, [_state(store, k) for k in range(30)])
    fast = bag.read_run(tmp_path / "b")
    monkeypatch.setattr(type(layout), "numbers", lambda self, datas: None)
    by_message = bag.read_run(tmp_path / "b")
    for k in fast["stream"]:
        assert np.array_equal(fast["stream"][k], by_message["stream"][k], equal_nan=True), k
    assert fast["faults"] == by_message["faults"]
