"""Score a run against a reference run (the limits of the reference's ``compare.py``, copied in test/data).

Limits for a real-time run at dt = 1 ms:

* speeds: max |omega error| over all inertias and samples <= 0.2 % of the reference's max |omega|;
* transitions: every lock/unlock of the reference (first sample in the new state) paired with the
  nearest same-kind transition of the same clutch within 100 ms, and within 1 ms of it; no
  missing or extra transitions;
* clutch torques (where the reference peak exceeds 1 N*m): RMS error <= 0.5 % of the peak;
* shaft torque: RMS error <= 0.5 % and max error <= 3 % of the peak.

Torque metrics leave out the samples within 2 samples of any transition of either run. A run on
another time grid is interpolated linearly onto the reference grid.
"""
from dataclasses import dataclass, field

import numpy as np

from ..model.run_csv import clutch_names

SPEED_TOL_PCT = 0.2
TRANSITION_TOL_S = 1e-3
MATCH_WINDOW_S = 0.1
TORQUE_RMS_TOL_PCT = 0.5
SHAFT_RMS_TOL_PCT = 0.5
SHAFT_MAX_TOL_PCT = 3.0
GUARD_SAMPLES = 2
RATED_PEAK_NM = 1.0  # clutches whose reference torque never exceeds this are not rated


def transitions(t, locked):
    """Lock (0->1) and unlock (1->0) instants [(t, kind)], t the first sample in the new state."""
    state = np.asarray(locked) > 0.5
    idx = np.flatnonzero(state[1:] != state[:-1]) + 1
    return [(float(t[i]), "lock" if state[i] else "unlock") for i in idx]


def _pair(ref, sim, window):
    """Greedy nearest same-kind pairing: (pairs [(t_ref, t_sim, kind)], missing, extra)."""
    used, pairs, missing = set(), [], []
    for t_ref, kind in ref:
        options = [(abs(ts - t_ref), j) for j, (ts, ks) in enumerate(sim)
                   if ks == kind and j not in used and abs(ts - t_ref) <= window]
        if not options:
            missing.append((t_ref, kind))
            continue
        _, j = min(options)
        used.add(j)
        pairs.append((t_ref, sim[j][0], kind))
    extra = [s for j, s in enumerate(sim) if j not in used]
    return pairs, missing, extra


@dataclass
class Score:
    """Figures of a comparison; :attr:`passed` when every limit holds."""

    speed_err_pct: float = 0.0
    worst_transition_ms: float = 0.0
    missing: list = field(default_factory=list)
    extra: list = field(default_factory=list)
    torque_rms_pct: dict = field(default_factory=dict)  # clutch -> RMS error % of peak
    shaft_rms_pct: float = 0.0
    shaft_max_pct: float = 0.0

    @property
    def passed(self):
        return (self.speed_err_pct <= SPEED_TOL_PCT
                and abs(self.worst_transition_ms) <= TRANSITION_TOL_S * 1e3 + 1e-6
                and not self.missing and not self.extra
                and all(v <= TORQUE_RMS_TOL_PCT for v in self.torque_rms_pct.values())
                and self.shaft_rms_pct <= SHAFT_RMS_TOL_PCT
                and self.shaft_max_pct <= SHAFT_MAX_TOL_PCT)

    def summary(self):
        """One line with the worst figures."""
        tq = max(self.torque_rms_pct.values(), default=0.0)
        return (f"{'PASS' if self.passed else 'FAIL'} speed {self.speed_err_pct:.3f}% "
                f"worst transition {self.worst_transition_ms:+.2f} ms, {len(self.missing)} missing, "
                f"{len(self.extra)} extra; torque RMS worst {tq:.3f}%; shaft RMS "
                f"{self.shaft_rms_pct:.3f}% max {self.shaft_max_pct:.2f}%")


def score(ref, sim, clutches=None):
    """Compare run `sim` against reference `ref` (both ``{column: array}``).

    Parameters
    ----------
    ref, sim : dict
        Columns of the CSV contract (see :func:`pgbox_sim.model.run_csv.read_run_csv`).
    clutches : sequence of str, optional
        Clutch names; by default taken from the reference's ``locked_*`` columns.

    Returns
    -------
    Score
    """
    if clutches is None:
        clutches = clutch_names(ref)
    t_ref, t_sim = ref["t"], sim["t"]
    same = t_ref.size == t_sim.size and np.max(np.abs(t_ref - t_sim)) < 1e-9
    inside = np.ones(t_ref.size, bool) if same else (
        (t_ref >= t_sim[0] - 1e-12) & (t_ref <= t_sim[-1] + 1e-12))
    tm = t_ref[inside]

    def sim_on_grid(col):
        return sim[col] if same else np.interp(tm, t_sim, sim[col])

    out = Score()
    speed_cols = [c for c in ref if c.startswith("omega_")]
    w_ref = np.vstack([ref[c][inside] for c in speed_cols])
    w_sim = np.vstack([sim_on_grid(c) for c in speed_cols])
    out.speed_err_pct = 100.0 * np.max(np.abs(w_sim - w_ref)) / np.max(np.abs(w_ref))

    keep = np.ones(tm.size, bool)
    for c in clutches:
        tr_ref = transitions(t_ref, ref[f"locked_{c}"])
        tr_sim = transitions(t_sim, sim[f"locked_{c}"])
        pairs, missing, extra = _pair(tr_ref, tr_sim, MATCH_WINDOW_S)
        out.missing += [(c, *x) for x in missing]
        out.extra += [(c, *x) for x in extra]
        for t_r, t_s, _ in pairs:
            if abs(t_s - t_r) * 1e3 >= abs(out.worst_transition_ms):
                out.worst_transition_ms = (t_s - t_r) * 1e3
        for t_tr, _ in tr_ref + tr_sim:
            i = int(np.searchsorted(tm, t_tr - 1e-12))
            keep[max(0, i - GUARD_SAMPLES):i + GUARD_SAMPLES + 1] = False
    if keep.sum() < 2:
        keep[:] = True

    for c in clutches:
        tq_ref = ref[f"torque_{c}"][inside]
        peak = np.max(np.abs(tq_ref))
        if peak <= RATED_PEAK_NM:
            continue
        err = (sim_on_grid(f"torque_{c}") - tq_ref)[keep]
        out.torque_rms_pct[c] = 100.0 * np.sqrt(np.mean(err ** 2)) / peak
    y_ref = ref["shaft_torque"][inside]
    peak = max(np.max(np.abs(y_ref)), 1e-12)
    err = (sim_on_grid("shaft_torque") - y_ref)[keep]
    out.shaft_rms_pct = 100.0 * np.sqrt(np.mean(err ** 2)) / peak
    out.shaft_max_pct = 100.0 * np.max(np.abs(err)) / peak
    return out
