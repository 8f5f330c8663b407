/* A small FMI 2.0 co-simulation FMU in C that checks how a master drives it
 * (tests/test_master_generic.py writes its model description and builds it
 * with the system C compiler).
 *
 *   Real    0 time_out      output     the FMU's time [s]
 *   Real    1 gain          parameter  start 1
 *   Real    2 offset        parameter  start 0
 *   Real    3 u             input      start 0
 *   Real    4 y             output     gain * u + offset, always from the input set last (direct feedthrough)
 *   Real    5 wave          output     amplitude * sin(2 pi frequency time)
 *   Real    6 frequency     parameter  start 1 [Hz]
 *   Real    7 amplitude     parameter  start 1
 *   Real    8 stair_period  parameter  start 0.01 [s]
 *   Real    9 discard_at    parameter  start 1e300 [s]: a step past it returns fmi2Discard
 *   Integer 0 stair         output     floor(time / stair_period)
 *   Integer 1 restores      output     fmi2SetFMUstate calls so far
 *   Boolean 0 odd           output     stair is odd
 *   Boolean 1 discard_terminates  parameter  start false: the discard ends the run (the FMU stays at
 *                                      discard_at, its last successful time)
 *   String  0 label         output     "even" or "odd"
 *
 * Like 20-sim's FMUs, fmi2SetupExperiment sets every parameter back to its
 * start value: a value set before it is lost. A step from another time than
 * the FMU's is refused (fmi2Error), and so is an fmi2SetFMUstate to a state
 * older than a communication point announced with
 * noSetFMUStatePriorToCurrentPoint = fmi2True (an FMU may drop its history
 * then).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    double r[10];
    int restores;
    int discard_terminates;
    int terminated;
    double last_ok;
} State;

typedef struct {
    const fmi2CallbackFunctions *cb;
    char name[128];
    State s;
    double committed; /* the latest point announced with noSetFMUStatePriorToCurrentPoint = fmi2True */
} Model;

static const double DEFAULTS[10] = {0, 1, 0, 0, 0, 0, 1, 1, 0.01, 1e300};

static void logmsg(Model *m, fmi2Status s, const char *msg) {
    if (m->cb && m->cb->logger) m->cb->logger(m->cb->componentEnvironment, m->name, s, "log", "%s", msg);
}

static fmi2Status fail(Model *m, const char *msg) {
    logmsg(m, fmi2Error, msg);
    return fmi2Error;
}

static int stair(const State *s) { return (int)floor(s->r[0] / s->r[8] + 1e-9); }

static void outputs(State *s) {
    s->r[4] = s->r[1] * s->r[3] + s->r[2];
    s->r[5] = s->r[7] * sin(2 * M_PI * s->r[6] * s->r[0]);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type t, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    Model *m = calloc(1, sizeof(Model));
    m->cb = cb;
    strncpy(m->name, name ? name : "probe", sizeof m->name - 1);
    memcpy(m->s.r, DEFAULTS, sizeof DEFAULTS);
    m->committed = -1e300;
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    Model *m = c;
    memcpy(m->s.r, DEFAULTS, sizeof DEFAULTS); /* every parameter back to its start value */
    m->s.discard_terminates = 0;
    m->s.r[0] = start;
    m->s.last_ok = start;
    outputs(&m->s);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model *m = c;
    outputs(&m->s);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 9) return fail(m, "fmi2GetReal: no such value reference");
        v[i] = m->s.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0 || vr[i] == 4 || vr[i] == 5 || vr[i] > 9) return fail(m, "fmi2SetReal: not settable");
        m->s.r[vr[i]] = v[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = stair(&m->s);
        else if (vr[i] == 1) v[i] = m->s.restores;
        else return fail(m, "fmi2GetInteger: no such value reference");
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    return fail(c, "fmi2SetInteger: not settable");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = stair(&m->s) % 2;
        else if (vr[i] == 1) v[i] = m->s.discard_terminates;
        else return fail(m, "fmi2GetBoolean: no such value reference");
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 1) m->s.discard_terminates = v[i] != 0;
        else return fail(m, "fmi2SetBoolean: not settable");
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = stair(&m->s) % 2 ? "odd" : "even";
        else return fail(m, "fmi2GetString: no such value reference");
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    return fail(c, "fmi2SetString: not settable");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Model *m = c;
    State *copy = *s ? (State *)*s : malloc(sizeof(State));
    *copy = m->s;
    *s = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    Model *m = c;
    const State *st = s;
    char buf[256];
    if (st->r[0] < m->committed - 1e-12 * (1 + fabs(m->committed))) {
        snprintf(buf, sizeof buf,
                 "fmi2SetFMUstate to t = %.17g, before t = %.17g announced with noSetFMUStatePriorToCurrentPoint = "
                 "fmi2True",
                 st->r[0], m->committed);
        return fail(m, buf);
    }
    int restores = m->s.restores + 1;
    m->s = *st;
    m->s.restores = restores;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    free(*s);
    *s = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    Model *m = c;
    char buf[256];
    if (fabs(t - m->s.r[0]) > 1e-9 * (1 + fabs(t))) {
        snprintf(buf, sizeof buf, "fmi2DoStep from t = %.17g, but the FMU is at t = %.17g", t, m->s.r[0]);
        return fail(m, buf);
    }
    if (noPrior && t > m->committed) m->committed = t;
    if (t + h > m->s.r[9] * (1 + 1e-12)) {
        logmsg(m, fmi2Discard, "discard_at reached");
        if (m->s.discard_terminates && m->s.r[9] > t) { /* it got as far as discard_at */
            m->s.r[0] = m->s.r[9];
            m->s.last_ok = m->s.r[9];
        }
        m->s.terminated = m->s.discard_terminates;
        return fmi2Discard;
    }
    m->s.r[0] = t + h;
    m->s.last_ok = t + h;
    outputs(&m->s);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    Model *m = c;
    if (k != fmi2LastSuccessfulTime) return fmi2Error;
    *v = m->s.last_ok;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    Model *m = c;
    if (k != fmi2Terminated) return fmi2Error;
    *v = m->s.terminated;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return fmi2Error; }
