"""Shift-quality metrics from the state stream (no ROS): offline on a CSV or bag, and live.

A *stream* is a mapping of column name to array with the names of the run CSV (docs/model.md
sec. 6): ``t``, ``omega_1..n``, ``slip_<clutch>``, ``torque_<clutch>``, ``locked_<clutch>``,
``load_torque``, and optionally ``pressure_<clutch>`` [Pa].

For each shift (from a request at time t_r to the gear B):

* ``shift_time`` [s]: t_r to the first sample whose locked set is gear B (the lock of the
  on-coming element; for a shift to neutral the release of the off-going one).
* ``clutch_energy`` [J]: per element, the integral of |torque * slip| over the window.
* output torque T_out = J_out * d(w_out)/dt + T_load [N*m], the torque the gearbox delivers
  to the output member (what the vehicle feels). Its deviation from a straight line between
  its mean over 50 ms before t_r and its mean over the last 50 ms of the window: ``torque_dev_peak``
  and ``torque_dev_rms`` [N*m].
* ``jerk_peak`` [rad/s^3]: the largest |d^2 w_out/dt^2| in the window.
* ``flare`` [rad/s]: how far the input speed rises above the higher of the two synchronous
  speeds r_A*w_out and r_B*w_out (0 if it never does).

The window runs from t_r to ``settle`` seconds after the shift ended (0.2 s by default), or to
the next request, or to the end of the data, whichever comes first.

Shift feel, from the body's acceleration a = ``vehicle_acceleration`` [m/s^2] (NaN where the
stream has none; docs/metrics.md gives the formulas):

* ``accel_peak_to_peak`` [m/s^2]: max a - min a over the window;
* ``jerk_vehicle_peak`` [m/s^3]: the largest |da/dt| over the window;
* ``torque_hole`` [m/s^2] and ``torque_hole_duration`` [s], power-on upshifts only: how far a
  dips below the lower of its levels before the request and at the window's end, and for how
  long it stays below half that depth (0 where it does not dip; NaN for other shifts);
* ``vdv`` [m/s^1.75]: the vibration dose value (int a_w^4 dt)^(1/4) over the window, a_w the
  acceleration weighted by ISO 2631-1's W_d (fore-and-aft, seated);
* ``shuffle_amplitude`` [m/s^2], ``shuffle_frequency`` [Hz], ``shuffle_decay`` (damping ratio)
  of the ringing of a about its trend in the :data:`SHUFFLE_S` after the lock.
"""
from collections import deque
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..model.gearbox import shift_label
from ..model.run_csv import clutch_names

SETTLE_S = 0.2   # [s] window after the end of a shift: the shaft's ringing belongs to it
MEAN_S = 0.05    # [s] averaging span of the output torque before and after
SHUFFLE_S = 1.0  # [s] after the lock in which the driveline's ringing is measured
FEEL_LEAD_S = 2.0   # [s] before the request the W_d weighting starts (at rest), to settle
#: The per-shift metrics by name (the sweeps' limits, the test bench's expectations).
FEEL_METRICS = ("accel_peak_to_peak", "jerk_vehicle_peak", "torque_hole", "torque_hole_duration",
                "vdv", "shuffle_amplitude", "shuffle_frequency", "shuffle_decay")
METRICS = ("shift_time", "torque_dev_peak", "torque_dev_rms", "jerk_peak", "flare",
           *FEEL_METRICS)
#: Metrics that apply to some shifts only: NaN elsewhere (the torque hole of a downshift, the
#: ringing's frequency and decay where no ringing was found), which a limit leaves out
WHERE_APPLICABLE = ("torque_hole", "torque_hole_duration", "shuffle_frequency", "shuffle_decay")
#: ISO 2631-1 W_d (horizontal, seated): band limits f1, f2 [Hz], the acceleration-velocity
#: transition f3, f4 [Hz] and its Q4
WD_BAND = (0.4, 100.0)
WD_TRANSITION = (2.0, 2.0, 0.63)


@dataclass
class ShiftQuality:
    """Metrics of one shift; units in the field comments."""

    from_gear: object            # gear id (None: unknown)
    to_gear: int
    request_time: float          # [s]
    shift_time: float            # [s] request to the target gear's locked set (nan: never)
    clutch_energy: dict = field(default_factory=dict)  # clutch -> [J]
    torque_dev_peak: float = float("nan")  # [N*m]
    torque_dev_rms: float = float("nan")   # [N*m]
    jerk_peak: float = float("nan")        # [rad/s^3]
    flare: float = float("nan")            # [rad/s]
    accel_peak_to_peak: float = float("nan")    # [m/s^2]
    jerk_vehicle_peak: float = float("nan")     # [m/s^3]
    torque_hole: float = float("nan")           # [m/s^2] depth
    torque_hole_duration: float = float("nan")  # [s]
    vdv: float = float("nan")                   # [m/s^1.75]
    shuffle_amplitude: float = float("nan")     # [m/s^2]
    shuffle_frequency: float = float("nan")     # [Hz]
    shuffle_decay: float = float("nan")         # damping ratio of the ringing

    @property
    def completed(self):
        return bool(np.isfinite(self.shift_time))

    @property
    def label(self):
        return shift_label(self.from_gear, self.to_gear)


def gear_series(stream, gearbox):
    """Gear id implied by the locked set at each sample (None where it is no gear)."""
    names = clutch_names(stream)
    idx = [gearbox.clutch_index(c) for c in names]
    masks = sum((np.asarray(stream[f"locked_{c}"]) > 0.5).astype(np.int64) << j
                for j, c in enumerate(names))
    # each locked set once (as a bit mask): a run has a few dozen of them in its thousands of
    # samples
    patterns, which = np.unique(masks, return_inverse=True)
    gears = [gearbox.gear_of(idx[j] for j in range(len(names)) if int(m) >> j & 1)
             for m in patterns]
    return [gears[k] for k in np.ravel(which)]


def output_torque(stream, gearbox):
    """T_out = J_out * d(w_out)/dt + T_load [N*m] at each sample; behind a driveline the load
    on the output is its shafts' torque (``half_shaft_torque`` over the final drive)."""
    t = np.asarray(stream["t"], float)
    w_out = np.asarray(stream[f"omega_{gearbox.output_index + 1}"], float)
    j_out = gearbox.inertia[gearbox.output_index]
    if gearbox.compliances and "half_shaft_torque" in stream:
        load = np.asarray(stream["half_shaft_torque"], float) / gearbox.compliances[0].torque_factor
    else:
        load = np.asarray(stream["load_torque"], float)
    return j_out * np.gradient(w_out, t) + load


def wd_weighting(fs):
    """ISO 2631-1's W_d weighting as a digital filter at sampling rate `fs` [Hz]: the band
    limits (second-order Butterworth high pass at f1, low pass at f2, left out where f2 is
    above the Nyquist frequency) and the transition (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2),
    each section by the bilinear transform s = 2 fs (z - 1)/(z + 1).

    Returns
    -------
    ndarray, shape (k, 6)
        Second-order sections ``[b0, b1, b2, 1, a1, a2]`` (scipy.signal's sos layout).
    """
    w1, w2 = (2.0 * np.pi * f for f in WD_BAND)
    f3, f4, q4 = WD_TRANSITION
    w3, w4 = 2.0 * np.pi * f3, 2.0 * np.pi * f4
    # analog sections (numerator, denominator), coefficients of s^2, s, 1
    sections = [((1.0, 0.0, 0.0), (1.0, np.sqrt(2.0) * w1, w1 * w1)),
                ((0.0, 1.0 / w3, 1.0), (1.0 / (w4 * w4), 1.0 / (q4 * w4), 1.0))]
    if w2 < np.pi * fs:
        sections.append(((0.0, 0.0, w2 * w2), (1.0, np.sqrt(2.0) * w2, w2 * w2)))
    k = 2.0 * fs
    sos = []
    for num, den in sections:
        b, a = ([c2 * k * k + c1 * k + c0, 2.0 * (c0 - c2 * k * k), c2 * k * k - c1 * k + c0]
                for c2, c1, c0 in (num, den))
        sos.append([*(v / a[0] for v in b), 1.0, a[1] / a[0], a[2] / a[0]])
    return np.array(sos)


def weighted(sos, x):
    """`x` through the sections `sos`, each started at rest on x[0] (the steady state of a
    constant input: what a weighting that ran before would hold)."""
    y = np.asarray(x, float).tolist()
    for b0, b1, b2, _, a1, a2 in sos.tolist():
        gain = (b0 + b1 + b2) / (1.0 + a1 + a2)
        u0 = y[0]
        z2 = (b2 - a2 * gain) * u0               # transposed direct form II, steady
        z1 = (b1 - a1 * gain) * u0 + z2
        for n, u in enumerate(y):
            v = b0 * u + z1
            z1 = b1 * u - a1 * v + z2
            z2 = b2 * u - a2 * v
            y[n] = v
    return np.array(y)


def _feel(q, t, a, i_before, i0, i1, lock_i, i_hard, upshift_on):
    """The shift-feel metrics of `q` from the body's acceleration `a` [m/s^2] at times `t`:
    the window i0:i1, its averaging span from i_before, the lock at lock_i (None: never),
    the data ending at i_hard; `upshift_on`: a power-on upshift (the torque hole's)."""
    win = slice(i0, i1)
    aw, tw = a[win], t[win]
    if aw.size < 3 or not np.isfinite(aw).all():
        return
    q.accel_peak_to_peak = float(aw.max() - aw.min())
    q.jerk_vehicle_peak = float(np.max(np.abs(np.gradient(a[i_before:i1], t[i_before:i1])
                                              [i0 - i_before:])))
    if upshift_on:
        level0 = float(np.mean(a[i_before:i0 + 1]))
        level1 = float(np.mean(aw[tw >= tw[-1] - MEAN_S]))
        depth = max(0.0, min(level0, level1) - float(aw.min()))
        q.torque_hole = depth
        below = aw < min(level0, level1) - 0.5 * depth
        q.torque_hole_duration = float(np.sum(np.diff(tw)[below[:-1]])) if depth > 0 else 0.0
    # W_d from rest FEEL_LEAD_S before the request (or the stream's start): settled by then
    i_lead = int(np.searchsorted(t, t[i0] - FEEL_LEAD_S - 1e-12))
    seg_t, seg_a = t[i_lead:i1], a[i_lead:i1]
    dt = float(np.median(np.diff(seg_t)))
    a_w = weighted(wd_weighting(1.0 / dt), seg_a)
    q.vdv = float(np.sum(a_w[i0 - i_lead:] ** 4) * dt) ** 0.25
    if lock_i is not None:
        end = min(float(t[lock_i]) + SHUFFLE_S, float(t[i_hard - 1]))
        j1 = int(np.searchsorted(t, end + 1e-12))
        _shuffle(q, t[lock_i:j1], a[lock_i:j1])


def _shuffle(q, t, a):
    """Amplitude, frequency and damping ratio of the ringing of `a` about its trend: a damped
    cosine on a straight line, c0 + c1 t + A exp(-s t) cos(w t + phi), fitted by least squares
    from the guesses its zero crossings and swings give (the guesses themselves where the fit
    does not converge)."""
    if t.size < 20:
        return
    tau = t - t[0]
    line = np.polyval(np.polyfit(tau, a, 1), tau)
    osc = a - line
    q.shuffle_amplitude = float(np.max(np.abs(osc)))
    cross = np.flatnonzero(np.signbit(osc[1:]) != np.signbit(osc[:-1]))
    if cross.size < 3:
        return
    half = float(np.mean(np.diff(tau[cross])))
    peaks = np.array([np.max(np.abs(osc[c0 + 1:c1 + 1])) for c0, c1 in zip(cross, cross[1:])])
    if not (peaks > 0).all():
        return
    mids = tau[(cross[:-1] + cross[1:]) // 2]
    decay = max(0.0, -float(np.polyfit(mids, np.log(peaks), 1)[0])) if peaks.size > 1 else 0.0
    omega = np.pi / half
    phase = np.pi / 2 - omega * float(tau[cross[0]])
    if osc[cross[0]] > 0.0:   # falling through zero at the first crossing
        phase += np.pi

    guess = np.array([line[0], (line[-1] - line[0]) / max(tau[-1], 1e-9),
                      peaks[0] * np.exp(decay * mids[0]), decay, omega, phase])
    fit = _fit_ringing(tau, a, guess)
    if fit is not None and 0.25 * omega < fit[4] < 4.0 * omega and 0.0 <= fit[3] < fit[4]:
        c0, c1, _, decay, omega, _ = fit
        q.shuffle_amplitude = float(np.max(np.abs(a - c0 - c1 * tau)))
    q.shuffle_frequency = float(omega / (2.0 * np.pi))
    q.shuffle_decay = float(decay / np.hypot(decay, omega))


def _fit_ringing(x, y, p, iterations=60):
    """Levenberg-Marquardt for c0 + c1 x + A exp(-s x) cos(w x + phi) from `p`; the fitted
    parameters, or None where it does not converge (numpy alone: scipy's optimizer would
    cost the live meter's process most of a second to import)."""
    def residual(p):
        e = np.exp(-p[3] * x)
        return p[0] + p[1] * x + p[2] * e * np.cos(p[4] * x + p[5]) - y
    with np.errstate(over="ignore", invalid="ignore"):   # a trial step may overflow: refused
        r = residual(p)
        cost, lam = float(r @ r), 1e-3
        for _ in range(iterations):
            e, arg = np.exp(-p[3] * x), p[4] * x + p[5]
            c, sn = e * np.cos(arg), e * np.sin(arg)
            J = np.column_stack([np.ones_like(x), x, c, -x * p[2] * c, -x * p[2] * sn,
                                 -p[2] * sn])
            JtJ, g = J.T @ J, J.T @ r
            while True:
                try:
                    step = np.linalg.solve(JtJ + lam * np.diag(np.diag(JtJ) + 1e-12), -g)
                except np.linalg.LinAlgError:
                    return None
                trial = p + step
                r_trial = residual(trial)
                new = float(r_trial @ r_trial)
                if np.isfinite(new) and new <= cost:
                    break
                lam *= 4.0
                if lam > 1e12:
                    return p if np.isfinite(p).all() else None
            done = cost - new <= 1e-12 * max(cost, 1e-300)
            p, r, cost, lam = trial, r_trial, new, max(lam / 3.0, 1e-12)
            if done:
                break
    return p if np.isfinite(p).all() else None


def shift_quality(stream, gearbox, request_time, from_gear, to_gear, window_end=None,
                  settle=SETTLE_S):
    """Metrics of the shift requested at `request_time` [s]; see the module docstring.

    Parameters
    ----------
    stream : mapping of str to array
    gearbox : Gearbox
    request_time : float
        [s]
    from_gear, to_gear : int
        Gear ids (from_gear may be None if unknown).
    window_end : float, optional
        [s] hard end of the window (the next request).
    settle : float
        [s] window after the shift ended.

    Returns
    -------
    ShiftQuality
    """
    return _shift_quality(stream, gearbox, _Series(stream, gearbox), request_time, from_gear,
                          to_gear, window_end, settle)


class _Series:
    """What every shift of a stream reads over the whole stream, made once for all of them:
    the times, the gear at each sample, the output torque [N*m] and the output's jerk
    [rad/s^3] (these two when first asked: a window too short for them asks for none)."""

    def __init__(self, stream, gearbox):
        self.stream, self.gearbox = stream, gearbox
        self.t = np.asarray(stream["t"], float)
        self.gears = gear_series(stream, gearbox)
        self.w_out = np.asarray(stream[f"omega_{gearbox.output_index + 1}"], float)

    @cached_property
    def output_torque(self):
        return output_torque(self.stream, self.gearbox)

    @cached_property
    def jerk(self):
        return np.gradient(np.gradient(self.w_out, self.t), self.t)


def _shift_quality(stream, gearbox, series, request_time, from_gear, to_gear, window_end,
                   settle):
    t, gears = series.t, series.gears
    hard_end = t[-1] if window_end is None else min(window_end, t[-1])
    i0 = int(np.searchsorted(t, request_time - 1e-12))
    i_hard = int(np.searchsorted(t, hard_end + 1e-12))
    lock_i = next((i for i in range(i0, i_hard) if gears[i] == to_gear), None)
    q = ShiftQuality(from_gear, to_gear, float(request_time), float("nan"))
    if lock_i is not None:
        q.shift_time = float(t[lock_i] - request_time)
        end = min(t[lock_i] + settle, hard_end)
    else:
        end = hard_end
    i1 = int(np.searchsorted(t, end + 1e-12))
    if i1 - i0 < 3:
        return q
    win = slice(i0, i1)
    tw = t[win]
    for c in clutch_names(stream):
        power = np.abs(np.asarray(stream[f"torque_{c}"], float)[win] *
                       np.asarray(stream[f"slip_{c}"], float)[win])  # [W]
        q.clutch_energy[c] = float(np.trapezoid(power, tw))
    t_out = series.output_torque
    before = (t >= request_time - MEAN_S) & (t <= request_time)
    after = (t >= end - MEAN_S) & (t <= end)
    level0 = t_out[before].mean() if before.any() else t_out[i0]
    level1 = t_out[after].mean()
    ref = level0 + (level1 - level0) * (tw - tw[0]) / (tw[-1] - tw[0])
    dev = t_out[win] - ref
    q.torque_dev_peak = float(np.max(np.abs(dev)))
    q.torque_dev_rms = float(np.sqrt(np.mean(dev ** 2)))
    w_out = series.w_out
    q.jerk_peak = float(np.max(np.abs(series.jerk[win])))
    w_in = np.asarray(stream[f"omega_{gearbox.input_index + 1}"], float)[win]
    ratios = (_ratio(gearbox, from_gear), _ratio(gearbox, to_gear))
    syncs = [r * w_out[win] for r in ratios if r is not None]
    if syncs:
        q.flare = float(max(0.0, np.max(w_in - np.maximum.reduce(syncs))))
    if "vehicle_acceleration" in stream:
        upshift_on = (None not in ratios and min(from_gear, to_gear) >= 1
                      and abs(ratios[1]) < abs(ratios[0]) and level0 > 0.0)
        i_before = int(np.flatnonzero(before)[0]) if before.any() else i0
        _feel(q, t, np.asarray(stream["vehicle_acceleration"], float), min(i_before, i0), i0,
              i1, lock_i, i_hard, upshift_on)
    return q


def find_shifts(stream, gearbox):
    """Shifts in a stream with no request records: ``[(start_time, from_gear, to_gear)]``.

    A shift is a change between two gears of the table in the locked-set sequence. Its start
    is the first sample after the previous gear was reached at which a pressure of an element
    of the shift left its value there (with ``pressure_*`` columns, as in a bag), else the first
    change of lock state (a CSV has no pressures: the torque phase before it is not counted).
    """
    t = np.asarray(stream["t"], float)
    gears = gear_series(stream, gearbox)
    names = clutch_names(stream)
    have_p = all(f"pressure_{c}" in stream for c in names)
    shifts, prev, prev_i = [], None, 0
    for i, g in enumerate(gears):
        if g is None or g == prev:
            continue
        if prev is not None:
            moving = sorted(gearbox.gears[prev] ^ gearbox.gears[g])
            start = None
            if have_p:
                for j in moving:
                    p = np.asarray(stream[f"pressure_{gearbox.clutch_names[j]}"], float)
                    changed = np.flatnonzero(np.abs(p[prev_i:i + 1] - p[prev_i]) > 1.0e3)
                    if changed.size:
                        k = prev_i + int(changed[0])
                        start = k if start is None else min(start, k)
            if start is None:
                start = next(k for k in range(prev_i + 1, i + 1) if gears[k] != prev)
            shifts.append((float(t[start]), prev, g))
        prev, prev_i = g, i
    return shifts


def shift_reports(stream, gearbox, requests=None, settle=SETTLE_S):
    """Metrics of every shift of a stream.

    Parameters
    ----------
    requests : list of (float, int or None, int), optional
        ``(request_time [s], from_gear, to_gear)`` as recorded by a controller; found from the
        stream with :func:`find_shifts` when not given.

    Returns
    -------
    list of ShiftQuality
    """
    requests = find_shifts(stream, gearbox) if requests is None else sorted(requests)
    series = _Series(stream, gearbox) if requests else None
    out = []
    for k, (t_r, a, b) in enumerate(requests):
        nxt = requests[k + 1][0] if k + 1 < len(requests) else None
        out.append(_shift_quality(stream, gearbox, series, t_r, a, b, nxt, settle))
    return out


#: The shift-feel columns of :func:`format_table`: (metric, heading, unit, format)
FEEL_COLUMNS = (("accel_peak_to_peak", "a_pp", "[m/s2]", "6.2f"),
                ("jerk_vehicle_peak", "jerk_v", "[m/s3]", "7.1f"),
                ("torque_hole", "hole", "[m/s2]", "6.2f"),
                ("vdv", "vdv", "[m/s^1.75]", "10.3f"),
                ("shuffle_amplitude", "shuffle", "[m/s2]", "7.3f"),
                ("shuffle_frequency", "f_sh", "[Hz]", "5.2f"),
                ("shuffle_decay", "zeta", "", "5.3f"))


def format_table(reports, clutches):
    """The shift-quality table as text lines; the shift-feel columns where any shift has
    them (a plant with a vehicle)."""
    feel = any(np.isfinite(q.accel_peak_to_peak) for q in reports)
    head = (f"{'shift':>6} {'t_req':>7} {'time':>6} " +
            " ".join(f"{'E_' + c:>7}" for c in clutches) +
            f" {'Tdev_pk':>8} {'Tdev_rms':>8} {'jerk_pk':>9} {'flare':>6}")
    units = (f"{'':>6} {'[s]':>7} {'[s]':>6} " + " ".join(f"{'[J]':>7}" for _ in clutches) +
             f" {'[N*m]':>8} {'[N*m]':>8} {'[rad/s3]':>9} {'[r/s]':>6}")
    if feel:
        widths = [max(int(fmt.split(".")[0]), len(unit)) for _, _, unit, fmt in FEEL_COLUMNS]
        head += "".join(f" {name:>{w}}" for (_, name, _, _), w in zip(FEEL_COLUMNS, widths))
        units += "".join(f" {unit:>{w}}" for (_, _, unit, _), w in zip(FEEL_COLUMNS, widths))
    lines = [head, units]
    for q in reports:
        took = f"{q.shift_time:6.3f}" if q.completed else f"{'FAIL':>6}"
        line = (f"{q.label:>6} {q.request_time:7.3f} {took} " +
                " ".join(f"{q.clutch_energy.get(c, float('nan')):7.0f}" for c in clutches) +
                f" {q.torque_dev_peak:8.0f} {q.torque_dev_rms:8.0f} {q.jerk_peak:9.0f}"
                f" {q.flare:6.1f}")
        if feel:
            line += "".join(f" {getattr(q, metric):>{w}.{fmt.split('.')[1]}}"
                            for (metric, _, _, fmt), w in zip(FEEL_COLUMNS, widths))
        lines.append(line)
    return lines


class LiveShiftMeter:
    """Shift quality from a live state stream, one sample at a time.

    Keeps the samples from shortly before the newest request (bounded: at most
    ``max_window`` seconds), and reports a shift when its window has passed.

    Parameters
    ----------
    gearbox : Gearbox
    max_window : float
        [s] longest window kept; a shift not ended by then is reported as not completed.
    """

    def __init__(self, gearbox, max_window=5.0, settle=SETTLE_S):
        self.gearbox, self.max_window, self.settle = gearbox, max_window, settle
        self._cols = (["t"] + [f"omega_{i + 1}" for i in range(len(gearbox.inertia_names))] +
                      [f"{k}_{c}" for k in ("slip", "torque", "locked")
                       for c in gearbox.clutch_names] + ["load_torque", "vehicle_acceleration",
                                                         "half_shaft_torque"])
        self._feel = False   # whether the stream has the body's acceleration
        self._rows = deque()
        self._request = None   # (t, from, to)
        self._ended_at = None  # [s] time the target gear was first seen

    def request(self, t, from_gear, to_gear):
        """A shift was requested at `t` [s]; returns the report of an unfinished previous one."""
        done = self._report(window_end=t) if self._request is not None else None
        self._request, self._ended_at = (t, from_gear, to_gear), None
        return done

    def add(self, t, speeds, slips, torques, locked, load_torque, gear,
            acceleration=float("nan"), half_shaft_torque=float("nan")):
        """One state sample (with the body's `acceleration` [m/s^2] and the driveline's
        `half_shaft_torque` [N*m] where the plant has them); returns a :class:`ShiftQuality`
        when a shift's window ends (with an acceleration: :data:`SHUFFLE_S` after the lock,
        for the shuffle)."""
        # a flat tuple: the locked flags become numbers in the report's array
        self._rows.append((t, *speeds, *slips, *torques, *locked, load_torque, acceleration,
                           half_shaft_torque))
        self._feel = acceleration == acceleration
        keep_from = (self._request[0] if self._request else t) - FEEL_LEAD_S - 1e-9
        while self._rows and self._rows[0][0] < keep_from:
            self._rows.popleft()
        if self._request is None:
            return None
        if self._ended_at is None and gear == self._request[2]:
            self._ended_at = t
        wait = max(self.settle, SHUFFLE_S) if self._feel else self.settle
        if (self._ended_at is not None and t >= self._ended_at + wait) or \
                t - self._request[0] >= self.max_window:
            return self._report()
        return None

    def _report(self, window_end=None):
        t_r, a, b = self._request
        self._request = None
        data = np.array(self._rows, float)
        stream = {c: data[:, k] for k, c in enumerate(self._cols)}
        if not self._feel:
            del stream["vehicle_acceleration"]
        if not np.isfinite(stream["half_shaft_torque"]).all():
            del stream["half_shaft_torque"]
        return shift_quality(stream, self.gearbox, t_r, a, b, window_end=window_end,
                             settle=self.settle)


def _ratio(gearbox, gear):
    if gear is None or gear not in gearbox.gears:
        return None
    r = gearbox.ratio(gear)
    return None if r is None or not np.isfinite(r) else r
