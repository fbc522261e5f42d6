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
A driveline adds compliances (docs/model.md section 10): ``Mc`` is then a vector, one torque
state per compliance (the shaft's first, zero without a shaft), ``h`` a matrix ``H`` of their
rows and ``f = B u - H^T My``; forcing terms may drive a compliance's state directly (a tyre's
relaxation), through ``Bx``.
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
        n, nc, k = gearbox.n_speeds, gearbox.n_clutches, gearbox.n_compliances
        extra = gearbox.extra_torque_rows   # further external torques (a torque converter)
        self.n, self.nc, self.k, self.m, self.nu = n, nc, k, n + k, nc + 2 + len(extra)
        self.M_inv = np.linalg.inv(gearbox.M)
        H = self.H = gearbox.compliance_rows
        self.stiffness, self.damping = gearbox.compliance_stiffness, gearbox.compliance_damping
        # generalized forces from the non-stiff torques u = (Min, Mload, T_1..T_nc, extra..)
        self.B = np.column_stack([gearbox.drive_row, -gearbox.load_row, -gearbox.G.T,
                                  *(gearbox.S.T @ row for row in extra)])
        # forcing terms that drive a compliance's torque state (a tyre's relaxation)
        self.Bx = np.zeros((k, self.nu))
        for j, rate in enumerate(gearbox.extra_rates):
            if rate >= 0:
                self.Bx[rate, nc + 2 + j] = 1.0
        # observation rows, the same in every mode: slips, compliance torques My, speeds
        nw = gearbox.S.shape[0]
        kin = np.zeros((nc + k + nw, self.m))
        kin[:nc, :n] = gearbox.G
        kin[nc:nc + k, :n] = self.damping[:, None] * H
        kin[nc:nc + k, n:] = np.eye(k)
        kin[nc + k:, :n] = gearbox.S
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
        H = table.H
        A = np.zeros((m, m))
        A[:n, :n] = -(P @ H.T) @ (table.damping[:, None] * H)
        A[:n, n:] = -P @ H.T
        A[n:, :n] = table.stiffness[:, None] * H
        self.A = A
        Bu = np.zeros((m, table.nu))
        Bu[:n] = P @ table.B
        Bu[n:] = table.Bx
        self.Bu = Bu
        # reactions from (u, My): T = R (B u - H^T My)
        self.react = np.column_stack([R @ table.B, -(R @ H.T)])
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
        my = top[t.m + nc:t.m + nc + t.k]  # compliance torques My1 of [x0; u0 + u1]
        react_my = self.react[:, nu:]
        rows_T = np.hstack([react_my @ my, self.react[:, :nu]])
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
