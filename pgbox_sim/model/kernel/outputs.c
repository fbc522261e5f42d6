/* The state's bytes written by the kernel: a state message's outputs (outputs_into, the
 * simulator's) and the plant's doubles (doubles_into, powertrain_sim.py's output writer). */
#include "step_kernel.h"

static void put_doubles(char *buf, int64_t at, const double *v, Py_ssize_t n)
{
    if (at >= 0)
        memcpy(buf + at, v, (size_t)n * sizeof(double));
}

/* outputs_into(st, con, mask, buf, offsets, copies, t, gear) */
PyObject *py_outputs_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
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
PyObject *py_doubles_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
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

