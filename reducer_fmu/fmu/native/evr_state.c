/* The FMU state of the native reducer FMU (evr_state.h): get, set, free and serialise.
 *
 * A state is complete: the core's dynamics state and outputs, the inputs, the parameters
 * the C code honours (gain, channel switches, damping; the mesh model through the state's
 * size: the nonlinear mesh adds the contact state), the status counters and the build's
 * GUID. Restoring is bit-identical. A state of another build (GUID), of other sizes or of
 * other parameter values, or one taken before a successful initialisation, is refused with
 * fmi2Error and a logged reason; the instance's state is then unchanged.
 */
#include "evr_state.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    char guid[65];
    int nx, ny, nc, nd;
    double gain;
    double *sw, *dp, *x, *y;
    double speed, torque;
    int status, refused, initialised;
} state_t;

static void free_state(state_t *s) {
    if (!s) return;
    free(s->sw); free(s->dp); free(s->x); free(s->y);
    free(s);
}

static state_t *new_state(const instance_t *inst) {
    const evr_model *m = inst->model;
    state_t *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->nx = evr_core_state_size(inst->core);
    s->ny = m->na + EVR_N_FIXED_OUT;
    s->nc = m->nc;
    s->nd = m->nd;
    memcpy(s->guid, m->guid, sizeof s->guid);
    s->sw = calloc(s->nc, sizeof(double));
    s->dp = calloc(s->nd ? s->nd : 1, sizeof(double));
    s->x = calloc(s->nx, sizeof(double));
    s->y = calloc(s->ny, sizeof(double));
    if (!s->sw || !s->dp || !s->x || !s->y) { free_state(s); return NULL; }
    return s;
}

static void capture(instance_t *inst, state_t *s) {
    s->gain = inst->gain;
    memcpy(s->sw, inst->sw, s->nc * sizeof(double));
    memcpy(s->dp, inst->dp, s->nd * sizeof(double));
    memcpy(s->x, evr_core_state(inst->core), s->nx * sizeof(double));
    memcpy(s->y, evr_core_outputs(inst->core), s->ny * sizeof(double));
    s->speed = inst->speed;
    s->torque = inst->torque;
    s->status = inst->status;
    s->refused = inst->refused;
    s->initialised = inst->initialised;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    instance_t *inst = c;
    if (!inst || !state) return fmi2Error;
    if (*state && ((state_t *)*state)->nx != evr_core_state_size(inst->core)) { /* the mesh model changed */
        free_state(*state);
        *state = NULL;
    }
    state_t *s = *state ? (state_t *)*state : new_state(inst);
    if (!s) {
        evr_log(inst, fmi2Error, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    capture(inst, s);
    *state = s;
    return fmi2OK;
}

static const char *state_mismatch(const instance_t *inst, const state_t *s) {
    const evr_model *m = inst->model;
    if (strcmp(s->guid, m->guid) != 0) return "the state is of another build of the FMU (GUID differs)";
    int nx = evr_core_state_size(inst->core);
    if (s->ny == m->na + EVR_N_FIXED_OUT && s->nc == m->nc && s->nd == m->nd
        && (s->nx == 2 + 2 * m->n || s->nx == 2 + 2 * m->n + EVR_N_EXTRA) && s->nx != nx)
        return "the state is of the other mesh model (nonlinear_mesh differs)";
    if (s->nx != nx || s->ny != m->na + EVR_N_FIXED_OUT || s->nc != m->nc || s->nd != m->nd)
        return "the state's sizes differ from this FMU's";
    if (!inst->initialised) return "this instance is not initialised (set the same parameters and initialise it first)";
    if (s->gain != inst->gain || memcmp(s->sw, inst->sw, s->nc * sizeof(double)) != 0
        || memcmp(s->dp, inst->dp, s->nd * sizeof(double)) != 0)
        return "the state is for other parameter values (excitation gain, channel switches or damping)";
    if (!s->initialised) return "the state was taken before a successful initialisation";
    for (int i = 0; i < s->nx; i++) {
        if (!isfinite(s->x[i])) return "the dynamics state is not finite";
    }
    return NULL;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    instance_t *inst = c;
    if (!inst || !state) return fmi2Error;
    const state_t *s = state;
    const char *why = state_mismatch(inst, s);
    if (why) {
        evr_log(inst, fmi2Error, "fmi2SetFMUstate refused: %s; the state is unchanged", why);
        return fmi2Error;
    }
    memcpy(evr_core_state(inst->core), s->x, s->nx * sizeof(double));
    memcpy(evr_core_outputs(inst->core), s->y, s->ny * sizeof(double));
    inst->speed = s->speed;
    inst->torque = s->torque;
    inst->status = s->status;
    inst->refused = s->refused;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    if (state && *state) {
        free_state(*state);
        *state = NULL;
    }
    return fmi2OK;
}

static size_t state_bytes(const state_t *s) {
    return 8 + 64 + 4 * 7 + 8 * (size_t)(1 + s->nc + s->nd + s->nx + s->ny + 2);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c;
    if (!state || !size) return fmi2Error;
    *size = state_bytes(state);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte out[], size_t size) {
    instance_t *inst = c;
    const state_t *s = state;
    if (!s || size < state_bytes(s)) {
        evr_log(inst, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, %zu needed", size, s ? state_bytes(s) : 0);
        return fmi2Error;
    }
    char *p = out;
    memcpy(p, EVR_STATE_MAGIC, 8); p += 8;
    memcpy(p, s->guid, 64); p += 64;
    int32_t ints[7] = {s->nx, s->ny, s->nc, s->nd, s->status, s->refused, s->initialised};
    memcpy(p, ints, sizeof ints); p += sizeof ints;
    memcpy(p, &s->gain, 8); p += 8;
    memcpy(p, s->sw, 8 * s->nc); p += 8 * s->nc;
    memcpy(p, s->dp, 8 * s->nd); p += 8 * s->nd;
    memcpy(p, s->x, 8 * s->nx); p += 8 * s->nx;
    memcpy(p, s->y, 8 * s->ny); p += 8 * s->ny;
    memcpy(p, &s->speed, 8); p += 8;
    memcpy(p, &s->torque, 8);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size, fmi2FMUstate *state) {
    instance_t *inst = c;
    if (!inst || !state) return fmi2Error;
    const evr_model *m = inst->model;
    state_t *s = new_state(inst);
    if (!s) return fmi2Error;
    const char *why = NULL;
    if (!in || size < 8 + 64 + 28 || memcmp(in, EVR_STATE_MAGIC, 8) != 0) {
        why = "not a serialised EVReducer state";
    } else {
        int32_t ints[7];
        memcpy(ints, in + 72, sizeof ints);
        if (memcmp(in + 8, m->guid, 64) != 0) why = "the state is of another build of the FMU (GUID differs)";
        else if (ints[0] != s->nx && (ints[0] == 2 + 2 * m->n || ints[0] == 2 + 2 * m->n + EVR_N_EXTRA)
                 && ints[1] == s->ny)
            why = "the state is of the other mesh model (nonlinear_mesh differs)";
        else if (ints[0] != s->nx || ints[1] != s->ny || ints[2] != s->nc || ints[3] != s->nd)
            why = "the state's sizes differ from this FMU's";
        else if (size != state_bytes(s)) why = "the serialised state has the wrong length";
        else {
            const char *p = in + 100;
            s->status = ints[4]; s->refused = ints[5]; s->initialised = ints[6];
            memcpy(&s->gain, p, 8); p += 8;
            memcpy(s->sw, p, 8 * s->nc); p += 8 * s->nc;
            memcpy(s->dp, p, 8 * s->nd); p += 8 * s->nd;
            memcpy(s->x, p, 8 * s->nx); p += 8 * s->nx;
            memcpy(s->y, p, 8 * s->ny); p += 8 * s->ny;
            memcpy(&s->speed, p, 8); p += 8;
            memcpy(&s->torque, p, 8);
        }
    }
    if (why) {
        evr_log(inst, fmi2Error, "fmi2DeSerializeFMUstate refused: %s", why);
        free_state(s);
        return fmi2Error;
    }
    *state = s;
    return fmi2OK;
}
