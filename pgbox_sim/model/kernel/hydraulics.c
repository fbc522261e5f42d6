#include "step_kernel.h"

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
PyObject *py_actuators_advance(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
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

