"""Gearbox files: reading and checking the YAML description of a gearbox (docs/model.md section 7).

Every failure raises :class:`~pgbox_sim.model.validate.ConfigError` naming the file, the field
(a dotted path such as ``planetary_sets[2].k``) and the value.
"""
import numpy as np

from .config_files import config_path
from .gearbox import RANK_TOL, FrictionLaw, Gearbox, TorqueCharacteristic, gear_id
from .validate import (ConfigError, load_yaml_file, mapping, name, non_negative, number, positive,
                       sequence)


def load_gearbox(path):
    """Load and check a gearbox YAML file.

    Parameters
    ----------
    path : str or Path
        The gearbox file (schema: ``config/six_speed.yaml``).

    Returns
    -------
    Gearbox

    Raises
    ------
    ConfigError
        If the file is missing, is not YAML, or describes an invalid or singular topology; the
        message names the file, the field and the value.
    """
    return load_yaml_file(path, "gearbox file", gearbox_from_dict)


def gearbox_from_dict(data):
    """Build a :class:`Gearbox` from a loaded YAML mapping (see :func:`load_gearbox`)."""
    mapping(data, "gearbox", required=("inertias", "planetary_sets", "input", "output",
                                       "clutches", "friction", "gears",
                                       "input_torque_characteristic"),
            optional=("name", "shaft", "generalized_speeds"))
    names, inertia = _inertias(data["inertias"])
    index = {n: i for i, n in enumerate(names)}

    def member(value, field):
        if value not in index:
            raise ConfigError(f"{field}: unknown inertia {value!r} (known: {', '.join(names)})")
        return index[value]

    set_names, C = _planetary_sets(data["planetary_sets"], len(names), member)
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

    clutch_names, kinds, members, c_F, D = _clutches(data["clutches"], nw, member)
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
    gears, ratios = _gears(data["gears"], clutch_names)
    characteristic = _characteristic(data["input_torque_characteristic"])
    for arr in (inertia, C, S, M, c_F, G, shaft_row):
        arr.setflags(write=False)
    return Gearbox(
        name=str(data.get("name", "gearbox")), inertia_names=names, inertia=inertia,
        constraints=C, set_names=set_names, generalized=tuple(generalized), S=S, M=M,
        clutch_names=clutch_names, clutch_kinds=kinds, clutch_members=members, c_F=c_F, G=G,
        shaft_names=shaft_names, shaft_row=shaft_row, stiffness=stiffness, damping=damping,
        input_index=input_index, output_index=output_index, friction=friction, gears=gears,
        nominal_ratios=ratios, input_characteristic=characteristic)


def _inertias(items):
    sequence(items, "inertias", min_len=1)
    names, values = [], []
    for i, item in enumerate(items):
        mapping(item, f"inertias[{i}]", required=("name", "inertia"))
        nm = name(item["name"], f"inertias[{i}].name")
        if nm in names:
            raise ConfigError(f"inertias[{i}].name: duplicate inertia {nm!r}")
        names.append(nm)
        values.append(positive(item["inertia"], f"inertias[{i}].inertia"))
    return tuple(names), np.array(values)


def _planetary_sets(items, nw, member):
    sequence(items, "planetary_sets")
    rows, set_names = [], []
    for i, item in enumerate(items):
        field = f"planetary_sets[{i}]"
        mapping(item, field, required=("sun", "ring", "carrier", "k"), optional=("name",))
        sun, ring, carrier = (member(item[r], f"{field}.{r}") for r in ("sun", "ring", "carrier"))
        if len({sun, ring, carrier}) < 3:
            raise ConfigError(f"{field}: sun, ring and carrier must be three different inertias")
        k = number(item["k"], f"{field}.k")
        if abs(k - 1.0) < 1e-12 or abs(k) < 1e-12:
            raise ConfigError(f"{field}.k: k = {item['k']!r} makes the set degenerate "
                              "(k = 1 ties sun to ring, k = 0 ties sun to carrier)")
        row = np.zeros(nw)
        row[sun] += 1.0
        row[ring] -= k
        row[carrier] -= 1.0 - k
        rows.append(row)
        set_names.append(str(item.get("name", f"set{i + 1}")))
    if not rows:
        return (), np.zeros((0, nw))
    return tuple(set_names), np.vstack(rows)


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
    sequence(items, "clutches", min_len=1)
    names, kinds, members, c_F, rows = [], [], [], [], []
    for i, item in enumerate(items):
        field = f"clutches[{i}]"
        mapping(item, field, required=("name", "kind", "c_F"), optional=("inertias", "inertia"))
        nm = name(item["name"], f"{field}.name")
        if nm in names:
            raise ConfigError(f"{field}.name: duplicate clutch {nm!r}")
        row = np.zeros(nw)
        if item["kind"] == "clutch":
            pair = sequence(item.get("inertias"), f"{field}.inertias", min_len=2)
            if len(pair) != 2:
                raise ConfigError(f"{field}.inertias: a clutch joins exactly 2 inertias, got {pair!r}")
            a, b = (member(v, f"{field}.inertias[{j}]") for j, v in enumerate(pair))
            if a == b:
                raise ConfigError(f"{field}.inertias: clutch {nm!r} joins inertia {pair[0]!r} "
                                  "to itself")
            row[a], row[b] = 1.0, -1.0
            members.append((a, b))
        elif item["kind"] == "brake":
            a = member(item.get("inertia"), f"{field}.inertia")
            row[a] = 1.0
            members.append((a,))
        else:
            raise ConfigError(f"{field}.kind: expected 'clutch' or 'brake', got {item['kind']!r}")
        names.append(nm)
        kinds.append(item["kind"])
        c_F.append(positive(item["c_F"], f"{field}.c_F"))
        rows.append(row)
    return tuple(names), tuple(kinds), tuple(members), np.array(c_F), np.vstack(rows)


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
    mapping(data, "gears", optional=data.keys() if isinstance(data, dict) else ())
    gears, ratios = {}, {}
    for key, item in data.items():
        field = f"gears.{key}"
        gid = gear_id(key, field)
        if gid in gears:
            raise ConfigError(f"{field}: gear listed twice")
        mapping(item, field, required=("closed",), optional=("ratio",))
        closed = set()
        for j, c in enumerate(sequence(item["closed"], f"{field}.closed")):
            if c not in clutch_names:
                raise ConfigError(f"{field}.closed[{j}]: unknown clutch {c!r} "
                                  f"(known: {', '.join(clutch_names)})")
            closed.add(clutch_names.index(c))
        gears[gid] = frozenset(closed)
        ratios[gid] = number(item["ratio"], f"{field}.ratio") if "ratio" in item else None
    return gears, ratios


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
    return config_path("six_speed.yaml")
