#include "step_kernel.h"

/* road_load(vehicle, w_out, grade) -> [N*m]: VehicleData.load_torque (vehicle.py), the same
 * operations in the same order; vehicle: (mass, g, rolling resistance, air density, c_d A,
 * wheel radius, final drive, efficiency, the smooth sign's width) as floats. */
PyObject *py_road_load(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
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

