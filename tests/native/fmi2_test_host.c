/*
 * A minimal native FMI 2.0 co-simulation host for tests/test_native_loader.py: no Python
 * of its own. It dlopens an FMU binary RTLD_LOCAL (as FMI hosts do) and drives one
 * instance through the whole life cycle, a seat sine on three inputs (z, vz, az):
 *
 *   fmi2_test_host BINARY RESOURCE_URI GUID STEPS H IN_VRS OUT_VRS AMPLITUDE FREQUENCY [NAN_STEP]
 *
 * IN_VRS: three comma-separated value references (displacement, velocity, acceleration);
 * OUT_VRS: comma-separated outputs read after every step. NAN_STEP: at that step the
 * displacement is set to NaN. Prints one line per logger message ("log STATUS CATEGORY
 * MESSAGE", the message formatted printf-style as a C host does), per failing call
 * ("status CALL CODE"), per step ("out T Y1 Y2 ...", %.17g) and, after instantiation,
 * PYTHONHOME and PYTHONPATH as the process then has them ("env ..."). Exit 0 when every call
 * returned fmi2OK, 2 if fmi2Instantiate returned NULL, 3 if a call failed (the host stops
 * there, frees the instance and exits normally).
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...) {
    (void)env;
    (void)name;
    char text[16384];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    for (char *p = text; *p; p++)
        if (*p == '\n') *p = ' ';
    printf("log %d %s %s\n", status, category ? category : "", text);
    fflush(stdout);
}

static int parse_vrs(const char *s, fmi2ValueReference *out, int max) {
    int n = 0;
    while (*s && n < max) {
        char *end;
        out[n++] = (fmi2ValueReference)strtoul(s, &end, 10);
        s = *end == ',' ? end + 1 : end;
        if (end == s && *s) break;
    }
    return n;
}

#define LOAD(name, type)                                                    \
    type name = (type)dlsym(lib, #name);                                    \
    if (!name) {                                                            \
        printf("missing %s\n", #name);                                      \
        return 4;                                                           \
    }

#define CHECK(call, expr)                                                   \
    do {                                                                    \
        fmi2Status s_ = (expr);                                             \
        if (s_ != fmi2OK) {                                                 \
            printf("status %s %d\n", call, s_);                             \
            rc = 3;                                                         \
            goto done;                                                      \
        }                                                                   \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 10) {
        fprintf(stderr, "usage: %s BINARY URI GUID STEPS H IN_VRS OUT_VRS AMPLITUDE FREQUENCY [NAN_STEP]\n", argv[0]);
        return 64;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("dlopen failed: %s\n", dlerror());
        return 5;
    }
    typedef fmi2Component (*inst_t)(const char *, int, const char *, const char *, const fmi2CallbackFunctions *,
                                    int, int);
    typedef fmi2Status (*setup_t)(fmi2Component, int, double, double, int, double);
    typedef fmi2Status (*mode_t_)(fmi2Component);
    typedef fmi2Status (*real_t)(fmi2Component, const fmi2ValueReference *, size_t, double *);
    typedef fmi2Status (*setreal_t)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
    typedef fmi2Status (*step_t)(fmi2Component, double, double, int);
    typedef void (*free_t)(fmi2Component);
    LOAD(fmi2Instantiate, inst_t)
    LOAD(fmi2SetupExperiment, setup_t)
    LOAD(fmi2EnterInitializationMode, mode_t_)
    LOAD(fmi2ExitInitializationMode, mode_t_)
    LOAD(fmi2SetReal, setreal_t)
    LOAD(fmi2GetReal, real_t)
    LOAD(fmi2DoStep, step_t)
    LOAD(fmi2Terminate, mode_t_)
    LOAD(fmi2FreeInstance, free_t)

    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    fmi2ValueReference in_vr[3], out_vr[64];
    if (parse_vrs(argv[6], in_vr, 3) != 3) {
        fprintf(stderr, "IN_VRS needs three value references\n");
        return 64;
    }
    int n_out = parse_vrs(argv[7], out_vr, 64);
    double amp = atof(argv[8]), w = 2 * M_PI * atof(argv[9]);
    int nan_step = argc > 10 ? atoi(argv[10]) : -1;

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", 1 /* fmi2CoSimulation */, argv[3], argv[2], &cb, 0, 1 /* loggingOn */);
    if (!c) {
        printf("instantiate NULL\n");
        return 2;
    }
    /* what the loader left of the environment it set for the interpreter's start */
    printf("env PYTHONHOME=%s PYTHONPATH=%s\n", getenv("PYTHONHOME") ? getenv("PYTHONHOME") : "(unset)",
           getenv("PYTHONPATH") ? getenv("PYTHONPATH") : "(unset)");
    int rc = 0;
    double y[64];
    CHECK("fmi2SetupExperiment", fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK("fmi2EnterInitializationMode", fmi2EnterInitializationMode(c));
    CHECK("fmi2ExitInitializationMode", fmi2ExitInitializationMode(c));
    for (int k = 0; k < steps; k++) {
        double t = k * h;
        double u[3] = {amp * sin(w * t), amp * w * cos(w * t), -amp * w * w * sin(w * t)};
        if (k == nan_step) u[0] = NAN;
        CHECK("fmi2SetReal", fmi2SetReal(c, in_vr, 3, u));
        CHECK("fmi2DoStep", fmi2DoStep(c, t, h, 1));
        CHECK("fmi2GetReal", fmi2GetReal(c, out_vr, (size_t)n_out, y));
        printf("out %.17g", t + h);
        for (int i = 0; i < n_out; i++) printf(" %.17g", y[i]);
        printf("\n");
    }
    CHECK("fmi2Terminate", fmi2Terminate(c));
done:
    fmi2FreeInstance(c);
    printf("done %d\n", rc);
    return rc;
}
