"""The run CSV contract: one row per step, ``t, omega_1..n, slip_*, torque_*, locked_*,
shaft_torque, input_torque, load_torque`` (docs/model.md, "Scenario files and the run CSV").

The columns follow the gearbox (its inertias and clutches), so a run of any box has its own
header; readers take the clutch names from the ``locked_<clutch>`` columns.
"""
import numpy as np


def csv_columns(gearbox):
    """Header of the run CSV: t, omega_*, slip_*, torque_*, locked_*, shaft/input/load torque."""
    return run_columns(len(gearbox.inertia_names), gearbox.clutch_names)


def run_columns(nw, cl):
    """The run CSV's columns for `nw` inertias and clutches named `cl`."""
    return (["t"] + [f"omega_{i}" for i in range(1, nw + 1)] + [f"slip_{c}" for c in cl]
            + [f"torque_{c}" for c in cl] + [f"locked_{c}" for c in cl]
            + ["shaft_torque", "input_torque", "load_torque"])


#: Columns a run of a powertrain with parts adds after those of its gearbox.
POWERTRAIN_COLUMNS = ("engine_speed", "turbine_speed", "vehicle_speed", "vehicle_acceleration",
                      "pump_torque", "turbine_torque", "pedal", "brake", "grade",
                      "torque_reduction", "vehicle_jerk", "half_shaft_torque", "wheel_speed",
                      "tyre_slip")


def powertrain_columns(powertrain):
    """The extra columns of a powertrain run: engine and turbine speed [rad/s], vehicle speed
    [m/s] and acceleration [m/s^2], converter torques [N*m], the inputs, the driveline's
    vehicle jerk [m/s^3], half-shaft torque [N*m], wheel speed [rad/s] and tyre slip (NaN
    where the plant has no such part: PowertrainSimulator.driveline_outputs), and per element with
    hydraulics its setpoint and actual pressure [Pa] and fill fraction (empty without parts);
    with a thermal section the ATF's temperature and each plate's [degC]."""
    if not powertrain.has_parts:
        return []
    names = [powertrain.gearbox.clutch_names[i] for i in
             sorted(powertrain.gearbox.clutch_index(n) for n in powertrain.actuators)]
    return (list(POWERTRAIN_COLUMNS) + [f"pressure_command_{c}" for c in names]
            + [f"pressure_{c}" for c in names] + [f"fill_{c}" for c in names]
            + thermal_columns(powertrain))


def thermal_columns(powertrain):
    """``atf_temperature`` and ``temperature_<element>`` per plate model [degC] (none without
    a thermal section), plates in the gearbox's element order."""
    th = powertrain.thermal
    if th is None:
        return []
    return ["atf_temperature"] + [f"temperature_{c}" for c in plate_order(powertrain)]


def plate_order(powertrain):
    """The elements with a plate model, in the gearbox's element order."""
    names = powertrain.gearbox.clutch_names
    return sorted(powertrain.thermal.plates, key=names.index)


def clutch_names(columns):
    """Clutch names of a run's columns (``locked_<clutch>``), in column order."""
    return [c[len("locked_"):] for c in columns if c.startswith("locked_")]


def read_run_csv(path):
    """Read a run CSV into ``{column: array}``; raise ValueError on a malformed file."""
    with open(path) as f:
        header = [h.strip() for h in f.readline().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.shape[1] != len(header):
        raise ValueError(f"{path}: {len(header)} header fields but {data.shape[1]} data columns")
    cols = {h: data[:, i] for i, h in enumerate(header)}
    if np.any(np.diff(cols["t"]) <= 0):
        raise ValueError(f"{path}: time column not strictly increasing")
    return cols
