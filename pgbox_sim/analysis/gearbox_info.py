"""``pgbox-sim info``: the tables a transmission engineer looks at first, for any gearbox file.

Each gear's closed elements and ratio, the step to the next gear and the spread; the shift
matrix (off-going > on-coming elements of every pair of gears, and the kind of shift); the
static torque of every element and planetary-set member per unit input torque in each gear; the
slip speed of every element per unit input speed in each gear (which elements over-speed where).
"""
from ..model import gear_analysis as ga
from ..model.driveline import first_mode

KIND_MARK = {ga.SINGLE_SWAP: "S", ga.DOUBLE_SWAP: "D", ga.FREEWHEEL_SHIFT: "F",
             ga.ENGAGE: "E", ga.RELEASE: "r", ga.NOT_POSSIBLE: "-"}


def gear_order(gearbox):
    """Gears in the order of a gear table: N, forward 1..n with their variants, reverses."""
    fwd = gearbox.forward_gears
    variants = sorted(g for g in gearbox.gears if g not in fwd and g > 0)
    reverse = sorted((g for g in gearbox.gears if g < 0), reverse=True)
    order = [g for g in (0,) if g in gearbox.gears] + fwd + variants + reverse
    return order


def info(gearbox):
    """Everything :func:`format_info` prints, as plain data (what ``--json`` writes).

    Returns
    -------
    dict
        ``name``, ``elements`` (name, kind, members), ``gears`` (key, closed, ratio, step),
        ``spread``, ``shifts`` (from, to, kind, off_going, on_coming), ``static_torque`` and
        ``slip_speed`` per gear key.
    """
    names, label = gearbox.clutch_names, gearbox.label
    steps, spread = ga.steps_and_spread(gearbox)
    order = gear_order(gearbox)
    gears = []
    for g in order:
        ratio = gearbox.ratio(g)
        gears.append(dict(gear=label(g), closed=[names[i] for i in sorted(gearbox.gears[g])],
                          ratio=ratio, step=steps.get(g)))
        if gearbox.compliances and g != 0:   # a driveline: its first mode in the gear
            gears[-1]["first_mode"] = first_mode(gearbox, g)
            if gearbox.lockup:   # and with the converter's lock-up clutch open
                gears[-1]["first_mode_open"] = first_mode(gearbox, g, lockup=False)
    shifts = []
    for (a, b), s in ga.shift_matrix(gearbox).items():
        shifts.append(dict(**{"from": label(a), "to": label(b)}, kind=s.kind,
                           off_going=[names[i] for i in s.off_going],
                           on_coming=[names[i] for i in s.on_coming]))
    torque, slip = {}, {}
    for g in order:
        st = ga.static_torques(gearbox, g)
        if st is not None:
            torque[label(g)] = dict(elements=dict(zip(names, st["elements"].tolist())),
                                    members=st["members"], output=st["output"])
            slip[label(g)] = dict(zip(names, ga.slip_speeds(gearbox, g).tolist()))
    elements = [dict(name=n, kind=k, members=[gearbox.inertia_names[j] for j in m])
                for n, k, m in zip(names, gearbox.clutch_kinds, gearbox.clutch_members)]
    return dict(name=gearbox.name, elements=elements, gears=gears, spread=spread,
                shifts=shifts, static_torque=torque, slip_speed=slip)


def format_info(gearbox):
    """The tables of :func:`info` as lines of text."""
    data = info(gearbox)
    names = gearbox.clutch_names
    kinds = ", ".join(f"{e['name']} {e['kind'].replace('_', '-')}" for e in data["elements"])
    shaft = f"shaft {'-'.join(gearbox.shaft_names)}" if gearbox.shaft_names else "no shaft"
    out = [f"{gearbox.name}: {len(gearbox.inertia_names)} members, "
           f"{len(gearbox.set_names)} planetary sets, {shaft}; elements: {kinds}", "",
           f"{'gear':<5} {'closed':<14} {'ratio':>8} {'step':>6}"]
    for g in data["gears"]:
        ratio = "free" if g["ratio"] is None else f"{g['ratio']:.4f}"
        step = "" if g["step"] is None else f"{g['step']:.3f}"
        mode, open_ = g.get("first_mode"), g.get("first_mode_open")
        shuffle = f"  first mode {mode[0]:.2f} Hz, damping {mode[1]:.3f}" if mode else ""
        if mode and open_:
            shuffle += f" (lock-up open: {open_[0]:.2f} Hz, {open_[1]:.3f})"
        out.append(f"{g['gear']:<5} {' '.join(g['closed']) or '-':<14} {ratio:>8} {step:>6}"
                   f"{shuffle}")
    out.append(f"spread {data['spread']:.3f}")
    keys = [g["gear"] for g in data["gears"]]
    cell = {(s["from"], s["to"]): s for s in data["shifts"]}
    width = max(8, *(len(_shift_cell(s)) + 1 for s in data["shifts"]))
    out += ["", "shift matrix (row: from, column: to; off-going>on-coming, "
                "S single swap, D double swap, F freewheel shift, E engage, r release, "
                "- not possible):",
            f"{'':<5}" + "".join(f"{k:>{width}}" for k in keys)]
    for a in keys:
        row = "".join(f"{'.' if a == b else _shift_cell(cell[(a, b)]):>{width}}" for b in keys)
        out.append(f"{a:<5}" + row)
    out += ["", "static torque per unit input torque [N*m/N*m] (elements: opposing positive "
                "slip; output: the balancing load):",
            f"{'gear':<5}" + "".join(f"{n:>8}" for n in names) + f"{'output':>9}"]
    for key, st in data["static_torque"].items():
        out.append(f"{key:<5}" + "".join(f"{st['elements'][n]:8.3f}" for n in names)
                   + f"{st['output']:9.3f}")
    out += ["", "torques on the planetary-set members per unit input torque (sun / ring / "
                "carrier):", f"{'gear':<5}" + "".join(f"{s:>24}" for s in gearbox.set_names)]
    for key, st in data["static_torque"].items():
        cells = []
        for s in gearbox.set_names:
            m = st["members"][s]
            cells.append("/".join("  gnd" if m[r] is None else f"{m[r]:5.2f}"
                                  for r in ("sun", "ring", "carrier")))
        out.append(f"{key:<5}" + "".join(f"{c:>24}" for c in cells))
    out += ["", "element slip per unit input speed [rad/s per rad/s] (0: closed):",
            f"{'gear':<5}" + "".join(f"{n:>8}" for n in names)]
    for key, sl in data["slip_speed"].items():
        out.append(f"{key:<5}" + "".join(f"{sl[n]:8.3f}" for n in names))
    return out


def _shift_cell(shift):
    mark = KIND_MARK[shift["kind"]]
    if shift["kind"] == ga.NOT_POSSIBLE:
        return mark
    return f"{''.join(shift['off_going']) or '0'}>{''.join(shift['on_coming']) or '0'} {mark}"
