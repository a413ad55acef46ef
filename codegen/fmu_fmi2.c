/*
 * FMI 2.0 co-simulation wrapper around three generated CasADi functions (auvdepth, issue 27).
 *
 * Hand-written and model-independent.  Everything about the model comes from
 * fmu_model.h, written by auvdepth.codegen.fmu from the Python block
 * (auvdepth.control.cosim): the variables (value reference, type, causality,
 * variability, start value, name), the internal state size and the three
 * functions
 *
 *   FMU_INIT(v) -> s0              internal state from the variables
 *   FMU_STEP(s, v, t) -> s_next    one internal step of length v[FMU_STEP_INDEX]
 *   FMU_OUTPUTS(s, v, t) -> y      the outputs (FMU_OUT_INDEX: where each goes in v)
 *
 * Every variable's value lives in one double per variable (Integer and Boolean
 * as whole numbers), the vector v the functions read.  fmi2DoStep(t, H) takes
 * H / h internal steps (H a whole multiple of h) at t_start + k h, k counted
 * as an integer so that the step times are exact multiples.  Errors go to the
 * logger callback and return fmi2Error; nothing here exits or prints.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define FMU_MAX1(n) ((n) > 0 ? (n) : 1)
#include "fmu_model.h"

typedef enum { MODE_INSTANTIATED, MODE_INIT, MODE_STEP, MODE_TERMINATED, MODE_ERROR } fmu_mode;

/* What a saved FMU state holds (fmi2GetFMUstate copies it whole). */
typedef struct {
    double v[FMU_N_VARS];   /* every variable's value */
    double s[FMU_MAX1(FMU_N_STATE)];
    double t_start, h;      /* start time, internal step */
    long long k;            /* internal steps taken */
    int dirty;              /* outputs to recompute */
    fmu_mode mode;
} fmu_core;

typedef struct {
    fmu_core c;
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
} fmu_instance;

static void fmu_log(fmu_instance *m, fmi2Status status, const char *category, const char *fmt, ...) {
    char text[512];
    va_list ap;
    if (m == NULL || m->cb.logger == NULL) return;
    if (status == fmi2OK && !m->logging) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    /* the message is passed as an argument, never as the format */
    m->cb.logger(m->cb.componentEnvironment, m->name, status, category, "%s", text);
}

static fmi2Status fmu_error(fmu_instance *m, const char *fmt, const char *detail) {
    fmu_log(m, fmi2Error, "logStatusError", fmt, detail);
    return fmi2Error;
}

static double fmu_time(const fmu_instance *m) { return m->c.t_start + (double)m->c.k * m->c.h; }

static int fmu_index(fmi2ValueReference vr) {
    for (int i = 0; i < FMU_N_VARS; i++)
        if (FMU_VR[i] == vr) return i;
    return -1;
}

static void fmu_defaults(fmu_instance *m) {
    memset(&m->c, 0, sizeof m->c);
    for (int i = 0; i < FMU_N_VARS; i++) m->c.v[i] = FMU_START[i];
    m->c.h = FMU_START[FMU_STEP_INDEX];
    m->c.mode = MODE_INSTANTIATED;
    m->c.dirty = 1;
}

static int fmu_call(int which, double *s, double *v, double t, double *out) {
    const casadi_real *arg[FMU_MAX1(FMU_SZ_ARG)];
    casadi_real *res[FMU_MAX1(FMU_SZ_RES)];
    casadi_int iw[FMU_MAX1(FMU_SZ_IW)];
    casadi_real w[FMU_MAX1(FMU_SZ_W)];
    if (which == 0) {
        arg[0] = v;
        res[0] = out;
        return FMU_INIT(arg, res, iw, w, 0);
    }
    arg[0] = s; arg[1] = v; arg[2] = &t;
    res[0] = out;
    return which == 1 ? FMU_STEP(arg, res, iw, w, 0) : FMU_OUTPUTS(arg, res, iw, w, 0);
}

/* Outputs (and, before the first step, the initial state) from the current variables. */
static fmi2Status fmu_refresh(fmu_instance *m) {
    double y[FMU_MAX1(FMU_N_OUT)];
    if (!m->c.dirty) return fmi2OK;
    if (m->c.mode == MODE_INSTANTIATED || m->c.mode == MODE_INIT) {
        if (fmu_call(0, NULL, m->c.v, 0.0, m->c.s)) return fmu_error(m, "%s", "the initial state failed to evaluate");
    }
    if (fmu_call(2, m->c.s, m->c.v, fmu_time(m), y)) return fmu_error(m, "%s", "the outputs failed to evaluate");
    for (int i = 0; i < FMU_N_OUT; i++) m->c.v[FMU_OUT_INDEX[i]] = y[i];
    m->c.dirty = 0;
    return fmi2OK;
}

static fmi2Status fmu_check_state(fmu_instance *m, const char *what) {
    if (m == NULL) return fmi2Error;
    if (m->c.mode == MODE_ERROR) return fmu_error(m, "%s: the instance is in error after a failed call; reset it", what);
    if (m->c.mode == MODE_TERMINATED) return fmu_error(m, "%s: the instance is terminated; reset it", what);
    return fmi2OK;
}

/* ------------------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    fmu_instance *m = (fmu_instance *)c;
    (void)nCategories; (void)categories;
    if (m == NULL) return fmi2Error;
    m->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmu_instance probe, *m;
    (void)fmuResourceLocation; (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) return NULL;
    memset(&probe, 0, sizeof probe);
    probe.cb = *functions;
    snprintf(probe.name, sizeof probe.name, "%s", instanceName ? instanceName : FMU_MODEL_IDENTIFIER);
    if (fmuType != fmi2CoSimulation) {
        fmu_error(&probe, "%s: this FMU supports co-simulation only (fmuType = fmi2CoSimulation)", FMU_MODEL_IDENTIFIER);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, FMU_GUID) != 0) {
        fmu_error(&probe, "the GUID %s does not match this binary's; use the modelDescription.xml of the same FMU",
                  fmuGUID ? fmuGUID : "(null)");
        return NULL;
    }
    m = (fmu_instance *)functions->allocateMemory(1, sizeof(fmu_instance));
    if (m == NULL) {
        fmu_error(&probe, "%s", "out of memory");
        return NULL;
    }
    *m = probe;
    m->logging = loggingOn ? 1 : 0;
    fmu_defaults(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    fmu_instance *m = (fmu_instance *)c;
    if (m != NULL) m->cb.freeMemory(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    fmu_instance *m = (fmu_instance *)c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (fmu_check_state(m, "fmi2SetupExperiment")) return fmi2Error;
    if (m->c.mode != MODE_INSTANTIATED) return fmu_error(m, "%s", "fmi2SetupExperiment: call it before initialization");
    if (!isfinite(startTime)) return fmu_error(m, "%s", "fmi2SetupExperiment: the start time must be finite");
    m->c.t_start = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    fmu_instance *m = (fmu_instance *)c;
    if (fmu_check_state(m, "fmi2EnterInitializationMode")) return fmi2Error;
    m->c.mode = MODE_INIT;
    m->c.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    fmu_instance *m = (fmu_instance *)c;
    double h;
    if (fmu_check_state(m, "fmi2ExitInitializationMode")) return fmi2Error;
    h = m->c.v[FMU_STEP_INDEX];
    if (!(isfinite(h) && h > 0.0)) {
        m->c.mode = MODE_ERROR;
        return fmu_error(m, "the internal step %s must be a positive number of seconds", FMU_NAME[FMU_STEP_INDEX]);
    }
    m->c.dirty = 1;
    m->c.mode = MODE_INIT;
    if (fmu_refresh(m) != fmi2OK) {                   /* s = init(v), outputs at the start */
        m->c.mode = MODE_ERROR;
        return fmi2Error;
    }
    m->c.h = h;
    m->c.k = 0;
    m->c.mode = MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    fmu_instance *m = (fmu_instance *)c;
    if (m == NULL) return fmi2Error;
    m->c.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    fmu_instance *m = (fmu_instance *)c;
    if (m == NULL) return fmi2Error;
    fmu_defaults(m);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get and set */

static fmi2Status fmu_get(fmu_instance *m, const fmi2ValueReference vr[], size_t nvr, char type, double *out) {
    if (fmu_check_state(m, "fmi2Get")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || out == NULL)) return fmu_error(m, "%s", "fmi2Get: NULL array");
    if (fmu_refresh(m) != fmi2OK) return fmi2Error;
    for (size_t j = 0; j < nvr; j++) {
        int i = fmu_index(vr[j]);
        if (i < 0 || FMU_TYPE[i] != type) {
            char what[96];
            snprintf(what, sizeof what, "%u of type %c", (unsigned)vr[j], type);
            return fmu_error(m, "fmi2Get: no variable with value reference %s", what);
        }
        out[j] = m->c.v[i];
    }
    return fmi2OK;
}

static fmi2Status fmu_set_one(fmu_instance *m, fmi2ValueReference vr, char type, double value) {
    int i = fmu_index(vr);
    if (i < 0 || FMU_TYPE[i] != type) {
        char what[96];
        snprintf(what, sizeof what, "%u of type %c", (unsigned)vr, type);
        return fmu_error(m, "fmi2Set: no variable with value reference %s", what);
    }
    if (FMU_CAUSALITY[i] == 'o') return fmu_error(m, "fmi2Set: %s is an output and cannot be set", FMU_NAME[i]);
    if (FMU_VARIABILITY[i] == 'f' && m->c.mode == MODE_STEP)
        return fmu_error(m, "fmi2Set: %s is a fixed parameter: set it before fmi2ExitInitializationMode", FMU_NAME[i]);
    if (isnan(value)) return fmu_error(m, "fmi2Set: NaN given for %s", FMU_NAME[i]);
    m->c.v[i] = value;
    m->c.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return fmu_get((fmu_instance *)c, vr, nvr, 'R', value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    double tmp[FMU_N_VARS];
    fmi2Status st;
    if (nvr > FMU_N_VARS) return fmu_error((fmu_instance *)c, "%s", "fmi2GetInteger: more references than variables");
    st = fmu_get((fmu_instance *)c, vr, nvr, 'I', tmp);
    for (size_t j = 0; st == fmi2OK && j < nvr; j++) value[j] = (fmi2Integer)tmp[j];
    return st;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    double tmp[FMU_N_VARS];
    fmi2Status st;
    if (nvr > FMU_N_VARS) return fmu_error((fmu_instance *)c, "%s", "fmi2GetBoolean: more references than variables");
    st = fmu_get((fmu_instance *)c, vr, nvr, 'B', tmp);
    for (size_t j = 0; st == fmi2OK && j < nvr; j++) value[j] = tmp[j] != 0.0 ? fmi2True : fmi2False;
    return st;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    if (nvr == 0) return fmi2OK;
    return fmu_error((fmu_instance *)c, "%s", "fmi2GetString: this FMU has no String variables");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    fmu_instance *m = (fmu_instance *)c;
    if (fmu_check_state(m, "fmi2SetReal")) return fmi2Error;
    for (size_t j = 0; j < nvr; j++)
        if (fmu_set_one(m, vr[j], 'R', value[j]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    fmu_instance *m = (fmu_instance *)c;
    if (fmu_check_state(m, "fmi2SetInteger")) return fmi2Error;
    for (size_t j = 0; j < nvr; j++)
        if (fmu_set_one(m, vr[j], 'I', (double)value[j]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    fmu_instance *m = (fmu_instance *)c;
    if (fmu_check_state(m, "fmi2SetBoolean")) return fmi2Error;
    for (size_t j = 0; j < nvr; j++)
        if (fmu_set_one(m, vr[j], 'B', value[j] ? 1.0 : 0.0) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    if (nvr == 0) return fmi2OK;
    return fmu_error((fmu_instance *)c, "%s", "fmi2SetString: this FMU has no String variables");
}

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    fmu_instance *m = (fmu_instance *)c;
    if (m == NULL || state == NULL) return fmi2Error;
    if (*state == NULL) {
        *state = m->cb.allocateMemory(1, sizeof(fmu_core));
        if (*state == NULL) return fmu_error(m, "%s", "fmi2GetFMUstate: out of memory");
    }
    memcpy(*state, &m->c, sizeof(fmu_core));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    fmu_instance *m = (fmu_instance *)c;
    if (m == NULL) return fmi2Error;
    if (state == NULL) return fmu_error(m, "%s", "fmi2SetFMUstate: NULL state");
    memcpy(&m->c, state, sizeof(fmu_core));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    fmu_instance *m = (fmu_instance *)c;
    if (m == NULL || state == NULL) return fmi2Error;
    if (*state != NULL) m->cb.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state; (void)size;
    return fmu_error((fmu_instance *)c, "%s", "FMU states cannot be serialized (canSerializeFMUstate = false)");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)state; (void)bytes; (void)size;
    return fmu_error((fmu_instance *)c, "%s", "FMU states cannot be serialized (canSerializeFMUstate = false)");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)bytes; (void)size; (void)state;
    return fmu_error((fmu_instance *)c, "%s", "FMU states cannot be serialized (canSerializeFMUstate = false)");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return fmu_error((fmu_instance *)c, "%s", "directional derivatives are not provided");
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fmu_error((fmu_instance *)c, "%s", "input derivatives are not used (canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fmu_error((fmu_instance *)c, "%s", "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
}

static fmi2Status fmu_steps(fmu_instance *m, long long n) {
    double s_next[FMU_MAX1(FMU_N_STATE)];
    for (long long j = 0; j < n; j++) {
        double t = fmu_time(m);
        char when[64];
        if (fmu_call(1, m->c.s, m->c.v, t, s_next)) {
            m->c.mode = MODE_ERROR;
            return fmu_error(m, "%s", "the internal step failed to evaluate");
        }
        for (int i = 0; i < FMU_N_STATE; i++) {
            if (!isfinite(s_next[i])) {
                m->c.mode = MODE_ERROR;
                snprintf(when, sizeof when, "%.17g", t);
                return fmu_error(m, "the internal state became NaN or inf in the step from t = %s s (inputs or "
                                    "parameters far out of range?)", when);
            }
        }
        memcpy(m->c.s, s_next, sizeof s_next);
        m->c.k++;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    fmu_instance *m = (fmu_instance *)c;
    double now, ratio;
    long long n;
    char text[160];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (fmu_check_state(m, "fmi2DoStep")) return fmi2Error;
    if (m->c.mode != MODE_STEP) return fmu_error(m, "%s", "fmi2DoStep: call fmi2ExitInitializationMode first");
    now = fmu_time(m);
    if (!(fabs(currentCommunicationPoint - now) <= 1e-9 * fmax(1.0, fabs(now)))) {
        snprintf(text, sizeof text, "%.17g s, but the FMU is at %.17g s", currentCommunicationPoint, now);
        return fmu_error(m, "fmi2DoStep: the communication point is %s (restore a state to step from elsewhere)", text);
    }
    ratio = communicationStepSize / m->c.h;
    n = llround(ratio);
    if (!(isfinite(ratio) && n >= 1 && fabs((double)n * m->c.h - communicationStepSize) <= 1e-9 * communicationStepSize)) {
        snprintf(text, sizeof text, "%.17g s is not a whole multiple of the internal step %s = %.17g s",
                 communicationStepSize, FMU_NAME[FMU_STEP_INDEX], m->c.h);
        return fmu_error(m, "fmi2DoStep: the step %s", text);
    }
    if (fmu_refresh(m) != fmi2OK) return fmi2Error;    /* outputs at the communication point, as the master saw them */
    if (fmu_steps(m, n) != fmi2OK) return fmi2Error;
    m->c.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return fmu_error((fmu_instance *)c, "%s", "fmi2CancelStep: steps are never asynchronous");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return fmu_error((fmu_instance *)c, "%s", "fmi2GetStatus: steps are never asynchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    fmu_instance *m = (fmu_instance *)c;
    if (m == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmu_error(m, "%s", "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *value = fmu_time(m);
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return fmu_error((fmu_instance *)c, "%s", "fmi2GetIntegerStatus: no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return fmu_error((fmu_instance *)c, "%s", "fmi2GetBooleanStatus: no boolean status");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return fmu_error((fmu_instance *)c, "%s", "fmi2GetStringStatus: no string status");
}
