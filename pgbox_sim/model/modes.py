"""Per-mode matrices of the constrained gearbox (docs/model.md section 2).

A *mode* is the set of locked clutches, stored as a bitmask (bit i = clutch i locked). For a mode
with locked Jacobian rows ``G_L`` the KKT system

    [ M    G_L^T ] [ qddot ]   [ f ]
    [ G_L  0     ] [ T_L   ] = [ 0 ]

is solved once, symbolically, into two matrices that the real-time step only multiplies:

* ``P`` (n, n), the constrained compliance: ``qddot = P f``;
* ``R`` (nc, n), the reactions: ``T_L = R f`` (zero rows for open clutches). Redundant locks
  (a tie-up) make ``G_L M^-1 G_L^T`` singular; its pseudo-inverse gives the minimum-norm split.

The state is ``x = (q, Mc)`` [rad/s, N*m] and the non-stiff forcing ``u = (Min, Mload, T_1..T_nc)``
[N*m] enters linearly through ``f = B u - h My`` with ``My = Mc + mu h q`` (the shaft torque).
Within a mode the dynamics are ``x' = A x + Bu u``; the trapezoidal rule over a step ``dt`` with
``u`` averaged between the ends gives ``x1 = Phi x0 + Gam (u0 + u1)``, stored as one matrix.
"""
import numpy as np

#: Below this many clutches every mode is built at start (2**nc modes); above, on first use.
EAGER_MODES_MAX_CLUTCHES = 8


class ModeTable:
    """Matrices of every mode of a gearbox for a fixed step.

    Parameters
    ----------
    gearbox : Gearbox
        The topology (see :mod:`pgbox_sim.model.gearbox`).
    dt : float
        Nominal step [s]; :meth:`step_matrix` builds other step sizes on demand (events).
    eager : bool, optional
        Build every mode now (a real-time loop: no first-use cost in a tick) or each on first
        use (an offline run visits a few). Default: now up to
        :data:`EAGER_MODES_MAX_CLUTCHES` clutches.
    """

    def __init__(self, gearbox, dt, eager=None):
        self.gearbox = gearbox
        self.dt = float(dt)
        n, nc = gearbox.n_speeds, gearbox.n_clutches
        extra = gearbox.extra_torque_rows   # further external torques (a torque converter)
        self.n, self.nc, self.m, self.nu = n, nc, n + 1, nc + 2 + len(extra)
        self.M_inv = np.linalg.inv(gearbox.M)
        h = gearbox.shaft_row
        # generalized forces from the non-stiff torques u = (Min, Mload, T_1..T_nc, extra..)
        self.B = np.column_stack([gearbox.drive_row, -gearbox.output_row, -gearbox.G.T,
                                  *(gearbox.S.T @ row for row in extra)])
        # observation rows, the same in every mode: slips, shaft torque My, inertia speeds
        nw = gearbox.S.shape[0]
        kin = np.zeros((nc + 1 + nw, self.m))
        kin[:nc, :n] = gearbox.G
        kin[nc, :n] = gearbox.damping * h
        kin[nc, n] = 1.0
        kin[nc + 1:, :n] = gearbox.S
        self.kin = kin
        self._modes = {}
        build_all = nc <= EAGER_MODES_MAX_CLUTCHES if eager is None else eager
        if build_all:
            for mask in range(1 << nc):
                self.mode(mask)

    # ---- building -------------------------------------------------------------------------
    def mode(self, mask):
        """The :class:`Mode` of locked-set bitmask `mask` (built once, then cached)."""
        mode = self._modes.get(mask)
        if mode is None:
            mode = self._modes[mask] = Mode(self, mask)
        return mode

    def locked_rows(self, mask):
        """Indices of the clutches locked in `mask`."""
        return [i for i in range(self.nc) if mask >> i & 1]


class Mode:
    """Matrices of one locked set; see the module docstring for the equations."""

    def __init__(self, table, mask):
        gb = table.gearbox
        n, m = table.n, table.m
        self.mask = mask
        self.locked = tuple(table.locked_rows(mask))
        self.free = tuple(i for i in range(table.nc) if i not in self.locked)
        Minv = table.M_inv
        P, R = Minv.copy(), np.zeros((table.nc, n))
        if self.locked:
            GL = gb.G[list(self.locked)]
            K = GL @ Minv @ GL.T
            RL = np.linalg.pinv(K, rcond=1e-10) @ GL @ Minv
            P = Minv - Minv @ GL.T @ RL
            P = 0.5 * (P + P.T)  # symmetric by construction; remove round-off
            R[list(self.locked)] = RL
        self.P, self.R = P, R
        self.projection = P @ gb.M  # M-orthogonal projection onto the mode's speeds
        h = gb.shaft_row
        A = np.zeros((m, m))
        A[:n, :n] = -gb.damping * np.outer(P @ h, h)
        A[:n, n] = -P @ h
        A[n, :n] = gb.stiffness * h
        self.A = A
        Bu = np.zeros((m, table.nu))
        Bu[:n] = P @ table.B
        self.Bu = Bu
        # reactions from (u, My): T = R (B u - h My)
        self.react = np.column_stack([R @ table.B, -(R @ h)])
        # d T_L / d u, per locked clutch: [(i, row over u), ...] for corrections in the step
        self.react_u = [(i, self.react[i, :table.nu].tolist()) for i in self.locked]
        self._table = table
        self.step = self.step_matrix(table.dt)
        self.fast = self._fast_matrix()

    def _fast_matrix(self):
        """Nominal step with the reactions too: ``[x1; kin x1; T1] = fast @ [x0; u0+u1; u1]``."""
        t = self._table
        nc, nu = t.nc, t.nu
        top = self.step  # (m + nkin, m + nu)
        my = top[t.m + nc]  # shaft torque My1 as a function of [x0; u0 + u1]
        react_my = self.react[:, nu]
        rows_T = np.hstack([np.outer(react_my, my), self.react[:, :nu]])
        return np.vstack([np.hstack([top, np.zeros((top.shape[0], nu))]), rows_T])

    def step_matrix(self, dt):
        """Stacked trapezoidal step: ``[x1; kin x1] = step @ [x0; u0 + u1]`` for step `dt` [s].

        Returns
        -------
        ndarray, shape (m + nkin, m + nu)
            Rows ``0..m-1`` give the new state; the rest its observation (slips, My, speeds).
        """
        m = self._table.m
        eye = np.eye(m)
        W = np.linalg.inv(eye - 0.5 * dt * self.A)
        phi = W @ (eye + 0.5 * dt * self.A)
        gam = 0.5 * dt * W @ self.Bu
        top = np.hstack([phi, gam])
        return np.vstack([top, self._table.kin @ top])
