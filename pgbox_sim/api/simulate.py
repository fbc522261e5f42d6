"""``pg.simulate``: one drive of a plant against a controller, or one scenario file, as a
:class:`Run` whose tables a notebook reads (docs/python.md).

A drive is the test bench's offline case without expectations: the same initial values,
steps, controllers and plant, the same loop (:func:`~pgbox_sim.testbench.suite_offline.
run_case`), so what a notebook finds a suite file can hold.
"""
import dataclasses
from pathlib import Path

from ..model.validate import ConfigError
from ..testbench.suite_file import suite_from_dict
from ..testbench.suite_offline import CaseRunError, example_values, run_case
from .plant import load_plant

#: The columns of a record that are not a state field a tick.
_NOT_COLUMNS = ("events", "step_times", "shifts", "phase", "gearbox", "faults", "diagnostics")


class HoldGear:
    """No controller: the initial gear's elements stay at the holding pressure, whatever is
    requested (the offline contract's smallest class)."""

    def __init__(self, gearbox=None, params=None):
        self.on_event = None

    def request(self, gear):
        """Ignored: nothing shifts."""

    def on_state(self, t, gear, input_speed, output_speed, slips, locked, **plant):
        """None: the pressures in force stay."""
        return None


class Run:
    """What a drive or a scenario left: ``record`` (the state's columns by name, and the
    events), and its tables.

    Attributes
    ----------
    plant : Plant
    record : dict
        ``t`` [s] and every state field a tick (the run CSV's names: ``omega_1``,
        ``slip_A``, ``engine_speed``...), and ``events``, ``shifts``, ``phase``.
    """

    def __init__(self, plant, record, name="run"):
        self.plant, self.record, self.name = plant, record, name

    def to_pandas(self):
        """The states as a pandas DataFrame: index ``t`` [s], a column a state field, named as
        in the run CSV (docs/model.md section 6) and the test bench's records."""
        import numpy as np
        import pandas as pd
        columns = {k: v for k, v in self.record.items()
                   if k not in _NOT_COLUMNS and isinstance(v, np.ndarray) and k != "t"}
        return pd.DataFrame(columns, index=pd.Index(self.record["t"], name="t"))

    @property
    def shifts(self):
        """One row a shift: the shift-quality metrics of docs/metrics.md (``shift_time`` [s],
        ``jerk_peak`` [rad/s^3], ``energy_<element>`` [J], ...)."""
        import pandas as pd
        rows = []
        for s in self.record.get("shifts", []):
            row = {}
            for k, v in dataclasses.asdict(s).items():
                if isinstance(v, dict):   # the per-element energies
                    row.update({f"{k}_{e}": x for e, x in v.items()})
                else:
                    row[k] = v
            rows.append(row)
        return pd.DataFrame(rows)

    @property
    def events(self):
        """The controller's events: ``t`` [s], ``kind`` (accepted, refused, done, failed),
        ``from_gear``, ``to_gear``, ``message``."""
        import pandas as pd
        return pd.DataFrame(list(self.record.get("events", [])),
                            columns=["t", "kind", "from_gear", "to_gear", "message"])

    def plot(self, path):
        """The test bench's case plot of the run into the PNG `path`."""
        from ..testbench.suite_reports import plot_case, plot_data
        from ..testbench.suite_run import CaseResult
        case = dataclasses.make_dataclass("Drive", ["name"])(self.name)
        result = CaseResult(case, "simulated", plot=plot_data(self.record))
        plot_case(result, Path(path))
        return Path(path)

    def __repr__(self):
        t = self.record["t"]
        return (f"Run({self.name!r} of {self.plant.name}: {len(t)} states over "
                f"{t[-1] - t[0]:g} s, {len(self.record.get('shifts', []))} shifts)")


def _controller(controller):
    """(the suite's controller key, the object put in its place or None, the holding pressure
    of an example set or None)."""
    if isinstance(controller, str):
        return {"example": controller}, None, example_values(controller).get("holding_pressure")
    obj = HoldGear() if controller is None else controller
    return {"python": "pgbox_sim.api.simulate:HoldGear"}, obj, None


def simulate(plant, duration=None, initial=None, steps=(), controller=None, scenario=None,
             node=None, dt=None):
    """Simulate one drive of `plant`, or one scenario file.

    Parameters
    ----------
    plant : Plant or str
        A plant of :func:`~pgbox_sim.api.plant.load_plant`, a bundled name or a path.
    duration : float
        [s] of the drive (not with `scenario`).
    initial : dict
        The initial values a suite case's ``initial`` takes: ``gear``, ``input_speed`` and
        ``output_speed`` [rad/s], ``engine_speed`` [rad/s], ``brake`` (0..1),
        ``atf_temperature`` [degC] (docs/testing.md).
    steps : list of dict
        The drive, as a suite case's ``steps``: ``{"pedal": 0.3}``, ``{"brake": 0.0, "wait":
        1.0}``, ``{"gear": 2}``, a fault...
    controller : str or object or None
        The name of an example parameter set (``"zf_8hp70_car"``), an object of the offline
        contract (docs/testing.md), or None: the initial gear held.
    scenario : str or Path
        A scenario file (docs/model.md section 6) instead of a drive: its pressures and
        torques as it gives them, no controller.
    node : dict
        gearbox_sim's parameters for the drive (``holding_pressure`` [Pa], ``rate_hz``...);
        the example set's holding pressure by default.
    dt : float
        [s] the step, as ``1 / rate_hz`` (default 1 ms).

    Returns
    -------
    Run

    Raises
    ------
    pgbox_sim.model.validate.ConfigError
        On a bad value, naming it as a suite file's field (``cases[0].steps[1].pedal``).
    RuntimeError
        If the drive could not run (a controller that breaks its contract, a non-finite
        state), saying why.
    """
    plant = load_plant(plant)
    if scenario is not None:
        if duration is not None or initial or steps or controller is not None:
            raise ConfigError("simulate: a scenario gives its own inputs and duration: give "
                              "scenario alone (with the plant)")
        return _scenario_run(plant, scenario)
    if duration is None:
        raise ConfigError("simulate: duration [s] of the drive is needed")
    key, obj, hold = _controller(controller)
    node = dict(node or {})
    if hold is not None:
        node.setdefault("holding_pressure", hold)
    if dt is not None:
        node["rate_hz"] = 1.0 / float(dt)
    data = {"name": "simulate", "plant": plant.source, "node": node, "controller": key,
            "offline": True,
            "cases": [{"name": "run", "duration": duration, "initial": dict(initial or {}),
                       "steps": [dict(s) for s in steps], "expect": []}]}
    suite = suite_from_dict(data, Path.cwd(), require_expectations=False)
    suite.powertrain = plant.powertrain
    if obj is not None:
        suite.controller = ("object", obj)
    try:
        record = run_case(suite, suite.cases[0])
    except CaseRunError as exc:
        raise RuntimeError(f"simulate: {exc}") from None
    return Run(plant, record)


def _scenario_run(plant, path):
    from ..control.shift_quality import shift_reports
    from ..model.run import run_scenario
    from ..model.scenario import load_scenario
    scenario = load_scenario(path)
    if scenario.gearbox.name != plant.name:
        raise ConfigError(f"scenario: {path} is for {scenario.gearbox.name}, not {plant.name}")
    result = run_scenario(scenario)
    record = result.as_columns()
    record["events"] = []
    record["shifts"] = shift_reports(record, scenario.gearbox)
    return Run(plant, record, name=Path(path).stem)
