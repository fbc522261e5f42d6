/*
 * What every part of the compiled step shares: the layout of the flat state vector and of the
 * constants, the buffers' checks, the tables, and the entry points each part defines (the
 * module itself is gearbox_step.c). See pgbox_sim/model/step_kernel.py for what the kernel
 * does; each part follows its Python twin operation by operation, in the same order, so that
 * the two agree to the last bit (built with -ffp-contract=off: setup.py).
 */
#ifndef PGBOX_STEP_KERNEL_H
#define PGBOX_STEP_KERNEL_H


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

static inline void make_layout(layout_t *L, const double *con)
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
static inline int get_doubles(PyObject *obj, Py_buffer *view, Py_ssize_t need, int writable,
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
static inline int get_state(PyObject *st_obj, PyObject *con_obj, int writable, layout_t *L,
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


/* A piecewise-linear table (n, x[n], y[n]), constant outside: as tables.Table.__call__. */
static inline double table(const double *t, double x)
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

static inline const double *next_table(const double *t)
{
    return t + 1 + 2 * (Py_ssize_t)t[0];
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

/* The entry points of the parts (METH_FASTCALL), in the module's table (gearbox_step.c). */
PyObject *py_outputs_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_doubles_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_actuators_advance(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_accumulate_losses(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_heat_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_road_load(PyObject *self, PyObject *const *args, Py_ssize_t nargs);

#endif
