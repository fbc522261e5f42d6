"""The states of an offline test case, one row per tick, written by the plant's own output
writer (:meth:`PowertrainSimulator.output_writer
<pgbox_sim.model.powertrain_sim.PowertrainSimulator.output_writer>`: one compiled call where the
compiled step is current, the bytes a state message is packed from) into one buffer made at the
start, and read back as the columns the verdicts take (:mod:`~pgbox_sim.testbench.verdicts`).

Per tick this makes no list and no dict: the record of a case that built a dict of outputs
and four lists per tick cost about a quarter of the case's time.
"""
import math

import numpy as np

from ..model.powertrain_sim import DRIVELINE_OUTPUTS

#: What the ``gear`` byte holds when the locked set matches no gear (a shift's slipping phase).
NO_GEAR = -128

#: Fields checked for non-finite values, every :data:`CHECK_EVERY` ticks.
_CHECKED = ("speeds", "slips", "torques", "shaft_torque", "input_torque", "load_torque")
CHECK_EVERY = 250


def _row_dtype(nw, nc):
    return np.dtype([("t", "<f8"), ("speeds", "<f8", (nw,)), ("slips", "<f8", (nc,)),
                     ("torques", "<f8", (nc,)), ("pressures", "<f8", (nc,)),
                     ("setpoints", "<f8", (nc,)), ("shaft_torque", "<f8"),
                     ("input_torque", "<f8"), ("load_torque", "<f8"), ("engine_speed", "<f8"),
                     ("turbine_speed", "<f8"), ("vehicle_speed", "<f8"),
                     ("acceleration", "<f8"), ("atf_temperature", "<f8"),
                     ("clutch_temperatures", "<f8", (nc,)), ("vehicle_jerk", "<f8"),
                     ("half_shaft_torque", "<f8"), ("wheel_speed", "<f8"), ("tyre_slip", "<f8"),
                     ("locked", "u1", (nc,)), ("gear", "i1")])


class NonFiniteState(ValueError):
    """A state with a NaN or an infinity in it; ``t`` [s] is the first such state's time."""

    def __init__(self, t):
        super().__init__(f"non-finite state at t = {t:.4f} s")
        self.t = t


class CaseRecord:
    """Room for `n_states` states of `sim` (a :class:`PowertrainSimulator`), filled by
    :meth:`take`, read by :meth:`columns`."""

    def __init__(self, sim, n_states):
        gb = sim.powertrain.gearbox
        self.gearbox = gb
        self.rows = np.zeros(n_states, dtype=_row_dtype(len(gb.inertia_names), gb.n_clutches))
        for name in ("engine_speed", "vehicle_speed", "acceleration", "atf_temperature",
                     "clutch_temperatures", *DRIVELINE_OUTPUTS):
            self.rows[name] = math.nan   # what a powertrain without that part never writes
        size = self.rows.dtype.itemsize
        offsets = {name: self.rows.dtype.fields[name][1] for name in self.rows.dtype.names
                   if name != "t"}
        self._write = sim.output_writer(offsets, no_gear=NO_GEAR)
        self._bytes = memoryview(self.rows.view(np.uint8).reshape(-1))
        self._size, self._t, self._sim = size, self.rows["t"], sim
        self.n = 0

    def take(self):
        """Record the state `sim` is in now.

        Raises
        ------
        NonFiniteState
            Checked every :data:`CHECK_EVERY` states (and by :meth:`columns`): the first
            state with a NaN or an infinity where the model must have numbers.
        """
        k, size = self.n, self._size
        self._write(self._bytes[k * size:(k + 1) * size])
        self._t[k] = self._sim.t
        self.n = k + 1
        if self.n % CHECK_EVERY == 0:
            self._check(self.n - CHECK_EVERY)

    def _check(self, start):
        block = self.rows[start:self.n]
        bad = np.zeros(block.size, dtype=bool)
        for name in _CHECKED:
            values = block[name]
            bad |= ~np.isfinite(values.reshape(block.size, -1)).all(axis=1)
        if bad.any():
            raise NonFiniteState(float(block["t"][int(np.argmax(bad))]))

    def columns(self):
        """The record so far as columns: the run CSV's
        (:func:`~pgbox_sim.model.run_csv.csv_columns`), then ``gear``
        (NaN in no gear), ``engine_speed, turbine_speed, vehicle_speed,
        vehicle_acceleration``, ``pressure_<element>`` (actual),
        ``pressure_command_<element>`` (the setpoints), ``atf_temperature`` and
        ``temperature_<element>`` [degC] (NaN without a thermal section), and the
        driveline's ``vehicle_jerk, half_shaft_torque, wheel_speed, tyre_slip`` (NaN without
        one)."""
        self._check(self.n - self.n % CHECK_EVERY)
        rows, gb = self.rows[:self.n], self.gearbox
        out = {"t": rows["t"]}
        for i in range(len(gb.inertia_names)):
            out[f"omega_{i + 1}"] = rows["speeds"][:, i]
        for j, c in enumerate(gb.clutch_names):
            out[f"slip_{c}"] = rows["slips"][:, j]
        for j, c in enumerate(gb.clutch_names):
            out[f"torque_{c}"] = rows["torques"][:, j]
        for j, c in enumerate(gb.clutch_names):
            out[f"locked_{c}"] = rows["locked"][:, j].astype(float)
        for name in ("shaft_torque", "input_torque", "load_torque"):
            out[name] = rows[name]
        gear = rows["gear"].astype(float)
        gear[rows["gear"] == NO_GEAR] = math.nan
        out.update(gear=gear, engine_speed=rows["engine_speed"],
                   turbine_speed=rows["turbine_speed"], vehicle_speed=rows["vehicle_speed"],
                   vehicle_acceleration=rows["acceleration"])
        for j, c in enumerate(gb.clutch_names):
            out[f"pressure_{c}"] = rows["pressures"][:, j]
        for j, c in enumerate(gb.clutch_names):
            out[f"pressure_command_{c}"] = rows["setpoints"][:, j]
        out["atf_temperature"] = rows["atf_temperature"]
        for j, c in enumerate(gb.clutch_names):
            out[f"temperature_{c}"] = rows["clutch_temperatures"][:, j]
        for name in DRIVELINE_OUTPUTS:
            out[name] = rows[name]
        return out
