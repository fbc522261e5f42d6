/*
 * The example controller's plate-temperature estimate over one state, compiled: the loop of
 * PlateTemperatures.update (pgbox_sim/control/temperature.py), its Python twin, operation by
 * operation in the same order, so that the two give the same doubles (built with
 * -ffp-contract=off: setup.py). The thresholds (warned, hot) stay in Python: this returns the
 * hottest plate, and Python looks at each element only when that is above the warning or an
 * element is held hot.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#define MAX_ELEMENTS 64

/* The i-th item of a sequence as a double (a list's or a tuple's without a new reference). */
static inline int item(PyObject *seq, Py_ssize_t i, double *out)
{
    PyObject *v = PySequence_Fast_GET_ITEM(seq, i);
    *out = PyFloat_AsDouble(v);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* plates_advance(temps, index, c_f, slips, commanded, coef) -> hottest [degC]
 *   temps: float64 buffer, one plate a modelled element (written);
 *   index: the elements' indices into slips and commanded (a tuple of ints);
 *   c_f:   float64 buffer, [N*m/Pa] per modelled element;
 *   slips, commanded: lists (or tuples) of floats per element of the gearbox;
 *   coef:  float64 buffer (a, b, decay, t_atf, conductance, kiss, decay_factor, dt,
 *          heat_capacity). */
static PyObject *py_plates_advance(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError,
                        "plates_advance(temps, index, c_f, slips, commanded, coef)");
        return NULL;
    }
    Py_buffer vt, vc, vk;
    if (PyObject_GetBuffer(args[0], &vt, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
        return NULL;
    if (PyObject_GetBuffer(args[2], &vc, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(&vt);
        return NULL;
    }
    if (PyObject_GetBuffer(args[5], &vk, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(&vt);
        PyBuffer_Release(&vc);
        return NULL;
    }
    PyObject *result = NULL, *slips = NULL, *commanded = NULL;
    const Py_ssize_t n = vt.len / 8;
    if (vt.itemsize != 8 || vc.itemsize != 8 || vk.itemsize != 8 || vc.len / 8 != n ||
        vk.len < 9 * 8 || n > MAX_ELEMENTS || !PyTuple_Check(args[1]) ||
        PyTuple_GET_SIZE(args[1]) != n) {
        PyErr_SetString(PyExc_ValueError, "plates_advance: temps, index and c_f must have "
                        "one float64 item a modelled element, coef 9");
        goto release;
    }
    slips = PySequence_Fast(args[3], "plates_advance: slips must be a sequence");
    commanded = slips ? PySequence_Fast(args[4], "plates_advance: commanded must be a "
                                                 "sequence") : NULL;
    if (commanded == NULL)
        goto release;
    double *temps = (double *)vt.buf;
    const double *c_f = (const double *)vc.buf, *k = (const double *)vk.buf;
    const double a = k[0], b = k[1], decay = k[2], t_atf = k[3], conductance = k[4],
                 kiss = k[5], decay_factor = k[6], dt = k[7], heat_capacity = k[8];
    const Py_ssize_t ns = PySequence_Fast_GET_SIZE(slips),
                     ncmd = PySequence_Fast_GET_SIZE(commanded);
    double hottest = -INFINITY;
    for (Py_ssize_t j = 0; j < n; j++) {
        const Py_ssize_t i = PyLong_AsSsize_t(PyTuple_GET_ITEM(args[1], j));
        if (i < 0 || i >= ns || i >= ncmd) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_IndexError, "plates_advance: an element index past "
                                "slips or commanded");
            goto release;
        }
        double slip, cmd;
        if (item(slips, i, &slip) < 0 || item(commanded, i, &cmd) < 0)
            goto release;
        double power;
        /* no slip or no clamp (not above the kiss point): no power */
        if (slip != 0.0 && cmd > kiss) {
            slip = fabs(slip);
            power = (a + b * exp(-decay * slip)) * c_f[j] * (cmd - kiss) * slip;
        } else {
            power = 0.0;
        }
        double temp = temps[j];
        if (conductance > 0.0) {
            const double target = t_atf + power / conductance;
            temp = target + (temp - target) * decay_factor;
        } else {
            temp += power * dt / heat_capacity;
        }
        temps[j] = temp;
        if (temp > hottest) /* (a NaN is above no threshold, in Python as here) */
            hottest = temp;
    }
    result = PyFloat_FromDouble(hottest);
release:
    Py_XDECREF(slips);
    Py_XDECREF(commanded);
    PyBuffer_Release(&vt);
    PyBuffer_Release(&vc);
    PyBuffer_Release(&vk);
    return result;
}

static PyMethodDef methods[] = {
    {"plates_advance", (PyCFunction)(void (*)(void))py_plates_advance, METH_FASTCALL,
     "plates_advance(temps, index, c_f, slips, commanded, coef) -> hottest: the plate "
     "estimate over one state (pgbox_sim.control.temperature)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_control_kernel",
    "The example controller's hot loops compiled (see pgbox_sim.control.temperature).", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__control_kernel(void)
{
    return PyModule_Create(&module);
}
