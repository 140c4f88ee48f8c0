/* Private to the native FMU's FMI 2.0 layer (evr_fmi2.c: the API; evr_state.c: the FMU
 * state): the instance and the logger. Not part of the FMU's interface.
 */
#ifndef EVR_FMI2_H
#define EVR_FMI2_H

#include "fmi2_api.h"
#include "evr_core.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED } phase_t;

typedef struct {
    char *name;
    fmi2CallbackFunctions cb;
    int logging;
    evr_model *model;
    evr_core *core;
    phase_t phase;
    int initialised;
    double start_time;
    double speed, torque;
    double gain;
    double *sw, *dp;
    int nonlinear; /* the Boolean parameter nonlinear_mesh (mesh model at initialisation) */
    int status, refused;
    int validity_warned; /* the once-per-instance warning for a point outside the linear model */
} instance_t;

/* A message to the host's logger: errors and warnings always, fmi2OK messages with loggingOn */
void evr_log(instance_t *inst, fmi2Status status, const char *fmt, ...);

#endif
