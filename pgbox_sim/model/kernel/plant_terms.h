/*
 * The plant's terms the gearbox step calls at every trial: the engine's torque, the
 * converter's two torques, the tyre's forcing (engine.py, converter.py, driveline.py), inline
 * in the step.
 */
#ifndef PGBOX_PLANT_TERMS_H
#define PGBOX_PLANT_TERMS_H

#include "step_kernel.h"

/* The engine's torque at `speed` with its states `eng` (pedal, governor, reduction, fuel cut):
 * as engine.Engine.torque. */
static inline double engine_torque(const double *sec, const double *eng, double speed)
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
static inline void converter_torques(const double *sec, double wp, double wt, double *out)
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
static inline void tyre_forcing(const double *sec, const double *x, const double *speeds, double *u)
{
    const double mc = x[(Py_ssize_t)sec[2]], t_max = sec[4];
    const double relax = sec[5] * fabs(speeds[(Py_ssize_t)sec[1]]);
    u[0] = mc - t_max * tanh(mc / t_max) + sec[6] * relax * mc;
    u[1] = -relax * mc;
}

#endif
