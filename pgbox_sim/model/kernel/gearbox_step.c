/*
 * The nominal model step compiled, the gearbox's part of the kernel and the module itself:
 * see pgbox_sim/model/step_kernel.py for what it does, the
 * layout of the flat state vector and of the constants, and the return codes. Every operation
 * follows the Python path of GearboxSimulator.step (simulator.py) and ClutchLocks.locate /
 * follow_slips (lock_logic.py) in the same order, so that the two agree to round-off.
 *
 * Built by setup.py (make setup, colcon build) as pgbox_sim.model._step_kernel; optional: without
 * it the simulator runs its Python path.
 *
 * The other parts, each beside its Python twin: outputs.c (the state's bytes), hydraulics.c,
 * thermal.c (the losses and the heat network), vehicle.c (the road load).
 */
#include "step_kernel.h"
#include "plant_terms.h"


static double mu_dynamic(double a, double b, double decay, double slip)
{
    return a + b * exp(-decay * fabs(slip));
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
