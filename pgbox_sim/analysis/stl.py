"""Signal temporal logic over a sampled run: a parser and a quantitative monitor.

A formula is text, as a requirement reads::

    G[0,20](vehicle_speed < 53.6)
    G[0,30](engine_speed < 314.2) implies G[0,4](vehicle_speed < 15.6)
    G[0,30]((gear != 2 and F[0.001,0.1] gear == 2) -> F[0.001,0.1] G[0,2.5] gear == 2)

- Predicates compare a signal with a number: ``field < c`` (``<=``, ``>``, ``>=``), or
  ``abs(field)``; ``gear == n`` and ``gear != n`` for a whole-numbered signal. A number may
  stand on the left (``53.6 > vehicle_speed``).
- Connectives: ``not``, ``and``, ``or``, ``implies`` (``->``), with parentheses; ``not`` binds
  tightest, then ``and``, ``or``, ``implies`` (to the right).
- Bounded temporal operators over intervals in seconds: ``G[a,b] phi`` (always), ``F[a,b] phi``
  (eventually), ``phi U[a,b] psi`` (until).

The robustness is the space robustness of Donzé and Maler (2010), in discrete time on the
run's samples: a predicate ``x < c`` is ``c - x`` (``x > c``: ``x - c``), ``gear == n`` is
``0.5 - |gear - n|`` (half a gear: positive in gear n, negative in any other; a sample between
gears, NaN, is in none: ``-0.5``), ``not`` negates, ``and`` and ``or`` are the least and the
greatest, ``G`` the least over its window, ``F`` the greatest, and ``phi U[a,b] psi`` at t the
greatest over t' in t + [a, b] of min(psi(t'), the least of phi over [t, t')). A NaN sample of
any other field is -inf (no comparison with NaN holds). The formula's robustness is its value at
the run's first sample; positive: it holds, by that margin in its predicates' unit; negative:
it fails by that much (0, a sample on its bound, holds).

A window that runs past the run's last sample is cut there; one with no sample left at all is
+inf for ``G`` (nothing can break it) and -inf for ``F`` (nothing can make it true), as RTAMT
evaluates a finished trace. A formula whose horizon (:attr:`Formula.horizon`) runs past the run
is judged on what was simulated; give the case a duration of at least the horizon to judge it
whole.

The sliding minima and maxima are van Herk and Gil-Werman's: O(n) in the run's length whatever
the window, in numpy.
"""
import math
import re
from dataclasses import dataclass, field

import numpy as np

#: The tokens of a formula, in the order they are tried.
TOKEN = re.compile(r"\s*(?:(?P<number>[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?)"
                   r"|(?P<op><=|>=|==|!=|->|<|>|\(|\)|\[|\]|,)"
                   r"|(?P<word>[A-Za-z_][A-Za-z0-9_.]*))")
WORDS = {"and", "or", "not", "implies", "abs", "G", "F", "U"}


class FormulaError(ValueError):
    """A formula that cannot be read: the message names the position (0-based) and what is
    wrong there."""

    def __init__(self, text, position, why):
        self.text, self.position, self.why = text, position, why
        super().__init__(f"position {position}: {why}")


@dataclass
class Formula:
    """A node of a parsed formula: ``op`` one of ``pred``, ``not``, ``and``, ``or``,
    ``implies``, ``G``, ``F``, ``U``."""

    op: str
    args: tuple = ()
    interval: tuple = None        # (a, b) [s] of a temporal operator
    signal: str = ""              # a predicate's field
    absolute: bool = False        # abs(field)
    compare: str = ""             # <, <=, >, >=, ==, !=
    bound: float = 0.0
    fields: set = field(default_factory=set)

    @property
    def signals(self):
        """The fields the formula reads (every predicate's)."""
        out = set(self.fields)
        for arg in self.args:
            out |= arg.signals
        return out

    @property
    def horizon(self):
        """[s] how far past a sample the formula looks."""
        inner = max((a.horizon for a in self.args), default=0.0)
        return (self.interval[1] if self.interval else 0.0) + inner


def parse(text, fields=None):
    """The :class:`Formula` of `text`.

    Parameters
    ----------
    text : str
        The formula (see the module's docstring).
    fields : collection of str, optional
        The signal names it may use; an unknown one is a FormulaError naming its position and
        the nearest known names.

    Raises
    ------
    FormulaError
        Naming the position and what is wrong there.
    """
    tokens = _tokens(text)
    parser = _Parser(text, tokens, fields)
    formula = parser.implies()
    if parser.k < len(tokens):
        kind, value, at = tokens[parser.k]
        raise FormulaError(text, at, f"{value!r} after a whole formula")
    return formula


def _tokens(text):
    out, at = [], 0
    while at < len(text):
        m = TOKEN.match(text, at)
        if m is None or m.end() == at:
            if text[at:].strip() == "":
                break
            start = at + len(text[at:]) - len(text[at:].lstrip())
            raise FormulaError(text, start, f"{text[start]!r} is not part of a formula")
        kind = m.lastgroup
        if kind is None:
            break
        out.append((kind, m.group(kind), m.start(kind)))
        at = m.end()
    return out


class _Parser:
    def __init__(self, text, tokens, fields):
        self.text, self.tokens, self.k = text, tokens, 0
        self.fields = None if fields is None else set(fields)

    def peek(self):
        return self.tokens[self.k] if self.k < len(self.tokens) else ("end", "", len(self.text))

    def take(self, value=None):
        kind, got, at = self.peek()
        if value is not None and got != value:
            what = "the end of the formula" if kind == "end" else repr(got)
            raise FormulaError(self.text, at, f"expected {value!r}, got {what}")
        self.k += 1
        return kind, got, at

    def implies(self):
        left = self.disjunction()
        if self.peek()[1] in ("implies", "->"):
            self.take()
            return Formula("implies", (left, self.implies()))
        return left

    def disjunction(self):
        out = self.conjunction()
        while self.peek()[1] == "or":
            self.take()
            out = Formula("or", (out, self.conjunction()))
        return out

    def conjunction(self):
        out = self.unary()
        while self.peek()[1] == "and":
            self.take()
            out = Formula("and", (out, self.unary()))
        return out

    def unary(self):
        kind, value, at = self.peek()
        if value == "not":
            self.take()
            return Formula("not", (self.unary(),))
        if value in ("G", "F"):
            self.take()
            interval = self.interval()
            return Formula(value, (self.unary(),), interval=interval)
        left = self.primary()
        if self.peek()[1] == "U":
            self.take()
            interval = self.interval()
            return Formula("U", (left, self.primary()), interval=interval)
        return left

    def interval(self):
        _, _, at = self.take("[")
        a = self.number()
        self.take(",")
        b = self.number()
        self.take("]")
        if not 0.0 <= a <= b or not math.isfinite(b):
            raise FormulaError(self.text, at, f"interval [{a:g},{b:g}]: expected 0 <= a <= b, "
                                              f"finite, in seconds")
        return a, b

    def number(self):
        kind, value, at = self.take()
        if kind != "number":
            raise FormulaError(self.text, at, f"expected a number, got {value or 'the end'!r}")
        return float(value)

    def primary(self):
        kind, value, at = self.peek()
        if value == "(":
            self.take()
            inner = self.implies()
            self.take(")")
            return inner
        if kind == "number":   # a number on the left: c < x is x > c
            bound = self.number()
            op_at = self.peek()[2]
            compare = self.comparison()
            signal, absolute = self.signal()
            flipped = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}
            return self.predicate(signal, absolute, flipped[compare], bound, op_at)
        signal, absolute = self.signal()
        op_at = self.peek()[2]
        compare = self.comparison()
        return self.predicate(signal, absolute, compare, self.number(), op_at)

    def predicate(self, signal, absolute, compare, bound, at):
        if compare in ("==", "!=") and (absolute or bound != round(bound)):
            raise FormulaError(self.text, at, f"{compare} compares a whole-numbered signal "
                                              f"(gear) with a whole number")
        return Formula("pred", signal=signal, absolute=absolute, compare=compare, bound=bound,
                       fields={signal})

    def comparison(self):
        kind, value, at = self.take()
        if value not in ("<", "<=", ">", ">=", "==", "!="):
            raise FormulaError(self.text, at, f"expected a comparison (<, <=, >, >=, ==, !=), "
                                              f"got {value or 'the end'!r}")
        return value

    def signal(self):
        kind, value, at = self.take()
        if value == "abs":
            self.take("(")
            name, _ = self.signal()
            self.take(")")
            return name, True
        if kind != "word" or value in WORDS:
            raise FormulaError(self.text, at, f"expected a state field, got "
                                              f"{value or 'the end'!r}")
        if self.fields is not None and value not in self.fields:
            import difflib
            close = difflib.get_close_matches(value, sorted(self.fields), n=3, cutoff=0.6)
            hint = f" (nearest: {', '.join(close)})" if close else ""
            raise FormulaError(self.text, at, f"{value!r} is not a state field{hint}")
        return value, False


# ---- the monitor --------------------------------------------------------------------------

def robustness(formula, signals, dt):
    """The robustness signal of `formula` at every sample: a float array.

    Parameters
    ----------
    formula : Formula
    signals : mapping
        Each field the formula names -> its samples (equal lengths, uniform step `dt`).
    dt : float
        [s] the sampling step.
    """
    n = len(next(iter(signals.values())))
    return _rho(formula, signals, dt, n)


def gear_margin(gears, gear):
    """Each sample's robustness of ``gear == n``: 0.5 - |gear - n| (half a gear: > 0 in it,
    < 0 in another), -0.5 between gears (NaN: in none)."""
    gears = np.asarray(gears, dtype=float)
    return np.where(np.isnan(gears), -0.5, 0.5 - np.abs(gears - gear))


def _samples(interval, dt):
    a, b = interval
    return int(math.ceil(a / dt - 1e-9)), int(math.floor(b / dt + 1e-9))


def _rho(f, signals, dt, n):
    op = f.op
    if op == "pred":
        x = np.asarray(signals[f.signal], dtype=float)
        if f.absolute:
            x = np.abs(x)
        c = f.bound
        if f.compare in ("==", "!="):
            r = gear_margin(x, c)
            return r if f.compare == "==" else -r
        r = c - x if f.compare in ("<", "<=") else x - c
        return np.where(np.isnan(r), -np.inf, r)
    if op == "not":
        return -_rho(f.args[0], signals, dt, n)
    if op in ("and", "or", "implies"):
        a, b = (_rho(g, signals, dt, n) for g in f.args)
        if op == "implies":
            return np.maximum(-a, b)
        return np.minimum(a, b) if op == "and" else np.maximum(a, b)
    lo, hi = _samples(f.interval, dt)
    if op in ("G", "F"):
        return window_extreme(_rho(f.args[0], signals, dt, n), lo, hi, op == "G")
    phi, psi = (_rho(g, signals, dt, n) for g in f.args)
    return _until(phi, psi, lo, hi)


def window_extreme(x, lo, hi, least):
    """At each sample k the least (`least`) or the greatest of `x` over samples k + lo ..
    k + hi, the window cut at the end; +inf (least) or -inf where it holds no sample. O(n):
    the prefix and suffix extremes of blocks of the window's length (van Herk, Gil-Werman)."""
    n = len(x)
    neutral = np.inf if least else -np.inf
    w = hi - lo + 1
    acc = np.minimum if least else np.maximum
    size = -(-(n + hi + 1) // w) * w          # padded to whole blocks past every window's end
    padded = np.full(size, neutral)
    padded[:n] = x
    blocks = padded.reshape(-1, w)
    prefix = acc.accumulate(blocks, axis=1).ravel()
    suffix = acc.accumulate(blocks[:, ::-1], axis=1)[:, ::-1].ravel()
    start = np.arange(n) + lo                 # each window: start .. start + w - 1
    return acc(suffix[start], prefix[start + w - 1])


def _until(phi, psi, lo, hi):
    """(phi U[lo,hi] psi) at each sample: the greatest over j in k + [lo, hi] of
    min(psi[j], the least of phi over k .. j - 1): psi comes, phi held until then (RTAMT's
    discrete-time until). O(n (hi - lo)): for the short windows a requirement's until has."""
    n = len(phi)
    pad = np.full(n + hi + 1, np.inf)
    pad[:n] = phi
    psi_pad = np.full(n + hi + 1, -np.inf)
    psi_pad[:n] = psi
    k = np.arange(n)
    # the least of phi over k .. k + lo - 1 (none: +inf)
    running = window_extreme(phi, 0, lo - 1, True) if lo > 0 else np.full(n, np.inf)
    out = np.full(n, -np.inf)
    for d in range(lo, hi + 1):
        out = np.maximum(out, np.minimum(psi_pad[k + d], running))
        running = np.minimum(running, pad[k + d])
    return out


@dataclass
class Evaluation:
    """A formula judged on a run: its robustness at the first sample, and a witness: the
    sample that decides it (where a failing formula fails: the worst sample of the window of
    the operator that fails, followed down through the connectives)."""

    robustness: float
    witness: int = 0


def evaluate(formula, signals, dt):
    """The formula's :class:`Evaluation` on the run `signals` sampled every `dt` [s]."""
    n = len(next(iter(signals.values())))
    rho = _rho(formula, signals, dt, n)
    return Evaluation(float(rho[0]), _witness(formula, signals, dt, n, 0))


def _witness(f, signals, dt, n, k):
    """The sample that decides `f` at sample `k`."""
    op = f.op
    if op in ("pred", "not", "U") or k >= n:
        return min(k, n - 1)
    if op in ("G", "F"):
        lo, hi = _samples(f.interval, dt)
        inner = _rho(f.args[0], signals, dt, n)[k + lo:k + hi + 1]
        if not inner.size:
            return n - 1
        j = k + lo + int(np.argmin(inner) if op == "G" else np.argmax(inner))
        return _witness(f.args[0], signals, dt, n, j)
    a, b = (float(_rho(g, signals, dt, n)[k]) for g in f.args)
    if op == "and":
        pick = 0 if a <= b else 1
    elif op == "or":
        pick = 0 if a >= b else 1
    else:   # implies: the consequent decides unless the premise is false enough
        pick = 1 if b >= -a else 0
    return _witness(f.args[pick], signals, dt, n, k)
