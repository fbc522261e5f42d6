"""The shift-feel metrics (control/shift_quality.py, docs/metrics.md) against closed forms on
streams made here: a shift of the paper's box from its reference run, with a body acceleration
written over it whose peak-to-peak, jerk, dip, ringing and vibration dose are known."""
import math

import numpy as np
import pytest
from scipy import signal

from pgbox_sim.control.shift_quality import (FEEL_METRICS, METRICS, SHUFFLE_S, LiveShiftMeter,
                                             format_table, shift_quality, wd_weighting)
from pgbox_sim.model.run_csv import read_run_csv

from test_shift_quality import DATA, REQUEST_S, SETTLE_S, first_lock_time, raw_rows


@pytest.fixture(scope="module")
def upshift():
    """The reference 3->4 of the paper's box, held in 4th from its end to 3 s (its last state
    repeated: the shuffle is measured over the second after the lock)."""
    stream = read_run_csv(DATA / "upshift_3_4.ref.csv")
    t_lock = first_lock_time(raw_rows("upshift_3_4.ref.csv"), {"F1", "F4"}, REQUEST_S)
    t = stream["t"]
    dt = float(t[1] - t[0])
    more = np.arange(1, int(round((3.0 - t[-1]) / dt)) + 1)
    held = {k: np.concatenate([np.asarray(v), np.full(len(more), np.asarray(v)[-1])])
            for k, v in stream.items()}
    held["t"] = np.concatenate([t, t[-1] + dt * more])
    return held, t_lock


def with_acceleration(stream, a):
    out = dict(stream)
    out["vehicle_acceleration"] = np.asarray(a, float)
    return out


def test_peak_to_peak_jerk_and_a_dip_of_known_depth_and_width(six_speed, upshift):
    """a = 2 m/s^2 with a cosine dip of 1.2 m/s^2 over 0.2 s centred in the window: the
    peak-to-peak is the dip, the jerk peak the dip's steepest slope pi A / T, the hole's
    depth the dip and its width at half depth T / 2 (power-on: the box drives forward)."""
    stream, t_lock = upshift
    t = stream["t"]
    depth, width, centre = 1.2, 0.2, REQUEST_S + 0.1
    x = np.clip((t - centre) / width, -0.5, 0.5)
    a = 2.0 - depth * 0.5 * (1.0 + np.cos(2 * np.pi * x))
    q = shift_quality(with_acceleration(stream, a), six_speed, REQUEST_S, 3, 4)
    assert q.completed and t_lock + SETTLE_S > centre + width
    assert q.accel_peak_to_peak == pytest.approx(depth, rel=1e-6)
    assert q.jerk_vehicle_peak == pytest.approx(np.pi * depth / width, rel=2e-3)
    assert q.torque_hole == pytest.approx(depth, rel=1e-6)
    assert q.torque_hole_duration == pytest.approx(width / 2, abs=2e-3)


def test_a_downshift_has_no_torque_hole_and_a_flat_drive_none_of_depth(six_speed, upshift):
    stream, _ = upshift
    flat = with_acceleration(stream, np.full(len(stream["t"]), 1.5))
    q = shift_quality(flat, six_speed, REQUEST_S, 3, 4)
    assert q.torque_hole == 0.0 and q.torque_hole_duration == 0.0
    assert q.accel_peak_to_peak == pytest.approx(0.0, abs=1e-12)
    assert q.vdv == pytest.approx(0.0, abs=1e-9)   # W_d passes no constant
    down = shift_quality(flat, six_speed, REQUEST_S, 4, 3)
    assert math.isnan(down.torque_hole) and math.isnan(down.torque_hole_duration)


def test_the_ringing_after_the_lock_is_measured_as_written(six_speed, upshift):
    """A damped cosine at 4 Hz, damping ratio 0.12, 0.8 m/s^2, from the lock on a sloped
    line: its amplitude, frequency and damping ratio come back."""
    stream, t_lock = upshift
    t = stream["t"]
    f, zeta, amp = 4.0, 0.12, 0.8
    wn = 2 * np.pi * f / math.sqrt(1 - zeta ** 2)
    tau = np.clip(t - t_lock, 0.0, None)
    ring = amp * np.exp(-zeta * wn * tau) * np.cos(2 * np.pi * f * tau)
    a = 1.0 + 0.3 * t + np.where(t >= t_lock, ring, amp)
    assert t[-1] > t_lock + SHUFFLE_S
    q = shift_quality(with_acceleration(stream, a), six_speed, REQUEST_S, 3, 4)
    assert q.shuffle_frequency == pytest.approx(f, rel=1e-3)
    assert q.shuffle_decay == pytest.approx(zeta, rel=1e-2)
    assert q.shuffle_amplitude == pytest.approx(amp, rel=1e-2)


def test_vdv_of_a_sine_is_its_weighted_amplitude_to_the_fourth_root(six_speed, upshift):
    """VDV of A sin(2 pi f t) over a window T long is |W_d(f)| A (3 T / 8)^(1/4), the filter
    settled (started 2 s before the window), to 1 %. W_d at 1 Hz is 1.0 and at 8 Hz about
    0.25 (ISO 2631-1's table: 1.01 and 0.253)."""
    t = np.arange(0.0, 40.0, 1e-3)
    fs = 1000.0
    sos = wd_weighting(fs)
    gain = {f: abs(signal.sosfreqz(sos, worN=[f], fs=fs)[1][0]) for f in (1.0, 8.0)}
    assert gain[1.0] == pytest.approx(1.01, abs=0.02)
    assert gain[8.0] == pytest.approx(0.253, abs=0.01)
    # a stream of the paper's box long enough for the filter to settle: the run repeated
    stream, _ = upshift
    n = len(t)
    base = {k: np.resize(np.asarray(v), n) for k, v in stream.items()}
    base["t"] = t
    for name in [c for c in base if c.startswith("locked_")]:   # in 4th all the time
        base[name] = np.full(n, 1.0 if name in ("locked_F1", "locked_F4") else 0.0)
    amp, f = 0.5, 8.0
    a = amp * np.sin(2 * np.pi * f * t)
    q = shift_quality(with_acceleration(base, a), six_speed, 5.0, 3, 4, settle=5.0)
    window = 5.0   # [s] the lock (at once: in 4th) plus the settle time
    assert q.vdv == pytest.approx(gain[f] * amp * (3 * window / 8) ** 0.25, rel=0.01)


def test_the_live_meter_reports_what_the_offline_metrics_give(six_speed, upshift):
    stream, t_lock = upshift
    t = stream["t"]
    a = 1.0 + np.where(t >= t_lock, 0.5 * np.exp(-(t - t_lock)) * np.sin(25.0 * (t - t_lock)), 0)
    full = with_acceleration(stream, a)
    names = six_speed.clutch_names
    meter = LiveShiftMeter(six_speed)
    meter.request(REQUEST_S, 3, 4)
    report = None
    for k in range(len(t)):
        locked = [full[f"locked_{c}"][k] > 0.5 for c in names]
        gear = six_speed.gear_of(i for i, v in enumerate(locked) if v)
        report = report or meter.add(t[k], [full[f"omega_{i + 1}"][k] for i in range(8)],
                                     [full[f"slip_{c}"][k] for c in names],
                                     [full[f"torque_{c}"][k] for c in names], locked,
                                     full["load_torque"][k], gear, a[k])
    assert report is not None
    offline = shift_quality(full, six_speed, REQUEST_S, 3, 4)
    for name in FEEL_METRICS:
        assert getattr(report, name) == pytest.approx(getattr(offline, name), rel=1e-9,
                                                      nan_ok=True), name
    assert np.isfinite(report.shuffle_frequency)
    assert set(FEEL_METRICS) <= set(METRICS)
    table = "\n".join(format_table([report], list(names)))
    assert "shuffle" in table and "vdv" in table


def test_without_an_acceleration_the_feel_is_nan_and_the_table_as_before(six_speed, upshift):
    stream, _ = upshift
    q = shift_quality(stream, six_speed, REQUEST_S, 3, 4)
    assert all(math.isnan(getattr(q, name)) for name in FEEL_METRICS)
    assert "shuffle" not in "\n".join(format_table([q], list(six_speed.clutch_names)))
