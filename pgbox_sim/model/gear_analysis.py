"""What a transmission engineer reads off a gear table first, computed from the topology alone:
the ratio of each gear, the steps and the spread, the shift matrix, the static torque of every
element and planetary-set member per unit input torque (the paper's Table 1, generalised) and
every element's slip speed per unit input speed.

Static torques are those of a steady state with a rigid shaft: unit input torque, the output
held by the load that balances it (no acceleration, no losses). A redundant locked set (a
brake beside a freewheel) takes the minimum-norm split, as in the model.
"""
from dataclasses import dataclass

import numpy as np

from .gearbox import GEAR_NEUTRAL

SINGLE_SWAP = "single swap"
DOUBLE_SWAP = "double swap"
FREEWHEEL_SHIFT = "freewheel shift"
ENGAGE = "engage"          # from neutral: only on-coming elements
RELEASE = "release"        # to neutral: only off-going elements
NOT_POSSIBLE = "not possible"


@dataclass(frozen=True)
class ShiftKind:
    """How gear `from_gear` becomes `to_gear`: off-going and on-coming element indices, split
    into friction elements and one-way clutches, and the kind (one of the module constants)."""

    from_gear: int
    to_gear: int
    off_going: tuple
    on_coming: tuple
    kind: str

    @property
    def possible(self):
        return self.kind != NOT_POSSIBLE


def shift_kind(gearbox, from_gear, to_gear):
    """Classify the shift `from_gear` -> `to_gear` of `gearbox` (see :class:`ShiftKind`).

    * single swap: one friction element out, one in (no freewheel changes);
    * double swap: two out, two in;
    * freewheel shift: a one-way clutch goes out or comes in, with at most one friction element
      changing the other way (3HP22 1->2: apply the 2nd brake, the freewheel frees itself);
    * engage / release: from / to neutral (no torque to hand over: the elements of the old gear
      that neutral does not keep are released, those of the new gear applied);
    * not possible: anything else (the example controller refuses it).
    """
    a, b = gearbox.gears[from_gear], gearbox.gears[to_gear]
    off, on = tuple(sorted(a - b)), tuple(sorted(b - a))
    free = gearbox.free_direction
    off_f = [i for i in off if not free[i]]
    on_f = [i for i in on if not free[i]]
    off_w = [i for i in off if free[i]]
    on_w = [i for i in on if free[i]]
    if from_gear == to_gear:
        kind = NOT_POSSIBLE
    elif from_gear == GEAR_NEUTRAL:   # nothing carries torque yet: apply what the gear needs
        kind = ENGAGE
    elif to_gear == GEAR_NEUTRAL:     # the torque goes away: release (and set neutral's own)
        kind = RELEASE
    elif (off_w or on_w) and len(off_w) + len(on_w) == 1 and \
            ((off_w and not off_f and len(on_f) <= 1) or (on_w and not on_f and len(off_f) <= 1)):
        kind = FREEWHEEL_SHIFT
    elif off_w or on_w:
        kind = NOT_POSSIBLE
    elif len(off_f) == 1 and len(on_f) == 1:
        kind = SINGLE_SWAP
    elif len(off_f) == 2 and len(on_f) == 2:
        kind = DOUBLE_SWAP
    else:
        kind = NOT_POSSIBLE
    return ShiftKind(from_gear, to_gear, off, on, kind)


def shift_matrix(gearbox):
    """:class:`ShiftKind` of every ordered pair of different gears, as a dict keyed by
    ``(from_gear, to_gear)``."""
    gears = sorted(gearbox.gears)
    return {(a, b): shift_kind(gearbox, a, b) for a in gears for b in gears if a != b}


def steps_and_spread(gearbox):
    """Steps between adjacent forward gears (ratio_n / ratio_n+1) and the spread
    (ratio of 1st / ratio of the top gear); ``(dict gear -> step to the next, spread)``."""
    fwd = gearbox.forward_gears
    ratios = {g: gearbox.ratio(g) for g in fwd}
    steps = {g: ratios[g] / ratios[h] for g, h in zip(fwd, fwd[1:])}
    spread = ratios[fwd[0]] / ratios[fwd[-1]] if len(fwd) > 1 else 1.0
    return steps, spread


def static_torques(gearbox, gear):
    """Steady-state torques per unit input torque in `gear` (rigid shaft, balanced load).

    Returns
    -------
    dict
        ``elements``: torque of each element [N*m per N*m of input], opposing positive slip
        (0 for an open one); ``members``: per planetary set, the torques the set exerts on its
        sun, ring and carrier; ``output``: the load that balances unit input torque (the ratio);
        ``shaft``: the shaft torque (0 without a shaft). None for a gear that leaves more
        than one degree of freedom (neutral).
    """
    closed = sorted(gearbox.gears[gear])
    if gearbox.rigid_speed_basis(closed).shape[1] != 1:
        return None
    C = gearbox.constraints                   # (nsets, nw): C w = 0
    nsets, nw = C.shape
    D = gearbox.element_rows                  # (nc, nw): slip = D w
    ext_in = np.zeros(nw)
    ext_in[gearbox.input_index] = 1.0
    ext_out = np.zeros(nw)
    ext_out[gearbox.output_index] = -1.0      # the load acts against the output
    cols = [C.T, D[closed].T, ext_out[:, None]]
    if gearbox.shaft_names:
        a, b = (gearbox.inertia_names.index(n) for n in gearbox.shaft_names)
        h = np.zeros(nw)
        h[a], h[b] = 1.0, -1.0
        cols.append(h[:, None])
    # balance on every inertia: ext_in + load*ext_out - C^T lam - D_L^T T - h My = 0
    A = np.hstack(cols)
    A[:, :nsets + len(closed)] *= -1.0
    if gearbox.shaft_names:
        A[:, -1] *= -1.0
    x, *_ = np.linalg.lstsq(A, -ext_in, rcond=None)
    lam, T_L, load = x[:nsets], x[nsets:nsets + len(closed)], x[nsets + len(closed)]
    elements = np.zeros(gearbox.n_clutches)
    elements[closed] = T_L
    members = {}
    for s, set_name in enumerate(gearbox.set_names):
        members[set_name] = {role: float(-C[s, j] * lam[s]) if j is not None else None
                             for role, j in gearbox.set_members[s].items()}
    return dict(elements=elements, members=members, output=float(load),
                shaft=float(x[-1]) if gearbox.shaft_names else 0.0)


def slip_speeds(gearbox, gear):
    """Slip of every element per unit input speed in `gear` (rigid shaft); None for neutral."""
    basis = gearbox.rigid_speed_basis(gearbox.gears[gear])
    if basis.shape[1] != 1:
        return None
    q = basis[:, 0] / (gearbox.input_row @ basis[:, 0])
    return gearbox.G @ q
