/* The plates' and the ATF's heat: the losses of a step accumulated (simulator.py) and one step
 * of the thermal network (thermal.py). */
#include "step_kernel.h"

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
PyObject *py_accumulate_losses(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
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


/* heat_step(con, plate_temperatures, heat, dt, pump_speed, atf_temperature) -> (ATF
 * temperature, heat in, heat out, [plate temperatures]): ThermalNetwork.advance_heat
 * (thermal.py), the same operations in the same order, with the heat [J] of each plate and
 * the ATF's taken from the float64 `heat` (plates, then the ATF; zeroed here). con: (n, the
 * ATF's heat capacity, the cooler's conductance, the ambient temperature, each plate's
 * conductance, conductance per flow and heat capacity, the cooling flow's table). */
PyObject *py_heat_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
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

