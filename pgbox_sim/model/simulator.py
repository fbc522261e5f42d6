"""Fixed-step simulation of the gearbox with exact clutch lock/unlock (docs/model.md sections 2-5).

Integration: the trapezoidal rule (A-stable, second order) on the stiff linear part (the elastic
shaft, through the mode's constrained compliance) with the non-stiff torques ``u`` (input torque,
friction) averaged between the ends of the step; the end value of ``u`` comes from a predictor
(``u`` evaluated with the speeds at the start and the pressures at the end) and one corrector.
Pressures and torque commands ramp linearly over a step from their previous to their new value.

Events: after a trial step the slips and reactions are checked; the earliest lock (slip reaching
zero) or unlock (reaction reaching the static capacity) is located inside the step by linear
interpolation, the model is integrated to it, the mode is resolved there and the rest of the
step is taken. The location and the resolution (unlock the most overloaded first, test lock
candidates in clutch order with an M-orthogonal projection, repeat) are
:class:`~pgbox_sim.model.lock_logic.ClutchLocks`; this module does the stepping.
"""
import math
import struct

import numpy as np

from . import step_kernel
from .lock_logic import DIRECTION_DEADBAND, ClutchLocks
from .modes import ModeTable
from .validate import ConfigError

MAX_EVENTS_PER_STEP = 8  # mode changes located within one step before the rest is accepted


class GearboxSimulator:
    """The gearbox model integrated with a fixed step.

    Parameters
    ----------
    gearbox : Gearbox
        Topology and parameters.
    dt : float
        Fixed step [s].

    Notes
    -----
    Call :meth:`reset` before :meth:`step`. After every step the attributes :attr:`t`,
    :attr:`speeds`, :attr:`slips`, :attr:`torques`, :attr:`locked`, :attr:`shaft_torque`,
    :attr:`input_torque`, :attr:`load_torque` describe the state at the end of the step (in the
    mode after any event at that instant).
    """

    def __init__(self, gearbox, dt, modes=None, input_torque=None, external_torques=None,
                 kernel_forcing=None):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt: must be a finite step > 0 s, got {dt!r}")
        self.gearbox = gearbox
        self.dt = float(dt)
        # per-mode matrices; pass a table built for the same gearbox and dt to share it
        self.modes = modes if modes is not None else ModeTable(gearbox, self.dt)
        fr = gearbox.friction
        self._mu_a, self._mu_b, self._mu_decay = fr.a, fr.b, fr.decay
        self._cF = gearbox.c_F.tolist()
        self._capacity_factors = [1.0] * gearbox.n_clutches
        self._drag = [0.0] * gearbox.n_clutches   # [N*m/(rad/s)] of each element while open
        self._has_drag = False
        # input torque of the input speed: the file's characteristic, or an engine model
        self._char = gearbox.input_characteristic if input_torque is None else input_torque
        # external_torques(speeds, compliance states) -> the extra torques of
        # gearbox.extra_torque_rows [N*m]
        self._external = external_torques
        self._n_extra = len(gearbox.extra_torque_rows)
        self._nw = len(gearbox.inertia_names)
        self._nc = gearbox.n_clutches
        self._m, self._k = self.modes.m, self.modes.k
        self._n_q = self._m - self._k   # generalized speeds; the compliances' states follow
        # index of the driven member's speed (the input, or the engine) in a trial's output
        self._in_obs = self._m + self._nc + self._k + gearbox.drive
        self.locks = ClutchLocks(gearbox, self.modes)
        self._dir = self.locks.direction  # the same list: friction reads the lock logic's directions
        self._gear_of_mask = {}  # locked-set bitmask -> gear id (or None)
        self._lock_patterns = {}  # locked-set bitmask -> (locked list, locked indices)
        self._x = None
        self._setup_kernel(input_torque, kernel_forcing or {})

    def _setup_kernel(self, input_torque, forcing):
        """Use the compiled nominal step (:mod:`~pgbox_sim.model.step_kernel`) where it covers
        this gearbox. The state then lives in one flat vector while the kernel steps, and in
        the lists of the Python path otherwise; ``_lists_ok`` and ``_arrays_ok`` say which is
        current, and each side is refreshed from the other only when it is needed.

        `forcing` describes `input_torque` and the external torques for the kernel:
        ``engine`` (the EngineData behind an engine's ``torque``), ``converter`` (ConverterData,
        pump index, turbine index); without it, either callable keeps the Python path."""
        self._kernel = None
        self._lists_ok = self._arrays_ok = True
        self._now_lists = {}   # name -> list read from the flat state since the last step
        if (not step_kernel.available() or self._nc > step_kernel.MAX_KERNEL_CLUTCHES
                or (input_torque is not None and "engine" not in forcing)
                or (self._external is not None and not {"converter", "tyre"} & set(forcing))):
            return
        nk = self._nc + self._k + self._nw
        layout = step_kernel.KernelLayout(self._m, self._nc, nk, self.modes.nu)
        con = step_kernel.constants(self.gearbox, layout, self._in_obs,
                                    engine=forcing.get("engine"),
                                    converter=forcing.get("converter"),
                                    tyre=forcing.get("tyre"))
        if con is None:
            return
        if step_kernel.state_size(con) != layout.size:
            raise RuntimeError(f"step kernel: the extension's state layout has "
                               f"{step_kernel.state_size(con)} entries, KernelLayout "
                               f"{layout.size}: rebuild it (make setup)")
        self._layout, self._con = layout, con
        self._st = np.zeros(layout.size)
        self._engine_values = None   # the engine's states last written into it
        self._spans = {name: layout.span(name) for name in (
            "x", "obs", "u", "u_prev", "T", "mu", "mu_prev", "p", "dir", "armed", "needed",
            "p_end", "engine", "drag")}
        self._views = {name: self._st[span] for name, span in self._spans.items()}
        self._kernel = step_kernel.nominal_step
        self._row_kernel = step_kernel.state_row_into
        self._loss_kernel = step_kernel.accumulate_losses

    def set_capacity_factor(self, i, factor):
        """Element `i`'s friction, its static capacity and its sliding torque, x `factor` from
        now on (worn plates: the fault ``capacity_loss``); 1.0 gives the gearbox's exactly
        back. A locked element whose reaction the new capacity cannot carry breaks away in the
        next step."""
        base = self.gearbox.c_F.tolist()[i]
        c_f = base if factor == 1.0 else base * float(factor)
        cap = c_f * self.gearbox.friction.mu_static
        self._capacity_factors[i] = float(factor)
        self._cF[i] = c_f
        self.locks.set_capacity_per_pa(i, cap)
        if self._kernel is not None:   # its constants: c_F[nc], then capacity per Pa[nc]
            self._con[step_kernel.CON_HEAD + i] = c_f
            self._con[step_kernel.CON_HEAD + self._nc + i] = cap

    def set_drag(self, elements, coefficient):
        """The drag while open of element `elements` (an index, or a sequence of them): a
        torque `coefficient` [N*m/(rad/s)] x its slip, opposing the slip, beside its friction
        (the oil sheared between open plates; the thermal model sets it from the ATF's
        temperature). 0.0, the default, is no drag."""
        for i in ((elements,) if isinstance(elements, int) else elements):
            if self.gearbox.free_direction[i]:
                raise ValueError(f"set_drag: element {self.gearbox.clutch_names[i]!r} is a "
                                 f"one-way clutch, which has no plates to drag")
            self._drag[i] = float(coefficient)
        self._has_drag = any(self._drag)
        if self._kernel is not None:
            self._st[self._spans["drag"]] = self._drag

    def drag(self, i):
        """Element `i`'s drag coefficient [N*m/(rad/s)] (:meth:`set_drag`)."""
        return self._drag[i]

    def capacity_factor(self, i):
        """The factor on element `i`'s friction (:meth:`set_capacity_factor`; 1.0: healthy)."""
        return self._capacity_factors[i]

    def set_engine_state(self, torque_state):
        """What the engine's torque depends on besides its speed, for the compiled step:
        :meth:`Engine.torque_state <pgbox_sim.model.engine.Engine.torque_state>`'s (pedal,
        governor torque [N*m], reduction in force [N*m], fuel cut), set before each step,
        after the engine's states have advanced; written as the kernel reads them where they
        changed (the kernel only reads them)."""
        if self._kernel is None or torque_state == self._engine_values:
            return
        self._engine_values = torque_state
        pedal, governor, reduction, fuel_cut = torque_state
        self._views["engine"][:] = (pedal, governor, reduction, 1.0 if fuel_cut else 0.0)

    @property
    def kernel(self):
        """True when the nominal steps run compiled (:mod:`~pgbox_sim.model.step_kernel`)."""
        return self._kernel is not None

    def _push(self):
        """The flat state from the Python path's lists (before a compiled step)."""
        st, sp, L = self._st, self._spans, self._layout
        st[sp["x"]] = self._x
        st[sp["obs"]] = self._obs
        st[sp["u"]] = self._u
        st[sp["u_prev"]] = self._u_prev
        st[sp["T"]] = self._T
        st[sp["mu"]] = [math.nan if v is None else v for v in self._mu]
        st[sp["mu_prev"]] = [math.nan if v is None else v for v in self._mu_prev]
        st[sp["p"]] = self._p
        st[sp["dir"]] = self.locks.direction
        st[sp["armed"]] = self.locks.armed
        st[sp["needed"]] = self.locks.needed
        st[L.min_prev] = self._min_prev
        st[L.load] = self._load
        st[L.in_cmd] = math.nan if self._input_cmd is None else self._input_cmd
        self._arrays_ok = True

    def _pull(self):
        """The Python path's lists from the flat state (after compiled steps)."""
        st, sp, L = self._st, self._spans, self._layout
        self._x = st[sp["x"]].tolist()
        self._obs = st[sp["obs"]].tolist()
        self._u = st[sp["u"]].tolist()
        self._u_prev = st[sp["u_prev"]].tolist()
        self._T = st[sp["T"]].tolist()
        self._mu = [None if v != v else v for v in st[sp["mu"]].tolist()]
        self._mu_prev = [None if v != v else v for v in st[sp["mu_prev"]].tolist()]
        self._p = st[sp["p"]].tolist()
        locks = self.locks
        locks.direction[:] = st[sp["dir"]].tolist()
        locks.armed[:] = [v != 0.0 for v in st[sp["armed"]].tolist()]
        locks.needed[:] = st[sp["needed"]].tolist()
        self._min_prev = float(st[L.min_prev])
        self._load = float(st[L.load])
        in_cmd = float(st[L.in_cmd])
        self._input_cmd = None if in_cmd != in_cmd else in_cmd
        self._lists_ok = True

    def _lists(self):
        """Make the lists current (read access from Python)."""
        if not self._lists_ok:
            self._pull()

    _NOW = {"obs": "_obs", "u": "_u", "T": "_T", "p": "_p", "x": "_x"}

    def _now(self, name):
        """One of the lists (``obs``, ``u``, ``T``, ``p``, ``x``) as it is now, read from the compiled
        step's state when that is newer, without making the other lists (a read per step)."""
        if self._lists_ok:
            return getattr(self, self._NOW[name])
        got = self._now_lists.get(name)   # made once a step (read only, here and by callers)
        if got is None:
            got = self._now_lists[name] = self._views[name].tolist()
        return got

    # ---- set-up -------------------------------------------------------------------------
    def reset(self, gear, input_speed, output_speed=None, shaft_torque=None, pressures=None,
              input_torque=None, load_torque=0.0, t=0.0, also_locked=(), member_speeds=None):
        """Put the model in `gear` at rest on its constraints.

        Parameters
        ----------
        gear : int
            Gear id of the gear table (0 neutral, -1 reverse).
        input_speed : float
            w_input [rad/s].
        output_speed : float, optional
            w_output [rad/s]; required where the gear leaves it free (neutral).
        shaft_torque : float, optional
            Initial elastic torque Mc [N*m]; None sets the static preload of a rigid shaft.
        pressures : sequence of float, optional
            Clutch pressures at `t` [Pa], config order; default all zero.
        input_torque : float, optional
            Commanded input torque [N*m]; None follows the gearbox characteristic.
        load_torque : float
            Load torque against the output [N*m].
        t : float
            Start time [s].
        also_locked : iterable of int
            Elements locked at the start beside the gear's (a converter's lock-up clutch).
        member_speeds : dict, optional
            ``{inertia index: speed [rad/s]}`` of members the gear leaves free (the engine
            behind an open converter).

        Raises
        ------
        ConfigError
            If the gear is unknown or the speeds do not fit the gear.
        """
        gb = self.gearbox
        self._lists_ok = True   # everything below is set anew
        if gear not in gb.gears:
            known = ", ".join(gb.label(g) for g in sorted(gb.gears))
            raise ConfigError(f"initial.gear: {gb.label(gear) if isinstance(gear, int) else gear!r}"
                              f" is not in the gear table ({known})")
        closed = sorted(set(gb.gears[gear]) | set(also_locked))
        p = [0.0] * self._nc if pressures is None else [float(v) for v in pressures]
        q = self._initial_speeds(closed, input_speed, output_speed, member_speeds or {})
        self._p = p
        self._input_cmd = None if input_torque is None else float(input_torque)
        self._load = float(load_torque)
        slips = gb.G @ q
        mask = sum(1 << i for i in closed)
        self.locks.reset(mask, slips)
        # the compliances' preload with every element that holds at the start (the gear's, and
        # any other at zero slip with pressure: the service brake of a car standing)
        eps = gb.friction.slip_threshold
        holding = sorted(set(closed) | {i for i in range(self._nc) if p[i] > 0.0
                                        and abs(float(gb.G[i] @ q)) < eps})
        preload = self._static_preload(q, holding)
        if shaft_torque is not None:
            preload[0] = float(shaft_torque)
        self._x = np.concatenate([q, preload]).tolist()
        self._set_mode(mask)
        self._history = False
        self.t = float(t)
        self._t_start, self._n = float(t), 0
        self._evaluate_state()
        eps = gb.friction.slip_threshold
        free = gb.free_direction
        self._resolve({i for i in range(self._nc)
                       if not mask >> i & 1 and abs(self._obs[i]) < eps and (p[i] > 0 or free[i])})

    def _initial_speeds(self, closed, input_speed, output_speed, member_speeds):
        gb = self.gearbox
        rows = [gb.G[i] for i in closed] + [gb.S[j] for j in member_speeds]
        rhs = [0.0] * len(closed) + [float(v) for v in member_speeds.values()]
        held = gb.held_compliances   # the shaft and a driveline's: rigid at the start
        rows += list(gb.compliance_rows[list(held)])
        rhs += [0.0] * len(held)
        rows.append(gb.input_row)
        rhs.append(float(input_speed))
        if output_speed is not None:
            rows.append(gb.output_row)
            rhs.append(float(output_speed))
        A, b = np.vstack(rows), np.array(rhs)
        if np.linalg.matrix_rank(A) < gb.n_speeds:
            if output_speed is None:
                raise ConfigError("initial.output_speed: required, the gear leaves the output "
                                  "speed free (give initial.output_speed in rad/s)")
            # members that the gear leaves free beyond input and output (a neutral with
            # nothing closed): the speeds of least kinetic energy, min q'Mq with A q = b
            Minv = self.modes.M_inv
            q = Minv @ A.T @ (np.linalg.pinv(A @ Minv @ A.T, rcond=1e-10) @ b)
        else:
            q, *_ = np.linalg.lstsq(A, b, rcond=None)
        scale = max(1.0, float(np.max(np.abs(b))))
        if np.max(np.abs(A @ q - b)) > 1e-9 * scale:
            raise ConfigError(f"initial: input_speed {input_speed!r} and output_speed "
                              f"{output_speed!r} violate the gear's kinematics")
        return q

    def _static_preload(self, q, closed):
        """Torques of the compliances (the shaft's first) as if rigid at t0: KKT with the
        gear's locks and every compliance's w_from = w_to (zero where there is none)."""
        gb = self.gearbox
        k = self._k
        rigid = list(gb.held_compliances)
        preload = np.zeros(k)
        if not rigid:
            return preload
        slips = (gb.G @ q).tolist()
        w_in = float(gb.drive_row @ q)
        u = self._forcing(slips, w_in, self._p, self._input_cmd, self._load,
                          self.modes.mode(sum(1 << i for i in closed)), None,
                          (gb.S @ q).tolist(), 0, [0.0] * k)
        f = self.modes.B @ np.array(u)
        H = self.modes.H[rigid]
        Gx = np.vstack([gb.G[closed], H]) if closed else H
        Minv = self.modes.M_inv
        lam = np.linalg.pinv(Gx @ Minv @ Gx.T, rcond=1e-10) @ (Gx @ Minv @ f)
        preload[rigid] = lam[len(closed):]
        return preload

    # ---- forcing --------------------------------------------------------------------------
    def _forcing(self, slips, w_in, p, input_cmd, load, mode, mu_out, obs=None, w_at=0,
                 states=None):
        """Non-stiff torques u = (Min, Mload, T_1..T_nc, extra..) [N*m]; friction only where
        slipping; the extra (external) torques from the inertia speeds ``obs[w_at:w_at + nw]``
        and the compliances' torque states `states` (the shaft's first).

        `mu_out`, when a list, receives mu_d of each slipping clutch with pressure.
        """
        u = [self._char(w_in) if input_cmd is None else input_cmd, load] + [0.0] * self._nc
        a, b, decay, cF, d = self._mu_a, self._mu_b, self._mu_decay, self._cF, self._dir
        for i in mode.free:
            if p[i] > 0.0:
                mu = a + b * math.exp(-decay * abs(slips[i]))
                if mu_out is not None:
                    mu_out[i] = mu
                u[2 + i] = cF[i] * p[i] * mu * d[i]
        if self._has_drag:
            drag = self._drag
            for i in mode.free:
                if drag[i]:
                    u[2 + i] += drag[i] * slips[i]
        if self._external is not None:
            u += self._external(obs[w_at:w_at + self._nw], states)
        return u

    def _predict(self, p_end, in_end, load_end, extrapolate):
        """u at the end of a step from the inputs at the end and the speed-dependent factors
        (mu_d, the input characteristic) at the start, or, with `extrapolate`, linearly
        extrapolated from the last two steps (second order, like Adams-Bashforth 2)."""
        u0, mu0 = self._u, self._mu
        if in_end is not None:
            min_end = in_end
        elif extrapolate:
            min_end = 2.0 * u0[0] - self._min_prev
        else:
            min_end = u0[0]
        u = [min_end, load_end] + [0.0] * self._nc
        a, b, decay, cF, d = self._mu_a, self._mu_b, self._mu_decay, self._cF, self._dir
        mu_prev = self._mu_prev if extrapolate else None
        for i in self._mode.free:
            if p_end[i] > 0.0:
                mu = mu0[i]
                if mu is None:
                    mu = a + b * math.exp(-decay * abs(self._obs[i]))
                elif extrapolate and mu_prev[i] is not None:
                    mu = 2.0 * mu - mu_prev[i]
                u[2 + i] = cF[i] * p_end[i] * mu * d[i]
        if self._has_drag:   # at the slip of the step's start
            drag, obs = self._drag, self._obs
            for i in self._mode.free:
                if drag[i]:
                    u[2 + i] += drag[i] * obs[i]
        if self._n_extra:   # held, or extrapolated like Min
            k0 = 2 + self._nc
            if extrapolate:
                u += [2.0 * a - b for a, b in zip(u0[k0:], self._u_prev[k0:])]
            else:
                u += u0[k0:]
        return u

    # ---- one step -------------------------------------------------------------------------
    def step(self, pressures, input_torque=None, load_torque=None):
        """Advance the model by one fixed step `dt`.

        Parameters
        ----------
        pressures : sequence of float
            Clutch pressures [Pa] at the end of the step, config order (ramped linearly from the
            previous values over the step). Not checked here: callers validate commands.
        input_torque : float, optional
            Commanded input torque at the end of the step [N*m]; None: the characteristic.
        load_torque : float, optional
            Load torque at the end of the step [N*m]; None keeps the previous value.
        """
        t_end = self._t_start + (self._n + 1) * self.dt
        if self._history and self._kernel is not None:   # the nominal step compiled
            if not self._arrays_ok:
                self._push()
            mode = self._mode
            code = self._kernel(self._st, self._con, mode.fast, mode.react, self._mask,
                                pressures, input_torque, load_torque)
            if code & 3 != step_kernel.EVENT_INSIDE:
                self._lists_ok, self._now_lists = False, {}
                self._n += 1
                self.t = t_end
                if code & 3 == step_kernel.ACCEPTED_RESOLVE:
                    self._resolve_after_kernel(code)
                return
            self._lists()   # an event inside the step: the Python path takes it
        self._step_python(pressures, input_torque, load_torque, t_end)

    def _step_python(self, pressures, input_torque, load_torque, t_end):
        """:meth:`step` in Python: the nominal trial, then events located and resolved."""
        p_end = list(pressures)
        load_end = self._load if load_torque is None else float(load_torque)
        mode = self._mode
        if self._history:
            res = self._trial_fast(mode, p_end, input_torque, load_end)
        else:
            res = self._trial(mode.step, mode, p_end, input_torque, load_end)
        theta, cand, brk = self._detect(res, p_end)
        events = 0
        while theta < 1.0 - 1e-9 and events < MAX_EVENTS_PER_STEP:
            events += 1
            remaining = t_end - self.t
            if theta > 1e-12:  # integrate to the event, then resolve there
                p_ev, in_ev, load_ev = self._inputs_at(theta, p_end, input_torque, load_end)
                h_ev = theta * remaining
                res = self._trial(mode.step_matrix(h_ev), mode, p_ev, in_ev, load_ev)
                _, more, _ = self._detect(res, p_ev)
                self._accept(res, p_ev, in_ev, load_ev, self.t + h_ev)
                cand |= more
            self._resolve(cand, brk)
            mode = self._mode
            res = self._trial(mode.step_matrix(t_end - self.t), mode, p_end, input_torque,
                              load_end)
            theta, cand, brk = self._detect(res, p_end)
        self._accept(res, p_end, input_torque, load_end, t_end)
        self._history = events == 0
        if (cand or brk) and self._resolve(cand, brk):
            self._history = False
        self._n += 1
        self.t = t_end

    def _resolve_after_kernel(self, code):
        """A compiled step ended on an event: resolve it in Python, as :meth:`step` does."""
        _, cand, brk = step_kernel.decode(code)
        self._pull()
        self._history = not self._resolve(cand, brk)

    def run_rows(self, pressures, input_torque, load_torque, rows, start=1, stop=None):
        """Steps of an open-loop run with every input known: step k (from `start` to `stop`
        - 1) takes ``pressures[k]`` and ``input_torque[k]`` and writes :meth:`row` into
        ``rows[k]``.

        Parameters
        ----------
        pressures : ndarray, shape (n, nc)
            Clutch pressures [Pa] at the end of each step.
        input_torque : ndarray, shape (n,)
            Commanded input torque [N*m] at the end of each step; NaN: the characteristic.
        load_torque : float
            Load torque [N*m], the same for every step.
        rows : ndarray, shape (n, len(row()))
            Receives the state after each step.
        start, stop : int
            The steps to take (default: 1 to the end).

        Notes
        -----
        The same as calling :meth:`step` and :meth:`write_row` for each k; with the compiled
        kernel, runs of nominal steps are taken in one call.
        """
        stop = len(rows) if stop is None else stop
        k, load = start, float(load_torque)
        if self._kernel is not None:
            pressures = np.ascontiguousarray(pressures, dtype=float)
            input_torque = np.ascontiguousarray(input_torque, dtype=float)
        while k < stop:
            if self._history and self._kernel is not None:
                if not self._arrays_ok:
                    self._push()
                mode = self._mode
                k_next, code = step_kernel.run_steps(
                    self._st, self._con, mode.fast, mode.react, self._mask, pressures,
                    input_torque, load, self._t_start, self.dt, self._n, (k, stop), rows)
                if k_next > k:
                    self._lists_ok, self._now_lists = False, {}
                    self._n += k_next - k
                    self.t = self._t_start + self._n * self.dt
                k = k_next
                if code < 0 or k >= stop:
                    break
                if code & 3 == step_kernel.ACCEPTED_RESOLVE:   # taken; resolve, then its row
                    self._lists_ok, self._now_lists = False, {}
                    self._n += 1
                    self.t = self._t_start + self._n * self.dt
                    self._resolve_after_kernel(code)
                    self.write_row(rows[k])
                    k += 1
                    continue
            # no history, or the kernel found an event in this step: the Python path takes it
            tau = float(input_torque[k])
            self._lists()
            self._step_python(list(map(float, pressures[k])), None if tau != tau else tau, load,
                              self._t_start + (self._n + 1) * self.dt)
            self.write_row(rows[k])
            k += 1

    def _inputs_at(self, theta, p_end, in_end, load_end):
        """Inputs a fraction `theta` of the way from now to the step's end values."""
        p_ev = [p0 + theta * (p1 - p0) for p0, p1 in zip(self._p, p_end)]
        in_ev = None if in_end is None else (self._u[0] + theta * (in_end - self._u[0])
                                             if self._input_cmd is not None else in_end)
        return p_ev, in_ev, self._load + theta * (load_end - self._load)

    def _trial(self, step_matrix, mode, p_end, in_end, load_end):
        """Predictor and corrector over one (sub)step in `mode`; the state is not changed.

        Returns (observation list [x1, slips, My, speeds], u1, reactions list).
        """
        x0, u0, m, nc = self._x, self._u, self._m, self._nc
        u1 = self._predict(p_end, in_end, load_end, False)
        obs = (step_matrix @ np.array(x0 + [a + b for a, b in zip(u0, u1)])).tolist()
        mu1 = [None] * nc
        k, n = self._k, self._n_q
        w_at = m + nc + k
        u1 = self._forcing(obs[m:m + nc], obs[self._in_obs], p_end, in_end, load_end, mode, None,
                           obs, w_at, obs[n:m])
        obs = (step_matrix @ np.array(x0 + [a + b for a, b in zip(u0, u1)])).tolist()
        u1 = self._forcing(obs[m:m + nc], obs[self._in_obs], p_end, in_end, load_end, mode, mu1,
                           obs, w_at, obs[n:m])
        if mode.mask:
            reactions = (mode.react @ np.array(u1 + obs[m + nc:m + nc + k])).tolist()
        else:
            reactions = [0.0] * nc
        return obs, u1, reactions, mu1

    def _trial_fast(self, mode, p_end, in_end, load_end):
        """The nominal step with extrapolated u: one matrix product gives the new state, its
        observation and the reactions; the reactions are then corrected for u's true value."""
        m, nc = self._m, self._nc
        up = self._predict(p_end, in_end, load_end, True)
        z = self._x + [a + b for a, b in zip(self._u, up)] + up
        out = (mode.fast @ np.array(z)).tolist()
        nk = len(out) - nc
        obs = out[:nk]
        mu1 = [None] * nc
        u1 = self._forcing(obs[m:m + nc], obs[self._in_obs], p_end, in_end, load_end, mode, mu1,
                           obs, m + nc + self._k, obs[self._n_q:m])
        T = out[nk:]
        for i, row in mode.react_u:
            T[i] += sum([r * (a - b) for r, a, b in zip(row, u1, up)])
        return obs, u1, T, mu1

    def _accept(self, res, p, in_cmd, load, t):
        obs, u, T, mu = res
        m, nc = self._m, self._nc
        self._mu_prev, self._min_prev, self._u_prev = self._mu, self._u[0], self._u
        self._x = obs[:m]
        self._obs = obs[m:]
        self._u, self._T, self._mu = u, T, mu
        self._p = p
        self._input_cmd = in_cmd
        self._load = load
        self.t = t
        self.locks.follow_slips(self._obs, p)
        self._arrays_ok = False

    # ---- mode logic ----------------------------------------------------------------------
    def _set_mode(self, mask):
        self.locks.set_mode(mask)
        self._mask = mask
        self._mode = self.locks.mode

    def _detect(self, res, p_end):
        """Earliest event of the trial `res`: (theta, lock candidates, breakaway candidates)."""
        obs, T1, m, nc = res[0], res[2], self._m, self._nc
        return self.locks.locate(self._obs, self._T, self._p, obs[m:m + nc], T1, p_end)

    def _resolve(self, candidates, breakaway=()):
        """Make the locked set consistent now (:meth:`ClutchLocks.resolve`); True if it changed."""
        x, changed = self.locks.resolve(self.t, self._x, self._p, self._reactions, candidates,
                                        breakaway)
        self._mask, self._mode = self.locks.mask, self.locks.mode
        self._x = x
        self._evaluate_state()
        return changed

    def _reactions(self, x, mode):
        return self._evaluate(x, mode)[2]

    def _evaluate_state(self):
        """Observation, forcing and reactions of the current state in the current mode."""
        self._obs, self._u, self._T, self._mu = self._evaluate(self._x, self._mode)
        self._arrays_ok = False

    def _evaluate(self, x, mode):
        m, nc = self._m, self._nc
        obs = (self.modes.kin @ np.array(x)).tolist()
        mu = [None] * nc
        k = self._k
        u = self._forcing(obs[:nc], obs[nc + k + self.gearbox.drive], self._p,
                          self._input_cmd, self._load, mode, mu, obs, nc + k, list(x[m - k:m]))
        if mode.mask:
            T = (mode.react @ np.array(u + obs[nc:nc + k])).tolist()
        else:
            T = [0.0] * nc
        return obs, u, T, mu

    # ---- event-driven use (a variable-step solver drives the same mode logic) ------------
    def derivative(self, x, pressures):
        """dx/dt [rad/s^2, N*m/s] of state `x` (q, Mc) in the current mode and directions."""
        self._lists()
        mode = self._mode
        obs = self.modes.kin @ x
        k = self._k
        u = self._forcing(obs[:self._nc], obs[self._nc + k + self.gearbox.drive],
                          pressures, self._input_cmd, self._load, mode, None,
                          obs.tolist(), self._nc + k, list(x[self._m - k:self._m]))
        return mode.A @ x + mode.Bu @ np.array(u)

    def reactions(self, x, pressures):
        """Torques [N*m] the locked clutches carry at state `x` (zeros for open clutches)."""
        self._lists()
        self._p = list(pressures)
        self._arrays_ok = False
        return self._evaluate(list(x), self._mode)[2]

    def set_state(self, t, x, pressures):
        """Set time [s], state `x` (q, Mc) and pressures [Pa] in the current mode, unresolved."""
        self._lists()
        self.t = float(t)
        self._x = [float(v) for v in x]
        self._p = list(pressures)
        self._evaluate_state()
        self._history = False

    def jump_to(self, t, x, pressures, candidates=(), arm=(), breakaway=()):
        """Set the state at instant `t` (after a located event) and resolve the mode there.

        Parameters
        ----------
        t : float
            Time [s].
        x : array_like
            State (q, Mc) [rad/s, N*m].
        pressures : sequence of float
            Pressures at `t` [Pa].
        candidates : iterable of int
            Clutches whose slip reached zero: tested for locking.
        arm : iterable of int
            Clutches whose slip has moved away from zero: armed for lock tests again.
        breakaway : iterable of int
            Locked clutches whose reaction reached their capacity: unlocked.

        Returns
        -------
        bool
            True if the locked set changed.
        """
        self.set_state(t, x, pressures)
        armed, free = self.locks.armed, self.gearbox.free_direction
        for i in arm:
            armed[i] = True
        for i in self._mode.free:
            if abs(self._obs[i]) > DIRECTION_DEADBAND and not free[i]:
                self._dir[i] = 1.0 if self._obs[i] > 0.0 else -1.0
        changed = self._resolve(set(candidates), breakaway)
        for i in set(candidates) - set(self._mode.locked):
            if armed[i] and not free[i]:  # crossed zero without pressure: friction reverses
                self._dir[i] = -self._dir[i]
        self._history = False
        return changed

    @property
    def events(self):
        """Located lock/unlock events ``(t [s], clutch, 'lock'|'unlock', torque [N*m],
        capacity [N*m])`` since the last :meth:`reset`."""
        return self.locks.events

    @property
    def armed(self):
        """Per clutch: may it lock when its slip reaches zero (False right after breakaway)."""
        self._lists()
        return list(self.locks.armed)

    @property
    def directions(self):
        """Per clutch friction direction (+1/-1) used while slipping."""
        self._lists()
        return list(self._dir)

    @property
    def mode(self):
        """The current :class:`pgbox_sim.model.modes.Mode`."""
        return self._mode

    # ---- outputs --------------------------------------------------------------------------
    @property
    def speeds(self):
        """Inertia speeds w_1..w_nw [rad/s]."""
        return self._now("obs")[self._nc + self._k:]

    @property
    def slips(self):
        """Clutch slips s_i [rad/s]."""
        return self._now("obs")[:self._nc]

    def _lock_pattern(self):
        """(locked list, locked indices) of the current locked set, made once per set."""
        mask = self._mask
        pattern = self._lock_patterns.get(mask)
        if pattern is None:
            nc = self._nc
            pattern = self._lock_patterns[mask] = (
                [bool(mask >> i & 1) for i in range(nc)],
                tuple(i for i in range(nc) if mask >> i & 1))
        return pattern

    @property
    def torques(self):
        """Clutch torques [N*m], opposing positive slip: reaction if locked, else friction."""
        T = self._now("T")
        torques = self._now("u")[2:2 + self._nc]
        for i in self._lock_pattern()[1]:
            torques[i] = T[i]
        return torques

    @property
    def locked(self):
        """Lock state of each clutch (list of bool)."""
        return list(self._lock_pattern()[0])

    @property
    def locked_mask(self):
        """Locked set as a bitmask (bit i: clutch i)."""
        return self._mask

    @property
    def capacities(self):
        """Static capacities c_F*mu_s*p [N*m] at the current pressures."""
        return [c * p for c, p in zip(self.locks.capacity_per_pa, self._now("p"))]

    @property
    def pressures(self):
        """Applied clutch pressures [Pa]."""
        return list(self._now("p"))

    @property
    def shaft_torque(self):
        """Shaft torque My = Mc + mu*(w_from - w_to) [N*m]."""
        return self._now("obs")[self._nc]

    @property
    def compliance_torques(self):
        """Torques My [N*m] of the driveline's compliances (:attr:`Gearbox.compliances`, in
        their order; empty without a driveline): state plus damping."""
        nc = self._nc
        return self._now("obs")[nc + 1:nc + self._k]

    @property
    def compliance_states(self):
        """The compliances' torque states Mc [N*m], the shaft's first (x after q)."""
        return self._now("x")[self._n_q:]

    @property
    def input_torque(self):
        """Input torque [N*m] acting now."""
        return self._now("u")[0]

    @property
    def external_torques(self):
        """The extra external torques acting now [N*m] (a converter: pump, turbine)."""
        return self._now("u")[2 + self._nc:]

    @property
    def load_torque(self):
        """Load torque [N*m] acting now."""
        return self._now("u")[1]

    @property
    def state(self):
        """State vector x = (q, Mc): generalized speeds [rad/s] and elastic torque [N*m]."""
        self._lists()
        return np.array(self._x)

    def outputs(self):
        """Everything a state message carries, in one call (what a real-time publisher reads
        each tick).

        Returns
        -------
        tuple
            ``(speeds, slips, torques, capacities, pressures, locked, shaft_torque,
            input_torque, load_torque, gear)``: lists as the properties of the same names
            (locked: a list shared per locked set, not to be changed), then floats and the gear
            id or None.
        """
        nc = self._nc
        obs, u, T, p = self._now("obs"), self._now("u"), self._now("T"), list(self._now("p"))
        locked, locked_idx = self._lock_pattern()
        torques = u[2:2 + nc]
        for i in locked_idx:
            torques[i] = T[i]
        capacities = [c * v for c, v in zip(self.locks.capacity_per_pa, p)]
        return (obs[nc + self._k:], obs[:nc], torques, capacities, p, locked, obs[nc], u[0],
                u[1], self.gear)

    def output_writer(self, offsets, copies=(), no_gear=-128):
        """A function that writes what :meth:`outputs` gives into a buffer (a publisher that
        sends a state as its bytes): from the compiled step's state when that is current
        (:func:`step_kernel.outputs_into`, one call, no lists made), else from the lists.

        Parameters
        ----------
        offsets : dict
            Byte offset in the buffer of each field to write, by its name in
            :data:`step_kernel.OUTPUT_FIELDS`. Little endian: float64; ``locked`` one byte
            (0/1) per element; ``stamp`` the time given to ``write`` as int32 seconds and
            uint32 nanoseconds (rounded to the nearest); ``gear`` the gear id as int8.
        copies : sequence of (int, int, int)
            ``(destination, source, bytes)`` copied within the buffer after the fields are
            written (a field that repeats another).
        no_gear : int
            What ``gear`` is when the locked set matches no gear.

        Returns
        -------
        callable
            ``write(buf, t=0.0)``: the outputs now into the writable buffer `buf` (a
            ``bytearray``), the stamp of time `t` [s].
        """
        names = step_kernel.OUTPUT_FIELDS
        unknown = sorted(set(offsets) - set(names))
        if unknown:
            raise ValueError(f"output_writer: {unknown} are not outputs; expected some of "
                             f"{', '.join(names)}")
        arrays = {"speeds": self._nw, "slips": self._nc, "torques": self._nc,
                  "capacities": self._nc, "pressures": self._nc, "locked": self._nc}
        formats = {"locked": f"<{self._nc}?", "stamp": "<iI", "gear": "<b"}
        packers = [(k, struct.Struct(formats.get(name, f"<{arrays.get(name, 1)}d")),
                    offsets[name], name) for k, name in enumerate(names) if name in offsets]
        table = np.array([offsets.get(name, -1) for name in names], dtype=np.int64)
        moves = np.array([v for c in copies for v in c], dtype=np.int64)
        compiled = step_kernel.outputs_into if self._kernel is not None else None
        gear_of = self._gear_of_mask

        def write(buf, t=0.0):
            gear = gear_of.get(self._mask, -1)
            if gear == -1:   # not seen yet
                gear = self.gear
            if gear is None:
                gear = no_gear
            if compiled is not None and self._arrays_ok:
                compiled(self._st, self._con, self._mask, buf, table, moves, t, gear)
                return
            values = self.outputs()[:9] + (None, gear)
            for k, packer, at, name in packers:
                if name == "stamp":
                    packer.pack_into(buf, at, *divmod(int(round(t * 1e9)), 1_000_000_000))
                elif name in arrays:
                    packer.pack_into(buf, at, *values[k])
                else:
                    packer.pack_into(buf, at, values[k])
            for to, source, n in copies:
                buf[to:to + n] = buf[source:source + n]
        return write

    def row(self):
        """The state as one CSV row (list of float): t, speeds, slips, torques, locked (1/0),
        shaft, input and load torque (:func:`pgbox_sim.model.run_csv.csv_columns`)."""
        return ([self.t] + self.speeds + self.slips + self.torques
                + [1.0 if v else 0.0 for v in self._lock_pattern()[0]]
                + [self.shaft_torque, self.input_torque, self.load_torque])

    def write_row(self, row):
        """Write :meth:`row` into `row` (a float ndarray of its length), straight from the
        compiled step's state where that is current (no lists made)."""
        if self._lists_ok:
            row[:] = self.row()
        else:
            self._row_kernel(self._st, self._con, self.t, self._mask, row)

    def loss_spec(self, index, pump=None, turbine=None):
        """What :meth:`accumulate_losses` reads (a float vector): the elements `index` whose
        losses count, and the inertia indices of a torque converter's `pump` and `turbine`
        (None: no converter; its pump and turbine torques must be the first external
        torques)."""
        first = self._nc + self._k   # the speeds' start in the observation
        speeds = [-1.0, -1.0] if pump is None else [first + pump, first + turbine]
        return np.array([len(index), *speeds, *index], dtype=float)

    def accumulate_losses(self, spec, drag, half, acc):
        """The losses [W] at the step's end, integrated by the trapezoid into `acc`.

        Parameters
        ----------
        spec : ndarray
            From :meth:`loss_spec`: n elements, a converter or none.
        drag : float
            [N*m/(rad/s)] the drag coefficient of an open element: its drag torque is
            ``drag * slip``, its loss ``drag * slip**2``, into the ATF.
        half : float
            [s] half the step: the trapezoid's weight.
        acc : ndarray
            float64[2 (n + 1)], updated: the heat [J] of each element's plates and the ATF's,
            then the losses [W] at the last step's end (NaN: none yet, the first step). A
            locked element loses nothing; an open one ``|T slip| - drag slip**2`` (at least
            0) to its plates; the ATF takes the drag and the converter's loss.
        """
        if self._kernel is not None and self._arrays_ok:   # the flat state is current
            self._loss_kernel(self._st, self._con, self._mask, spec, drag, half, acc)
            return
        n, nc = int(spec[0]), self._nc
        locked = self._lock_pattern()[0]
        obs, u = self._now("obs"), self._now("u")
        plate, atf = [], 0.0
        for i in spec[3:3 + n].astype(int).tolist():
            if locked[i]:
                plate.append(0.0)
                continue
            s = obs[i]
            d = drag * s * s
            atf += d
            loss = abs(u[2 + i] * s) - d
            plate.append(loss if loss > 0.0 else 0.0)
        if spec[1] >= 0.0:
            atf += u[2 + nc] * obs[int(spec[1])] - u[3 + nc] * obs[int(spec[2])]
        plate.append(atf)
        before = acc[n + 1:].tolist()
        if before[0] != before[0]:
            before = plate
        for k, (b, loss) in enumerate(zip(before, plate)):
            acc[k] += half * (b + loss)
        acc[n + 1:] = plate

    @property
    def gear(self):
        """Gear id implied by the locked set, or None (in a shift)."""
        mask = self._mask
        gear = self._gear_of_mask.get(mask, -1)
        if gear == -1:   # not seen yet (None is a valid answer: no gear)
            gear = self._gear_of_mask[mask] = self.gearbox.gear_of(
                i for i in range(self._nc) if mask >> i & 1)
        return gear
