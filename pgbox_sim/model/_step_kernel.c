/*
 * The nominal model step compiled (and the hydraulics around it: actuators_advance, below):
 * see pgbox_sim/model/step_kernel.py for what it does, the
 * layout of the flat state vector and of the constants, and the return codes. Every operation
 * follows the Python path of GearboxSimulator.step (simulator.py) and ClutchLocks.locate /
 * follow_slips (lock_logic.py) in the same order, so that the two agree to round-off.
 *
 * Built by setup.py (make setup, colcon build) as pgbox_sim.model._step_kernel; optional: without
 * it the simulator runs its Python path.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* must equal lock_logic.py's constants; step_kernel.py checks them against the module's */
#define DIRECTION_DEADBAND 1e-9
#define CAPACITY_MARGIN 1e-9
#define SAME_INSTANT 1e-9

#define ACCEPTED 0
#define ACCEPTED_RESOLVE 1
#define EVENT_INSIDE 2
#define CAND_SHIFT 2
#define BRK_SHIFT 32

/* constants vector: m, nc, nk, nu, in_obs, a, b, decay, eps, below, above, nseg, the offset of
 * the engine section (0: none), the offset of the converter section (0: none), the number of
 * compliance torque states K (the shaft's and a driveline's), the offset of the tyre section
 * (0: none), then c_F[nc],
 * capacity per pressure[nc], free direction[nc], segments[4 * nseg], then the sections:
 *   engine: reduction floor, drag table, full-load table
 *   converter: engine (pump) inertia index, turbine inertia index, 1/K^2 table, torque ratio table
 *   tyre: wheel and body inertia index, the tread's state index in x, the index in u of its
 *         two forcing terms, saturation torque, relaxation rate per body speed, damping over
 *         stiffness (driveline.py: Tyre.forcing)
 * a table being n, x[n], y[n]. */
#define HEAD 16

typedef struct {
    Py_ssize_t m, nc, nk, nu, K;
    Py_ssize_t X, OBS, U, UPREV, T, MU, MUPREV, P, DIR, ARMED, NEEDED, MINPREV, LOAD, INCMD,
        PEND, ENG, DRAG, WZ, WOUT, WU, WMU, size;
} layout_t;

static void make_layout(layout_t *L, const double *con)
{
    L->m = (Py_ssize_t)con[0];
    L->nc = (Py_ssize_t)con[1];
    L->nk = (Py_ssize_t)con[2];
    L->nu = (Py_ssize_t)con[3];
    L->K = (Py_ssize_t)con[14];
    L->X = 0;
    L->OBS = L->X + L->m;
    L->U = L->OBS + L->nk;
    L->UPREV = L->U + L->nu;
    L->T = L->UPREV + L->nu;
    L->MU = L->T + L->nc;
    L->MUPREV = L->MU + L->nc;
    L->P = L->MUPREV + L->nc;
    L->DIR = L->P + L->nc;
    L->ARMED = L->DIR + L->nc;
    L->NEEDED = L->ARMED + L->nc;
    L->MINPREV = L->NEEDED + L->nc;
    L->LOAD = L->MINPREV + 1;
    L->INCMD = L->LOAD + 1;
    L->PEND = L->INCMD + 1;
    L->ENG = L->PEND + L->nc; /* the engine's pedal, governor torque, reduction, fuel cut */
    L->DRAG = L->ENG + 4; /* drag coefficient of each element while open [N*m/(rad/s)] */
    L->WZ = L->DRAG + L->nc;
    L->WOUT = L->WZ + L->m + 2 * L->nu;
    L->WU = L->WOUT + L->m + L->nk + L->nc;
    L->WMU = L->WU + L->nu;
    L->size = L->WMU + L->nc;
}

/* A float64 buffer of at least `need` items; writable if asked. 0 on success. */
static int get_doubles(PyObject *obj, Py_buffer *view, Py_ssize_t need, int writable,
                       const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return -1;
    if (view->itemsize != 8 || view->len < need * 8) {
        PyErr_Format(PyExc_ValueError, "%s: need a C-contiguous float64 array of %zd values",
                     name, need);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* The flat state st of a call, checked against the layout its constants con give (into *L):
 * st's view in *vst; con's in *vcon when the caller reads the constants (vcon not NULL), else
 * released here. The caller releases what it holds; -1 with an exception set, nothing held. */
static int get_state(PyObject *st_obj, PyObject *con_obj, int writable, layout_t *L,
                     Py_buffer *vst, Py_buffer *vcon)
{
    Py_buffer con;
    if (get_doubles(con_obj, &con, HEAD, 0, "con") < 0)
        return -1;
    make_layout(L, (const double *)con.buf);
    if (get_doubles(st_obj, vst, L->size, writable, "st") < 0) {
        PyBuffer_Release(&con);
        return -1;
    }
    if (vcon != NULL)
        *vcon = con;
    else
        PyBuffer_Release(&con);
    return 0;
}

static double mu_dynamic(double a, double b, double decay, double slip)
{
    return a + b * exp(-decay * fabs(slip));
}

/* A piecewise-linear table (n, x[n], y[n]), constant outside: as tables.Table.__call__. */
static double table(const double *t, double x)
{
    const Py_ssize_t n = (Py_ssize_t)t[0];
    const double *xs = t + 1, *ys = t + 1 + n;
    if (x <= xs[0])
        return ys[0];
    if (x >= xs[n - 1])
        return ys[n - 1];
    Py_ssize_t lo = 0, hi = n; /* bisect_right: the first k with xs[k] > x */
    while (lo < hi) {
        const Py_ssize_t mid = (lo + hi) / 2;
        if (x < xs[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    const Py_ssize_t k = lo;
    const double x0 = xs[k - 1], x1 = xs[k];
    return ys[k - 1] + (ys[k] - ys[k - 1]) * (x - x0) / (x1 - x0);
}

static const double *next_table(const double *t)
{
    return t + 1 + 2 * (Py_ssize_t)t[0];
}

/* The engine's torque at `speed` with its states `eng` (pedal, governor, reduction, fuel cut):
 * as engine.Engine.torque. */
static double engine_torque(const double *sec, const double *eng, double speed)
{
    const double floor_torque = sec[0];
    const double *drag_t = sec + 1, *full_t = next_table(drag_t);
    const double drag = table(drag_t, speed);
    if (eng[3] != 0.0)
        return drag;
    const double demand = drag + eng[0] * (table(full_t, speed) - drag) + eng[1];
    if (eng[2] > 0.0 && demand > floor_torque) {
        const double reduced = demand - eng[2];
        return reduced > floor_torque ? reduced : floor_torque;
    }
    return demand;
}

#define CONVERTER_SPEED_FLOOR 1e-6
/* (T_pump, T_turbine) of the converter: as converter.ConverterData.torques. */
static void converter_torques(const double *sec, double wp, double wt, double *out)
{
    const double *coef = sec + 2, *ratio = next_table(coef);
    out[0] = out[1] = 0.0;
    if (fabs(wp) < CONVERTER_SPEED_FLOOR && fabs(wt) < CONVERTER_SPEED_FLOOR)
        return;
    if (wp >= wt) {
        if (wp <= 0.0)
            return;
        double sr = wt / wp;
        sr = sr > 0.0 ? sr : 0.0;
        const double t_pump = table(coef, sr) * wp * wp;
        out[0] = t_pump;
        out[1] = table(ratio, sr) * t_pump;
        return;
    }
    if (wt <= 0.0)
        return;
    double sr = wp / wt;
    sr = sr > 0.0 ? sr : 0.0;
    const double t = -table(coef, sr) * wt * wt;
    out[0] = out[1] = t;
}

/* The tyre's two forcing terms from the trial's state: as driveline.Tyre.forcing. */
static void tyre_forcing(const double *sec, const double *x, const double *speeds, double *u)
{
    const double mc = x[(Py_ssize_t)sec[2]], t_max = sec[4];
    const double relax = sec[5] * fabs(speeds[(Py_ssize_t)sec[1]]);
    u[0] = mc - t_max * tanh(mc / t_max) + sec[6] * relax * mc;
    u[1] = -relax * mc;
}

static int64_t nominal_step(double *st, const double *con, const double *fast,
                            const double *react, int64_t mask, double in_end, double load_end,
                            const layout_t *L)
{
    const Py_ssize_t m = L->m, nc = L->nc, nk = L->nk, nu = L->nu, K = L->K;
    const Py_ssize_t in_obs = (Py_ssize_t)con[4];
    const double a = con[5], b = con[6], decay = con[7], eps = con[8];
    const double below = con[9], above = con[10];
    const Py_ssize_t nseg = (Py_ssize_t)con[11];
    const double *cF = con + HEAD, *cap = con + HEAD + nc, *free_dir = con + HEAD + 2 * nc;
    const double *seg = con + HEAD + 3 * nc;
    const int have_in = !isnan(in_end);
    double *up = st + L->WZ + m + nu; /* the predicted u, the last part of z */
    double *z = st + L->WZ, *out = st + L->WOUT, *u1 = st + L->WU, *mu1 = st + L->WMU;
    double *x = st + L->X, *obs = st + L->OBS, *u = st + L->U, *T = st + L->T;
    double *mu = st + L->MU, *mu_prev = st + L->MUPREV, *p = st + L->P, *d = st + L->DIR;
    double *armed = st + L->ARMED, *needed = st + L->NEEDED, *p_end = st + L->PEND;
    const double *drag = st + L->DRAG;
    Py_ssize_t i, j, r;

    /* predictor: u at the step's end, extrapolated from the last two steps */
    up[0] = have_in ? in_end : 2.0 * u[0] - st[L->MINPREV];
    up[1] = load_end;
    for (i = 0; i < nc; i++) {
        up[2 + i] = 0.0;
        if ((mask >> i) & 1)
            continue;
        if (drag[i] != 0.0) /* an open element's drag at the slip of the step's start */
            up[2 + i] = drag[i] * obs[i];
        if (!(p_end[i] > 0.0))
            continue;
        double mu_i = mu[i];
        if (isnan(mu_i))
            mu_i = mu_dynamic(a, b, decay, obs[i]);
        else if (!isnan(mu_prev[i]))
            mu_i = 2.0 * mu_i - mu_prev[i];
        up[2 + i] += cF[i] * p_end[i] * mu_i * d[i];
    }
    for (j = 2 + nc; j < nu; j++) /* external torques: extrapolated like Min */
        up[j] = 2.0 * u[j] - st[L->UPREV + j];
    /* z = [x0; u0 + up; up]; out = fast z = [x1; slips, My, speeds; T] */
    for (j = 0; j < m; j++)
        z[j] = x[j];
    for (j = 0; j < nu; j++)
        z[m + j] = u[j] + up[j];
    const Py_ssize_t nz = m + 2 * nu, nout = m + nk + nc;
    for (r = 0; r < nout; r++) {
        const double *row = fast + r * nz;
        double acc = 0.0;
        for (j = 0; j < nz; j++)
            acc += row[j] * z[j];
        out[r] = acc;
    }
    /* forcing at the trial end: the input torque, friction where slipping (mu_d recorded) */
    const double *slip1 = out + m;
    double *T1 = out + m + nk;
    const Py_ssize_t eng_off = (Py_ssize_t)con[12], conv_off = (Py_ssize_t)con[13];
    const Py_ssize_t tyre_off = (Py_ssize_t)con[15];
    if (have_in) {
        u1[0] = in_end;
    } else if (eng_off) {
        u1[0] = engine_torque(con + eng_off, st + L->ENG, out[in_obs]);
    } else {
        const double w = out[in_obs];
        if (w < seg[0]) {
            u1[0] = below;
        } else {
            u1[0] = above;
            for (Py_ssize_t k = 0; k < nseg; k++) {
                const double *s = seg + 4 * k;
                if (w <= s[1]) {
                    u1[0] = s[2] + s[3] * (w - s[0]);
                    break;
                }
            }
        }
    }
    u1[1] = load_end;
    for (i = 0; i < nc; i++) {
        u1[2 + i] = 0.0;
        mu1[i] = NAN;
        if ((mask >> i) & 1)
            continue;
        if (drag[i] != 0.0)
            u1[2 + i] = drag[i] * slip1[i];
        if (!(p_end[i] > 0.0))
            continue;
        mu1[i] = mu_dynamic(a, b, decay, slip1[i]);
        u1[2 + i] += cF[i] * p_end[i] * mu1[i] * d[i];
    }
    if (conv_off) { /* pump and turbine torques from the trial's speeds */
        const double *sec = con + conv_off, *speeds = out + m + nc + K;
        converter_torques(sec, speeds[(Py_ssize_t)sec[0]], speeds[(Py_ssize_t)sec[1]], u1 + 2 + nc);
    }
    if (tyre_off) { /* the tyre's slip and relaxation from the trial's state */
        const double *sec = con + tyre_off;
        tyre_forcing(sec, out, out + m + nc + K, u1 + (Py_ssize_t)sec[3]);
    }
    /* the reactions corrected for u's true value */
    for (i = 0; i < nc; i++) {
        if (!((mask >> i) & 1))
            continue;
        const double *row = react + i * (nu + K);
        double acc = 0.0;
        for (j = 0; j < nu; j++)
            acc += row[j] * (u1[j] - up[j]);
        T1[i] += acc;
    }

    /* the earliest event (ClutchLocks.locate) */
    double theta = 1.0;
    int64_t cand = 0, brk = 0;
    for (i = 0; i < nc; i++) {
        const int locked = (mask >> i) & 1;
        const double s0 = obs[i], s1 = slip1[i], T0 = T[i], Tt = T1[i], f = free_dir[i];
        double th = -1.0;
        int is_lock = 0;
        if (f != 0.0) { /* one-way clutch */
            if (locked) {
                const double m0 = T0 * f, m1 = Tt * f;
                if (m1 > 0.0)
                    th = m0 < 0.0 ? m0 / (m0 - m1) : 0.0;
            } else {
                const double a0 = f * s0, a1 = f * s1;
                is_lock = 1;
                if (a1 <= 0.0 && 0.0 < a0)
                    th = a0 / (a0 - a1);
                else if (a1 < 0.0)
                    th = 0.0;
                else if (a1 < eps && a1 < a0)
                    th = 1.0;
                else if (a0 <= DIRECTION_DEADBAND && a1 <= DIRECTION_DEADBAND)
                    th = 1.0;
            }
            if (th < 0.0)
                continue;
        } else if (locked) { /* unlock: the reaction reaches the capacity (or no pressure) */
            const double m1 = fabs(Tt) - cap[i] * p_end[i] * (1.0 + CAPACITY_MARGIN);
            if (m1 <= 0.0 && p_end[i] > 0.0)
                continue;
            const double m0 = fabs(T0) - cap[i] * p[i];
            th = (m0 < 0.0 && 0.0 < m1) ? m0 / (m0 - m1) : 0.0;
        } else { /* lock: an armed clutch with pressure whose slip reaches zero */
            if (armed[i] == 0.0 || (p_end[i] <= 0.0 && p[i] <= 0.0))
                continue;
            const double a0 = d[i] * s0, a1 = d[i] * s1;
            if (a1 <= 0.0 && 0.0 < a0)
                th = a0 / (a0 - a1);
            else if (fabs(a1) < eps && (fabs(a1) < fabs(a0) || p[i] <= 0.0))
                th = 1.0;
            else if (fabs(a0) <= DIRECTION_DEADBAND && fabs(a1) <= DIRECTION_DEADBAND)
                th = 1.0;
            else
                continue;
            is_lock = 1;
        }
        if (th < theta - SAME_INSTANT) {
            theta = th;
            cand = brk = 0;
        }
        if (th <= theta + SAME_INSTANT) {
            if (th < theta)
                theta = th;
            if (is_lock)
                cand |= (int64_t)1 << i;
            else
                brk |= (int64_t)1 << i;
        }
    }
    if (theta < 1.0 - 1e-9)
        return EVENT_INSIDE;

    /* accept: the step before becomes history, the trial the state */
    st[L->MINPREV] = u[0];
    for (i = 0; i < nc; i++)
        mu_prev[i] = mu[i];
    for (j = 0; j < nu; j++) {
        st[L->UPREV + j] = u[j];
        u[j] = u1[j];
    }
    for (j = 0; j < m; j++)
        x[j] = out[j];
    for (j = 0; j < nk; j++)
        obs[j] = out[m + j];
    for (i = 0; i < nc; i++) {
        T[i] = T1[i];
        mu[i] = mu1[i];
        p[i] = p_end[i];
    }
    st[L->LOAD] = load_end;
    st[L->INCMD] = in_end;
    /* follow the slips (ClutchLocks.follow_slips) */
    for (i = 0; i < nc; i++) {
        if ((mask >> i) & 1 || free_dir[i] != 0.0)
            continue;
        const double s = obs[i];
        if (fabs(s) >= eps || (armed[i] == 0.0 && fabs(s) <= DIRECTION_DEADBAND
                               && cap[i] * p[i] > needed[i]))
            armed[i] = 1.0;
        if (fabs(s) > DIRECTION_DEADBAND)
            d[i] = s > 0.0 ? 1.0 : -1.0;
    }
    return ((cand || brk) ? ACCEPTED_RESOLVE : ACCEPTED) | (cand << CAND_SHIFT)
           | (brk << BRK_SHIFT);
}

/* The buffers of a call: the constants, the state, the mode's matrices. */
typedef struct {
    Py_buffer con, st, fast, react;
    int n; /* how many are held, in that order */
} buffers_t;

static void release_all(buffers_t *B)
{
    Py_buffer *views[4] = {&B->con, &B->st, &B->fast, &B->react};
    for (int k = 0; k < B->n; k++)
        PyBuffer_Release(views[k]);
    B->n = 0;
}

/* con, st, fast, react of a call (args 1, 0, 2, 3), checked against the layout the constants
 * give. -1 with an exception set; release_all in every case. */
static int get_model(PyObject *const *args, buffers_t *B, layout_t *L)
{
    B->n = 0;
    if (get_doubles(args[1], &B->con, HEAD, 0, "con") < 0)
        return -1;
    B->n = 1;
    const double *con = (const double *)B->con.buf;
    make_layout(L, con);
    if (B->con.len < (HEAD + 3 * L->nc + 4 * (Py_ssize_t)con[11]) * 8) {
        PyErr_SetString(PyExc_ValueError, "con: shorter than its header says");
        return -1;
    }
    if (get_doubles(args[0], &B->st, L->size, 1, "st") < 0)
        return -1;
    B->n = 2;
    if (get_doubles(args[2], &B->fast, (L->m + L->nk + L->nc) * (L->m + 2 * L->nu), 0,
                    "fast") < 0)
        return -1;
    B->n = 3;
    if (get_doubles(args[3], &B->react, L->nc * (L->nu + L->K), 0, "react") < 0)
        return -1;
    B->n = 4;
    return 0;
}

/* The start of a call on the model: the argument count, then get_model. */
static int begin_call(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t expected,
                      const char *usage, buffers_t *B, layout_t *L)
{
    B->n = 0;
    if (nargs != expected) {
        PyErr_SetString(PyExc_TypeError, usage);
        return -1;
    }
    if (get_model(args, B, L) < 0) {
        release_all(B);
        return -1;
    }
    return 0;
}

/* A float or None (-> `none_value`); -1 with an exception set on anything else. */
static int float_or_none(PyObject *obj, double none_value, double *out, const char *name)
{
    if (obj == Py_None) {
        *out = none_value;
        return 0;
    }
    *out = PyFloat_AsDouble(obj);
    if (*out == -1.0 && PyErr_Occurred()) {
        PyErr_Format(PyExc_TypeError, "%s: a number or None", name);
        return -1;
    }
    return 0;
}

static PyObject *py_nominal_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    buffers_t B;
    layout_t L;
    if (begin_call(args, nargs, 8, "nominal_step(st, con, fast, react, mask, pressures, "
                                   "input_torque, load_torque)", &B, &L) < 0)
        return NULL;
    double *st = (double *)B.st.buf;
    const int64_t mask = PyLong_AsLongLong(args[4]);
    if (PyErr_Occurred()) {
        release_all(&B);
        return NULL;
    }
    double in_end, load_end;
    PyObject *seq = PySequence_Fast(args[5], "pressures: a sequence of numbers");
    if (seq == NULL || PySequence_Fast_GET_SIZE(seq) != L.nc
        || float_or_none(args[6], NAN, &in_end, "input_torque") < 0
        || float_or_none(args[7], st[L.LOAD], &load_end, "load_torque") < 0) {
        if (seq != NULL && !PyErr_Occurred())
            PyErr_Format(PyExc_ValueError, "pressures: %zd values expected", L.nc);
        Py_XDECREF(seq);
        release_all(&B);
        return NULL;
    }
    PyObject **items = PySequence_Fast_ITEMS(seq);
    for (Py_ssize_t i = 0; i < L.nc; i++)
        st[L.PEND + i] = PyFloat_AsDouble(items[i]);
    Py_DECREF(seq);
    if (PyErr_Occurred()) {
        release_all(&B);
        return NULL;
    }
    const int64_t code = nominal_step(st, (const double *)B.con.buf, (const double *)B.fast.buf,
                                      (const double *)B.react.buf, mask, in_end, load_end, &L);
    release_all(&B);
    return PyLong_FromLongLong(code);
}

static void state_row(const double *st, const layout_t *L, double t, int64_t mask, double *row)
{
    const Py_ssize_t nc = L->nc, nw = L->nk - L->nc - L->K;
    const double *obs = st + L->OBS, *u = st + L->U, *T = st + L->T;
    row[0] = t;
    for (Py_ssize_t j = 0; j < nw; j++)
        row[1 + j] = obs[nc + L->K + j];
    for (Py_ssize_t i = 0; i < nc; i++) {
        const int locked = (mask >> i) & 1;
        row[1 + nw + i] = obs[i];
        row[1 + nw + nc + i] = locked ? T[i] : u[2 + i];
        row[1 + nw + 2 * nc + i] = locked ? 1.0 : 0.0;
    }
    const Py_ssize_t k = 1 + nw + 3 * nc;
    row[k] = obs[nc];
    row[k + 1] = u[0];
    row[k + 2] = u[1];
}

/* Nominal steps over rows k0..k1-1 of an open-loop run until one needs Python: pressures
 * P[k] (n x nc), input torques IN[k] (NaN: the characteristic), the load, the CSV row of each
 * accepted step into ROWS[k]. Returns (next k, code of the step at next k or -1 when all done):
 * with EVENT_INSIDE nothing of that step was taken; with ACCEPTED_RESOLVE it was, its row not
 * written (the resolution comes first). */
static PyObject *py_run_steps(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    buffers_t B;
    layout_t L;
    if (begin_call(args, nargs, 13, "run_steps(st, con, fast, react, mask, P, IN, load, "
                                    "t_start, dt, n_done, (k0, k1), ROWS)", &B, &L) < 0)
        return NULL;
    const int64_t mask = PyLong_AsLongLong(args[4]);
    const double load = PyFloat_AsDouble(args[7]), t_start = PyFloat_AsDouble(args[8]);
    const double dt = PyFloat_AsDouble(args[9]);
    const long long n_done = PyLong_AsLongLong(args[10]);
    Py_ssize_t k0, k1;
    if (PyErr_Occurred() || !PyArg_ParseTuple(args[11], "nn", &k0, &k1)) {
        release_all(&B);
        return NULL;
    }
    const Py_ssize_t ncol = 1 + (L.nk - L.nc - L.K) + 3 * L.nc + 3;
    Py_buffer vp, vin, vrows;
    if (get_doubles(args[5], &vp, k1 * L.nc, 0, "P") < 0) {
        release_all(&B);
        return NULL;
    }
    if (get_doubles(args[6], &vin, k1, 0, "IN") < 0) {
        PyBuffer_Release(&vp);
        release_all(&B);
        return NULL;
    }
    if (get_doubles(args[12], &vrows, k1 * ncol, 1, "ROWS") < 0) {
        PyBuffer_Release(&vin);
        PyBuffer_Release(&vp);
        release_all(&B);
        return NULL;
    }
    double *st = (double *)B.st.buf, *rows = (double *)vrows.buf;
    const double *P = (const double *)vp.buf, *IN = (const double *)vin.buf;
    const double *con = (const double *)B.con.buf, *fast = (const double *)B.fast.buf;
    const double *react = (const double *)B.react.buf;
    Py_ssize_t k = k0;
    int64_t code = -1;
    for (; k < k1; k++) {
        for (Py_ssize_t i = 0; i < L.nc; i++)
            st[L.PEND + i] = P[k * L.nc + i];
        code = nominal_step(st, con, fast, react, mask, IN[k], load, &L);
        if ((code & 3) != ACCEPTED)
            break;
        state_row(st, &L, t_start + (double)(n_done + (k - k0) + 1) * dt, mask, rows + k * ncol);
        code = -1;
    }
    PyBuffer_Release(&vrows);
    PyBuffer_Release(&vin);
    PyBuffer_Release(&vp);
    release_all(&B);
    return Py_BuildValue("nL", k, (long long)code);
}

static PyObject *py_state_row_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "state_row_into(st, con, t, mask, row)");
        return NULL;
    }
    Py_buffer vst, vrow;
    const double t = PyFloat_AsDouble(args[2]);
    const int64_t mask = PyLong_AsLongLong(args[3]);
    if (PyErr_Occurred())
        return NULL;
    layout_t L;
    if (get_state(args[0], args[1], 0, &L, &vst, NULL) < 0)
        return NULL;
    if (get_doubles(args[4], &vrow, 1 + (L.nk - L.nc - L.K) + 3 * L.nc + 3, 1, "row") < 0) {
        PyBuffer_Release(&vst);
        return NULL;
    }
    state_row((const double *)vst.buf, &L, t, mask, (double *)vrow.buf);
    PyBuffer_Release(&vrow);
    PyBuffer_Release(&vst);
    Py_RETURN_NONE;
}

/* The outputs a state message carries, as outputs_into writes them: NOUT fields, each at a
 * byte offset of the buffer (< 0: not written); the stamp is a time as ROS stamps it (int32
 * seconds, uint32 nanoseconds), the gear one int8. */
#define NOUT 11
enum { O_SPEEDS, O_SLIPS, O_TORQUES, O_CAPACITIES, O_PRESSURES, O_LOCKED, O_SHAFT, O_INPUT,
       O_LOAD, O_STAMP, O_GEAR };

/* The writers of a state's bytes write little-endian values: refused on a big-endian host. */
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#define REFUSE_BIG_ENDIAN(name)                                                          \
    do {                                                                                 \
        PyErr_SetString(PyExc_RuntimeError, name " writes little-endian values: this "   \
                        "host is big endian");                                           \
        return NULL;                                                                     \
    } while (0)
#else
#define REFUSE_BIG_ENDIAN(name) ((void)0)
#endif

static void put_doubles(char *buf, int64_t at, const double *v, Py_ssize_t n)
{
    if (at >= 0)
        memcpy(buf + at, v, (size_t)n * sizeof(double));
}

/* outputs_into(st, con, mask, buf, offsets, copies, t, gear) */
static PyObject *py_outputs_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError,
                        "outputs_into(st, con, mask, buf, offsets, copies, t, gear)");
        return NULL;
    }
    REFUSE_BIG_ENDIAN("outputs_into");
    const int64_t mask = PyLong_AsLongLong(args[2]);
    const double t = PyFloat_AsDouble(args[6]);
    const long gear = PyLong_AsLong(args[7]);
    if (PyErr_Occurred())
        return NULL;
    if (gear < -128 || gear > 127) {
        PyErr_Format(PyExc_ValueError, "gear: %ld does not fit an int8", gear);
        return NULL;
    }
    Py_buffer vcon, vst, vbuf, voff, vcp;
    layout_t L;
    if (get_state(args[0], args[1], 0, &L, &vst, &vcon) < 0)
        return NULL;
    const double *con = (const double *)vcon.buf;
    int got = 2;
    if (PyObject_GetBuffer(args[3], &vbuf, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
        goto release;
    got = 3;
    if (PyObject_GetBuffer(args[4], &voff, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        goto release;
    got = 4;
    if (PyObject_GetBuffer(args[5], &vcp, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        goto release;
    got = 5;
    const Py_ssize_t nc = L.nc, nw = L.nk - L.nc - L.K;
    const Py_ssize_t size[NOUT] = {8 * nw, 8 * nc, 8 * nc, 8 * nc, 8 * nc, nc, 8, 8, 8, 8, 1};
    const int64_t *off = (const int64_t *)voff.buf, *cp = (const int64_t *)vcp.buf;
    const Py_ssize_t ncp = vcp.len / 8;
    int bad = 0;
    for (int k = 0; k < 2; k++) {
        const Py_buffer *v = k ? &vcp : &voff;
        bad |= v->itemsize != 8 || v->format == NULL
               || (strcmp(v->format, "q") != 0 && strcmp(v->format, "l") != 0);
    }
    bad |= voff.len != NOUT * 8 || ncp % 3 != 0;
    for (int f = 0; !bad && f < NOUT; f++)
        bad = off[f] >= 0 && off[f] + size[f] > vbuf.len;
    for (Py_ssize_t k = 0; !bad && k < ncp; k += 3)
        bad = cp[k] < 0 || cp[k + 1] < 0 || cp[k + 2] < 0 || cp[k] + cp[k + 2] > vbuf.len
              || cp[k + 1] + cp[k + 2] > vbuf.len;
    if (bad) {
        PyErr_Format(PyExc_ValueError, "offsets: need %d int64 byte offsets and copies int64 "
                     "(destination, source, bytes) triples, each inside the buffer of %zd "
                     "bytes", NOUT, vbuf.len);
        goto release;
    }
    const double *st = (const double *)vst.buf, *obs = st + L.OBS, *u = st + L.U,
                 *T = st + L.T, *p = st + L.P, *cap_per_pa = con + HEAD + nc;
    char *buf = (char *)vbuf.buf;
    put_doubles(buf, off[O_SPEEDS], obs + nc + L.K, nw);
    put_doubles(buf, off[O_SLIPS], obs, nc);
    put_doubles(buf, off[O_PRESSURES], p, nc);
    put_doubles(buf, off[O_SHAFT], obs + nc, 1);
    put_doubles(buf, off[O_INPUT], u, 1);
    put_doubles(buf, off[O_LOAD], u + 1, 1);
    for (Py_ssize_t i = 0; i < nc; i++) {
        const int locked = (mask >> i) & 1;
        const double torque = locked ? T[i] : u[2 + i], capacity = cap_per_pa[i] * p[i];
        if (off[O_TORQUES] >= 0)
            memcpy(buf + off[O_TORQUES] + 8 * i, &torque, sizeof(double));
        if (off[O_CAPACITIES] >= 0)
            memcpy(buf + off[O_CAPACITIES] + 8 * i, &capacity, sizeof(double));
        if (off[O_LOCKED] >= 0)
            buf[off[O_LOCKED] + i] = (char)locked;
    }
    if (off[O_STAMP] >= 0) {
        /* as Python's divmod(int(round(t * 1e9)), 10**9): round half to even, floor division */
        const int64_t ns = (int64_t)nearbyint(t * 1e9);
        int64_t sec = ns / 1000000000, nsec = ns % 1000000000;
        if (nsec < 0) {
            nsec += 1000000000;
            sec -= 1;
        }
        const int32_t s32 = (int32_t)sec;
        const uint32_t n32 = (uint32_t)nsec;
        memcpy(buf + off[O_STAMP], &s32, 4);
        memcpy(buf + off[O_STAMP] + 4, &n32, 4);
    }
    if (off[O_GEAR] >= 0)
        buf[off[O_GEAR]] = (char)(int8_t)gear;
    for (Py_ssize_t k = 0; k < ncp; k += 3)
        memmove(buf + cp[k], buf + cp[k + 1], (size_t)cp[k + 2]);
release:
    if (got >= 5)
        PyBuffer_Release(&vcp);
    if (got >= 4)
        PyBuffer_Release(&voff);
    if (got >= 3)
        PyBuffer_Release(&vbuf);
    if (got >= 2)
        PyBuffer_Release(&vst);
    PyBuffer_Release(&vcon);
    if (PyErr_Occurred())
        return NULL;
    Py_RETURN_NONE;
}

/* The hydraulics of the actuated elements, one step: hydraulics.advance_python in C, the same
 * operations in the same order (see there and hydraulics.ActuatorBank for the layouts).
 * con: k, dt, then per element index, fill volume, fill flow gain, max fill flow, time
 * constant, spring pressure, return time, lag, delay length, delay start (10); modifiers per
 * element: stuck, gain, offset, fill gain, frozen, kiss shift (6); state per element: fill,
 * pressure, setpoint, head (4). */
#define ACT_CON 10
#define ACT_MOD 6
#define ACT_ST 4

static void actuators_advance(const double *con, const double *mod, double *st, double *delay,
                              const double *setpoints, double *clamp)
{
    const Py_ssize_t k = (Py_ssize_t)con[0];
    const double dt = con[1];
    for (Py_ssize_t j = 0; j < k; j++) {
        const double *c = con + 2 + ACT_CON * j, *m = mod + ACT_MOD * j;
        double *s = st + ACT_ST * j;
        const double volume = c[1], flow_gain = c[2], max_flow = c[3], tc = c[4],
                     return_time = c[6], lag = c[7], n_delay = c[8];
        const double setpoint = setpoints[j];
        double fill = s[0], pressure = s[1], head = s[3], acting;
        if (n_delay > 0) {
            const Py_ssize_t at = (Py_ssize_t)(c[9] + head);
            acting = delay[at];
            delay[at] = setpoint;
            head = fmod(head + 1.0, n_delay);
        } else {
            acting = setpoint;
        }
        if (m[0] == m[0])
            acting = m[0];
        else if (m[1] != 1.0 || m[2] != 0.0)
            acting = fmax(0.0, acting * m[1] + m[2]);
        const double spring = c[5] + m[5];
        if (m[4] == 0.0) {
            double rest = dt;
            if (fill < 1.0) {
                double flow = 0.0;
                if (!(acting <= spring)) {
                    flow = flow_gain * acting;
                    flow = (max_flow < flow ? max_flow : flow) * m[3];
                }
                if (flow > 0.0) {
                    const double need = (1.0 - fill) * volume / flow;
                    if (need >= dt) {
                        fill += flow * dt / volume;
                        rest = 0.0;
                    } else {
                        fill = 1.0;
                        rest = dt - need;
                    }
                } else {
                    const double back = fill - dt / return_time;
                    fill = back > 0.0 ? back : 0.0;
                    rest = 0.0;
                }
                if (fill < 1.0)
                    pressure = 0.0;
            }
            if (fill >= 1.0 && rest > 0.0) {
                const double a = rest == dt ? lag : exp(-rest / tc);
                pressure = acting + (pressure - acting) * a;
                if (pressure < spring && acting < spring) {
                    const double back = 1.0 - dt / return_time;
                    fill = back > 0.0 ? back : 0.0;
                }
            }
        }
        s[0] = fill;
        s[1] = pressure;
        s[2] = setpoint;
        s[3] = head;
        const double over = pressure - spring;
        clamp[j] = fill >= 1.0 ? (over > 0.0 ? over : 0.0) : 0.0;
    }
}

/* actuators_advance(con, modifiers, state, delay, setpoints, clamp) */
static PyObject *py_actuators_advance(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError,
                        "actuators_advance(con, modifiers, state, delay, setpoints, clamp)");
        return NULL;
    }
    Py_buffer vcon, vmod, vst, vdelay;
    if (get_doubles(args[0], &vcon, 2, 0, "con") < 0)
        return NULL;
    const double *con = (const double *)vcon.buf;
    const Py_ssize_t k = (Py_ssize_t)con[0];
    if (vcon.len < (2 + ACT_CON * k) * 8) {
        PyBuffer_Release(&vcon);
        PyErr_SetString(PyExc_ValueError, "con: shorter than its header says");
        return NULL;
    }
    if (get_doubles(args[1], &vmod, ACT_MOD * k, 0, "modifiers") < 0) {
        PyBuffer_Release(&vcon);
        return NULL;
    }
    if (get_doubles(args[2], &vst, ACT_ST * k, 1, "state") < 0) {
        PyBuffer_Release(&vmod);
        PyBuffer_Release(&vcon);
        return NULL;
    }
    Py_ssize_t n_delay = 0;
    for (Py_ssize_t j = 0; j < k; j++)
        n_delay += (Py_ssize_t)con[2 + ACT_CON * j + 8];
    if (get_doubles(args[3], &vdelay, 0, 1, "delay") < 0) {
        PyBuffer_Release(&vst);
        PyBuffer_Release(&vmod);
        PyBuffer_Release(&vcon);
        return NULL;
    }
    double set[64], out[64];
    PyObject *seq = NULL;
    const char *bad = NULL;
    if (k > 64)
        bad = "at most 64 actuated elements";
    else if (vdelay.len < n_delay * 8)
        bad = "delay: shorter than the delay lines of con";
    else if (!PyList_Check(args[5]))
        bad = "clamp: a list";
    if (bad == NULL) {
        seq = PySequence_Fast(args[4], "setpoints: a sequence of numbers");
        if (seq == NULL)
            bad = "";
    }
    for (Py_ssize_t j = 0; bad == NULL && j < k; j++) {
        const Py_ssize_t i = (Py_ssize_t)con[2 + ACT_CON * j];
        if (i >= PySequence_Fast_GET_SIZE(seq) || i >= PyList_GET_SIZE(args[5])) {
            bad = "setpoints, clamp: shorter than the elements of con";
            break;
        }
        set[j] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, i));
        if (set[j] == -1.0 && PyErr_Occurred())
            bad = "";
    }
    if (bad == NULL)
        actuators_advance(con, (const double *)vmod.buf, (double *)vst.buf,
                          (double *)vdelay.buf, set, out);
    for (Py_ssize_t j = 0; bad == NULL && j < k; j++) {
        PyObject *v = PyFloat_FromDouble(out[j]);
        if (v == NULL)
            bad = "";
        else
            PyList_SetItem(args[5], (Py_ssize_t)con[2 + ACT_CON * j], v);
    }
    Py_XDECREF(seq);
    PyBuffer_Release(&vdelay);
    PyBuffer_Release(&vst);
    PyBuffer_Release(&vmod);
    PyBuffer_Release(&vcon);
    if (bad != NULL) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, bad);
        return NULL;
    }
    Py_RETURN_NONE;
}

/* The friction losses of a step's end [W] accumulated by the trapezoid (simulator.py:
 * GearboxSimulator.accumulate_losses, the same operations in the same order). spec:
 * n, the observation index of the converter's pump and turbine speeds (-1: no converter),
 * then the n element indices; acc: the heat [J] of each element and the ATF's (n + 1), then
 * the losses [W] at the step before's end (n + 1; NaN: none yet, the first step). An element
 * locked loses nothing; an open one loses |T s| - drag s^2 (at least 0) to its plates and
 * drag s^2 to the ATF, which also takes the converter's loss. */
static void accumulate_losses(const layout_t *L, const double *st, int64_t mask,
                              const double *spec, double drag, double half, double *acc)
{
    const Py_ssize_t n = (Py_ssize_t)spec[0], nc = L->nc;
    const double *obs = st + L->OBS, *u = st + L->U;
    double *heat = acc, *before = acc + n + 1, plate[65];
    double atf = 0.0;
    for (Py_ssize_t k = 0; k < n; k++) {
        const Py_ssize_t i = (Py_ssize_t)spec[3 + k];
        if (mask >> i & 1) {
            plate[k] = 0.0;
            continue;
        }
        const double s = obs[i];
        const double d = drag * s * s;
        atf += d;
        const double loss = fabs(u[2 + i] * s) - d;
        plate[k] = loss > 0.0 ? loss : 0.0;
    }
    if (spec[1] >= 0.0)
        atf += u[2 + nc] * obs[(Py_ssize_t)spec[1]] - u[3 + nc] * obs[(Py_ssize_t)spec[2]];
    plate[n] = atf;
    const int first = before[0] != before[0];
    for (Py_ssize_t k = 0; k <= n; k++) {
        heat[k] += half * ((first ? plate[k] : before[k]) + plate[k]);
        before[k] = plate[k];
    }
}

/* accumulate_losses(st, con, mask, spec, drag, half, acc) */
static PyObject *py_accumulate_losses(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError,
                        "accumulate_losses(st, con, mask, spec, drag, half, acc)");
        return NULL;
    }
    const int64_t mask = PyLong_AsLongLong(args[2]);
    const double drag = PyFloat_AsDouble(args[4]), half = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred())
        return NULL;
    Py_buffer vst, vspec, vacc;
    layout_t L;
    if (get_state(args[0], args[1], 0, &L, &vst, NULL) < 0)
        return NULL;
    PyObject *result = NULL;
    if (get_doubles(args[3], &vspec, 3, 0, "spec") < 0)
        goto release_st;
    const double *spec = (const double *)vspec.buf;
    const Py_ssize_t n = (Py_ssize_t)spec[0];
    if (n < 0 || n > 64 || vspec.len < (3 + n) * 8) {
        PyErr_SetString(PyExc_ValueError, "spec: n (0..64), two speed indices, n elements");
        goto release_spec;
    }
    for (Py_ssize_t k = 0; k < n; k++)
        if (spec[3 + k] < 0 || spec[3 + k] >= L.nc) {
            PyErr_SetString(PyExc_ValueError, "spec: an element index out of range");
            goto release_spec;
        }
    if (spec[1] >= 0.0 && (L.nu < L.nc + 4 || spec[1] >= L.nk || spec[2] < 0 ||
                           spec[2] >= L.nk)) {
        PyErr_SetString(PyExc_ValueError, "spec: a converter's speed index out of range, or no "
                        "external torques for it");
        goto release_spec;
    }
    if (get_doubles(args[6], &vacc, 2 * (n + 1), 1, "acc") < 0)
        goto release_spec;
    accumulate_losses(&L, (const double *)vst.buf, mask, spec, drag, half,
                      (double *)vacc.buf);
    result = Py_None;
    Py_INCREF(result);
    PyBuffer_Release(&vacc);
release_spec:
    PyBuffer_Release(&vspec);
release_st:
    PyBuffer_Release(&vst);
    return result;
}

/* road_load(vehicle, w_out, grade) -> [N*m]: VehicleData.load_torque (vehicle.py), the same
 * operations in the same order; vehicle: (mass, g, rolling resistance, air density, c_d A,
 * wheel radius, final drive, efficiency, the smooth sign's width) as floats. */
static PyObject *py_road_load(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 3 || !PyTuple_Check(args[0]) || PyTuple_GET_SIZE(args[0]) != 9) {
        PyErr_SetString(PyExc_TypeError, "road_load(vehicle: a tuple of 9 floats, w_out, grade)");
        return NULL;
    }
    double c[9];
    for (Py_ssize_t k = 0; k < 9; k++) {
        c[k] = PyFloat_AsDouble(PyTuple_GET_ITEM(args[0], k));
        if (c[k] == -1.0 && PyErr_Occurred())
            return NULL;
    }
    const double w_out = PyFloat_AsDouble(args[1]), grade = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred())
        return NULL;
    const double mass = c[0], g = c[1], f_r = c[2], rho = c[3], cd_a = c[4], r = c[5],
                 fd = c[6], eff = c[7], v0 = c[8];
    const double v = w_out * r / fd;
    const double theta = atan(grade);
    const double sgn = v / sqrt(v * v + v0 * v0);
    const double force = mass * g * (f_r * cos(theta) * sgn + sin(theta))
                         + 0.5 * rho * cd_a * v * fabs(v);
    const double torque = force * r / fd;
    return PyFloat_FromDouble(force * w_out >= 0.0 ? torque / eff : torque * eff);
}

/* heat_step(con, plate_temperatures, heat, dt, pump_speed, atf_temperature) -> (ATF
 * temperature, heat in, heat out, [plate temperatures]): ThermalNetwork.advance_heat
 * (thermal.py), the same operations in the same order, with the heat [J] of each plate and
 * the ATF's taken from the float64 `heat` (plates, then the ATF; zeroed here). con: (n, the
 * ATF's heat capacity, the cooler's conductance, the ambient temperature, each plate's
 * conductance, conductance per flow and heat capacity, the cooling flow's table). */
static PyObject *py_heat_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    enum { MAX_PLATES = 64 };
    if (nargs != 6 || !(PyList_Check(args[1]) || PyTuple_Check(args[1]))) {
        PyErr_SetString(PyExc_TypeError, "heat_step(con, plate_temperatures: a list or tuple, "
                        "heat, dt, pump_speed, atf_temperature)");
        return NULL;
    }
    const double dt = PyFloat_AsDouble(args[3]), pump_speed = PyFloat_AsDouble(args[4]),
                 t_old = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred())
        return NULL;
    Py_buffer vcon, vheat;
    if (get_doubles(args[0], &vcon, 4, 0, "con") < 0)
        return NULL;
    const double *con = (const double *)vcon.buf;
    const Py_ssize_t n = (Py_ssize_t)con[0];
    PyObject *result = NULL, *plates = NULL;
    if (n < 0 || n > MAX_PLATES || vcon.len / 8 < 4 + 3 * n + 1
            || con[4 + 3 * n] < 1.0
            || vcon.len / 8 < 4 + 3 * n + 1 + 2 * (Py_ssize_t)con[4 + 3 * n]
            || PySequence_Fast_GET_SIZE(args[1]) != n) {
        PyErr_Format(PyExc_ValueError, "heat_step: con for %zd plates (at most %d) and "
                     "their %zd temperatures do not match", n, MAX_PLATES,
                     PySequence_Fast_GET_SIZE(args[1]));
        PyBuffer_Release(&vcon);
        return NULL;
    }
    if (get_doubles(args[2], &vheat, n + 1, 1, "heat") < 0) {
        PyBuffer_Release(&vcon);
        return NULL;
    }
    double *heat = (double *)vheat.buf;
    const double c_atf = con[1], g_cool = con[2], ambient = con[3];
    const double q = table(con + 4 + 3 * n, fabs(pump_speed));
    const double atf_heat = heat[n];
    double num = c_atf / dt * t_old + atf_heat / dt + g_cool * ambient;
    double den = c_atf / dt + g_cool;
    double sources = atf_heat / dt;
    double alpha[MAX_PLATES], beta[MAX_PLATES];
    for (Py_ssize_t k = 0; k < n; k++) {
        const double t = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(args[1], k));
        if (t == -1.0 && PyErr_Occurred())
            goto release;
        const double g = con[4 + 3 * k] + con[5 + 3 * k] * q, c = con[6 + 3 * k] / dt;
        const double power = heat[k] / dt;
        sources += power;
        alpha[k] = (c * t + power) / (c + g);
        beta[k] = g / (c + g);
        num += g * alpha[k];
        den += g * (1.0 - beta[k]);
    }
    const double t_atf = num / den;
    plates = PyList_New(n);
    if (plates == NULL)
        goto release;
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *v = PyFloat_FromDouble(alpha[k] + beta[k] * t_atf);
        if (v == NULL)
            goto release;
        PyList_SET_ITEM(plates, k, v);
    }
    for (Py_ssize_t k = 0; k <= n; k++)
        heat[k] = 0.0;
    result = Py_BuildValue("(dddO)", t_atf, sources * dt, g_cool * (t_atf - ambient) * dt,
                           plates);
release:
    Py_XDECREF(plates);
    PyBuffer_Release(&vheat);
    PyBuffer_Release(&vcon);
    return result;
}

/* One value of a doubles_into source: a float (the element ignored), a list or tuple of
 * floats, or a float64 buffer; 0, or -1 with an exception set. */
static int source_value(PyObject *src, const Py_buffer *view, Py_ssize_t e, double *out)
{
    if (view != NULL) {
        if (e < 0 || e >= view->len / 8)
            goto range;
        *out = ((const double *)view->buf)[e];
        return 0;
    }
    PyObject *item = src;
    if (PyList_Check(src) || PyTuple_Check(src)) {
        if (e < 0 || e >= PySequence_Fast_GET_SIZE(src))
            goto range;
        item = PySequence_Fast_GET_ITEM(src, e);
    }
    *out = PyFloat_AsDouble(item);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
range:
    PyErr_Format(PyExc_IndexError, "doubles_into: element %zd outside its source", e);
    return -1;
}

/* doubles_into(buf, plan, sources): for each row (source, element, offset, a, b, c) of the
 * float64 plan, the element of sources[source] (source -1: the double at byte `element` of
 * buf itself) as ((value * a) / b) / c into buf at byte `offset`, little endian, in the
 * plan's order (a factor of 1 changes no bit: the plant's outputs as their Python forms
 * compute them). */
static PyObject *py_doubles_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 3 || !PyTuple_Check(args[2])) {
        PyErr_SetString(PyExc_TypeError, "doubles_into(buf, plan, sources: a tuple)");
        return NULL;
    }
    REFUSE_BIG_ENDIAN("doubles_into");
    enum { MAX_SOURCES = 16 };
    PyObject *sources = args[2];
    const Py_ssize_t ns = PyTuple_GET_SIZE(sources);
    if (ns > MAX_SOURCES) {
        PyErr_Format(PyExc_ValueError, "doubles_into: at most %d sources", MAX_SOURCES);
        return NULL;
    }
    Py_buffer vbuf, vplan, views[MAX_SOURCES];
    const Py_buffer *view_of[MAX_SOURCES];
    Py_ssize_t got = 0;
    PyObject *result = NULL;
    if (PyObject_GetBuffer(args[0], &vbuf, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
        return NULL;
    if (get_doubles(args[1], &vplan, 0, 0, "plan") < 0) {
        PyBuffer_Release(&vbuf);
        return NULL;
    }
    for (Py_ssize_t k = 0; k < ns; k++) {   /* float64 buffers among the sources */
        PyObject *src = PyTuple_GET_ITEM(sources, k);
        view_of[k] = NULL;
        if (PyFloat_Check(src) || PyList_Check(src) || PyTuple_Check(src)
                || !PyObject_CheckBuffer(src))
            continue;
        if (get_doubles(src, &views[got], 0, 0, "source") < 0)
            goto release;
        view_of[k] = &views[got++];
    }
    const double *plan = (const double *)vplan.buf;
    const Py_ssize_t rows = vplan.len / 8 / 6;
    if (vplan.len / 8 != 6 * rows) {
        PyErr_SetString(PyExc_ValueError, "doubles_into: plan rows of 6 (source, element, "
                        "offset, a, b, c)");
        goto release;
    }
    char *buf = (char *)vbuf.buf;
    for (Py_ssize_t r = 0; r < rows; r++) {
        const double *row = plan + 6 * r;
        const Py_ssize_t source = (Py_ssize_t)row[0], e = (Py_ssize_t)row[1],
                         at = (Py_ssize_t)row[2];
        double value;
        if (at < 0 || at + 8 > vbuf.len || source < -1 || source >= ns) {
            PyErr_Format(PyExc_ValueError, "doubles_into: plan row %zd: source %zd of %zd, "
                         "offset %zd in a buffer of %zd bytes", r, source, ns, at, vbuf.len);
            goto release;
        }
        if (source == -1) {
            if (e < 0 || e + 8 > vbuf.len) {
                PyErr_Format(PyExc_ValueError, "doubles_into: plan row %zd reads byte %zd of "
                             "a buffer of %zd bytes", r, e, vbuf.len);
                goto release;
            }
            memcpy(&value, buf + e, sizeof value);
        } else if (source_value(PyTuple_GET_ITEM(sources, source), view_of[source], e,
                                &value) < 0) {
            goto release;
        }
        value = value * row[3] / row[4] / row[5];
        memcpy(buf + at, &value, sizeof value);
    }
    Py_INCREF(Py_None);
    result = Py_None;
release:
    for (Py_ssize_t k = 0; k < got; k++)
        PyBuffer_Release(&views[k]);
    PyBuffer_Release(&vplan);
    PyBuffer_Release(&vbuf);
    return result;
}

static PyObject *py_constants(PyObject *self, PyObject *noargs)
{
    (void)self;
    (void)noargs;
    return Py_BuildValue("{s:d,s:d,s:d,s:d,s:i,s:i,s:i,s:i,s:i,s:i,s:i,s:i,s:i,s:i}", "DIRECTION_DEADBAND",
                         DIRECTION_DEADBAND, "CAPACITY_MARGIN", CAPACITY_MARGIN, "SAME_INSTANT",
                         SAME_INSTANT, "CONVERTER_SPEED_FLOOR", CONVERTER_SPEED_FLOOR, "HEAD",
                         HEAD, "CAND_SHIFT", CAND_SHIFT, "BRK_SHIFT", BRK_SHIFT, "NOUT", NOUT,
                         "STATE_DRAG", 1, "TYRE", 1, "LOSSES", 1,
                         "ROAD_LOAD", 1, "DOUBLES_INTO", 1, "HEAT_STEP", 1);
}

static PyObject *py_state_size(PyObject *self, PyObject *con_obj)
{
    (void)self;
    Py_buffer vcon;
    if (get_doubles(con_obj, &vcon, HEAD, 0, "con") < 0)
        return NULL;
    layout_t L;
    make_layout(&L, (const double *)vcon.buf);
    PyBuffer_Release(&vcon);
    return PyLong_FromSsize_t(L.size);
}

static PyMethodDef methods[] = {
    {"nominal_step", (PyCFunction)(void (*)(void))py_nominal_step, METH_FASTCALL,
     "nominal_step(st, con, fast, react, mask, pressures, input_torque, load_torque) -> int: "
     "one nominal step on the flat state st (see pgbox_sim.model.step_kernel)."},
    {"run_steps", (PyCFunction)(void (*)(void))py_run_steps, METH_FASTCALL,
     "run_steps(st, con, fast, react, mask, P, IN, load, t_start, dt, n_done, (k0, k1), ROWS)"
     " -> (k, code): nominal steps of an open-loop run until one needs Python."},
    {"state_row_into", (PyCFunction)(void (*)(void))py_state_row_into, METH_FASTCALL,
     "state_row_into(st, con, t, mask, row): the CSV row of the flat state into row."},
    {"outputs_into", (PyCFunction)(void (*)(void))py_outputs_into, METH_FASTCALL,
     "outputs_into(st, con, mask, buf, offsets, copies, t, gear): the outputs of the flat state "
     "written into the writable bytes buf at byte offsets (int64[11]: speeds, slips, torques, "
     "capacities, pressures as float64, locked as one byte each, shaft, input, load torque as "
     "float64, the stamp of time t as int32 s + uint32 ns, gear as int8; < 0: not written), "
     "little endian, then the copies (int64 triples: destination, source, bytes) made."},
    {"actuators_advance", (PyCFunction)(void (*)(void))py_actuators_advance, METH_FASTCALL,
     "actuators_advance(con, modifiers, state, delay, setpoints, clamp): the hydraulics of the "
     "actuated elements one step (see pgbox_sim.model.hydraulics.ActuatorBank)."},
    {"accumulate_losses", (PyCFunction)(void (*)(void))py_accumulate_losses, METH_FASTCALL,
     "accumulate_losses(st, con, mask, spec, drag, half, acc): the friction losses of the flat "
     "state's elements accumulated by the trapezoid (see "
     "GearboxSimulator.accumulate_losses)."},
    {"road_load", (PyCFunction)(void (*)(void))py_road_load, METH_FASTCALL,
     "road_load(vehicle, w_out, grade): the road load at the gearbox output [N*m] (see "
     "pgbox_sim.model.vehicle.VehicleData.load_torque)."},
    {"heat_step", (PyCFunction)(void (*)(void))py_heat_step, METH_FASTCALL,
     "heat_step(con, plate_temperatures, heat, dt, pump_speed, atf_temperature) -> (ATF "
     "temperature, heat in, heat out, plate temperatures): one step of the thermal network "
     "with the heat accumulated in heat, then zeroed (see ThermalNetwork.take_heat)."},
    {"doubles_into", (PyCFunction)(void (*)(void))py_doubles_into, METH_FASTCALL,
     "doubles_into(buf, plan, sources): doubles gathered from sources (floats, lists or tuples "
     "of floats, float64 buffers; -1: buf itself) into the writable bytes buf, each as "
     "((value * a) / b) / c by the float64 plan's rows (source, element, byte offset, a, b, c) "
     "(see PowertrainSimulator.output_writer)."},
    {"constants", py_constants, METH_NOARGS, "The thresholds and layout constants compiled in."},
    {"state_size", py_state_size, METH_O, "Length of the flat state vector for constants con."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_step_kernel",
    "The nominal model step compiled (see pgbox_sim.model.step_kernel).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__step_kernel(void)
{
    return PyModule_Create(&module);
}
