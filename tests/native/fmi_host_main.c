/* fmi_host_main.c -- a small FMI 2.0 co-simulation host in C around the master's native loop
 * (orchestrator/engine/native_loop.c, included below), for tests/test_standalone.py: the same source is
 * compiled for linux64 (cc) and for win64 (MinGW-w64, run under Wine), and runs standalone FMUs
 * from their unpacked folders with the plan the orchestrator's own native loop used.
 *
 *   fmi_host PLAN_FILE
 *
 * The plan (a text file written by the test) names each instance's library, resource location and
 * GUID in stepping order, and carries the native loop's arrays (what each instance reads, where each
 * input comes from, what is recorded). The host does what orchestrator/engine/master.py does around the
 * loop: instantiate, set up, initialise with outputs propagated to inputs in order before and after
 * leaving initialisation, read the first point, then rc_fixed_steps. It writes the recorded columns
 * as CSV (time first, %.17g). Any FMI status worse than fmi2Warning ends it with exit code 1 and the
 * call named on stderr.
 */
#include "native_loop.c"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
static void *open_library(const char *path) { return (void *)LoadLibraryA(path); }
static void *symbol(void *lib, const char *name) { return (void *)GetProcAddress((HMODULE)lib, name); }
#else
#include <dlfcn.h>
static void *open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(void *lib, const char *name) { return dlsym(lib, name); }
#endif

/* the FMI 2.0 types this host needs (fmi2FunctionTypes.h) */
typedef void (*fmi_logger)(void *env, const char *instance, int status, const char *category, const char *message,
                           ...);
typedef struct {
    fmi_logger logger;
    void *(*allocate)(size_t, size_t);
    void (*release)(void *);
    void (*step_finished)(void *, int);
    void *env;
} fmi_callbacks;
typedef void *(*fmi_instantiate)(const char *, int, const char *, const char *, const fmi_callbacks *, int, int);
typedef int (*fmi_setup)(void *, int, double, double, int, double);
typedef int (*fmi_mode)(void *);
typedef void (*fmi_free)(void *);

enum { FMI2_CO_SIMULATION = 1 };

static void logger(void *env, const char *instance, int status, const char *category, const char *message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %d %s: ", instance ? instance : "", status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void die(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fmi_host: ");
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(1);
}

static char line[1 << 16];

static const char *read_line(FILE *f, const char *what) {
    size_t n;
    if (fgets(line, sizeof line, f) == NULL) die("plan: missing %s", what);
    n = strlen(line);
    while (n > 0 && (line[n - 1] == '\n' || line[n - 1] == '\r')) line[--n] = 0;
    return line;
}

static char *copy(const char *s) {
    char *c = malloc(strlen(s) + 1);
    if (c == NULL) die("out of memory");
    strcpy(c, s);
    return c;
}

/* a line "COUNT v1 v2 ...": the values (at least one element allocated), *count set */
static int *read_ints(FILE *f, const char *what, int *count) {
    char *p = (char *)read_line(f, what), *end;
    long n = strtol(p, &end, 10), i;
    int *v;
    if (end == p || n < 0) die("plan: %s: no count", what);
    v = calloc((size_t)(n > 0 ? n : 1), sizeof *v);
    if (v == NULL) die("out of memory");
    for (i = 0; i < n; i++) {
        p = end;
        v[i] = (int)strtol(p, &end, 10);
        if (end == p) die("plan: %s: %ld values expected", what, n);
    }
    *count = (int)n;
    return v;
}

static void check(int status, const char *call, const char *instance, double t) {
    if (status > 1) die("%s of %s at t = %.17g s returned status %d", call, instance, t, status);
}

int main(int argc, char **argv) {
    FILE *f;
    double t0, h, stop;
    long steps, record_every, n_points, k;
    int n, jacobi, i, j, count, n_rec;
    char **names;
    void **comp, **get, **set, **step, **libs;
    int *read_off, *in_off, *in_src, *in_inst, *in_live, *rec_src;
    unsigned int *read_vr, *in_vr;
    double *values, *live, *inputs, *times, *data;
    fmi_callbacks callbacks = {logger, calloc, free, NULL, NULL};
    rc_plan plan;
    rc_outcome out;
    const char *csv;

    if (argc != 2) die("usage: fmi_host PLAN_FILE");
    f = fopen(argv[1], "r");
    if (f == NULL) die("cannot open the plan %s", argv[1]);
    if (strcmp(read_line(f, "header"), "rc-host-plan 1") != 0) die("plan: not an rc-host-plan 1 file");
    if (sscanf(read_line(f, "settings"), "%lf %lf %ld %lf %d %ld", &t0, &h, &steps, &stop, &jacobi, &record_every) !=
        6)
        die("plan: settings: t0 h steps stop jacobi record_every expected");
    if (sscanf(read_line(f, "instances"), "%d", &n) != 1 || n < 1 || n > RC_MAX_INSTANCES)
        die("plan: 1 to %d instances expected", RC_MAX_INSTANCES);
    names = calloc((size_t)n, sizeof *names);
    comp = calloc((size_t)n, sizeof *comp);
    get = calloc((size_t)n, sizeof *get);
    set = calloc((size_t)n, sizeof *set);
    step = calloc((size_t)n, sizeof *step);
    libs = calloc((size_t)n, sizeof *libs);
    if (!names || !comp || !get || !set || !step || !libs) die("out of memory");
    for (i = 0; i < n; i++) {
        char *lib, *uri;
        fmi_instantiate instantiate;
        names[i] = copy(read_line(f, "instance name"));
        lib = copy(read_line(f, "library"));
        uri = copy(read_line(f, "resource location"));
        libs[i] = open_library(lib);
        if (libs[i] == NULL) die("cannot load %s", lib);
        instantiate = (fmi_instantiate)symbol(libs[i], "fmi2Instantiate");
        get[i] = symbol(libs[i], "fmi2GetReal");
        set[i] = symbol(libs[i], "fmi2SetReal");
        step[i] = symbol(libs[i], "fmi2DoStep");
        if (!instantiate || !get[i] || !set[i] || !step[i]) die("%s: an FMI 2.0 function is missing", lib);
        comp[i] = instantiate(names[i], FMI2_CO_SIMULATION, read_line(f, "GUID"), uri, &callbacks, 0, 1);
        if (comp[i] == NULL) die("fmi2Instantiate of %s returned NULL", names[i]);
        free(lib);
        free(uri);
    }
    read_off = read_ints(f, "read_off", &count);
    if (count != n + 1) die("plan: read_off needs %d values", n + 1);
    read_vr = (unsigned int *)read_ints(f, "read_vr", &count);
    in_off = read_ints(f, "in_off", &count);
    if (count != n + 1) die("plan: in_off needs %d values", n + 1);
    in_vr = (unsigned int *)read_ints(f, "in_vr", &count);
    in_src = read_ints(f, "in_src", &count);
    in_inst = read_ints(f, "in_src_inst", &count);
    in_live = read_ints(f, "in_live", &count);
    rec_src = read_ints(f, "rec_src", &n_rec);
    csv = copy(read_line(f, "CSV path"));
    fclose(f);

    values = calloc((size_t)read_off[n] + 1, sizeof *values);
    live = calloc((size_t)read_off[n] + 1, sizeof *live);
    inputs = calloc((size_t)in_off[n] + 1, sizeof *inputs);
    n_points = steps / record_every + 1;
    times = calloc((size_t)n_points, sizeof *times);
    data = calloc((size_t)n_points * (size_t)(n_rec > 0 ? n_rec : 1), sizeof *data);
    if (!values || !live || !inputs || !times || !data) die("out of memory");
    plan.n = n, plan.jacobi = jacobi, plan.comp = comp, plan.get = get, plan.set = set, plan.step = step;
    plan.read_off = read_off, plan.read_vr = read_vr, plan.in_off = in_off, plan.in_vr = in_vr;
    plan.in_src = in_src, plan.in_src_inst = in_inst, plan.in_live = in_live, plan.n_rec = n_rec;
    plan.rec_src = rec_src, plan.values = values, plan.live = live, plan.inputs = inputs;

    /* initialisation as orchestrator/engine/master.py: set up, enter; outputs to inputs in order; exit; again */
    for (i = 0; i < n; i++) {
        check(((fmi_setup)symbol(libs[i], "fmi2SetupExperiment"))(comp[i], 0, 0.0, t0, 1, stop),
              "fmi2SetupExperiment", names[i], t0);
        check(((fmi_mode)symbol(libs[i], "fmi2EnterInitializationMode"))(comp[i]), "fmi2EnterInitializationMode",
              names[i], t0);
    }
    for (k = 0; k < 3; k++) {
        if (k == 1) {
            for (i = 0; i < n; i++)
                check(((fmi_mode)symbol(libs[i], "fmi2ExitInitializationMode"))(comp[i]),
                      "fmi2ExitInitializationMode", names[i], t0);
            continue;
        }
        for (i = 0; i < n; i++) {
            int a = in_off[i], b = in_off[i + 1];
            if (a == b) continue;
            for (j = a; j < b; j++) {
                int s = in_inst[j], m = read_off[s + 1] - read_off[s];
                check(((rc_get_real)get[s])(comp[s], read_vr + read_off[s], (size_t)m, values + read_off[s]),
                      "fmi2GetReal", names[s], t0);
                inputs[j] = values[in_src[j]];
            }
            check(((rc_set_real)set[i])(comp[i], in_vr + a, (size_t)(b - a), inputs + a), "fmi2SetReal", names[i],
                  t0);
        }
    }
    for (i = 0; i < n; i++) { /* the first point */
        int m = read_off[i + 1] - read_off[i];
        if (m) check(read_into(&plan, i, values), "fmi2GetReal", names[i], t0);
    }
    times[0] = t0;
    for (j = 0; j < n_rec; j++) data[j] = values[rec_src[j]];
    out.done = 0, out.k_rec = 1;
    if (rc_fixed_steps(&plan, t0, h, 0, steps, record_every, times, data, &out) != 0)
        die("step %ld: %s of %s returned status %d at t = %.17g s", out.done, out.call == RC_CALL_SET ? "fmi2SetReal"
            : out.call == RC_CALL_STEP ? "fmi2DoStep" : out.call == RC_CALL_GET ? "fmi2GetReal" : "an input",
            out.instance >= 0 ? names[out.instance] : "?", out.status, out.time);

    f = fopen(csv, "w");
    if (f == NULL) die("cannot write %s", csv);
    for (k = 0; k < out.k_rec; k++) {
        fprintf(f, "%.17g", times[k]);
        for (j = 0; j < n_rec; j++) fprintf(f, ",%.17g", data[(size_t)k * (size_t)n_rec + (size_t)j]);
        fputc('\n', f);
    }
    fclose(f);
    for (i = 0; i < n; i++) {
        check(((fmi_mode)symbol(libs[i], "fmi2Terminate"))(comp[i]), "fmi2Terminate", names[i], t0 + steps * h);
        ((fmi_free)symbol(libs[i], "fmi2FreeInstance"))(comp[i]);
    }
    return 0;
}
