"""Plots of a run: speeds, slips, clutch torques, pressures and lock states on one time axis;
for a car its speed, the body's acceleration and jerk (and, behind a driveline, the half-shaft
torque and the tyres' slip)."""
import numpy as np

from ..model.gearbox import shift_label
from ..model.run_csv import clutch_names

# legends right of the panels: the curves stay visible
LEGEND = dict(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0)


def plot_run(columns, out_path, title=None, pressures=None, shifts=(), gearbox=None):
    """Write a PNG of a run.

    Parameters
    ----------
    columns : dict
        ``{column: array}`` of the CSV contract (see :func:`pgbox_sim.model.run_csv.read_run_csv`).
    out_path : str or Path
        PNG file to write.
    title : str, optional
        Figure title.
    pressures : dict, optional
        ``{clutch: array [Pa]}`` on the same time axis; drawn in their own panel. Default: the
        ``pressure_<clutch>`` columns, if any (a bag has them, a run CSV does not).
    shifts : sequence of (float, int or None, int)
        ``(time [s], from_gear, to_gear)`` of shift requests, marked on every panel.
    gearbox : Gearbox, optional
        The run's gearbox: its member names label the speeds and its gear keys the shifts.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = columns["t"]
    if pressures is None:
        pressures = {c[len("pressure_"):]: v for c, v in columns.items()
                     if c.startswith("pressure_") and not c.startswith("pressure_command_")}
    commands = {c[len("pressure_command_"):]: v for c, v in columns.items()
                if c.startswith("pressure_command_")}
    clutches = clutch_names(columns)
    speeds = [c for c in columns if c.startswith("omega_")]
    car = "vehicle_speed" in columns and np.isfinite(columns["vehicle_speed"]).any()
    hot = "atf_temperature" in columns and np.isfinite(columns["atf_temperature"]).any()
    feel = car and "vehicle_acceleration" in columns and \
        np.isfinite(columns["vehicle_acceleration"]).any()
    driveline = "half_shaft_torque" in columns and np.isfinite(columns["half_shaft_torque"]).any()
    panels = ((5 if pressures else 4) + (2 if car else 0) + (1 if hot else 0) + (1 if feel else 0)
              + (1 if driveline else 0))
    fig, axes = plt.subplots(panels, 1, sharex=True, figsize=(11, 2.3 * panels + 1),
                             constrained_layout=True)
    ax = iter(axes)
    if car:   # the car: speed and gear; engine and turbine
        a = next(ax)
        a.plot(t, np.asarray(columns["vehicle_speed"]) * 3.6, "k", lw=1.2, label="vehicle")
        a.set_ylabel("speed [km/h]")
        if "gear" in columns:
            g = a.twinx()
            g.step(t, columns["gear"], where="post", color="tab:red", lw=1, label="gear")
            g.set_ylabel("gear", color="tab:red")
        a.legend(**LEGEND)
        a = next(ax)
        for c, label in (("engine_speed", "engine"), ("turbine_speed", "turbine (input)")):
            a.plot(t, columns[c], lw=1, label=label)
        if "slip_TCC" in columns:
            a.plot(t, columns["slip_TCC"], lw=1, label="TCC slip")
        a.set_ylabel("speed [rad/s]")
        a.legend(**LEGEND)
    if feel:   # the shift as felt: the body's acceleration, its jerk on a second axis
        a = next(ax)
        acc = np.asarray(columns["vehicle_acceleration"], float)
        a.plot(t, acc, "k", lw=1, label="acceleration")
        a.set_ylabel("acceleration [m/s²]")
        jerk = columns.get("vehicle_jerk")
        if jerk is None or not np.isfinite(jerk).any():
            jerk = np.gradient(acc, t)
        j = a.twinx()
        j.plot(t, jerk, color="tab:orange", lw=0.6, label="jerk")
        j.set_ylabel("jerk [m/s³]", color="tab:orange")
        a.legend(**LEGEND)
    if driveline:   # the half-shafts' torque and the tyres' slip
        a = next(ax)
        a.plot(t, columns["half_shaft_torque"], "k", lw=1, label="half-shafts")
        a.set_ylabel("torque at the wheels [N*m]")
        if "tyre_slip" in columns:
            s = a.twinx()
            s.plot(t, 100.0 * np.asarray(columns["tyre_slip"]), color="tab:green", lw=0.8)
            s.set_ylabel("tyre slip [%]", color="tab:green")
        a.legend(**LEGEND)
    a = next(ax)
    names = (list(gearbox.inertia_names) if gearbox is not None
             and len(gearbox.inertia_names) == len(speeds) else None)
    for k, c in enumerate(speeds):
        a.plot(t, columns[c], lw=1, label=names[k] if names else c.replace("omega_", "w"))
    a.set_ylabel("speed [rad/s]")
    a.legend(**LEGEND)
    a = next(ax)
    for c in clutches:
        a.plot(t, columns[f"slip_{c}"], lw=1, label=c)
    a.axhline(0.0, color="k", lw=0.5)
    a.set_ylabel("slip [rad/s]")
    a.legend(**LEGEND)
    a = next(ax)
    for c in clutches:
        a.plot(t, columns[f"torque_{c}"], lw=1, label=c)
    a.plot(t, columns["shaft_torque"], "k", lw=0.8, label="shaft My")
    a.set_ylabel("torque [N*m]")
    a.legend(**LEGEND)
    if pressures:
        a = next(ax)
        for k, (c, p) in enumerate(pressures.items()):
            color = f"C{k % 10}"
            a.plot(t, np.asarray(p) / 1e6, lw=1, color=color, label=c)
            if c in commands:   # the setpoint, dashed, where hydraulics make them differ
                a.plot(t, np.asarray(commands[c]) / 1e6, lw=0.8, ls="--", color=color)
        a.set_ylabel("pressure [MPa]" + ("  (dashed: setpoint)" if commands else ""))
        a.legend(**LEGEND)
    if hot:   # temperatures: the ATF's and each element's plates
        a = next(ax)
        a.plot(t, columns["atf_temperature"], "k", lw=1.2, label="ATF")
        for c in clutches:
            values = columns.get(f"temperature_{c}")
            if values is not None and np.isfinite(values).any():
                a.plot(t, values, lw=1, label=c)
        a.set_ylabel("temperature [°C]")
        a.legend(**LEGEND)
    a = next(ax)
    for j, c in enumerate(clutches):
        a.fill_between(t, j, j + 0.8 * columns[f"locked_{c}"], step="post", lw=0)
    a.set_yticks(np.arange(len(clutches)) + 0.4, clutches)
    for t_s, from_gear, to_gear in shifts:
        label = shift_label(from_gear, to_gear, gearbox)
        for panel in axes:
            panel.axvline(t_s, color="0.5", lw=0.6, ls="--", zorder=0)
        axes[0].annotate(label, (t_s, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(0, 2), textcoords="offset points", ha="center", va="bottom",
                         fontsize=7, color="0.3")
    a.set_ylabel("locked")
    a.set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
