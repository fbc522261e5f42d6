"""The state's bytes handed to the middleware by a thread of their own, outside the GIL, so that
a write the middleware holds up does not hold up the realtime loop.

Measured here (``python -m benchmarks.node.bench_faults subscribers``, docs/measured.md): while
50 reliable readers join and leave the state stream, Fast DDS's write of one state blocks for up
to 370 ms (the writer's matching of each new reader against its 5000-deep history), and rclpy's
``publish`` holds the GIL while it waits, so the loop thread that called it and every other
thread of the node stopped. Here the loop only copies the bytes into a queue, and a thread that
holds no GIL calls ``rcl_publish_serialized_message``: in C where the package's extension
``_state_sender`` is built (:func:`state_publisher`; no Python in that thread at all, so the
hand-over costs the loop no GIL round trips), else in Python through ctypes, which lets go of
the GIL during the call (:class:`StatePublisherThread`).
The states of a stall are published in order when the middleware takes them again; the plant
keeps its clock and takes its commands on time. No state is ever dropped: a queue of `capacity`
states (5 s) that is full makes the loop wait for room (counted: ``waited``, ``wait_max_s``),
so a middleware that stays more than 5 s behind slows the plant, as it did before, instead of
losing states.
"""
import collections
import ctypes
import sys
import threading
import time
from pathlib import Path

from .state_message import FAULT_LABEL_BYTES

#: Bytes a queue slot holds beyond a state without faults: its fault labels and some.
SLOT_SPARE = FAULT_LABEL_BYTES + 256

RCL_RET_OK = 0
QUEUE_STATES = 5000   # as deep as the state writer's history: 5 s at 1 kHz


class _SerializedMessage(ctypes.Structure):
    """``rcl_serialized_message_t`` (``rcutils_uint8_array_t``): the buffer, its length and
    capacity, and an allocator of four functions and a state (not used to publish)."""

    _fields_ = [("buffer", ctypes.c_char_p), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", ctypes.c_void_p * 5)]


def state_publisher(publisher, message_bytes, capacity=QUEUE_STATES, logger=None):
    """The state's publisher thread: the C one where it is built, else the Python one.

    Parameters
    ----------
    publisher : rclpy.publisher.Publisher
        The state's publisher (kept alive by the returned object).
    message_bytes : int
        The size of one serialized state [B] without faults (a queue slot holds
        :data:`SLOT_SPARE` more: the labels of the faults in force, at most
        :data:`~pgbox_sim.node.state_message.FAULT_LABEL_BYTES`).
    capacity : int
        States the queue holds; a push to a full one waits for room.
    logger : object, optional
        With an ``error`` method.

    Raises
    ------
    OSError
        If librcl's ``rcl_publish_serialized_message`` cannot be found.
    """
    try:
        from . import _state_sender
    except ImportError:
        return StatePublisherThread(publisher, capacity, logger)
    return CStatePublisher(_state_sender, publisher, message_bytes, capacity)


class CStatePublisher:
    """The C thread of ``_state_sender`` (same methods as :class:`StatePublisherThread`)."""

    kind = "C thread"

    def __init__(self, module, publisher, message_bytes, capacity):
        fn = _librcl()
        if fn is None:
            raise OSError("librcl.so not found: rcl_publish_serialized_message is needed to "
                          "publish outside the GIL")
        self._publisher = publisher
        self._sender = module.Sender(ctypes.cast(fn, ctypes.c_void_p).value,
                                     publisher.handle.pointer, capacity,
                                     message_bytes + SLOT_SPARE)
        self.publish = self._sender.push

    def stats(self):
        """``published``, ``waited`` (pushes that found the queue full), ``failed`` (refused
        by the middleware, or larger than a slot), ``queued``, ``max_queued``, ``call_max_s``
        (the longest the middleware held one publish), ``wait_max_s`` (the longest a push
        waited for room)."""
        out = self._sender.stats()
        out["failed"] += out.pop("oversize")
        out.pop("last_error")
        return out

    def close(self):
        """Publish what is queued, then end the thread."""
        self._sender.close()


def _librcl():
    """librcl, as loaded by rclpy (the venv's lib/, or a ROS install's on the loader's path)."""
    for name in ("librcl.so", str(Path(sys.prefix) / "lib" / "librcl.so")):
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            continue
        fn = lib.rcl_publish_serialized_message
        fn.argtypes = (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)   # the message by address
        fn.restype = ctypes.c_int
        return fn
    return None


class StatePublisherThread:
    """Publish serialized states from a Python thread, in the order they were queued (the
    fallback where ``_state_sender`` is not built).

    Parameters
    ----------
    publisher : rclpy.publisher.Publisher
        The state's publisher (kept alive by this object).
    capacity : int
        States the queue holds; a push to a full one waits for room.
    logger : object, optional
        With an ``error`` method: a publish the middleware refused.

    Raises
    ------
    OSError
        If librcl's ``rcl_publish_serialized_message`` cannot be found.
    """

    kind = "Python thread"

    def __init__(self, publisher, capacity=QUEUE_STATES, logger=None):
        self._publish = _librcl()
        if self._publish is None:
            raise OSError("librcl.so not found: rcl_publish_serialized_message is needed to "
                          "publish outside the GIL")
        self._publisher, self._pointer = publisher, publisher.handle.pointer
        self._queue = collections.deque()
        self._ready = threading.Condition(threading.Lock())
        self._stop = False
        self.capacity, self.logger = capacity, logger
        self.published = self.waited = self.failed = 0
        self.wait_max_s = 0.0
        self.max_queued = 0
        self.call_max_s = 0.0   # the longest the middleware held one publish [s]
        self._thread = threading.Thread(target=self._run, name="state_publisher", daemon=True)
        self._thread.start()

    def publish(self, data):
        """Queue one state's bytes (the loop's side: an append and a notify)."""
        with self._ready:
            queue = self._queue
            if len(queue) >= self.capacity and not self._stop:
                self.waited += 1
                t0 = time.perf_counter()
                self._ready.wait_for(lambda: len(queue) < self.capacity or self._stop)
                self.wait_max_s = max(self.wait_max_s, time.perf_counter() - t0)
            queue.append(data)
            if len(queue) > self.max_queued:
                self.max_queued = len(queue)
            self._ready.notify_all()

    def stats(self):
        """As :meth:`CStatePublisher.stats`."""
        return dict(published=self.published, waited=self.waited, failed=self.failed,
                    queued=len(self._queue), max_queued=self.max_queued,
                    call_max_s=self.call_max_s, wait_max_s=self.wait_max_s)

    def _run(self):
        msg = _SerializedMessage()
        address = ctypes.addressof(msg)
        pointer = ctypes.c_void_p(self._pointer)
        while True:
            with self._ready:
                while not self._queue and not self._stop:
                    self._ready.wait()
                if not self._queue:
                    return
                data = self._queue.popleft()
                self._ready.notify_all()   # room for a waiting push
            msg.buffer, msg.buffer_length = data, len(data)
            msg.buffer_capacity = len(data)
            t0 = time.perf_counter()
            ret = self._publish(pointer, address, None)   # the GIL is let go here
            held = time.perf_counter() - t0
            if held > self.call_max_s:
                self.call_max_s = held
            if ret == RCL_RET_OK:
                self.published += 1
            else:
                self.failed += 1
                if self.logger is not None and self.failed == 1:
                    self.logger.error(f"rcl_publish_serialized_message returned {ret}: a state "
                                      f"was not published (counted in the diagnostics)")

    def close(self, timeout=2.0):
        """Publish what is queued (for at most `timeout` [s]), then end the thread."""
        with self._ready:
            self._stop = True
            self._ready.notify()
        self._thread.join(timeout)
