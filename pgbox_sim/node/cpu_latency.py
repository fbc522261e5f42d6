"""A request to the kernel's power-management QoS that keeps the CPUs out of idle states slower
to leave than a bound (``/dev/cpu_dma_latency``, Linux): held while the file stays open.

A real-time loop sleeps most of each period. When the CPU then enters an idle state (in a
virtual machine: a halt that hands the core back to the host), the loop's wake-up and the first
tens of microseconds of its work after it pay for leaving it: a VM exit and entry, caches and
branch predictors the host has used meanwhile. Measured on this project's 2-core VM
(docs/measured.md): with 0 us held, the tick's work after a 1 ms sleep was a third of its cost
without, and the node met its targets. ``cyclictest`` holds the same request (0 us) by default.

The cost: idle CPUs poll instead of halting while the request is held, which is power on a
laptop and host CPU on a VM. The polling is idle time, not this process's CPU, and it gives way
at once to any task that can run.
"""
import os
import struct

PATH = "/dev/cpu_dma_latency"


class CpuLatencyRequest:
    """Hold ``max_us`` as the CPUs' largest wake-up latency from idle [us] until released.

    Parameters
    ----------
    max_us : int
        The bound [us]; 0 keeps every CPU polling when idle. Negative: ask nothing (off).
    path : str
        The PM QoS device (another file in tests).

    Attributes
    ----------
    held : bool
        Whether the kernel has the request now.
    reason : str or None
        Why it was not held (the device's error), None when held or off.
    """

    def __init__(self, max_us, path=PATH):
        self.max_us, self.path = int(max_us), path
        self.held, self.reason = False, None
        self._fd = None

    def hold(self):
        """Open the device and write the bound; returns :attr:`held`. Refused (no permission,
        no device): False, with :attr:`reason`; nothing raised."""
        if self.held or self.max_us < 0:
            return self.held
        try:
            fd = os.open(self.path, os.O_WRONLY)
        except OSError as exc:
            self.reason = f"{self.path}: {exc.strerror}"
            return False
        try:
            os.write(fd, struct.pack("=i", self.max_us))
        except OSError as exc:
            os.close(fd)
            self.reason = f"{self.path}: {exc.strerror}"
            return False
        self._fd, self.held, self.reason = fd, True, None
        return True

    def release(self):
        """Give the request back (closing the device ends it)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd, self.held = None, False

    def status(self):
        """One line for diagnostics and logs: held, off, or why not held."""
        if self.max_us < 0:
            return "off"
        if self.held:
            return f"{self.max_us} us held"
        return f"{self.max_us} us not held ({self.reason or 'not asked yet'})"

    def __enter__(self):
        self.hold()
        return self

    def __exit__(self, *exc):
        self.release()
