/* The jobs' FMI host loop in C (harness/runup/host_loop.py): steps k0 .. k1-1 of one FMU instance,
 * per step one fmi2SetReal of both inputs, fmi2DoStep and one fmi2GetReal of every recorded
 * output into row k + 1 of a preallocated array. The FMI functions are the FMU library's own,
 * passed as addresses; the calls are those of the Python loop beside it, in the same order. */
#include <stddef.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);

/* One communication step k from t over dt: the two inputs, doStep, the outputs into row k + 1 of values.
 * Returns nonzero if the FMU refused the input or the step (status above fmi2Warning). */
static inline int host_step(void *set_real, void *do_step, void *get_real, void *component,
                            const unsigned int *vr_in, const double *speed, const double *torque,
                            const unsigned int *vr_out, size_t n_out, double *values, size_t row_stride,
                            long k, double t, double dt)
{
    double u[2] = {speed[k], torque[k]};
    if (((set_real_fn)set_real)(component, vr_in, 2, u) > 1)
        return 1;
    if (((do_step_fn)do_step)(component, t, dt, 1) > 1)
        return 1;
    ((get_real_fn)get_real)(component, vr_out, n_out, values + (size_t)(k + 1) * row_stride);
    return 0;
}

/* Returns k1, or the first step whose input or step the FMU refused (status above fmi2Warning). */
__attribute__((visibility("default")))
long evr_host_steps(void *set_real, void *do_step, void *get_real, void *component,
                    const unsigned int *vr_in, const double *speed, const double *torque,
                    const unsigned int *vr_out, size_t n_out, double *values, size_t row_stride,
                    double h, long k0, long k1)
{
    for (long k = k0; k < k1; k++)
        if (host_step(set_real, do_step, get_real, component, vr_in, speed, torque, vr_out, n_out, values,
                      row_stride, k, (double)k * h, h))
            return k;
    return k1;
}

/* The same steps at given communication points: step k from times[k] for times[k + 1] - times[k]
 * (the points fmpy.simulate_fmu steps at, harness.runup.host_loop.fmpy_points). */
__attribute__((visibility("default")))
long evr_host_steps_at(void *set_real, void *do_step, void *get_real, void *component,
                       const unsigned int *vr_in, const double *speed, const double *torque,
                       const unsigned int *vr_out, size_t n_out, double *values, size_t row_stride,
                       const double *times, long k0, long k1)
{
    for (long k = k0; k < k1; k++)
        if (host_step(set_real, do_step, get_real, component, vr_in, speed, torque, vr_out, n_out, values,
                      row_stride, k, times[k], times[k + 1] - times[k]))
            return k;
    return k1;
}
