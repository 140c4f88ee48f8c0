/* FMI 2.0 co-simulation interface of the native reducer FMU, over the C core (evr_core.c).
 *
 * Every variable is served from the resource file's variable table (value reference ->
 * kind and index), so the same code serves any number of acceleration rows, channels
 * and damping parameters. Conventions (docs/fmu.md):
 *
 * - Refused calls return fmi2Error with a message through the host's logger; error and
 *   warning messages are logged whether or not debug logging is on, information messages
 *   only with loggingOn. The Integer outputs `status` (last fmi2DoStep status) and
 *   `refused_steps` record refusals for hosts that only record outputs.
 * - A refused fmi2DoStep leaves the state as it was (FMI: after fmi2Error the master
 *   restores a state, resets or frees; this FMU also accepts further valid steps).
 * - A currentCommunicationPoint that differs from the FMU's time by more than 1e-3 of
 *   the step is accepted with a logged warning (fmi2Warning): the FMU's time jumps to it.
 * - Parameters are set before fmi2ExitInitializationMode; build constants only accept
 *   their own value.
 * - FMU state: complete (modal state, outputs, inputs, status) and serialisable; a
 *   state of another build or configuration is refused with fmi2Error.
 */
#include "fmi2_api.h"
#include "evr_core.h"

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RESOURCE_FILE "evreducer.core"
#define STATE_MAGIC "EVRSTAT1"
#define TIME_TOLERANCE 1e-3 /* of the step: larger differences are a jump in time */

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
    int status, refused;
} instance_t;

typedef struct {
    char guid[65];
    int nx, ny, nc, nd;
    double gain;
    double *sw, *dp, *x, *y;
    double speed, torque;
    int status, refused, initialised;
} state_t;

static void logmsg(instance_t *inst, fmi2Status status, const char *fmt, ...) {
    if (!inst || !inst->cb.logger) return;
    if (status == fmi2OK && !inst->logging) return;
    char text[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    /* the message is a printf format for hosts that format it and plain text for those that
       do not (fmpy): pass it formatted, with any '%' doubled */
    char escaped[4200];
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    const char *cat = status == fmi2OK ? "logAll" : status == fmi2Warning ? "logStatusWarning" : "logStatusError";
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, cat, escaped);
}

/* file:///a/b%20c/resources -> /a/b c/resources */
static char *uri_to_path(const char *uri) {
    const char *p = uri;
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file:///", 8) == 0) p += 7;
    else if (strncmp(p, "file:/", 6) == 0) p += 5;
    size_t n = strlen(p);
    char *out = malloc(n + 2);
    if (!out) return NULL;
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        if (p[i] == '%' && i + 2 < n + 0 && isxdigit((unsigned char)p[i + 1]) && isxdigit((unsigned char)p[i + 2])) {
            char hex[3] = {p[i + 1], p[i + 2], 0};
            out[j++] = (char)strtol(hex, NULL, 16);
            i += 2;
        } else {
            out[j++] = p[i];
        }
    }
    while (j > 1 && out[j - 1] == '/') j--;
    out[j] = '\0';
    return out;
}

static const evr_var *var_of(const instance_t *inst, fmi2ValueReference vr) {
    const evr_model *m = inst->model;
    if (vr < (fmi2ValueReference)m->nvars && (fmi2ValueReference)m->vars[vr].vr == vr) return &m->vars[vr];
    for (int i = 0; i < m->nvars; i++) {
        if ((fmi2ValueReference)m->vars[i].vr == vr) return &m->vars[i];
    }
    return NULL;
}

static const char *var_name(const instance_t *inst, const evr_var *v) {
    return inst->model->names[v - inst->model->vars];
}

static void set_defaults(instance_t *inst) {
    const evr_model *m = inst->model;
    inst->gain = m->gain0;
    /* channels without a switch variable keep the resource file's setting */
    for (int k = 0; k < m->nc; k++) inst->sw[k] = evr_model_default_switch(m, k);
    for (int i = 0; i < m->nvars; i++) {
        const evr_var *v = &m->vars[i];
        int kind = (int)v->kind, idx = (int)v->index;
        if (kind == EVR_INPUT) {
            if (idx == 0) inst->speed = v->start; else inst->torque = v->start;
        } else if (kind == EVR_PARAM_GAIN) {
            inst->gain = v->start;
        } else if (kind == EVR_PARAM_SWITCH && idx < m->nc) {
            inst->sw[idx] = v->start;
        } else if (kind == EVR_PARAM_DAMPING && idx < m->nd) {
            inst->dp[idx] = v->start;
        }
    }
    inst->phase = ST_INSTANTIATED;
    inst->initialised = 0;
    inst->status = 0;
    inst->refused = 0;
    inst->start_time = 0.0;
}

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    if (!c) return fmi2Error;
    ((instance_t *)c)->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible;
    instance_t tmp = {0};
    tmp.name = (char *)(instanceName ? instanceName : "EVReducer");
    if (functions) tmp.cb = *functions;
    tmp.logging = loggingOn ? 1 : 0;
    if (fmuType != fmi2CoSimulation) {
        logmsg(&tmp, fmi2Error, "fmi2Instantiate: this FMU is for co-simulation only");
        return NULL;
    }
    if (!fmuResourceLocation) {
        logmsg(&tmp, fmi2Error, "fmi2Instantiate: no resource location given");
        return NULL;
    }
    char *dir = uri_to_path(fmuResourceLocation);
    if (!dir) return NULL;
    size_t len = strlen(dir) + strlen(RESOURCE_FILE) + 2;
    char *path = malloc(len);
    if (!path) { free(dir); return NULL; }
    snprintf(path, len, "%s/%s", dir, RESOURCE_FILE);
    free(dir);
    char err[1400];
    evr_model *m = evr_model_load(path, err, sizeof err);
    free(path);
    if (!m) {
        logmsg(&tmp, fmi2Error, "fmi2Instantiate: %s", err);
        return NULL;
    }
    if (fmuGUID && strcmp(fmuGUID, m->guid) != 0) {
        logmsg(&tmp, fmi2Error, "fmi2Instantiate: GUID %s does not match the resource file's %s (a resource "
               "file of another build?)", fmuGUID, m->guid);
        evr_model_free(m);
        return NULL;
    }
    instance_t *inst = calloc(1, sizeof *inst);
    if (!inst) { evr_model_free(m); return NULL; }
    *inst = tmp;
    inst->name = malloc(strlen(tmp.name) + 1);
    inst->model = m;
    inst->core = evr_core_new(m);
    inst->sw = calloc(m->nc, sizeof(double));
    inst->dp = calloc(m->nd ? m->nd : 1, sizeof(double));
    if (!inst->name || !inst->core || !inst->sw || !inst->dp) {
        logmsg(&tmp, fmi2Error, "fmi2Instantiate: out of memory or invalid resource file");
        free(inst->name); evr_core_free(inst->core); free(inst->sw); free(inst->dp); free(inst);
        evr_model_free(m);
        return NULL;
    }
    strcpy(inst->name, tmp.name);
    set_defaults(inst);
    logmsg(inst, fmi2OK, "EVReducer native FMU: %d modes up to %g Hz, %d excitation channel(s), %d acceleration "
           "outputs", m->n, m->cutoff_hz, m->nc, m->na);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    instance_t *inst = c;
    if (!inst) return;
    evr_core_free(inst->core);
    evr_model_free(inst->model);
    free(inst->sw);
    free(inst->dp);
    free(inst->name);
    free(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    if (inst->phase != ST_INSTANTIATED) {
        logmsg(inst, fmi2Error, "fmi2SetupExperiment: only allowed before fmi2EnterInitializationMode");
        return fmi2Error;
    }
    inst->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    if (inst->phase != ST_INSTANTIATED) {
        logmsg(inst, fmi2Error, "fmi2EnterInitializationMode: the instance is not in the instantiated state");
        return fmi2Error;
    }
    inst->phase = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    if (inst->phase != ST_INIT) {
        logmsg(inst, fmi2Error, "fmi2ExitInitializationMode: call fmi2EnterInitializationMode first");
        return fmi2Error;
    }
    if (evr_core_configure(inst->core, inst->gain, inst->sw, inst->dp) != 0) {
        logmsg(inst, fmi2Error, "initialisation failed: %s; fmi2DoStep will return fmi2Error",
               evr_core_message(inst->core));
        inst->phase = ST_STEP;
        return fmi2Error;
    }
    if (evr_core_init(inst->core, inst->speed, inst->torque, 0.0, inst->start_time) != 0) {
        logmsg(inst, fmi2Error, "initialisation failed: inputs at initialisation: %s; fmi2DoStep will return "
               "fmi2Error", evr_core_message(inst->core));
        inst->phase = ST_STEP;
        return fmi2Error;
    }
    inst->initialised = 1;
    inst->phase = ST_STEP;
    logmsg(inst, fmi2OK, "initialised: %d modes up to %g Hz, excitation gain %g", inst->model->n,
           inst->model->cutoff_hz, inst->gain);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    if (inst->refused) logmsg(inst, fmi2Warning, "terminated after %d refused communication step(s)", inst->refused);
    inst->phase = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    set_defaults(inst);
    return fmi2OK;
}

static fmi2Status unknown_vr(instance_t *inst, const char *fn, fmi2ValueReference vr) {
    logmsg(inst, fmi2Error, "%s: no variable with value reference %u", fn, vr);
    return fmi2Error;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    const double *y = evr_core_outputs(inst->core);
    for (size_t i = 0; i < nvr; i++) {
        const evr_var *v = var_of(inst, vr[i]);
        if (!v || v->type != 0) return unknown_vr(inst, "fmi2GetReal", vr[i]);
        switch ((int)v->kind) {
        case EVR_INPUT: value[i] = v->index == 0 ? inst->speed : inst->torque; break;
        case EVR_OUTPUT: value[i] = y[(int)v->index]; break;
        case EVR_PARAM_GAIN: value[i] = inst->gain; break;
        case EVR_PARAM_SWITCH: value[i] = inst->sw[(int)v->index]; break;
        case EVR_PARAM_DAMPING: value[i] = inst->dp[(int)v->index]; break;
        default: value[i] = v->start;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const evr_var *v = var_of(inst, vr[i]);
        if (!v || v->type != 1) return unknown_vr(inst, "fmi2GetInteger", vr[i]);
        if ((int)v->kind == EVR_STATUS) value[i] = v->index == 0 ? inst->status : inst->refused;
        else value[i] = (fmi2Integer)v->start;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)value;
    return nvr ? unknown_vr(c, "fmi2GetBoolean", vr[0]) : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    return nvr ? unknown_vr(c, "fmi2GetString", vr[0]) : fmi2OK;
}

static fmi2Status set_value(instance_t *inst, const evr_var *v, double value, const char *fn) {
    const char *name = var_name(inst, v);
    int kind = (int)v->kind;
    if (kind == EVR_INPUT) {
        if (v->index == 0) inst->speed = value; else inst->torque = value;
        return fmi2OK; /* checked at fmi2DoStep / fmi2ExitInitializationMode */
    }
    if (kind == EVR_OUTPUT || kind == EVR_STATUS) {
        logmsg(inst, fmi2Error, "%s: %s is an output and cannot be set", fn, name);
        return fmi2Error;
    }
    if (kind == EVR_CONSTANT) {
        if (value == v->start) return fmi2OK;
        logmsg(inst, fmi2Error, "%s: %s is fixed in the native FMU at %.17g (it needs the Python preprocessor); "
               "%.17g refused: rebuild with build_fmu.py --native, or use the pythonfmu FMU", fn, name, v->start, value);
        return fmi2Error;
    }
    if (inst->phase != ST_INSTANTIATED && inst->phase != ST_INIT) {
        logmsg(inst, fmi2Error, "%s: parameter %s is fixed: set it before fmi2ExitInitializationMode; %.17g refused",
               fn, name, value);
        return fmi2Error;
    }
    if (!isfinite(value) || (!isnan(v->min) && value < v->min) || (!isnan(v->max) && value > v->max)) {
        logmsg(inst, fmi2Error, "%s: parameter %s = %.17g is outside [%g, %g]", fn, name, value,
               isnan(v->min) ? -INFINITY : v->min, isnan(v->max) ? INFINITY : v->max);
        return fmi2Error;
    }
    if (kind == EVR_PARAM_GAIN) inst->gain = value;
    else if (kind == EVR_PARAM_SWITCH) inst->sw[(int)v->index] = value;
    else if (kind == EVR_PARAM_DAMPING) inst->dp[(int)v->index] = value;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    fmi2Status worst = fmi2OK;
    for (size_t i = 0; i < nvr; i++) {
        const evr_var *v = var_of(inst, vr[i]);
        if (!v || v->type != 0) return unknown_vr(inst, "fmi2SetReal", vr[i]);
        fmi2Status s = set_value(inst, v, value[i], "fmi2SetReal");
        if (s > worst) worst = s;
    }
    return worst;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    fmi2Status worst = fmi2OK;
    for (size_t i = 0; i < nvr; i++) {
        const evr_var *v = var_of(inst, vr[i]);
        if (!v || v->type != 1) return unknown_vr(inst, "fmi2SetInteger", vr[i]);
        fmi2Status s = set_value(inst, v, (double)value[i], "fmi2SetInteger");
        if (s > worst) worst = s;
    }
    return worst;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)value;
    return nvr ? unknown_vr(c, "fmi2SetBoolean", vr[0]) : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    return nvr ? unknown_vr(c, "fmi2SetString", vr[0]) : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    if (inst->phase != ST_STEP || !inst->initialised) {
        logmsg(inst, fmi2Error, "fmi2DoStep at t = %.17g s: the instance cannot step (%s); step refused", t,
               inst->phase == ST_STEP ? "its initialisation failed or a refused state was set" :
               "it is not initialised");
        inst->status = fmi2Error;
        inst->refused++;
        return fmi2Error;
    }
    double *x = evr_core_state(inst->core);
    fmi2Status result = fmi2OK;
    double own = x[1];
    if (!(fabs(t - own) <= TIME_TOLERANCE * fabs(h)) && isfinite(t)) {
        /* FMI: the master passes the FMU's own time unless it restored a state; after a
           refused step hosts often move on, so the jump is accepted and said */
        logmsg(inst, fmi2Warning, "fmi2DoStep: currentCommunicationPoint %.17g s differs from the FMU's time "
               "%.17g s by %.6g s; accepted: the FMU's time jumps to %.17g s (the interval is not simulated)",
               t, own, t - own, t);
        result = fmi2Warning;
    }
    if (!isfinite(t)) {
        logmsg(inst, fmi2Error, "fmi2DoStep: currentCommunicationPoint %.17g s is not finite; step refused", t);
        inst->status = fmi2Error;
        inst->refused++;
        return fmi2Error;
    }
    if (evr_core_step(inst->core, h, inst->speed, inst->torque) != 0) {
        logmsg(inst, fmi2Error, "fmi2DoStep at t = %.17g s: %s; step refused, state kept at t = %.17g s", t,
               evr_core_message(inst->core), own);
        inst->status = fmi2Error;
        inst->refused++;
        return fmi2Error;
    }
    x[1] = t + h; /* the host's clock: no drift between its sum of steps and ours */
    inst->status = result;
    return result;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    logmsg(c, fmi2Error, "fmi2CancelStep: fmi2DoStep is synchronous here, there is nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    if (s == fmi2DoStepStatus) {
        *value = (fmi2Status)inst->status;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    instance_t *inst = c;
    if (!inst) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = evr_core_state(inst->core)[1];
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!c) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

static fmi2Status not_supported(fmi2Component c, const char *fn) {
    logmsg(c, fmi2Error, "%s is not supported by this FMU", fn);
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return not_supported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return not_supported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return not_supported(c, "fmi2GetDirectionalDerivative");
}

/* ------------------------------------------------------------------ FMU state */
static void free_state(state_t *s) {
    if (!s) return;
    free(s->sw); free(s->dp); free(s->x); free(s->y);
    free(s);
}

static state_t *new_state(const evr_model *m) {
    state_t *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->nx = 2 + 2 * m->n;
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
    state_t *s = *state ? (state_t *)*state : new_state(inst->model);
    if (!s) {
        logmsg(inst, fmi2Error, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    capture(inst, s);
    *state = s;
    return fmi2OK;
}

static const char *state_mismatch(const instance_t *inst, const state_t *s) {
    const evr_model *m = inst->model;
    if (strcmp(s->guid, m->guid) != 0) return "the state is of another build of the FMU (GUID differs)";
    if (s->nx != 2 + 2 * m->n || s->ny != m->na + EVR_N_FIXED_OUT || s->nc != m->nc || s->nd != m->nd)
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
        logmsg(inst, fmi2Error, "fmi2SetFMUstate refused: %s; the state is unchanged", why);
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
        logmsg(inst, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, %zu needed", size, s ? state_bytes(s) : 0);
        return fmi2Error;
    }
    char *p = out;
    memcpy(p, STATE_MAGIC, 8); p += 8;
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
    state_t *s = new_state(m);
    if (!s) return fmi2Error;
    const char *why = NULL;
    if (!in || size < 8 + 64 + 28 || memcmp(in, STATE_MAGIC, 8) != 0) {
        why = "not a serialised EVReducer state";
    } else {
        int32_t ints[7];
        memcpy(ints, in + 72, sizeof ints);
        if (memcmp(in + 8, m->guid, 64) != 0) why = "the state is of another build of the FMU (GUID differs)";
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
        logmsg(inst, fmi2Error, "fmi2DeSerializeFMUstate refused: %s", why);
        free_state(s);
        return fmi2Error;
    }
    *state = s;
    return fmi2OK;
}
