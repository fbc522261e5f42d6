"""The nominal model step compiled: the no-event path of
:meth:`GearboxSimulator.step <pgbox_sim.model.simulator.GearboxSimulator.step>` in one call.

A step in which no clutch locks or unlocks is most steps. Its Python form (predictor with
extrapolated forcing, one product with the mode's ``fast`` matrix, friction at the trial end,
the reactions corrected for it, the event search of
:meth:`ClutchLocks.locate <pgbox_sim.model.lock_logic.ClutchLocks.locate>`, the accept and
:meth:`ClutchLocks.follow_slips <pgbox_sim.model.lock_logic.ClutchLocks.follow_slips>`) spends
its time in the interpreter, not in arithmetic. Here the same operations, in the same order,
are a small C extension (``kernel/*.c``, one file beside each Python twin, built by ``setup.py``: ``make setup``, ``colcon
build``) acting on one flat state vector whose layout is :class:`KernelLayout`. It was chosen
by measurement over numba: numba's step was as fast, but importing numba and loading its
cached kernel added 0.5 s to the start of every process (docs/measured.md).

The kernel decides nothing the Python path does not: when the trial step has an event inside
it, it changes nothing and says so, and the simulator takes the step in Python (location,
resolution, the rest of the step). When an event falls on the step's end (a lock candidate
within eps, a reaction at its capacity), the step is accepted and the resolution is left to
Python as well.

It covers the forcing it can evaluate itself: the input torque commanded, the gearbox's
piecewise-linear characteristic or the engine model (its tables and the states it has at the
step), and a torque converter's pump and turbine torques as the only external torques. Without the extension (not built),
or with ``PGBOX_STEP_KERNEL=python`` in the environment, everything runs in Python.
"""
import os

import numpy as np

from .converter import SPEED_FLOOR as CONVERTER_SPEED_FLOOR
from .gearbox import TorqueCharacteristic
from .lock_logic import CAPACITY_MARGIN, DIRECTION_DEADBAND, SAME_INSTANT

#: Environment variable: ``python`` turns the compiled kernel off (for comparison, debugging).
KERNEL_ENV = "PGBOX_STEP_KERNEL"

#: Kernel return codes (low two bits; candidates and breakaways above them, see
#: :func:`decode`).
ACCEPTED = 0        # step taken, nothing to resolve
ACCEPTED_RESOLVE = 1  # step taken, the locked set must be resolved at its end
EVENT_INSIDE = 2    # nothing changed: an event lies inside the step, take it in Python

_CAND_SHIFT, _BRK_SHIFT = 2, 32
CON_HEAD = 16   # entries of the constants vector before the per-element ones
MAX_KERNEL_CLUTCHES = 29   # candidates and breakaways fit the bits of one int64
#: What :func:`outputs_into` writes, in the order of its byte offsets: float64 arrays (speeds
#: per inertia, the rest per element), ``locked`` as one byte (0/1) per element, three float64
#: scalars [N*m], a time as ROS stamps it (int32 s, uint32 ns), the gear id as int8.
OUTPUT_FIELDS = ("speeds", "slips", "torques", "capacities", "pressures", "locked",
                 "shaft_torque", "input_torque", "load_torque", "stamp", "gear")

try:
    if os.environ.get(KERNEL_ENV, "").lower() == "python":
        raise ImportError(f"{KERNEL_ENV}=python")
    from . import _step_kernel
except ImportError:   # not built (or turned off): the simulator's Python path does everything
    _step_kernel = None


class KernelLayout:
    """Offsets into the flat state vector of a gearbox with ``m`` states, ``nc`` elements,
    ``nk`` observations (slips, My, speeds) and ``nu`` forcing terms.

    The vector holds, in order: x (q, the compliances' Mc), the observation, u, u of the step before, the
    clutch torques T, mu_d and mu_d of the step before (NaN: not slipping with pressure),
    the pressures, the friction directions, armed (1.0/0.0), the needed capacity of each
    disarmed clutch, then Min of the step before, the load torque, the commanded input
    torque (NaN: the characteristic), the pressures at the step's end, the engine's states
    (pedal, governor torque, reduction, fuel cut), the drag coefficient of each element while
    open, and scratch for the trial.
    """

    def __init__(self, m, nc, nk, nu):
        self.m, self.nc, self.nk, self.nu = m, nc, nk, nu
        self._sizes = {}
        at = 0
        for name, size in (("x", m), ("obs", nk), ("u", nu), ("u_prev", nu), ("T", nc),
                           ("mu", nc), ("mu_prev", nc), ("p", nc), ("dir", nc), ("armed", nc),
                           ("needed", nc), ("min_prev", 1), ("load", 1), ("in_cmd", 1),
                           ("p_end", nc), ("engine", 4), ("drag", nc), ("w_z", m + 2 * nu),
                           ("w_out", m + nk + nc),
                           ("w_u", nu), ("w_mu", nc)):
            setattr(self, name, at)
            self._sizes[name] = size
            at += size
        self.size = at

    def span(self, name):
        """The slice of field `name` in the flat state."""
        start = getattr(self, name)
        return slice(start, start + self._sizes[name])


def constants(gearbox, layout, in_obs, engine=None, converter=None, tyre=None):
    """The gearbox's constants as the kernel reads them (one float vector).

    Parameters
    ----------
    gearbox : Gearbox
    layout : KernelLayout
    in_obs : int
        Index of the driven member's speed in a trial's output vector.
    engine : EngineData, optional
        The engine whose torque drives the model (else the gearbox's characteristic).
    converter : tuple, optional
        ``(ConverterData, pump inertia index, turbine inertia index)``: the converter whose
        pump and turbine torques are the model's two external torques.
    tyre : sequence of float, optional
        A driveline's tyre as the kernel reads it (:meth:`Tyre.kernel_section
        <pgbox_sim.model.driveline.Tyre.kernel_section>`): its two forcing terms follow the
        converter's.

    Returns
    -------
    ndarray or None
        None when the kernel cannot evaluate the forcing (an input characteristic that is
        not piecewise linear, external torques other than a converter's).
    """
    char = gearbox.input_characteristic
    n_extra = layout.nu - layout.nc - 2
    if engine is None and not isinstance(char, TorqueCharacteristic):
        return None
    if n_extra != (2 if converter is not None else 0) + (2 if tyre is not None else 0):
        return None
    fr, nc = gearbox.friction, layout.nc
    segments = char.segments if isinstance(char, TorqueCharacteristic) else ()
    below, above = (char.below, char.above) if segments else (0.0, 0.0)
    body = (gearbox.c_F.tolist() + [c * fr.mu_static for c in gearbox.c_F.tolist()]
            + [float(f) for f in gearbox.free_direction] + [v for seg in segments for v in seg])
    head_size = CON_HEAD
    sections, engine_at, converter_at = [], 0, 0
    if engine is not None:
        engine_at = head_size + len(body)
        sections += [engine.reduction_floor] + _table(engine.drag) + _table(engine.full_load)
    if converter is not None:
        data, pump, turbine = converter
        converter_at = head_size + len(body) + len(sections)
        sections += [pump, turbine] + _table(data.coefficient) + _table(data.torque_ratio)
    tyre_at = 0
    if tyre is not None:
        tyre_at = head_size + len(body) + len(sections)
        sections += list(tyre)
    head = [layout.m, nc, layout.nk, layout.nu, in_obs, fr.a, fr.b, fr.decay,
            fr.slip_threshold, below, above, len(segments), engine_at, converter_at,
            gearbox.n_compliances, tyre_at]
    assert len(head) == CON_HEAD
    return np.array(head + body + sections, dtype=float)


def _table(table):
    """A :class:`~pgbox_sim.model.tables.Table` as the kernel reads it: n, x[n], y[n]."""
    return [len(table.xs)] + list(table.xs) + list(table.ys)


def decode(code):
    """(status, lock candidates, breakaway candidates) of a kernel's return value; the
    candidates as sets of element indices."""
    status = code & 3
    cand = (code >> _CAND_SHIFT) & ((1 << (_BRK_SHIFT - _CAND_SHIFT)) - 1)
    brk = code >> _BRK_SHIFT
    return status, _bits(cand), _bits(brk)


def _bits(mask):
    out, i = set(), 0
    while mask:
        if mask & 1:
            out.add(i)
        mask >>= 1
        i += 1
    return out


def _check_extension(ext):
    """The extension's compiled-in thresholds and layout constants against this module's (a
    stale build must not run with other thresholds than the Python path)."""
    built = ext.constants()
    ours = {"DIRECTION_DEADBAND": DIRECTION_DEADBAND, "CAPACITY_MARGIN": CAPACITY_MARGIN,
            "SAME_INSTANT": SAME_INSTANT, "CONVERTER_SPEED_FLOOR": CONVERTER_SPEED_FLOOR,
            "HEAD": CON_HEAD, "CAND_SHIFT": _CAND_SHIFT, "BRK_SHIFT": _BRK_SHIFT,
            "NOUT": len(OUTPUT_FIELDS), "STATE_DRAG": 1, "TYRE": 1,
            "LOSSES": 1, "ROAD_LOAD": 1, "DOUBLES_INTO": 1,
            "HEAT_STEP": 1}
    if built != ours:
        raise ImportError(f"pgbox_sim.model._step_kernel was built with {built}, the Python "
                          f"path has {ours}: rebuild it (make setup)")


if _step_kernel is not None:
    _check_extension(_step_kernel)
    nominal_step = _step_kernel.nominal_step
    state_row_into = _step_kernel.state_row_into
    run_steps = _step_kernel.run_steps
    outputs_into = _step_kernel.outputs_into
    actuators_advance = _step_kernel.actuators_advance
    accumulate_losses = _step_kernel.accumulate_losses
    road_load = _step_kernel.road_load
    doubles_into = _step_kernel.doubles_into
    heat_step = _step_kernel.heat_step
else:
    nominal_step = state_row_into = run_steps = outputs_into = actuators_advance = None
    accumulate_losses = road_load = doubles_into = heat_step = None


def available():
    """True when the compiled kernel can be used (the extension built, not turned off)."""
    return nominal_step is not None


def state_size(con):
    """Length of the flat state vector the extension expects for constants `con`."""
    return _step_kernel.state_size(con)


if __name__ == "__main__":
    print(f"step kernel: {'compiled (C extension)' if available() else 'Python path only'}")
