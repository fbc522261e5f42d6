"""Gearbox files: reading and checking the YAML description of a gearbox (docs/model.md section 7).

Every failure raises :class:`~pgbox_sim.model.validate.ConfigError` naming the file, the field
(a dotted path such as ``planetary_sets[2].k``) and the value.
"""
from pathlib import Path

import numpy as np

from .config_files import config_path
from .gearbox import (GEAR_NEUTRAL, GEAR_VARIANT_BASE, GROUND, RANK_TOL, Compliance,
                      FrictionLaw, Gearbox, TorqueCharacteristic, gear_id, variant_of)
from .validate import (ConfigError, load_yaml_file, mapping, name, non_negative, number, positive,
                       sequence)


TEETH_K_TOL = 5e-4  # relative agreement of a set's k with its tooth counts
RATIO_TOL = 1e-3    # relative agreement of a gear's nominal ratio with the topology's


def gearbox_path(spec, base_dir=None):
    """The file of gearbox `spec`: a path (relative to `base_dir` if given and the path is
    relative), or the name of a bundled box (``zf_8hp70``: ``config/gearboxes/zf_8hp70.yaml``)
    or powertrain (``zf_8hp70_car``: ``config/powertrains/zf_8hp70_car.yaml``).

    A spec that is neither an existing file nor a bundled name is returned as the path it
    names, so that reading it fails with that path in the message.
    """
    path = Path(spec)
    if base_dir is not None and not path.is_absolute():
        path = Path(base_dir) / path
    if path.is_file():
        return path
    if path.suffix == "" and Path(spec).name == str(spec):
        for folder in ("gearboxes", "powertrains"):
            bundled = config_path(folder, f"{spec}.yaml")
            if bundled.is_file():
                return bundled
    return path


def bundled_gearboxes():
    """Names of the gearbox files in ``config/gearboxes/`` (``six_speed``, ``zf_8hp70``, ...)."""
    return sorted(p.stem for p in config_path("gearboxes").glob("*.yaml"))


def load_gearbox(path):
    """Load and check a gearbox YAML file.

    Parameters
    ----------
    path : str or Path
        The gearbox file (schema: docs/model.md section 7), or the name of a bundled box
        (see :func:`gearbox_path`).

    Returns
    -------
    Gearbox

    Raises
    ------
    ConfigError
        If the file is missing, is not YAML, or describes an invalid or singular topology; the
        message names the file, the field and the value.
    """
    path = gearbox_path(path)
    return load_yaml_file(path, "gearbox file", gearbox_from_dict)


#: Sections of a gearbox file that describe the powertrain around it (read by
#: :mod:`pgbox_sim.model.powertrain`; the gearbox alone ignores them).
POWERTRAIN_SECTIONS = ("engine", "converter", "hydraulics", "vehicle", "sensors", "thermal",
                       "driveline")


def gearbox_from_dict(data, augment=None):
    """Build a :class:`Gearbox` from a loaded YAML mapping (see :func:`load_gearbox`).

    `augment` (used by the powertrain): ``{drive: inertia name the input torque acts on,
    auxiliary: [element names outside the gear table], lockup: [element names locked for
    ratios], extra_torques: [{inertia name: direction}, ...]}``.
    """
    mapping(data, "gearbox", required=("inertias", "planetary_sets", "input", "output",
                                       "clutches", "friction", "gears",
                                       "input_torque_characteristic"),
            optional=("name", "shaft", "generalized_speeds", *POWERTRAIN_SECTIONS))
    names, inertia = _inertias(data["inertias"])
    index = {n: i for i, n in enumerate(names)}

    def member(value, field, housing=False):
        """Index of inertia `value`; with `housing`, None for the housing ``ground``."""
        if housing and value == GROUND:
            return None
        if value not in index:
            known = ", ".join(names) + (f" or {GROUND}" if housing else "")
            raise ConfigError(f"{field}: unknown member {value!r} (known: {known})")
        return index[value]

    set_names, set_members, C = _planetary_sets(data["planetary_sets"], len(names), member)
    nsets, nw = C.shape
    if nw - nsets < 1:
        raise ConfigError(f"planetary_sets: {nsets} constraints on {nw} inertias leave no freedom")
    if np.linalg.matrix_rank(C, tol=RANK_TOL * np.abs(C).max()) < nsets:
        raise ConfigError("planetary_sets: the constraints are dependent (a set repeats others)")

    input_index = member(data["input"], "input")
    output_index = member(data["output"], "output")
    shaft = data.get("shaft")
    shaft_members = ()
    stiffness = damping = 0.0
    if shaft is not None:
        mapping(shaft, "shaft", required=("from", "to", "stiffness", "damping"))
        shaft_members = (member(shaft["from"], "shaft.from"), member(shaft["to"], "shaft.to"))
        if shaft_members[0] == shaft_members[1]:
            raise ConfigError(f"shaft: joins inertia {shaft['from']!r} to itself")
        stiffness = positive(shaft["stiffness"], "shaft.stiffness")
        damping = non_negative(shaft["damping"], "shaft.damping")

    preferred = [input_index, *shaft_members, output_index]
    if data.get("generalized_speeds") is not None:
        chosen = [member(v, f"generalized_speeds[{i}]")
                  for i, v in enumerate(sequence(data["generalized_speeds"], "generalized_speeds"))]
        generalized = _check_generalized(C, chosen)
    else:
        generalized = _choose_generalized(C, preferred)
    S = _speed_map(C, generalized)
    M = S.T @ np.diag(inertia) @ S

    clutch_names, kinds, members, c_F, free, D = _clutches(data["clutches"], nw, member)
    G = D @ S
    for i, row in enumerate(G):
        if np.max(np.abs(row)) < RANK_TOL:
            raise ConfigError(f"clutches[{i}] ({clutch_names[i]}): its slip is identically zero "
                              "(the planetary sets already tie its members together)")
    if shaft_members:
        shaft_row = S[shaft_members[0]] - S[shaft_members[1]]
        shaft_names = (names[shaft_members[0]], names[shaft_members[1]])
    else:
        shaft_row = np.zeros(S.shape[1])
        shaft_names = ()

    friction = _friction(data["friction"])
    gears, ratios, keys = _gears(data["gears"], clutch_names)
    characteristic = _characteristic(data["input_torque_characteristic"])
    for arr in (inertia, C, S, M, c_F, G, D, shaft_row):
        arr.setflags(write=False)
    gearbox = Gearbox(
        name=str(data.get("name", "gearbox")), inertia_names=names, inertia=inertia,
        constraints=C, set_names=set_names, set_members=set_members,
        generalized=tuple(generalized), S=S, M=M,
        clutch_names=clutch_names, clutch_kinds=kinds, clutch_members=members, c_F=c_F,
        free_direction=free, G=G, element_rows=D,
        shaft_names=shaft_names, shaft_row=shaft_row, stiffness=stiffness, damping=damping,
        input_index=input_index, output_index=output_index, friction=friction, gears=gears,
        nominal_ratios=ratios, input_characteristic=characteristic, gear_keys=keys,
        **_augmentation(augment, index, clutch_names, S))
    _check_gears(gearbox)
    return gearbox


def _augmentation(augment, index, clutch_names, S):
    """The Gearbox fields of a powertrain around the box (see :func:`gearbox_from_dict`)."""
    if not augment:
        return {}
    rows = []
    for torque in augment.get("extra_torques", ()):
        row = np.zeros(len(index))
        for member, direction in torque.items():
            row[index[member]] = direction
        row.setflags(write=False)
        rows.append(row)
    compliances = []
    for spec in augment.get("compliances", ()):
        a, b = index[spec["from"]], index[spec["to"]]
        row = S[a] - S[b]
        row.setflags(write=False)
        compliances.append(Compliance(name=spec["name"], members=(spec["from"], spec["to"]),
                                      row=row, stiffness=float(spec["stiffness"]),
                                      damping=float(spec["damping"]),
                                      torque_factor=float(spec.get("torque_factor", 1.0))))
    names = [c.name for c in compliances]
    rates = tuple(names.index(r) + 1 if r is not None else -1
                  for r in augment.get("extra_rates", [None] * len(rows)))
    return dict(drive_index=index[augment["drive"]] if augment.get("drive") else None,
                auxiliary=tuple(clutch_names.index(c) for c in augment.get("auxiliary", ())),
                lockup=tuple(clutch_names.index(c) for c in augment.get("lockup", ())),
                extra_torque_rows=tuple(rows), compliances=tuple(compliances),
                load_index=index[augment["load"]] if augment.get("load") else None,
                extra_rates=rates)


def _inertias(items):
    sequence(items, "inertias", min_len=1)
    names, values = [], []
    for i, item in enumerate(items):
        mapping(item, f"inertias[{i}]", required=("name", "inertia"), optional=("stand_in",))
        nm = name(item["name"], f"inertias[{i}].name")
        if nm in names:
            raise ConfigError(f"inertias[{i}].name: duplicate inertia {nm!r}")
        if nm == GROUND:
            raise ConfigError(f"inertias[{i}].name: {GROUND!r} is the housing (speed 0), not an "
                              "inertia; name the member otherwise")
        names.append(nm)
        values.append(positive(item["inertia"], f"inertias[{i}].inertia"))
        if "stand_in" in item and not non_negative(item["stand_in"], f"inertias[{i}].stand_in") \
                < values[-1]:
            raise ConfigError(f"inertias[{i}].stand_in: {item['stand_in']!r} is not below the "
                              f"member's inertia {item['inertia']!r} (it is the part of it that "
                              "stands in for a vehicle)")
    return tuple(names), np.array(values)


def _planetary_sets(items, nw, member):
    sequence(items, "planetary_sets")
    rows, set_names, members = [], [], []
    for i, item in enumerate(items):
        field = f"planetary_sets[{i}]"
        mapping(item, field, required=("sun", "ring", "carrier"),
                optional=("name", "k", "teeth", "pinions"))
        roles = ("sun", "ring", "carrier")
        named = [item[r] for r in roles]
        for r in roles:
            if not isinstance(item[r], str):
                raise ConfigError(f"{field}.{r}: expected a member name, got {item[r]!r}")
        twice = next((r for j, r in enumerate(roles) if named[j] in named[:j]), None)
        if twice is not None:
            raise ConfigError(f"{field}.{twice}: names member {item[twice]!r} twice; sun, ring "
                              "and carrier are three different members")
        sun, ring, carrier = (member(item[r], f"{field}.{r}", housing=True) for r in roles)
        k = _set_ratio(item, field)
        row = np.zeros(nw)
        for j, coef in ((sun, 1.0), (ring, -k), (carrier, -(1.0 - k))):
            if j is not None:   # the housing's speed is 0: its term drops out
                row[j] += coef
        rows.append(row)
        set_names.append(str(item.get("name", f"set{i + 1}")))
        members.append(dict(sun=sun, ring=ring, carrier=carrier))
    if not rows:
        return (), (), np.zeros((0, nw))
    return tuple(set_names), tuple(members), np.vstack(rows)


def _set_ratio(item, field):
    """Willis k of a set: from ``teeth`` (single pinion -z_r/z_s, double +z_r/z_s) or ``k``;
    where both are given they must agree to 5e-4 relative, and the teeth are used."""
    if "teeth" not in item and "k" not in item:
        raise ConfigError(f"{field}: give k or teeth: {{sun, ring}}")
    k = number(item["k"], f"{field}.k") if "k" in item else None
    if "teeth" in item:
        teeth = mapping(item["teeth"], f"{field}.teeth", required=("sun", "ring"))
        z = {}
        for part in ("sun", "ring"):
            value = teeth[part]
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{field}.teeth.{part}: expected a whole number of teeth >= 1, "
                                  f"got {value!r}")
            z[part] = value
        pinions = item.get("pinions", "single")
        if pinions not in ("single", "double"):
            raise ConfigError(f"{field}.pinions: expected single or double, got {pinions!r}")
        if pinions == "single" and z["ring"] <= z["sun"]:
            raise ConfigError(f"{field}.teeth: ring {z['ring']} must have more teeth than sun "
                              f"{z['sun']}")
        from_teeth = (-1.0 if pinions == "single" else 1.0) * z["ring"] / z["sun"]
        if k is not None and abs(k - from_teeth) > TEETH_K_TOL * abs(from_teeth):
            raise ConfigError(f"{field}.k: k = {item['k']!r} disagrees with teeth "
                              f"{z['ring']}/{z['sun']} ({pinions} pinion: k = {from_teeth:.6g})")
        k = from_teeth
    elif "pinions" in item:
        raise ConfigError(f"{field}.pinions: only with teeth (k already carries the sign)")
    if abs(k - 1.0) < 1e-12 or abs(k) < 1e-12:
        raise ConfigError(f"{field}.k: k = {k!r} makes the set degenerate "
                          "(k = 1 ties sun to ring, k = 0 ties sun to carrier)")
    return k


def _check_generalized(C, chosen):
    nsets, nw = C.shape
    if len(set(chosen)) != len(chosen) or len(chosen) != nw - nsets:
        raise ConfigError(f"generalized_speeds: need {nw - nsets} different inertias "
                          f"(inertias minus planetary sets), got {len(chosen)}")
    dependent = [j for j in range(nw) if j not in chosen]
    if dependent and np.linalg.matrix_rank(C[:, dependent]) < nsets:
        raise ConfigError("generalized_speeds: these speeds are not independent "
                          "(the others cannot be solved from them)")
    return list(chosen)


def _choose_generalized(C, preferred):
    """Greedy independent set: the dependent speeds are picked from the non-preferred first."""
    nsets, nw = C.shape
    order = [j for j in range(nw) if j not in preferred] + list(dict.fromkeys(reversed(preferred)))
    dependent = []
    for j in order:
        if len(dependent) == nsets:
            break
        if np.linalg.matrix_rank(C[:, dependent + [j]]) > len(dependent):
            dependent.append(j)
    return [j for j in range(nw) if j not in dependent]


def _speed_map(C, generalized):
    nsets, nw = C.shape
    dependent = [j for j in range(nw) if j not in generalized]
    S = np.zeros((nw, len(generalized)))
    S[generalized, np.arange(len(generalized))] = 1.0
    if dependent:
        S[dependent] = -np.linalg.solve(C[:, dependent], C[:, generalized])
    return S


def _clutches(items, nw, member):
    """Friction clutches and brakes, and one-way clutches: names, kinds, members, c_F [m^3],
    free direction (+1/-1 one-way, 0 friction) and the slip rows over the inertia speeds."""
    sequence(items, "clutches", min_len=1)
    names, kinds, members, c_F, free, rows = [], [], [], [], [], []
    for i, item in enumerate(items):
        field = f"clutches[{i}]"
        kind = item.get("kind") if isinstance(item, dict) else None
        if kind == "one_way":
            mapping(item, field, required=("name", "kind", "free"),
                    optional=("inertias", "inertia"))
        else:
            mapping(item, field, required=("name", "kind", "c_F"),
                    optional=("inertias", "inertia"))
        nm = name(item["name"], f"{field}.name")
        if nm in names:
            raise ConfigError(f"{field}.name: duplicate clutch {nm!r}")
        if kind not in ("clutch", "brake", "one_way"):
            raise ConfigError(f"{field}.kind: expected 'clutch', 'brake' or 'one_way', "
                              f"got {kind!r}")
        row = np.zeros(nw)
        if ("inertias" in item) == ("inertia" in item):
            raise ConfigError(f"{field}: give inertias: [a, b] (between two members) or "
                              "inertia: a (to the housing), not both")
        if "inertias" in item:
            pair = sequence(item["inertias"], f"{field}.inertias", min_len=2)
            if len(pair) != 2:
                raise ConfigError(f"{field}.inertias: an element joins exactly 2 members, "
                                  f"got {pair!r}")
            if pair[0] == pair[1]:
                raise ConfigError(f"{field}.inertias: {nm!r} joins member {pair[0]!r} to itself")
            ends = [member(v, f"{field}.inertias[{j}]", housing=True) for j, v in enumerate(pair)]
        else:
            ends = [member(item["inertia"], f"{field}.inertia"), None]
        if kind == "brake" and ends[1] is not None:
            raise ConfigError(f"{field}: a brake holds one member to the housing; give "
                              f"inertia: a (or kind: clutch between two members)")
        if kind == "clutch" and None in ends:
            raise ConfigError(f"{field}: a clutch joins two members; to the housing it is "
                              "kind: brake")
        if ends[0] is None:   # [ground, a]: slip = 0 - w_a
            row[ends[1]] = -1.0
        else:
            row[ends[0]] = 1.0
            if ends[1] is not None:
                row[ends[1]] = -1.0
        members.append(tuple(j for j in ends if j is not None))
        if kind == "one_way":
            direction = {"positive": 1, "negative": -1}.get(item["free"])
            if direction is None:
                raise ConfigError(f"{field}.free: expected positive or negative (the slip "
                                  f"direction it lets pass), got {item['free']!r}")
            free.append(direction)
            c_F.append(0.0)
        else:
            free.append(0)
            c_F.append(positive(item["c_F"], f"{field}.c_F"))
        names.append(nm)
        kinds.append(kind)
        rows.append(row)
    return (tuple(names), tuple(kinds), tuple(members), np.array(c_F), tuple(free),
            np.vstack(rows))


def _friction(data):
    mapping(data, "friction", required=("mu_static", "mu_dynamic", "radius", "slip_threshold"))
    mu_d = mapping(data["mu_dynamic"], "friction.mu_dynamic", required=("a", "b", "c"))
    law = FrictionLaw(
        mu_static=positive(data["mu_static"], "friction.mu_static"),
        a=non_negative(mu_d["a"], "friction.mu_dynamic.a"),
        b=non_negative(mu_d["b"], "friction.mu_dynamic.b"),
        c=non_negative(mu_d["c"], "friction.mu_dynamic.c"),
        radius=positive(data["radius"], "friction.radius"),
        slip_threshold=positive(data["slip_threshold"], "friction.slip_threshold"))
    if law.a + law.b <= 0.0:
        raise ConfigError("friction.mu_dynamic: a + b must be > 0 (no friction at zero slip)")
    return law


def _gears(data, clutch_names):
    """Gear table: (gear id -> closed element indices, gear id -> nominal ratio or None,
    gear id -> key for the variant gears)."""
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"gears: expected a mapping of gears to their closed elements, "
                          f"got {data!r}")
    gears, ratios, keys = {}, {}, {}
    next_variant = GEAR_VARIANT_BASE
    for key, item in data.items():
        field = f"gears.{key}"
        base = variant_of(key)
        if base is not None:
            gid, next_variant = next_variant, next_variant + 1
            keys[gid] = str(key).strip().upper()
            if gid > 127:
                raise ConfigError(f"{field}: too many variant gears (at most "
                                  f"{128 - GEAR_VARIANT_BASE})")
        else:
            gid = gear_id(key, field)
        if gid in gears:
            raise ConfigError(f"{field}: gear listed twice")
        mapping(item, field, required=("closed",), optional=("ratio",))
        closed = set()
        for j, c in enumerate(sequence(item["closed"], f"{field}.closed")):
            if c not in clutch_names:
                raise ConfigError(f"{field}.closed[{j}]: unknown clutch {c!r} "
                                  f"(known: {', '.join(clutch_names)})")
            if clutch_names.index(c) in closed:
                raise ConfigError(f"{field}.closed[{j}]: {c!r} listed twice")
            closed.add(clutch_names.index(c))
        gears[gid] = frozenset(closed)
        ratios[gid] = number(item["ratio"], f"{field}.ratio") if "ratio" in item else None
    for gid, key in keys.items():
        if variant_of(key) not in gears:
            raise ConfigError(f"gears.{key}: a variant of gear {variant_of(key)}, which the "
                              "table does not have")
    return gears, ratios, keys


def _check_gears(gearbox):
    """Each gear's closed set must fix the ratio (one degree of freedom left, the input and
    output both turning), neutral must leave the output free, and a nominal ratio must be the
    one the topology gives (to 0.1 %)."""
    for gid, closed in gearbox.gears.items():
        field = f"gears.{gearbox.label(gid)}"
        names = ", ".join(gearbox.clutch_names[i] for i in sorted(closed)) or "nothing"
        dof = gearbox.rigid_speed_basis(closed).shape[1]
        if gid == GEAR_NEUTRAL:
            if dof < 2:
                raise ConfigError(f"{field}.closed: [{names}] fixes the output to the input; "
                                  "neutral must leave the output free")
            continue
        if dof == 0:
            raise ConfigError(f"{field}.closed: [{names}] contradicts itself: it locks the "
                              "whole gearbox (no motion left)")
        if dof > 1:
            raise ConfigError(f"{field}.closed: [{names}] does not fix the ratio: {dof - 1} free "
                              "degree(s) of freedom left (an element missing)")
        ratio = gearbox.ratio(gid)
        if not np.isfinite(ratio) or abs(ratio) < RANK_TOL:
            raise ConfigError(f"{field}.closed: [{names}] holds the "
                              f"{'output' if not np.isfinite(ratio) else 'input'} still while "
                              "the other turns: no gear")
        nominal = gearbox.nominal_ratios.get(gid)
        if nominal is not None and abs(ratio - nominal) > RATIO_TOL * abs(ratio):
            raise ConfigError(f"{field}.ratio: {nominal!r} is not what the topology gives "
                              f"({ratio:.6g} with [{names}] closed)")


def _characteristic(data):
    mapping(data, "input_torque_characteristic", required=("below", "segments", "above"))
    segments = []
    last_to = -np.inf
    for i, seg in enumerate(sequence(data["segments"], "input_torque_characteristic.segments", 1)):
        field = f"input_torque_characteristic.segments[{i}]"
        mapping(seg, field, required=("from", "to", "offset", "slope"))
        w_from, w_to = number(seg["from"], f"{field}.from"), number(seg["to"], f"{field}.to")
        if w_to <= w_from or w_from < last_to:
            raise ConfigError(f"{field}: segments must be increasing and not overlap "
                              f"(from {seg['from']!r} to {seg['to']!r})")
        last_to = w_to
        segments.append((w_from, w_to, number(seg["offset"], f"{field}.offset"),
                         number(seg["slope"], f"{field}.slope")))
    return TorqueCharacteristic(below=number(data["below"], "input_torque_characteristic.below"),
                                segments=tuple(segments),
                                above=number(data["above"], "input_torque_characteristic.above"))


def default_gearbox_path():
    """Path of the bundled six-speed gearbox of the paper (source tree or installed share/)."""
    return config_path("gearboxes", "six_speed.yaml")
