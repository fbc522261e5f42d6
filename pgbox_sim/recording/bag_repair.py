"""Bags a killed recorder left unfinished, made whole again: ``pgbox-sim bag-repair DIR``.

A recorder killed with SIGKILL cannot close its bag: there is no ``metadata.yaml``, and an
MCAP file has no summary or footer (an SQLite file no metadata row). ``pgbox-record`` writes
its data out every ``--flush-interval`` (0.5 s), so the file holds every message up to then.
:func:`repair` reads the messages that are complete (MCAP: every whole record, in chunks or
not; SQLite: every committed row), moves the unfinished file aside (``*.unfinished``) and
writes a complete bag with the same name in its place, with rosbags.
"""
import sqlite3
import struct
import tempfile
from pathlib import Path

MCAP_MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x03, 0x04, 0x05, 0x06


class RepairError(ValueError):
    """The directory holds nothing that can be repaired."""


def unfinished(path):
    """Whether `path` is a bag directory a recorder did not close (no ``metadata.yaml``,
    one ``.mcap`` or ``.db3`` file)."""
    path = Path(path)
    return path.is_dir() and not (path / "metadata.yaml").exists() and \
        bool(list(path.glob("*.mcap")) + list(path.glob("*.db3")))


def _string(buf, at):
    n, = struct.unpack_from("<I", buf, at)
    return bytes(buf[at + 4:at + 4 + n]).decode(), at + 4 + n


def _records(buf, at, end):
    """(opcode, body) of each whole record of ``buf[at:end]``; stops at a cut record."""
    while at + 9 <= end:
        op, n = struct.unpack_from("<BQ", buf, at)
        if at + 9 + n > end:
            return
        yield op, memoryview(buf)[at + 9:at + 9 + n]
        at += 9 + n


def read_mcap(data):
    """Channels and messages of an MCAP file's bytes, as far as they are whole.

    Returns
    -------
    tuple
        ``(channels, messages)``: ``{channel id: (topic, message type)}`` and
        ``[(channel id, log time [ns], serialized data)]`` in file order.
    """
    if not data.startswith(MCAP_MAGIC):
        raise RepairError("not an MCAP file (no magic at its start)")
    schemas, channels, messages = {}, {}, []

    def take(records):
        for op, body in records:
            if op == OP_SCHEMA:
                sid, = struct.unpack_from("<H", body, 0)
                schemas[sid], _ = _string(body, 2)
            elif op == OP_CHANNEL:
                cid, sid = struct.unpack_from("<HH", body, 0)
                topic, _ = _string(body, 4)
                channels[cid] = (topic, schemas.get(sid))
            elif op == OP_MESSAGE:
                cid, _, log_time = struct.unpack_from("<HIQ", body, 0)
                messages.append((cid, log_time, bytes(body[22:])))
            elif op == OP_CHUNK:
                compression, at = _string(body, 28)
                n, = struct.unpack_from("<Q", body, at)
                inner = bytes(body[at + 8:at + 8 + n])
                if compression == "zstd":
                    import zstandard
                    inner = zstandard.ZstdDecompressor().decompress(
                        inner, max_output_size=struct.unpack_from("<Q", body, 16)[0])
                elif compression:
                    raise RepairError(f"chunk compression {compression!r} is not read here")
                take(_records(inner, 0, len(inner)))

    take(_records(data, len(MCAP_MAGIC), len(data)))
    return channels, messages


def read_sqlite(path):
    """Channels and messages committed to a rosbag2 SQLite file (as :func:`read_mcap`)."""
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
        channels = {cid: (topic, kind) for cid, topic, kind in
                    db.execute("SELECT id, name, type FROM topics")}
        messages = list(db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id"))
    return channels, [(c, t, bytes(d)) for c, t, d in messages]


def repair(path):
    """Make the unfinished bag in directory `path` whole, in place.

    Parameters
    ----------
    path : str or Path
        The bag directory (no ``metadata.yaml``).

    Returns
    -------
    dict
        ``messages`` recovered per topic, and ``moved``: where the unfinished file went.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    from .bag_types import typestore
    path = Path(path)
    if not unfinished(path):
        raise RepairError(f"{path}: not an unfinished bag (it has metadata.yaml, or no "
                          ".mcap/.db3 file)")
    (source,) = (list(path.glob("*.mcap")) + list(path.glob("*.db3")))[:1]
    if source.suffix == ".mcap":
        channels, messages = read_mcap(source.read_bytes())
        plugin = StoragePlugin.MCAP
    else:
        channels, messages = read_sqlite(source)
        plugin = StoragePlugin.SQLITE3
    if not channels:
        raise RepairError(f"{source}: no whole channel record; nothing to recover")
    store = typestore()
    counts = {}
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        fresh = Path(tmp) / path.name   # the bag's file names follow its directory's name
        writer = Writer(fresh, version=9, storage_plugin=plugin)
        writer.open()
        conns = {cid: writer.add_connection(topic, kind, typestore=store)
                 for cid, (topic, kind) in channels.items()}
        for cid, t, raw in messages:
            if cid in conns:
                writer.write(conns[cid], t, raw)
                topic = channels[cid][0]
                counts[topic] = counts.get(topic, 0) + 1
        writer.close()
        moved = source.with_name(source.name + ".unfinished")
        source.rename(moved)
        for item in fresh.iterdir():
            item.rename(path / item.name)
    return dict(messages=counts, moved=moved)


def flush(writer):
    """Put what `writer` (an open rosbags ``Writer``) holds in memory into its file: close the
    MCAP chunk being filled and flush the file, or commit SQLite's transaction. Returns False
    where the storage offers neither (a rosbags version that stores otherwise)."""
    storage = getattr(writer, "storage", None)
    if hasattr(storage, "close_chunk") and hasattr(storage, "bio"):   # MCAP
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
        return True
    if hasattr(storage, "conn"):   # SQLite
        storage.conn.commit()
        return True
    return False
