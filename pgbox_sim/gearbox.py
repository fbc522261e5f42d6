"""The gearbox as data: topology, inertias, clutches, gear table, and what follows from them.

A :class:`Gearbox` is built from a YAML file (``config/six_speed.yaml``) and derives, with no
knowledge of any particular gearbox:

* the planetary constraint matrix ``C`` (one Willis equation per set,
  ``w_sun - k*w_ring - (1-k)*w_carrier = 0``),
* a set of independent generalized speeds ``q`` (the configured ones, checked for rank, or a
  greedy choice) and ``S = dw/dq`` with ``w = S q``,
* the mass matrix ``M = S^T diag(J) S`` [kg*m^2],
* the clutch Jacobians ``G`` (row ``g_i = ds_i/dq``), the shaft row ``h`` (``w_from - w_to = h q``),
  the input and output rows.

Reference: N. N. Gorbatenko, "Application of Lagrange equations with undetermined multipliers to
modelling the motion of a planetary gearbox", 2018 (eqs. 1, 4-8, 13-15, 26, 29, 30).
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .validate import ConfigError, mapping, name, non_negative, number, positive, sequence

#: Gear ids of the special gears of a gear table.
GEAR_NEUTRAL = 0
GEAR_REVERSE = -1

_RANK_TOL = 1e-9  # relative singular-value tolerance for rank decisions


def gear_id(key, field):
    """Map a gear-table key (``N``, ``R`` or an integer >= 1) to its integer id."""
    text = str(key).strip().upper()
    if text == "N":
        return GEAR_NEUTRAL
    if text == "R":
        return GEAR_REVERSE
    try:
        gid = int(text)
    except ValueError:
        raise ConfigError(f"{field}: gear {key!r} is not N, R or a forward gear number") from None
    if gid < 1:
        raise ConfigError(f"{field}: forward gear numbers start at 1, got {key!r}")
    return gid


def gear_label(gid):
    """Inverse of :func:`gear_id`: ``0 -> 'N'``, ``-1 -> 'R'``, ``3 -> '3'``."""
    return {GEAR_NEUTRAL: "N", GEAR_REVERSE: "R"}.get(gid, str(gid))


def shift_label(from_gear, to_gear):
    """``'3->4'``, ``'N->R'``; an unknown `from_gear` (None) is ``'?'``."""
    return f"{'?' if from_gear is None else gear_label(from_gear)}->{gear_label(to_gear)}"


@dataclass(frozen=True)
class FrictionLaw:
    """Friction of the clutch discs (eqs. 26 and 30).

    mu_d(w) = a + b*exp(-c*radius*|w|) with w the slip [rad/s]; static capacity uses mu_static.
    """

    mu_static: float
    a: float
    b: float
    c: float
    radius: float  # equivalent disc radius [m]
    slip_threshold: float  # eps of the lock test [rad/s]

    @property
    def decay(self):
        """The exponent factor c*radius [s/rad] of mu_d."""
        return self.c * self.radius

    def mu_dynamic(self, slip):
        """Dynamic friction coefficient at slip speed `slip` [rad/s] (array or float)."""
        return self.a + self.b * np.exp(-self.decay * np.abs(slip))


@dataclass(frozen=True)
class TorqueCharacteristic:
    """Piecewise-linear torque of a speed, held constant outside its segments (eq. 29)."""

    below: float  # torque left of the first segment [N*m]
    segments: tuple  # ((w_from [rad/s], w_to [rad/s], offset [N*m], slope [N*m*s/rad]), ...)
    above: float  # torque right of the last segment [N*m]

    def __call__(self, speed):
        """Torque [N*m] at `speed` [rad/s] (a float; this sits in the real-time step)."""
        if speed < self.segments[0][0]:
            return self.below
        for w_from, w_to, offset, slope in self.segments:
            if speed <= w_to:
                return offset + slope * (speed - w_from)
        return self.above


@dataclass(frozen=True)
class Gearbox:
    """A planetary gearbox with lumped inertias, an elastic shaft and friction elements.

    Attributes are read-only numpy arrays; shapes use ``nw`` inertias, ``n`` generalized speeds
    and ``nc`` clutches.
    """

    name: str
    inertia_names: tuple
    inertia: np.ndarray  # (nw,) [kg*m^2]
    constraints: np.ndarray  # C, (nsets, nw): C w = 0
    set_names: tuple
    generalized: tuple  # indices into the inertias of the generalized speeds q
    S: np.ndarray  # (nw, n): w = S q
    M: np.ndarray  # (n, n) [kg*m^2]
    clutch_names: tuple
    clutch_kinds: tuple  # 'clutch' or 'brake'
    clutch_members: tuple  # ((a, b) or (a,)) inertia indices
    c_F: np.ndarray  # (nc,) [m^3]
    G: np.ndarray  # (nc, n): slip = G q
    shaft_names: tuple  # (from, to) inertia names, or () without a shaft
    shaft_row: np.ndarray  # h, (n,): w_from - w_to = h q (zeros without a shaft)
    stiffness: float  # c [N*m/rad]
    damping: float  # mu [N*m*s/rad]
    input_index: int
    output_index: int
    friction: FrictionLaw
    gears: dict  # gear id -> frozenset of clutch indices
    nominal_ratios: dict  # gear id -> ratio from the table (or None)
    input_characteristic: TorqueCharacteristic

    @property
    def n_speeds(self):
        """Number of generalized speeds (degrees of freedom with every clutch open)."""
        return self.S.shape[1]

    @property
    def n_clutches(self):
        """Number of friction elements."""
        return len(self.clutch_names)

    @property
    def input_row(self):
        """Row ``S[input]``: w_input = input_row @ q."""
        return self.S[self.input_index]

    @property
    def output_row(self):
        """Row ``S[output]``: w_output = output_row @ q."""
        return self.S[self.output_index]

    def clutch_index(self, clutch):
        """Index of clutch `clutch` (a name), or raise ConfigError naming the known ones."""
        try:
            return self.clutch_names.index(clutch)
        except ValueError:
            raise ConfigError(f"unknown clutch {clutch!r} (this gearbox has "
                              f"{', '.join(self.clutch_names)})") from None

    def gear_of(self, locked):
        """Gear id whose closed set equals the locked set `locked` (iterable of indices), or None."""
        key = frozenset(locked)
        for gid, closed in self.gears.items():
            if closed == key:
                return gid
        return None

    def rigid_speed_basis(self, locked):
        """Null-space basis (n, d) of the speeds with clutches `locked` closed and a rigid shaft."""
        rows = [self.G[i] for i in sorted(locked)]
        if self.shaft_names:
            rows.append(self.shaft_row)
        if not rows:
            return np.eye(self.n_speeds)
        return _null_space(np.vstack(rows))

    def ratio(self, gear):
        """Speed ratio w_input/w_output of gear id `gear` with a rigid shaft.

        Returns None where the gear leaves more than one degree of freedom (neutral).
        """
        basis = self.rigid_speed_basis(self.gears[gear])
        if basis.shape[1] != 1:
            return None
        w_in = self.input_row @ basis[:, 0]
        w_out = self.output_row @ basis[:, 0]
        if abs(w_out) < _RANK_TOL * max(abs(w_in), 1.0):
            return np.inf
        return float(w_in / w_out)

    def kinetic_energy(self, q):
        """Kinetic energy 1/2 q^T M q [J] for generalized speeds `q` (n,) or (k, n)."""
        q = np.asarray(q)
        return 0.5 * np.einsum("...i,ij,...j->...", q, self.M, q)


def _null_space(A):
    """Orthonormal basis of the null space of `A` (scipy-free, SVD with a relative tolerance)."""
    _, s, vt = np.linalg.svd(A)
    tol = _RANK_TOL * (s[0] if s.size else 1.0)
    rank = int(np.sum(s > tol))
    return vt[rank:].T.copy()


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
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"gearbox file {path}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"gearbox file {path}: not valid YAML ({exc})") from None
    try:
        return gearbox_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"gearbox file {path}: {exc}") from None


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
    if np.linalg.matrix_rank(C, tol=_RANK_TOL * np.abs(C).max()) < nsets:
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
        if np.max(np.abs(row)) < _RANK_TOL:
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
    """Path of the bundled six-speed gearbox (installed share/ or the source tree)."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / "config" / "six_speed.yaml",
                      here / "config" / "six_speed.yaml"):
        if candidate.is_file():
            return candidate
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("pgbox_sim")) / "config" / "six_speed.yaml"
    except Exception:  # noqa: BLE001 - no ament index outside ROS
        return here.parent / "config" / "six_speed.yaml"
