"""Verdicts of a test case's expectations on its record (docs/testing.md).

A *record* is what a run of a case left: ``t`` [s] and the state's fields per tick (the run
CSV's columns: ``omega_<k>``, ``slip_<element>``, ``torque_<element>``, ``locked_<element>``,
``pressure_<element>``, and ``gear``, ``engine_speed``, ``vehicle_speed``,
``vehicle_acceleration``, ...), ``phase`` (the controller's shift phase per tick, where known),
``events`` (``(t, kind, from_gear, to_gear, message)`` of the controller: accepted, refused,
done, failed), ``step_times`` (when each step was applied, None if never) and ``shifts``
(:class:`~pgbox_sim.control.shift_quality.ShiftQuality` of each shift) and ``gearbox``.
"""
import math
from dataclasses import dataclass

import numpy as np

from ..analysis import stl
from ..analysis.stl import gear_margin
from ..control.shift_quality import WHERE_APPLICABLE, output_torque

FLARE_LIMIT_RAD_S = 10.0    # [rad/s] input above the higher synchronous speed: a flare
TIE_UP_FRACTION = 0.5       # output torque below the new gear's level by this part of it
SETTLE_S = 0.2              # [s] a shift's window runs this long past its end
#: named conditions that are an event of the record -> its kind
EVENT_KINDS = {"shift_failed": "failed", "shift_refused": "refused",
               "command_timeout": "command_timeout"}
#: GearboxState's array fields -> the record's column prefix
ARRAY_FIELDS = {"clutch_slip": "slip_", "clutch_torque": "torque_", "clutch_locked": "locked_",
                "clutch_pressure": "pressure_", "clutch_pressure_command": "pressure_command_",
                "clutch_fill": "fill_", "clutch_temperature": "temperature_"}


#: Per-element fields of the state, as the record's column prefixes (``slip_A``, ...).
ELEMENT_PREFIXES = ("slip_", "torque_", "locked_", "pressure_", "pressure_command_", "fill_",
                    "temperature_")
#: Fields of the state that are one number a tick (NaN where the plant has no such part).
PLAIN_FIELDS = ("gear", "shaft_torque", "input_torque", "load_torque", "engine_speed",
                "engine_torque", "turbine_speed", "vehicle_speed", "vehicle_acceleration",
                "atf_temperature", "vehicle_jerk", "half_shaft_torque", "wheel_speed",
                "tyre_slip")


def state_fields(gearbox):
    """Every state field name an expectation may take on a plant with `gearbox` (the record's
    columns: ``engine_speed``, ``slip_A``, ``omega_3``, and their dotted forms
    ``clutch_slip.A``, ``speed.3``), sorted."""
    names = set(PLAIN_FIELDS)
    names |= {f"omega_{i + 1}" for i in range(len(gearbox.inertia_names))}
    names |= {f"speed.{i + 1}" for i in range(len(gearbox.inertia_names))}
    names |= {p + c for p in ELEMENT_PREFIXES for c in gearbox.clutch_names}
    names |= {f"{base}.{c}" for base in ARRAY_FIELDS for c in gearbox.clutch_names}
    return sorted(names)


@dataclass
class Verdict:
    """The outcome of one expectation: pass or fail, and where and how it failed."""

    expectation: object          # suite_file.Expectation
    passed: bool
    message: str
    time: float = math.nan       # [s] of the first violation
    value: float = math.nan      # its value
    worst: float = math.nan      # the worst value over the window
    limit: str = ""
    gear: object = None          # the gear at the first violation (None: between gears)
    phase: str = ""              # the controller's shift phase then
    #: the signed margin in the expectation's unit: > 0 holds by that much, < 0 fails by that
    #: much (0: on its bound, holds); -inf where it failed with nothing to measure, +inf where
    #: a condition that never happened held (docs/testing.md#robustness)
    robustness: float = math.nan


def column(record, name):
    """The record's array of state field `name` (``engine_speed``, ``clutch_slip.TCC``,
    ``speed.<member>``); KeyError naming the fields there are if it has none."""
    if "." in name:
        base, _, element = name.partition(".")
        if base in ARRAY_FIELDS and ARRAY_FIELDS[base] + element in record:
            return np.asarray(record[ARRAY_FIELDS[base] + element], dtype=float)
        if base == "speed" and f"omega_{element}" in record:
            return np.asarray(record[f"omega_{element}"], dtype=float)
    elif name in record and name not in ("events", "step_times", "shifts", "phase", "gearbox"):
        return np.asarray(record[name], dtype=float)
    known = sorted(k for k in record if isinstance(record[k], np.ndarray))
    raise KeyError(f"{name!r} is not a field of the state (e.g. {', '.join(known[:12])})")


def _at(record, k):
    gear = record["gear"][k] if "gear" in record else math.nan
    phase = record["phase"][k] if "phase" in record and k < len(record["phase"]) else ""
    return (None if not np.isfinite(gear) else int(gear)), phase


def _window_mask(t, spec, start=0.0):
    lo = spec.get("from", start)
    hi = spec.get("to", math.inf)
    return (t >= lo - 1e-12) & (t <= hi + 1e-12)


def _limit_text(spec):
    return " and ".join(f"{k} {spec[k]:g}" for k in ("min", "max") if k in spec)


def _outside(values, spec):
    bad = np.zeros(values.shape, dtype=bool)
    if "min" in spec:
        bad |= values < spec["min"]
    if "max" in spec:
        bad |= values > spec["max"]
    return bad | ~np.isfinite(values)


def margins(values, spec):
    """Each sample's signed distance to the limits of `spec` ({min, max}): > 0 inside them,
    < 0 outside, -inf where not finite."""
    out = np.full(values.shape, np.inf)
    if "min" in spec:
        out = np.minimum(out, values - spec["min"])
    if "max" in spec:
        out = np.minimum(out, spec["max"] - values)
    return np.where(np.isfinite(values), out, -np.inf)


def _bound_robustness(values, spec, must_hold):
    """always: the worst sample's distance to the limits; never: the least distance by which a
    sample stays out of the range (a sample in it: minus how deep)."""
    if not values.size:
        return math.inf
    inside = margins(values, spec)
    if must_hold:
        return float(inside.min())
    inside = np.where(np.isfinite(values), inside, -np.inf)   # NaN is out of every range
    return float(-inside.max())


def _bound_check(exp, record, name, spec, must_hold):
    """always (must_hold) or never (a range it must never enter)."""
    t = np.asarray(record["t"])
    values = column(record, name)
    mask = _window_mask(t, spec)
    outside = _outside(values, spec)
    bad = mask & (outside if must_hold else ~outside)
    window = values[mask]
    rho = _bound_robustness(window, spec, must_hold)
    if "max" in spec and must_hold:
        worst = float(np.max(window)) if window.size else math.nan
    elif "min" in spec and must_hold:
        worst = float(np.min(window)) if window.size else math.nan
    else:
        worst = float(window[np.argmax(bad[mask])]) if bad.any() else math.nan
    limit = _limit_text(spec) if must_hold else "not " + _limit_text(spec)
    if not bad.any():
        return Verdict(exp, True, f"{name} held {limit}", worst=worst, limit=limit,
                       robustness=rho)
    k = int(np.argmax(bad))
    gear, phase = _at(record, k)
    return Verdict(exp, False, f"{name} = {values[k]:.6g} at t = {t[k]:.3f} s (limit {limit}; "
                               f"worst {worst:.6g})", time=float(t[k]), value=float(values[k]),
                   worst=worst, limit=limit, gear=gear, phase=phase, robustness=rho)


def _named(record, name, spec, margins=None):
    """(times, values) where named condition `name` holds; a flare's or a tie-up's margin
    [rad/s, or a part of the torque] in each shift, (request time, limit - excess), appended
    to `margins` where given."""
    t = np.asarray(record["t"])
    if name in EVENT_KINDS:   # an event the controller or the node reported
        times = [e[0] for e in record.get("events", ()) if e[1] == EVENT_KINDS[name]]
        return np.array(times), np.ones(len(times))
    # flare and tie-up, per shift between two forward gears, in its window (request to the
    # lock of the new gear, plus SETTLE_S)
    gearbox = record["gearbox"]
    w_in = np.asarray(record[f"omega_{gearbox.input_index + 1}"])
    w_out = np.asarray(record[f"omega_{gearbox.output_index + 1}"])
    t_out = output_torque(record, gearbox) if name == "tie_up" else None
    times, values = [], []
    for sh in record.get("shifts", ()):
        if sh.from_gear not in gearbox.gears or sh.to_gear not in gearbox.gears or \
                min(sh.from_gear, sh.to_gear) < 1:
            continue
        r_a, r_b = gearbox.ratio(sh.from_gear), gearbox.ratio(sh.to_gear)
        end = sh.request_time + (sh.shift_time if sh.completed else 2.0) + SETTLE_S
        k = (t >= sh.request_time) & (t <= end)
        above_sync = w_in[k] - np.maximum(r_a * w_out[k], r_b * w_out[k])
        if name == "flare":   # the input above the higher synchronous speed
            excess = above_sync
            limit = FLARE_LIMIT_RAD_S
        else:   # the output torque below the new gear's level in a shift that did not
            # flare: two elements holding at once (a flare's torque hole is not a tie-up)
            before = (t >= sh.request_time - 0.05) & (t < sh.request_time)
            level = float(np.mean(t_out[before])) * r_b / r_a if before.any() else 0.0
            if level <= 0.0:   # power-off: the drive is not pushing, nothing to tie up
                continue
            if above_sync.max(initial=0.0) > FLARE_LIMIT_RAD_S:
                continue
            excess = (level - t_out[k]) / level
            limit = TIE_UP_FRACTION
        hit = excess > limit
        if margins is not None and excess.size:
            margins.append((sh.request_time, limit - float(excess.max())))
        if hit.any():
            times.append(float(t[k][np.argmax(hit)]))
            values.append(float(excess.max()))
    order = np.argsort(times)
    return np.array(times)[order], np.array(values)[order]


def _never_rejected(exp, record):
    """``{never: command_rejected}``: no command the plant refused (:mod:`.rejections`)."""
    rej = record.get("rejected_commands")
    if rej is None or not rej.count:
        return Verdict(exp, True, "no command refused", limit="never command_rejected",
                       robustness=math.inf)
    t_all = np.asarray(record["t"])
    idx = int(np.searchsorted(t_all, rej.first_t).clip(0, len(t_all) - 1)) \
        if math.isfinite(rej.first_t) else 0
    gear, phase = _at(record, idx)
    return Verdict(exp, False, rej.text(), time=rej.first_t, value=float(rej.count),
                   worst=float(rej.count), limit="never command_rejected", gear=gear,
                   phase=phase, robustness=-float(rej.count))


def _never_named(exp, record, name, spec):
    if name == "command_rejected":
        return _never_rejected(exp, record)
    t_all = np.asarray(record["t"])
    margins = []
    times, values = _named(record, name, spec, margins)
    mask = _window_mask(times, spec) if times.size else np.array([], dtype=bool)
    if name in EVENT_KINDS:   # a count: +inf none, minus how many
        rho = -float(mask.sum()) if mask.any() else math.inf
    else:   # the worst shift's margin to the condition's limit
        kept = [m for t0, m in margins if _window_mask(np.array([t0]), spec)[0]]
        rho = min(kept) if kept else math.inf
    if not mask.any():
        return Verdict(exp, True, f"no {name}", limit=f"never {name}", robustness=rho)
    k = int(np.argmax(mask))
    idx = int(np.searchsorted(t_all, times[k]).clip(0, len(t_all) - 1))
    gear, phase = _at(record, idx)
    message = next((e[4] for e in record.get("events", ()) if e[0] == times[k]), "")
    return Verdict(exp, False, f"{name} at t = {times[k]:.3f} s"
                               + (f": {message}" if message else ""),
                   time=float(times[k]), value=float(values[k]), worst=float(values[mask].max()),
                   limit=f"never {name}", gear=gear, phase=phase, robustness=min(rho, -0.0))


def _within(exp, record, spec):
    t = np.asarray(record["t"])
    if "after_step" in spec:
        start = record["step_times"][spec["after_step"]]
        if start is None:
            return Verdict(exp, False, f"step {spec['after_step']} was never applied",
                           limit=f"within {spec['within']:g} s", robustness=-math.inf)
    else:
        start = 0.0   # the case starts at t = 0 (a ROS run's first state is one tick later)
    end = start + spec["within"]
    mask = (t >= start - 1e-12) & (t <= end + 1e-12)
    if "diagnostic" in spec:   # a diagnostic the controller reported, in the window
        want = spec["diagnostic"]
        found = [d for d in record.get("diagnostics", ())
                 if d[1] == want.get("level", d[1]) and d[2] == want.get("code", d[2])]
        what = " ".join(f"{k} {v}" for k, v in sorted(want.items())) or "any"
        limit = f"diagnostic {what} within {spec['within']:g} s of t = {start:.3f} s"
        tick = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        hit = [d for d in found if start - 1.5 * tick <= d[0] <= end + 1e-12]
        if hit:
            return Verdict(exp, True, f"{hit[0][1]} {hit[0][2]} at t = {hit[0][0]:.3f} s: "
                                      f"{hit[0][3]}", time=float(hit[0][0]), limit=limit,
                           robustness=float(len(hit)))
        k = int(np.searchsorted(t, end).clip(0, len(t) - 1))
        gear, phase = _at(record, k)
        seen = ", ".join(f"{d[2]} at {d[0]:.3f} s" for d in record.get("diagnostics", ()))
        return Verdict(exp, False, f"no diagnostic {what} by t = {end:.3f} s"
                                   + (f" (seen: {seen})" if seen else ""), time=float(end),
                       limit=limit, gear=gear, phase=phase, robustness=-math.inf)
    if "occurs" in spec:   # a named condition, at least once in the window
        times, _ = _named(record, spec["occurs"], spec)
        # from one tick before the step: a controller answers a request applied with the
        # state at t from the newest state it has (t - dt)
        tick = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        hit = times[(times >= start - 1.5 * tick) & (times <= end + 1e-12)] \
            if times.size else times
        limit = f"{spec['occurs']} within {spec['within']:g} s of t = {start:.3f} s"
        if hit.size:
            message = next((e[4] for e in record.get("events", ()) if e[0] == hit[0]), "")
            return Verdict(exp, True, f"{spec['occurs']} at t = {hit[0]:.3f} s"
                                      + (f": {message}" if message else ""),
                           time=float(hit[0]), limit=limit, robustness=float(hit.size))
        k = int(np.searchsorted(t, end).clip(0, len(t) - 1))
        gear, phase = _at(record, k)
        return Verdict(exp, False, f"no {spec['occurs']} by t = {end:.3f} s", time=float(end),
                       limit=limit, gear=gear, phase=phase, robustness=-math.inf)
    if "gear" in spec:
        values = np.asarray(record["gear"], dtype=float)
        ok = values == spec["gear"]
        what = f"gear {spec['gear']}"
        sample = gear_margin(values, spec["gear"])
    else:
        values = column(record, spec["field"])
        ok = ~_outside(values, spec)
        what = f"{spec['field']} {_limit_text(spec)}"
        sample = margins(values, spec)
    rho = float(sample[mask].max()) if mask.any() else -math.inf   # the best sample
    hit = mask & ok
    limit = f"{what} within {spec['within']:g} s of t = {start:.3f} s"
    if hit.any():
        k = int(np.argmax(hit))
        return Verdict(exp, True, f"{what} at t = {t[k]:.3f} s", time=float(t[k]),
                       value=float(values[k]), limit=limit, robustness=rho)
    k = int(np.searchsorted(t, end).clip(0, len(t) - 1))
    gear, phase = _at(record, k)
    seen = values[mask]
    worst = float(seen.max() if "max" not in spec else seen.min()) if seen.size else math.nan
    return Verdict(exp, False, f"not {what} by t = {end:.3f} s (at the end of the window "
                               f"{values[k]:.6g})", time=float(end), value=float(values[k]),
                   worst=worst, limit=limit, gear=gear, phase=phase, robustness=rho)


def power_on(record, shift, gearbox):
    """Whether the drive pushed into `shift`: the output torque's mean over the 50 ms before
    its request is positive (the drive turning the output forward)."""
    t = np.asarray(record["t"])
    before = (t >= shift.request_time - 0.05) & (t < shift.request_time)
    if not before.any():
        return False
    return float(np.mean(output_torque(record, gearbox)[before])) > 0.0


def _selected(shift, selector, gearbox, power_on=None):
    if "->" in str(selector):
        a, b = (gearbox.gear_by_label(p) for p in str(selector).split("->"))
        return shift.from_gear == a and shift.to_gear == b
    if selector == "all":
        return True
    up = shift_direction(shift, gearbox)
    if selector == "upshifts":
        return up == "up"
    if selector == "downshifts":
        return up == "down"
    return power_on is (selector == "power_on")


def shift_direction(shift, gearbox):
    """``up`` (to a lower ratio), ``down`` or ``other`` (from neutral, to reverse)."""
    if shift.from_gear is None or shift.from_gear not in gearbox.gears or \
            shift.to_gear not in gearbox.gears or min(shift.from_gear, shift.to_gear) < 1:
        return "other"
    ra, rb = abs(gearbox.ratio(shift.from_gear)), abs(gearbox.ratio(shift.to_gear))
    return "up" if rb < ra else "down"


def _metric(shift, name):
    if name.startswith("energy_"):
        element = name[len("energy_"):]
        return float(sum(shift.clutch_energy.values()) if element == "total"
                     else shift.clutch_energy.get(element, 0.0))
    return float(getattr(shift, name))


def _shifts(exp, record, spec, gearbox):
    chosen = [s for s in record.get("shifts", ())
              if _selected(s, spec["shifts"], gearbox,
                           power_on(record, s, gearbox) if "power" in str(spec["shifts"])
                           else None)]
    if not chosen:
        return Verdict(exp, False, f"no shift of {spec['shifts']!r} in the case",
                       limit=str(spec["shifts"]), robustness=-math.inf)
    closest = None   # (margin over the limit's size, margin) of the metric nearest its limit
    for name, limits in spec.items():
        if name == "shifts":
            continue
        values = np.array([_metric(s, name) for s in chosen])
        applies = np.isfinite(values) if name in WHERE_APPLICABLE else np.ones(len(values), bool)
        if not applies.any():
            return Verdict(exp, False, f"{name} applies to none of the {len(chosen)} shifts of "
                                       f"{spec['shifts']!r} (docs/metrics.md)",
                           limit=f"{name} {_limit_text(limits)}", robustness=-math.inf)
        rho = float(margins(values[applies], limits).min())   # the worst shift's
        size = max(abs(v) for v in limits.values()) or 1.0
        if closest is None or rho / size < closest[0]:
            closest = (rho / size, rho)
        bad = _outside(values, limits) & applies
        if bad.any():
            k = int(np.argmax(bad))
            s = chosen[k]
            seen = values[applies]
            worst = float(np.nanmax(seen) if "max" in limits else np.nanmin(seen))
            t = np.asarray(record["t"])
            idx = int(np.searchsorted(t, s.request_time).clip(0, len(t) - 1))
            gear, phase = _at(record, idx)
            return Verdict(exp, False, f"shift {s.label} at t = {s.request_time:.3f} s: {name} "
                                       f"= {values[k]:.6g} (limit {_limit_text(limits)}; worst "
                                       f"{worst:.6g} over {len(chosen)} shifts)",
                           time=float(s.request_time), value=float(values[k]), worst=worst,
                           limit=f"{name} {_limit_text(limits)}", gear=gear, phase=phase,
                           robustness=rho)
    return Verdict(exp, True, f"{len(chosen)} shifts within their limits",
                   limit=", ".join(f"{k} {_limit_text(v)}" for k, v in spec.items()
                                   if k != "shifts"), robustness=closest[1])


def _stl(exp, record):
    """``{stl: FORMULA}``: the formula's robustness at the run's first state
    (:mod:`pgbox_sim.analysis.stl`); where it fails, the worst state of its outermost window."""
    formula = exp.spec["formula"]
    t = np.asarray(record["t"])
    signals = {name: column(record, name) for name in sorted(formula.signals)}
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    judged = stl.evaluate(formula, signals, dt)
    rho = judged.robustness
    span = float(t[-1] - t[0]) if t.size else 0.0
    short = (f" (its horizon {formula.horizon:g} s runs past the run's {span:.3f} s: judged "
             f"on what was simulated)") if formula.horizon > span + 1e-9 else ""
    limit = f"stl {exp.spec['stl']}"
    if rho >= 0.0:
        return Verdict(exp, True, f"holds{short}", value=rho, worst=rho, limit=limit,
                       robustness=rho)
    k = judged.witness
    gear, phase = _at(record, k)
    return Verdict(exp, False, f"fails, worst at t = {t[k]:.3f} s{short}",
                   time=float(t[k]), value=rho, worst=rho, limit=limit, gear=gear, phase=phase,
                   robustness=rho)


def evaluate(expectation, record, gearbox):
    """The :class:`Verdict` of `expectation` on `record`; never raises on a record that lacks
    a field: that is a failed expectation naming the field."""
    spec = expectation.spec
    try:
        if expectation.kind == "always":
            return _bound_check(expectation, record, spec["always"], spec, True)
        if expectation.kind == "never":
            if "min" in spec or "max" in spec:
                return _bound_check(expectation, record, spec["never"], spec, False)
            return _never_named(expectation, record, spec["never"], spec)
        if expectation.kind == "within":
            return _within(expectation, record, spec)
        if expectation.kind == "stl":
            return _stl(expectation, record)
        return _shifts(expectation, record, spec, gearbox)
    except KeyError as exc:   # (its place is said beside the message, not in it)
        return Verdict(expectation, False, exc.args[0], robustness=-math.inf)
