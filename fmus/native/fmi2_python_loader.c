/*
 * fmi2_python_loader.c -- native loader in front of a pythonfmu 0.7 FMU binary.
 *
 * Installed by orchestrator/fmubuild/native_loader.py as binaries/linux64/<modelIdentifier>.so;
 * pythonfmu's own binary sits beside it as <modelIdentifier>_pythonfmu.so. Every FMI 2.0
 * function that pythonfmu exports is exported here and forwarded to it. On top of that:
 *
 * 1. Python for native hosts. pythonfmu's binary needs the Python C API from the host
 *    process but does not link libpython. On the first fmi2Instantiate of a process that
 *    has no Python (Py_IsInitialized is not visible), the loader dlopens a shared libpython
 *    with RTLD_GLOBAL: $RIDECOMFORT_LIBPYTHON if set (then only that one), else the one
 *    recorded at build time in resources/python_hint.txt, else the well-known sonames.
 *    For that first instantiation it also sets PYTHONHOME (unless set) to the build's home
 *    or the one found above the libpython, never the one the interpreter would derive from
 *    the python3 on PATH, and PYTHONPATH (unless PYTHONPATH or PYTHONHOME is set) to
 *    $RIDECOMFORT_PYTHONPATH or to the hint's site-packages, so that numpy is found, and
 *    restores the environment afterwards. A process that already has Python (FMPy,
 *    libcosimpy) gets nothing extra; one whose Python is older than 3.11 is told so.
 * 2. The resource location is decoded in full (file:///, file:/, file://localhost/,
 *    percent-encoding of any byte) and handed to pythonfmu as a plain path, the one form
 *    it reads correctly (it decodes only %20). A path it would still misread (a literal
 *    "%20", bytes that are not UTF-8) is handed over as a symbolic link in a private
 *    temporary folder, removed by fmi2FreeInstance.
 * 3. Status that tells the truth. pythonfmu cannot return fmi2Error from Python. Each
 *    instance of the loader owns an int "status cell" whose address it gives the FMU's
 *    Python glue once per instance (fmi2SetString on the reserved value reference
 *    RC_STATUS_VR, see fmus/ridecomfort_fmi.py); the glue writes 1 into it when it refuses
 *    a call and the instance is in its error state (whose Real outputs read NaN). The
 *    loader clears the cell before and reads it after every forwarded call and returns
 *    fmi2Error then, from the first fmi2DoStep on (see truth: OSP libcosim aborts on an
 *    fmi2Error before it): a store and a load per call, no extra call into Python.
 *
 * Failures never crash the host: a missing libpython, binary or numpy is reported through
 * the host's logger (category logStatusError, status fmi2Error) and on stderr, with what
 * was tried and how to fix it, and fmi2Instantiate returns NULL; other calls on an
 * invalid instance return fmi2Error with NaN for every Real and "" for every String they
 * hand back (Ecos calls on the NULL it wraps, and reads the strings), as does any failed
 * fmi2GetReal.
 *
 * Needs only libc and libdl. Build: cc -shared -fPIC -O2 -fvisibility=hidden
 *   -Wl,-Bsymbolic -o <id>.so fmi2_python_loader.c -ldl
 */

#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define EXPORT __attribute__((visibility("default")))

/* --- FMI 2.0 types (the standard's ABI; no header needed) ------------------------------ */

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* --- the loader's contract with the Python glue (fmus/ridecomfort_fmi.py) ---------------- */

#define RC_STATUS_VR 0x7FFFFF00u                     /* outside every FMU's value references */
#define RC_STATUS_PREFIX "ridecomfort-status-cell:"  /* + decimal address of the instance's int */
#define RC_HINT_FILE "python_hint.txt"               /* in resources/, written at build time */
#define RC_REAL_SUFFIX "_pythonfmu.so"               /* pythonfmu's binary beside this one */
#define RC_MAGIC 0x52434c44u                         /* "RCLD" */

/* --- pythonfmu's binary --------------------------------------------------------------------- */

#define RC_FUNCTIONS(X)                  \
    X(fmi2GetTypesPlatform)              \
    X(fmi2GetVersion)                    \
    X(fmi2SetDebugLogging)               \
    X(fmi2Instantiate)                   \
    X(fmi2FreeInstance)                  \
    X(fmi2SetupExperiment)               \
    X(fmi2EnterInitializationMode)       \
    X(fmi2ExitInitializationMode)        \
    X(fmi2Terminate)                     \
    X(fmi2Reset)                         \
    X(fmi2GetReal)                       \
    X(fmi2GetInteger)                    \
    X(fmi2GetBoolean)                    \
    X(fmi2GetString)                     \
    X(fmi2SetReal)                       \
    X(fmi2SetInteger)                    \
    X(fmi2SetBoolean)                    \
    X(fmi2SetString)                     \
    X(fmi2GetFMUstate)                   \
    X(fmi2SetFMUstate)                   \
    X(fmi2FreeFMUstate)                  \
    X(fmi2SerializedFMUstateSize)        \
    X(fmi2SerializeFMUstate)             \
    X(fmi2DeSerializeFMUstate)           \
    X(fmi2GetDirectionalDerivative)      \
    X(fmi2SetRealInputDerivatives)       \
    X(fmi2GetRealOutputDerivatives)      \
    X(fmi2DoStep)                        \
    X(fmi2CancelStep)                    \
    X(fmi2GetStatus)                     \
    X(fmi2GetRealStatus)                 \
    X(fmi2GetIntegerStatus)              \
    X(fmi2GetBooleanStatus)              \
    X(fmi2GetStringStatus)

typedef const char *(*fn_fmi2GetTypesPlatform)(void);
typedef const char *(*fn_fmi2GetVersion)(void);
typedef fmi2Status (*fn_fmi2SetDebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
typedef fmi2Component (*fn_fmi2Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                             const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef void (*fn_fmi2FreeInstance)(fmi2Component);
typedef fmi2Status (*fn_fmi2SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*fn_fmi2EnterInitializationMode)(fmi2Component);
typedef fmi2Status (*fn_fmi2ExitInitializationMode)(fmi2Component);
typedef fmi2Status (*fn_fmi2Terminate)(fmi2Component);
typedef fmi2Status (*fn_fmi2Reset)(fmi2Component);
typedef fmi2Status (*fn_fmi2GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*fn_fmi2GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
typedef fmi2Status (*fn_fmi2GetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
typedef fmi2Status (*fn_fmi2GetString)(fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]);
typedef fmi2Status (*fn_fmi2SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
typedef fmi2Status (*fn_fmi2SetInteger)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]);
typedef fmi2Status (*fn_fmi2SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[]);
typedef fmi2Status (*fn_fmi2SetString)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]);
typedef fmi2Status (*fn_fmi2GetFMUstate)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*fn_fmi2SetFMUstate)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*fn_fmi2FreeFMUstate)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*fn_fmi2SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*fn_fmi2SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
typedef fmi2Status (*fn_fmi2DeSerializeFMUstate)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
typedef fmi2Status (*fn_fmi2GetDirectionalDerivative)(fmi2Component, const fmi2ValueReference[], size_t,
                                                      const fmi2ValueReference[], size_t, const fmi2Real[],
                                                      fmi2Real[]);
typedef fmi2Status (*fn_fmi2SetRealInputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                                     const fmi2Integer[], const fmi2Real[]);
typedef fmi2Status (*fn_fmi2GetRealOutputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                                      const fmi2Integer[], fmi2Real[]);
typedef fmi2Status (*fn_fmi2DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*fn_fmi2CancelStep)(fmi2Component);
typedef fmi2Status (*fn_fmi2GetStatus)(fmi2Component, const fmi2StatusKind, fmi2Status *);
typedef fmi2Status (*fn_fmi2GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real *);
typedef fmi2Status (*fn_fmi2GetIntegerStatus)(fmi2Component, const fmi2StatusKind, fmi2Integer *);
typedef fmi2Status (*fn_fmi2GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean *);
typedef fmi2Status (*fn_fmi2GetStringStatus)(fmi2Component, const fmi2StatusKind, fmi2String *);

static struct {
#define RC_FIELD(name) fn_##name name;
    RC_FUNCTIONS(RC_FIELD)
#undef RC_FIELD
} R;

static pthread_mutex_t g_lock = PTHREAD_MUTEX_INITIALIZER;
static void *g_real = NULL;       /* handle of pythonfmu's binary, loaded once */
static char g_real_path[8400];    /* ... from here */
static void *g_libpython = NULL;  /* a libpython this loader loaded (never unloaded) */
static char g_libpython_path[4096];

/* --- one instance ------------------------------------------------------------------------ */

typedef struct {
    unsigned int magic;
    volatile int status; /* the status cell: 1 = the glue refused the current call */
    int stepped;         /* fmi2DoStep called since fmi2Instantiate or fmi2Reset (see truth) */
    fmi2Component real;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char *name;
    char *link_dir; /* private folder holding the "resources" link, or NULL */
    fmi2CallbackFunctions quiet; /* handed to pythonfmu when the host turned logging off (quiet_logger) */
} Instance;

/* --- small helpers ------------------------------------------------------------------------- */

typedef struct {
    char text[8192];
    size_t len;
} Buf;

static void buf_add(Buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void buf_add(Buf *b, const char *fmt, ...) {
    if (b->len >= sizeof b->text - 1) return;
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(b->text + b->len, sizeof b->text - b->len, fmt, ap);
    va_end(ap);
    if (n > 0) b->len += (size_t)n < sizeof b->text - b->len ? (size_t)n : sizeof b->text - 1 - b->len;
}

/* Log through the host's logger; the message is its format string (as cppfmu does), so
 * every '%' is doubled. Without a logger: stderr. */
static void say(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                const char *fmt, ...) __attribute__((format(printf, 5, 6)));
static void say(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                const char *fmt, ...) {
    char msg[8192], esc[16384];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    size_t j = 0;
    for (size_t i = 0; msg[i] && j < sizeof esc - 3; i++) {
        if (msg[i] == '%') esc[j++] = '%';
        esc[j++] = msg[i];
    }
    esc[j] = '\0';
    const char *category = status >= fmi2Error ? "logStatusError" : "logStatusWarning";
    if (logger)
        logger(env, name ? name : "", status, category, esc);
    else
        fprintf(stderr, "[%s] %s: %s\n", name ? name : "", category, msg);
}

/* The logger pythonfmu gets when the host instantiated with loggingOn = fmi2False. pythonfmu 0.7
 * then reports nothing at all, not even why it refuses a call, and a host may ignore every status
 * (the Ecos CLI discards them): the refusal would be silent. So the real FMU always logs, here;
 * errors (and worse) go to the host's logger and to stderr, anything milder is dropped as the host
 * asked. The message is pythonfmu's text (a '%%' in it stands for '%'). */
static void quiet_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                         fmi2String message, ...) {
    Instance *in = (Instance *)env;
    if (status < fmi2Error || !in || in->magic != RC_MAGIC) return;
    char text[8192];
    size_t j = 0;
    for (size_t i = 0; message && message[i] && j < sizeof text - 1; i++) {
        if (message[i] == '%' && message[i + 1] == '%') i++;
        text[j++] = message[i];
    }
    text[j] = '\0';
    fprintf(stderr, "[%s] %s: %s\n", name ? name : "", category ? category : "logStatusError", text);
    fflush(stderr);
    say(in->logger, in->env, name, status, "%s", text);
}

static int is_file(const char *path) {
    struct stat st;
    return path && *path && stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* An unpacked pythonfmu resources folder: pythonfmu 0.7 crashes the host on any other. */
static int is_resources(const char *path) {
    char file[4200];
    snprintf(file, sizeof file, "%s/slavemodule.txt", path);
    return is_file(file);
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The local path of an FMU resource location, malloc'ed; NULL (with *why set) if it is not
 * one. "file:" URIs (file:///p, file:/p, file://localhost/p) are percent-decoded byte by
 * byte; a '%' not followed by two hex digits, and '#' and '?', are kept as they are (hosts
 * that paste a path after "file://" without encoding it still work). Anything else is
 * taken as a plain path. Repeated slashes are collapsed and a trailing one removed. */
static char *resource_path(const char *uri, const char **why) {
    if (!uri || !*uri) {
        *why = "the host passed no fmuResourceLocation";
        return NULL;
    }
    const char *p = uri;
    int is_uri = strncmp(p, "file:", 5) == 0;
    if (is_uri) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (strncmp(p, "localhost/", 10) == 0)
                p += 9;
            else if (*p != '/') {
                *why = "the fmuResourceLocation names a remote host (file://HOST/...), not a local folder";
                return NULL;
            }
        }
        if (*p != '/') {
            *why = "the fmuResourceLocation is not an absolute file URI";
            return NULL;
        }
    }
    size_t n = strlen(p);
    char *out = malloc(n + 1);
    if (!out) {
        *why = "out of memory";
        return NULL;
    }
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        char c = p[i];
        if (is_uri && c == '%' && i + 2 < n + 1 && hexval(p[i + 1]) >= 0 && hexval(p[i + 2]) >= 0) {
            c = (char)(hexval(p[i + 1]) * 16 + hexval(p[i + 2]));
            i += 2;
            if (c == '\0') {
                free(out);
                *why = "the fmuResourceLocation contains %00";
                return NULL;
            }
        }
        if (c == '/' && j > 0 && out[j - 1] == '/') continue;
        out[j++] = c;
    }
    while (j > 1 && out[j - 1] == '/') j--;
    out[j] = '\0';
    return out;
}

static int valid_utf8(const unsigned char *s) {
    while (*s) {
        int extra = *s < 0x80 ? 0 : (*s >> 5) == 6 ? 1 : (*s >> 4) == 14 ? 2 : (*s >> 3) == 30 ? 3 : -1;
        if (extra < 0) return 0;
        s++;
        for (int k = 0; k < extra; k++, s++)
            if ((*s & 0xC0) != 0x80) return 0;
    }
    return 1;
}

/* pythonfmu 0.7 replaces every "%20" by a space and strips a "file://" anywhere in what it
 * is given; it hands the result to Python as UTF-8. A path that survives that is passed as
 * it is; any other goes through a symbolic link (returned malloc'ed, its folder in *dir). */
static char *path_for_pythonfmu(const char *path, int ascii_only, char **dir, const char **why) {
    *dir = NULL;
    int ascii = 1;
    for (const unsigned char *q = (const unsigned char *)path; *q; q++) ascii &= *q < 0x80;
    if (!strstr(path, "%20") && !strstr(path, "file://") && valid_utf8((const unsigned char *)path) &&
        (ascii || !ascii_only))
        return strdup(path);
    const char *tmp = getenv("TMPDIR");
    char templ[4096];
    snprintf(templ, sizeof templ, "%s/rc_fmu_XXXXXX", tmp && *tmp && !strstr(tmp, "%20") ? tmp : "/tmp");
    if (!mkdtemp(templ)) {
        *why = "no private temporary folder for a link to the resources (mkdtemp failed)";
        return NULL;
    }
    char link[4200];
    snprintf(link, sizeof link, "%s/resources", templ);
    if (symlink(path, link) != 0) {
        rmdir(templ);
        *why = "no link to the resources could be made in the temporary folder";
        return NULL;
    }
    *dir = strdup(templ);
    return strdup(link);
}

static void remove_link_dir(char *dir) {
    if (!dir) return;
    char link[4200];
    snprintf(link, sizeof link, "%s/resources", dir);
    unlink(link);
    rmdir(dir);
    free(dir);
}

/* One "key=value" line of resources/python_hint.txt into out (empty if absent). */
static void read_hint(const char *resources, const char *key, char *out, size_t size) {
    out[0] = '\0';
    char file[4200];
    snprintf(file, sizeof file, "%s/" RC_HINT_FILE, resources);
    FILE *f = fopen(file, "r");
    if (!f) return;
    char line[8192];
    size_t klen = strlen(key);
    while (fgets(line, sizeof line, f)) {
        if (strncmp(line, key, klen) == 0 && line[klen] == '=') {
            char *v = line + klen + 1;
            v[strcspn(v, "\r\n")] = '\0';
            snprintf(out, size, "%s", v);
            break;
        }
    }
    fclose(f);
}

/* "3.11" of a "3.11.7 (main, ...)" version string (Py_GetVersion needs no interpreter). */
static void python_version(void *handle, char *out, size_t size) {
    out[0] = '\0';
    const char *(*get)(void) = (const char *(*)(void))dlsym(handle ? handle : RTLD_DEFAULT, "Py_GetVersion");
    if (!get) return;
    const char *v = get();
    int major = 0, minor = 0;
    if (v && sscanf(v, "%d.%d", &major, &minor) == 2) snprintf(out, size, "%d.%d", major, minor);
}

static int version_ok(const char *v) {
    int major = 0, minor = 0;
    return sscanf(v, "%d.%d", &major, &minor) == 2 && (major > 3 || (major == 3 && minor >= 11));
}

/* The file that holds the Python already in this process (a libpython, or a statically linked
 * executable), for messages. */
static void python_in_process(char *out, size_t size) {
    Dl_info info;
    void *sym = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    snprintf(out, size, "%s", sym && dladdr(sym, &info) && info.dli_fname ? info.dli_fname : "linked into the host");
}

static int is_dir(const char *path) {
    struct stat st;
    return path && *path && stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* A Python installation's home (sys.base_prefix) holds lib/pythonX.Y/os.py. */
static int python_home_ok(const char *home, const char *version) {
    char file[4300];
    snprintf(file, sizeof file, "%s/lib/python%s/os.py", home, version);
    return is_file(file);
}

/* The home of the Python whose libpython is `handle`: the nearest folder above the library's own
 * that is a Python home of that version (pyenv's <prefix>/lib/libpython3.11.so.1.0: <prefix>;
 * Debian's /usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0: /usr). Empty if none is found. */
static void home_of_library(void *handle, const char *version, char *out, size_t size) {
    out[0] = '\0';
    Dl_info info;
    void *sym = dlsym(handle, "Py_GetVersion");
    char dir[4096];
    if (!sym || !dladdr(sym, &info) || !info.dli_fname || !realpath(info.dli_fname, dir)) return;
    for (char *slash = strrchr(dir, '/'); slash; slash = strrchr(dir, '/')) {
        *slash = '\0';
        const char *d = *dir ? dir : "/";
        if (python_home_ok(d, version)) {
            snprintf(out, size, "%s", d);
            return;
        }
        if (!*dir) return;
    }
}

static int same_file(const char *a, const char *b) {
    struct stat sa, sb;
    return a && b && *a && *b && stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev &&
           sa.st_ino == sb.st_ino;
}

/* --- loading (under g_lock) ------------------------------------------------------------------- */

/* Python for a process that has none: 0 on success, else a message in *msg. */
static int ensure_python(const char *resources, const char *ident, Buf *msg) {
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) { /* the host's own, or loaded before */
        char v[32], where[4096];
        python_version(NULL, v, sizeof v);
        if (!*v || version_ok(v)) return 0;
        python_in_process(where, sizeof where);
        /* a loader never loads one this old: the host brought it (a Python host, or LD_PRELOAD) */
        buf_add(msg,
                "%s: this FMU runs Python code in the host process's Python, which is Python %s (%s); the FMU "
                "needs Python >= 3.11 with numpy.\n"
                "Fix: run the host with Python 3.11 or newer (e.g. FMPy installed for that Python), or, for a "
                "native host, do not preload this libpython (the FMU then loads the Python it was built with; "
                "RIDECOMFORT_LIBPYTHON names another).",
                ident, v, where);
        return -1;
    }
    char hint[4096];
    read_hint(resources, "libpython", hint, sizeof hint);
    const char *env = getenv("RIDECOMFORT_LIBPYTHON");
    const char *sonames[] = {"libpython3.14.so.1.0", "libpython3.13.so.1.0", "libpython3.12.so.1.0",
                             "libpython3.11.so.1.0", "libpython3.so"};
    const char *candidates[8];
    int n = 0;
    if (env && *env)
        candidates[n++] = env; /* an explicit choice: no silent fallback to another Python */
    else {
        if (*hint) candidates[n++] = hint;
        for (size_t k = 0; k < sizeof sonames / sizeof *sonames; k++) candidates[n++] = sonames[k];
    }
    Buf tried = {{0}, 0};
    for (int k = 0; k < n; k++) {
        void *h = dlopen(candidates[k], RTLD_NOW | RTLD_GLOBAL);
        if (!h) {
            const char *e = dlerror();
            buf_add(&tried, "\n  %s%s: %s", candidates[k],
                    env && *env ? " (RIDECOMFORT_LIBPYTHON)" : (k == 0 && *hint ? " (recorded at build time)" : ""),
                    e ? e : "cannot be loaded");
            continue;
        }
        char v[32];
        python_version(h, v, sizeof v);
        if (!version_ok(v)) {
            buf_add(&tried, "\n  %s: Python %s, but the FMU needs Python >= 3.11", candidates[k], *v ? v : "?");
            dlclose(h);
            continue;
        }
        g_libpython = h;
        snprintf(g_libpython_path, sizeof g_libpython_path, "%s", candidates[k]);
        return 0;
    }
    buf_add(msg,
            "%s: this FMU runs Python code (pythonfmu) and the host process has no Python. It needs a shared "
            "libpython of Python >= 3.11 with numpy; none could be loaded. Tried:%s\n"
            "Fix: set RIDECOMFORT_LIBPYTHON to the path of such a libpython, e.g. the output of\n"
            "  python3 -c \"import sysconfig as s; print(s.get_config_var('LIBDIR') + '/' + "
            "s.get_config_var('INSTSONAME'))\"\n"
            "and, if numpy is not in that Python's own site-packages, RIDECOMFORT_PYTHONPATH to the folder "
            "holding numpy (or preload it yourself: LD_PRELOAD=<libpython> with PYTHONPATH=<site-packages>).",
            ident, tried.text);
    return -1;
}

static void own_binary(char *out, size_t size) {
    Dl_info info;
    out[0] = '\0';
    if (dladdr((void *)&own_binary, &info) && info.dli_fname) snprintf(out, size, "%s", info.dli_fname);
}

/* pythonfmu 0.7 keeps its interpreter state in a static std::shared_ptr and also resets that
 * pointer from an ELF destructor (finalizePythonInterpreter). On dlclose the destructor runs
 * first and all is well; but when the process exits with the library still loaded, the C++
 * static destructor runs first (an exit handler) and the ELF destructor then releases the
 * control block a second time, a use-after-free that now and then corrupts the heap
 * ("corrupted double-linked list", SIGABRT at the host's exit). Exit handlers run in reverse
 * order of registration, so a handler registered after pythonfmu's binary is loaded runs
 * before its static destructor: it resets the pointer while it is alive, and both of
 * pythonfmu's own clean-ups then find it empty.
 *
 * pythonfmu's binary can stay loaded to the end even when the host unloads the FMU (and this
 * loader, and that handler with it): glibc never unloads the library that gave the process
 * its first definition of a C++ "unique" symbol (STB_GNU_UNIQUE: the inline statics of
 * libstdc++'s templates, which pythonfmu's binary defines; LD_DEBUG=files shows "activating
 * NODELETE" for it), so the first pythonfmu FMU loaded in a process keeps its binary whatever
 * the host does. FMPy unloads each FMU in fmi2FreeInstance: with four pythonfmu FMUs, one run
 * in 53 ended in "corrupted double-linked list" (valgrind: the first FMU's binary, at exit). So:
 * - in a Python host (the interpreter was running before pythonfmu's first instance here),
 *   pythonfmu's state holds nothing but that pointer: rc_unload resets it when the host
 *   unloads the FMU, while the binary is still loaded, and nothing is left to release twice;
 * - where pythonfmu started the interpreter, this loader stays loaded (keep_loaded), as the
 *   interpreter does, and the exit handler with it.
 * A host that keeps the FMU loaded to the end (Ecos) gets the exit handler in either case. */
static void (*g_real_finalize)(void) = NULL;
static int g_host_python = -1; /* 1: the interpreter was the host's when pythonfmu first ran here, 0: not; -1 not yet */

static void rc_exit(void) {
    if (g_real && g_real_finalize) g_real_finalize();
    g_real_finalize = NULL; /* done: rc_unload, which runs later at exit, has nothing to reset */
}

static int python_running(void) {
    int (*initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    return initialized && initialized();
}

/* Keep this loader (and so pythonfmu's binary, and the exit handler) until the process ends. */
static void keep_loaded(void) {
    static int kept = 0;
    char self[4096];
    if (kept) return;
    own_binary(self, sizeof self);
    void *h = *self ? dlopen(self, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE) : NULL;
    if (h) {
        dlclose(h); /* the reference RTLD_NOLOAD took; RTLD_NODELETE keeps the library */
        kept = 1;
    } else {
        dlerror(); /* no error left behind for the host to find */
    }
}

/* pythonfmu's binary beside this one (or under the resources' ../binaries/linux64): 0 on
 * success, else a message in *msg. */
static int ensure_real(const char *resources, const char *ident, Buf *msg) {
    if (g_real) return 0;
    char self[4096], cand[2][4200];
    own_binary(self, sizeof self);
    const char *base = strrchr(self, '/');
    base = base ? base + 1 : self;
    char stem[1024];
    snprintf(stem, sizeof stem, "%s", base);
    char *dot = strstr(stem, ".so");
    if (dot) *dot = '\0';
    snprintf(cand[0], sizeof cand[0], "%.*s%s%s", (int)(base - self), self, stem, RC_REAL_SUFFIX);
    snprintf(cand[1], sizeof cand[1], "%s/../binaries/linux64/%s%s", resources, stem, RC_REAL_SUFFIX);
    Buf tried = {{0}, 0};
    for (int k = 0; k < 2; k++) {
        if (!is_file(cand[k])) {
            buf_add(&tried, "\n  %s: no such file", cand[k]);
            continue;
        }
        void *h = dlopen(cand[k], RTLD_NOW | RTLD_LOCAL);
        if (!h) {
            const char *e = dlerror();
            buf_add(&tried, "\n  %s: %s", cand[k], e ? e : "cannot be loaded");
            continue;
        }
        Buf missing = {{0}, 0};
#define RC_LOAD(name)                                   \
    R.name = (fn_##name)dlsym(h, #name);                \
    if (!R.name) buf_add(&missing, " %s", #name);
        RC_FUNCTIONS(RC_LOAD)
#undef RC_LOAD
        if (missing.len) {
            buf_add(&tried, "\n  %s: lacks%s", cand[k], missing.text);
            dlclose(h);
            continue;
        }
        g_real = h;
        snprintf(g_real_path, sizeof g_real_path, "%s", cand[k]);
        g_real_finalize = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
        if (g_real_finalize) atexit(rc_exit);
        return 0;
    }
    buf_add(msg,
            "%s: pythonfmu's binary could not be loaded; tried:%s\n"
            "The FMU is incomplete or was unpacked without its binaries (rebuild it with build_fmus.py).",
            ident, tried.text);
    return -1;
}

/* 1 while the interpreter this loader loaded has not been started yet. */
static int starting_interpreter(void) {
    if (!g_libpython) return 0;
    int (*initialized)(void) = (int (*)(void))dlsym(g_libpython, "Py_IsInitialized");
    return initialized && !initialized();
}

/* UTF-8 mode for the interpreter pythonfmu is about to start (Py_Initialize's compatible
 * configuration ignores PYTHONUTF8; the Py_UTF8Mode flag, read by Py_Initialize, is not):
 * 1 if set, 0 if not (no such flag, or PYTHONUTF8=0 asks for the locale's encoding). */
static int utf8_mode_for_start(void) {
    const char *env = getenv("PYTHONUTF8");
    if (env && strcmp(env, "0") == 0) return 0;
    int *flag = (int *)dlsym(g_libpython, "Py_UTF8Mode");
    if (!flag) return 0;
    *flag = 1;
    return 1;
}

/* PYTHONPATH for the first start of an interpreter this loader loaded; returns the value set
 * (in `used`) or NULL if it left the environment alone. */
static const char *python_path_for_start(const char *resources, char *used, size_t size) {
    used[0] = '\0';
    if (!starting_interpreter() || getenv("PYTHONPATH")) return NULL;
    const char *env = getenv("RIDECOMFORT_PYTHONPATH");
    if (env && *env) {
        snprintf(used, size, "%s", env);
    } else {
        if (getenv("PYTHONHOME")) return NULL;
        char v_hint[64], v_lib[32];
        read_hint(resources, "version", v_hint, sizeof v_hint);
        python_version(g_libpython, v_lib, sizeof v_lib);
        if (!*v_hint || strcmp(v_hint, v_lib) != 0) return NULL; /* another Python: its own path */
        read_hint(resources, "pythonpath", used, size);
        if (!*used) return NULL;
    }
    setenv("PYTHONPATH", used, 1);
    return used;
}

/* PYTHONHOME for the first start of an interpreter this loader loaded, unless the environment has
 * one: an embedded interpreter otherwise takes its home from the first `python3` on PATH, which
 * may be another installation of the same version (Debian's /usr/bin/python3 in front of a pyenv
 * build: the standard library of one, the extension modules of neither, "No module named
 * 'math'"). The home is the build's (the hint's `home` and `exec_home`, sys.base_prefix and
 * sys.base_exec_prefix) when the libpython is the hint's, else the one found above the libpython
 * (home_of_library). Returns the value set (in `used`) or NULL. */
static const char *python_home_for_start(const char *resources, char *used, size_t size) {
    used[0] = '\0';
    if (!starting_interpreter() || getenv("PYTHONHOME")) return NULL;
    char v[32], lib[4096], home[4096], exec_home[4096];
    python_version(g_libpython, v, sizeof v);
    read_hint(resources, "libpython", lib, sizeof lib);
    read_hint(resources, "home", home, sizeof home);
    read_hint(resources, "exec_home", exec_home, sizeof exec_home);
    Dl_info info;
    void *sym = dlsym(g_libpython, "Py_GetVersion");
    const char *loaded = sym && dladdr(sym, &info) ? info.dli_fname : NULL;
    if (same_file(loaded, lib) && python_home_ok(home, v)) {
        if (*exec_home && strcmp(exec_home, home) != 0 && is_dir(exec_home))
            snprintf(used, size, "%s:%s", home, exec_home);
        else
            snprintf(used, size, "%s", home);
    } else {
        home_of_library(g_libpython, v, used, size);
        if (!*used) return NULL; /* nothing better known than the interpreter's own search */
    }
    setenv("PYTHONHOME", used, 1);
    return used;
}

/* The few Python C API calls the loader makes itself (stable ABI, looked up at run time in the
 * process's interpreter); NULL when there is no running interpreter or a call is missing. */
typedef void *PyObj;
typedef struct {
    int (*gil_ensure)(void);
    void (*gil_release)(int);
    PyObj (*import)(const char *);
    PyObj (*compile)(const char *, const char *, int);
    void (*fetch)(PyObj *, PyObj *, PyObj *);
    void (*normalize)(PyObj *, PyObj *, PyObj *);
    void (*clear)(void);
    PyObj (*str)(PyObj);
    PyObj (*getattr)(PyObj, const char *);
    const char *(*utf8)(PyObj, long *);
    void (*decref)(PyObj);
    int (*is_subclass)(PyObj, PyObj);
    PyObj *import_error;
} PyApi;

static const PyApi *python_api(void) {
    static PyApi api;
    if (!python_running()) return NULL;
    api.gil_ensure = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    api.gil_release = (void (*)(int))dlsym(RTLD_DEFAULT, "PyGILState_Release");
    api.import = (PyObj(*)(const char *))dlsym(RTLD_DEFAULT, "PyImport_ImportModule");
    api.compile = (PyObj(*)(const char *, const char *, int))dlsym(RTLD_DEFAULT, "Py_CompileString");
    api.fetch = (void (*)(PyObj *, PyObj *, PyObj *))dlsym(RTLD_DEFAULT, "PyErr_Fetch");
    api.normalize = (void (*)(PyObj *, PyObj *, PyObj *))dlsym(RTLD_DEFAULT, "PyErr_NormalizeException");
    api.clear = (void (*)(void))dlsym(RTLD_DEFAULT, "PyErr_Clear");
    api.str = (PyObj(*)(PyObj))dlsym(RTLD_DEFAULT, "PyObject_Str");
    api.getattr = (PyObj(*)(PyObj, const char *))dlsym(RTLD_DEFAULT, "PyObject_GetAttrString");
    api.utf8 = (const char *(*)(PyObj, long *))dlsym(RTLD_DEFAULT, "PyUnicode_AsUTF8AndSize");
    api.decref = (void (*)(PyObj))dlsym(RTLD_DEFAULT, "Py_DecRef");
    api.is_subclass = (int (*)(PyObj, PyObj))dlsym(RTLD_DEFAULT, "PyObject_IsSubclass");
    api.import_error = (PyObj *)dlsym(RTLD_DEFAULT, "PyExc_ImportError");
    if (!api.gil_ensure || !api.gil_release || !api.import || !api.compile || !api.fetch || !api.normalize ||
        !api.clear || !api.str || !api.getattr || !api.utf8 || !api.decref || !api.is_subclass || !api.import_error ||
        !*api.import_error)
        return NULL;
    return &api;
}

/* The exception being raised as "Name: text" into *out (cleared); returns 1 if it is not an
 * ImportError (a SyntaxError, a NameError...: the fault is in the FMU's own code, whatever the
 * Python environment), 0 if it is one (numpy missing, a module of another Python). The GIL held. */
static int take_exception(const PyApi *py, Buf *out) {
    PyObj type = NULL, value = NULL, tb = NULL;
    py->fetch(&type, &value, &tb);
    if (type) py->normalize(&type, &value, &tb); /* the exception object, not its arguments */
    PyObj name = type ? py->getattr(type, "__name__") : NULL;
    PyObj text = value ? py->str(value) : NULL;
    const char *n = name ? py->utf8(name, NULL) : NULL;
    const char *t = text ? py->utf8(text, NULL) : NULL;
    buf_add(out, "%s: %s", n ? n : "an exception", t ? t : "?");
    int own_code = type && py->is_subclass(type, *py->import_error) == 0;
    py->clear();
    if (name) py->decref(name);
    if (text) py->decref(text);
    if (type) py->decref(type);
    if (value) py->decref(value);
    if (tb) py->decref(tb);
    return own_code;
}

/* The FMU's module name from resources/slavemodule.txt into module[size]; 0 if there is none. */
static int slave_module(const char *resources, char *module, size_t size) {
    char file[4200];
    snprintf(file, sizeof file, "%s/slavemodule.txt", resources);
    FILE *f = fopen(file, "r");
    if (!f) return 0;
    if (!fgets(module, (int)size, f)) module[0] = '\0';
    fclose(f);
    module[strcspn(module, "\r\n")] = '\0';
    return *module != '\0';
}

/* Why the FMU's Python code did not start (pythonfmu 0.7 returns NULL without a word): import
 * its module again in the interpreter pythonfmu started and report the exception. Returns 1 when
 * the fault is the FMU's own code (see take_exception), 0 otherwise. */
static int diagnose_python(const char *resources, Buf *out) {
    const PyApi *py = python_api();
    char module[256];
    if (!py || !slave_module(resources, module, sizeof module)) return 0;
    int own_code = 0;
    int gil = py->gil_ensure();
    PyObj mod = py->import(module);
    if (mod) {
        py->decref(mod);
        buf_add(out, " Its module %s imports; its FMU class failed to start.", module);
    } else {
        Buf why = {{0}, 0};
        own_code = take_exception(py, &why);
        if (own_code)
            buf_add(out, " %s, raised importing its module %s.", why.text, module);
        else
            buf_add(out, " Importing its module %s raised %s.", module, why.text);
    }
    py->gil_release(gil);
    return own_code;
}

/* 1 (and why, into *msg) if the FMU's module file does not compile, checked in a running
 * interpreter before pythonfmu is asked: pythonfmu 0.7 imports the module by name, which gives
 * back a module of that name imported earlier in the process (a sound copy of the same FMU),
 * then compiles the file itself and, when that fails, calls Py_Finalize on the host's Python and
 * releases objects it does not own: the host process crashed (SIGSEGV). Reads the file as
 * pythonfmu does (resources/<module>.py). */
static int module_does_not_compile(const char *resources, const char *ident, Buf *msg) {
    const PyApi *py = python_api();
    char module[256], file[4400];
    if (!py || !slave_module(resources, module, sizeof module)) return 0;
    snprintf(file, sizeof file, "%s/%s.py", resources, module);
    FILE *f = fopen(file, "rb");
    if (!f) return 0; /* pythonfmu says what is missing */
    char *text = NULL;
    size_t len = 0, cap = 0, n;
    char block[65536];
    while ((n = fread(block, 1, sizeof block, f)) > 0) {
        if (len + n + 1 > cap) {
            cap = 2 * (len + n + 1);
            char *more = realloc(text, cap);
            if (!more) {
                free(text);
                fclose(f);
                return 0;
            }
            text = more;
        }
        memcpy(text + len, block, n);
        len += n;
    }
    fclose(f);
    if (!text) return 0;
    text[len] = '\0';
    char name[300];
    snprintf(name, sizeof name, "%s.py", module);
    int broken = 0;
    int gil = py->gil_ensure();
    PyObj code = strlen(text) == len ? py->compile(text, name, 257 /* Py_file_input */) : NULL;
    if (code)
        py->decref(code);
    else {
        Buf why = {{0}, 0};
        if (strlen(text) == len)
            take_exception(py, &why);
        else
            buf_add(&why, "ValueError: the file holds a NUL byte");
        buf_add(msg, "%s: the FMU's own Python code is broken: %s, compiling its module %s.\nFix: correct that code "
                "(the FMU's sources) and build the FMU again; the Python environment is not the cause.", ident,
                why.text, module);
        broken = 1;
    }
    py->gil_release(gil);
    free(text);
    return broken;
}

/* Why pythonfmu returned NULL, and what would fix it, into *msg. */
static void explain_start_failure(const char *resources, const char *handed, const char *ident, const char *set_path,
                                  const char *set_home, Buf *msg) {
    char v[32], where[4200], hint_path[8192];
    python_version(NULL, v, sizeof v);
    int own = g_libpython != NULL; /* this FMU's loader loaded (and had pythonfmu start) the interpreter */
    if (own)
        snprintf(where, sizeof where, "%s, loaded for this FMU", g_libpython_path);
    else {
        python_in_process(where, sizeof where);
        strncat(where, ", already in the process", sizeof where - strlen(where) - 1);
    }
    Buf why = {{0}, 0};
    if (diagnose_python(handed, &why)) { /* its own code's fault: that first, and no advice on Python */
        buf_add(msg, "%s: the FMU's own Python code is broken:%s\nFix: correct that code (the FMU's sources) and "
                "build the FMU again; the Python environment is not the cause.", ident, why.text);
        return;
    }
    buf_add(msg, "%s: the FMU's Python code could not be started.%s", ident, why.text);
    buf_add(msg, " Python %s (%s); home: %s; Python path: %s.", *v ? v : "?", where,
            set_home ? set_home : "the interpreter's own search",
            set_path ? set_path : "the interpreter's default (PYTHONPATH as the host has it)");
    read_hint(resources, "pythonpath", hint_path, sizeof hint_path);
    for (char *save = NULL, *dir = strtok_r(hint_path, ":", &save); dir; dir = strtok_r(NULL, ":", &save))
        if (!is_dir(dir)) buf_add(msg, " The site-packages recorded at build time, %s, does not exist here.", dir);
    if (own)
        buf_add(msg,
                "\nFix: the FMU needs numpy; if that is what is missing, set RIDECOMFORT_PYTHONPATH to the "
                "site-packages folder of a Python %s that has it, or RIDECOMFORT_LIBPYTHON to the libpython of "
                "another Python >= 3.11 with numpy.",
                *v ? v : "3.x");
    else
        buf_add(msg,
                "\nFix: this process's Python was started before this FMU (by the host, or by another FMU's "
                "loader, whose message comes first); RIDECOMFORT_LIBPYTHON and RIDECOMFORT_PYTHONPATH act only "
                "where the first FMU of a process starts Python. For a Python host: install numpy for that "
                "Python (python -m pip install numpy).");
}

/* --- the status cell ------------------------------------------------------------------------- */

static void attach_status_cell(Instance *in, int attach) {
    char text[64];
    snprintf(text, sizeof text, RC_STATUS_PREFIX "%lu", attach ? (unsigned long)(size_t)&in->status : 0UL);
    const fmi2ValueReference vr = RC_STATUS_VR;
    fmi2String value = text;
    R.fmi2SetString(in->real, &vr, 1, &value);
    in->status = 0;
}

/* The status a call returns: fmi2Error when the glue refused it (the status cell is set), from the
 * first fmi2DoStep on. Before it, a refusal returns what pythonfmu's own binary returns (fmi2OK):
 * OSP libcosim makes every call of instantiation, initialisation and the exchange after it in
 * worker threads that catch nothing, so an fmi2Error there throws a cosim::error past its C API and
 * aborts the whole host process; its step catches and fails the step. The refusal is logged, the
 * instance is in its error state (its Real outputs read NaN) and the first fmi2DoStep returns
 * fmi2Error, so every host still stops or shows it; FMPy raises there instead of at the call. */
static inline fmi2Status truth(Instance *in, fmi2Status s) {
    return in->status && in->stepped && s < fmi2Error ? fmi2Error : s;
}

static inline Instance *instance(fmi2Component c) {
    Instance *in = (Instance *)c;
    return in && in->magic == RC_MAGIC && in->real ? in : NULL;
}

/* --- exported FMI functions -------------------------------------------------------------------- */

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }

EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions ? functions->componentEnvironment : NULL;
    char ident[1024], self[4096];
    own_binary(self, sizeof self);
    const char *base = strrchr(self, '/');
    snprintf(ident, sizeof ident, "%s", base ? base + 1 : (*self ? self : "FMU"));
    char *dot = strstr(ident, ".so");
    if (dot) *dot = '\0';

    if (!functions || !logger) {
        say(NULL, NULL, instanceName, fmi2Error, "%s: fmi2Instantiate needs the host's callback functions with a logger",
            ident);
        return NULL;
    }
    const char *why = NULL;
    char *resources = resource_path(fmuResourceLocation, &why);
    if (resources && !is_resources(resources)) {
        /* a host that pasted a path containing '%' after "file://" without encoding it */
        char *raw = NULL;
        if (strncmp(fmuResourceLocation, "file://", 7) == 0 && fmuResourceLocation[7] == '/')
            raw = strdup(fmuResourceLocation + 7);
        if (raw && is_resources(raw)) {
            free(resources);
            resources = raw;
        } else {
            free(raw);
            free(resources);
            resources = NULL;
            why = "no unpacked FMU resources folder (with slavemodule.txt) there";
        }
    }
    if (!resources) {
        say(logger, env, instanceName, fmi2Error, "%s: %s (fmuResourceLocation = %s)", ident, why,
            fmuResourceLocation ? fmuResourceLocation : "NULL");
        return NULL;
    }
    Instance *in = calloc(1, sizeof *in);
    char *handed = NULL;
    if (!in) {
        say(logger, env, instanceName, fmi2Error, "%s: out of memory", ident);
        free(resources);
        return NULL;
    }
    in->magic = RC_MAGIC;
    in->logger = logger;
    in->env = env;
    in->name = strdup(instanceName ? instanceName : "");

    Buf msg = {{0}, 0};
    char pythonpath[8192], pythonhome[8300];
    const char *set_path = NULL, *set_home = NULL;
    pthread_mutex_lock(&g_lock);
    int ok = ensure_python(resources, ident, &msg) == 0 && ensure_real(resources, ident, &msg) == 0;
    if (ok) {
        /* an interpreter started here by pythonfmu (Py_Initialize: no PEP 538/540 in the C locale of a
         * bare environment) decodes paths as UTF-8 only in its UTF-8 mode; without it, a non-ASCII path
         * goes through the link */
        int ascii_only = starting_interpreter() && !utf8_mode_for_start();
        handed = path_for_pythonfmu(resources, ascii_only, &in->link_dir, &why);
        if (!handed) {
            buf_add(&msg, "%s: the resources folder %s cannot be handed to pythonfmu: %s", ident, resources, why);
            ok = 0;
        }
    }
    if (ok) {
        set_path = python_path_for_start(resources, pythonpath, sizeof pythonpath);
        set_home = python_home_for_start(resources, pythonhome, sizeof pythonhome);
        const fmi2CallbackFunctions *handed_functions = functions;
        if (!loggingOn) { /* see quiet_logger */
            fmi2CallbackFunctions quiet = {quiet_logger, functions->allocateMemory, functions->freeMemory,
                                           functions->stepFinished, (fmi2ComponentEnvironment)in};
            memcpy(&in->quiet, &quiet, sizeof quiet);
            handed_functions = &in->quiet;
        }
        int broken = module_does_not_compile(handed, ident, &msg); /* before pythonfmu crashes the host on it */
        if (!broken) {
            if (g_host_python < 0) g_host_python = python_running(); /* when pythonfmu makes its state */
            in->real = R.fmi2Instantiate(instanceName, fmuType, fmuGUID, handed, handed_functions, visible, 1);
            if (!g_host_python && python_running()) keep_loaded(); /* pythonfmu started it: see g_real_finalize */
        }
        /* read by the interpreter's start, which is over: the host's environment as it was */
        if (set_path) unsetenv("PYTHONPATH");
        if (set_home) unsetenv("PYTHONHOME");
        if (!in->real) {
            if (!broken) explain_start_failure(resources, handed, ident, set_path, set_home, &msg);
            ok = 0;
        }
    }
    pthread_mutex_unlock(&g_lock);
    free(resources);
    free(handed);
    if (!ok) {
        /* on stderr too, whatever the host's logging: a host may show FMU messages only when asked
         * (Ecos: at --logLevel debug), and an FMU that does not start must never go unnoticed */
        fprintf(stderr, "[%s] logStatusError: %s\n", instanceName ? instanceName : "", msg.text);
        fflush(stderr);
        say(logger, env, instanceName, fmi2Error, "%s", msg.text);
        remove_link_dir(in->link_dir);
        free(in->name);
        in->magic = 0;
        free(in);
        return NULL;
    }
    attach_status_cell(in, 1);
    return in;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *in = instance(c);
    if (!in) return;
    attach_status_cell(in, 0); /* the Python instance may outlive this memory (reference cycles) */
    R.fmi2FreeInstance(in->real);
    in->magic = 0;
    in->real = NULL;
    remove_link_dir(in->link_dir);
    free(in->name);
    free(in);
}

#define RC_CALL(call)                \
    Instance *in = instance(c);      \
    if (!in) return fmi2Error;       \
    in->status = 0;                  \
    fmi2Status s = R.call;           \
    return truth(in, s)

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    RC_CALL(fmi2SetDebugLogging(in->real, on, n, categories));
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    RC_CALL(fmi2SetupExperiment(in->real, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { RC_CALL(fmi2EnterInitializationMode(in->real)); }

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { RC_CALL(fmi2ExitInitializationMode(in->real)); }

EXPORT fmi2Status fmi2Terminate(fmi2Component c) { RC_CALL(fmi2Terminate(in->real)); }

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Instance *in = instance(c);
    if (!in) return fmi2Error;
    in->status = 0;
    in->stepped = 0;
    fmi2Status s = R.fmi2Reset(in->real);
    if (s <= fmi2Warning) attach_status_cell(in, 1); /* pythonfmu built a new Python instance */
    return s;
}

/* Values a failed read hands back: every Real NaN (a host that ignores the status then records NaN,
 * never a plausible number), every String "" (hosts read them without looking at the status: Ecos
 * 0.7 runs strlen on each), Integers and Booleans 0. Also what a call on no instance (an
 * fmi2Instantiate that returned NULL, which Ecos wraps and calls on) gets. */
static const char rc_empty[] = "";

static void nan_reals(size_t n, fmi2Real value[]) {
    if (value)
        for (size_t i = 0; i < n; i++) value[i] = NAN;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *in = instance(c);
    if (!in) {
        nan_reals(n, value);
        return fmi2Error;
    }
    in->status = 0;
    fmi2Status s = truth(in, R.fmi2GetReal(in->real, vr, n, value));
    if (s >= fmi2Error) nan_reals(n, value);
    return s;
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    Instance *in = instance(c);
    if (!in) {
        if (value) memset(value, 0, n * sizeof *value);
        return fmi2Error;
    }
    in->status = 0;
    return truth(in, R.fmi2GetInteger(in->real, vr, n, value));
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    Instance *in = instance(c);
    if (!in) {
        if (value) memset(value, 0, n * sizeof *value);
        return fmi2Error;
    }
    in->status = 0;
    return truth(in, R.fmi2GetBoolean(in->real, vr, n, value));
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    for (size_t i = 0; value && i < n; i++) value[i] = rc_empty; /* valid even where the FMU writes none */
    Instance *in = instance(c);
    if (!in) return fmi2Error;
    in->status = 0;
    return truth(in, R.fmi2GetString(in->real, vr, n, value));
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    RC_CALL(fmi2SetReal(in->real, vr, n, value));
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer value[]) {
    RC_CALL(fmi2SetInteger(in->real, vr, n, value));
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean value[]) {
    RC_CALL(fmi2SetBoolean(in->real, vr, n, value));
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    RC_CALL(fmi2SetString(in->real, vr, n, value));
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { RC_CALL(fmi2GetFMUstate(in->real, state)); }

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { RC_CALL(fmi2SetFMUstate(in->real, state)); }

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    RC_CALL(fmi2FreeFMUstate(in->real, state));
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    RC_CALL(fmi2SerializedFMUstateSize(in->real, state, size));
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    RC_CALL(fmi2SerializeFMUstate(in->real, state, bytes, size));
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate *state) {
    RC_CALL(fmi2DeSerializeFMUstate(in->real, bytes, size, state));
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                               const fmi2ValueReference known[], size_t nKnown,
                                               const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    RC_CALL(fmi2GetDirectionalDerivative(in->real, unknown, nUnknown, known, nKnown, dvKnown, dvUnknown));
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real value[]) {
    RC_CALL(fmi2SetRealInputDerivatives(in->real, vr, n, order, value));
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real value[]) {
    RC_CALL(fmi2GetRealOutputDerivatives(in->real, vr, n, order, value));
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *in0 = instance(c);
    if (in0) in0->stepped = 1; /* from here on a refusal returns fmi2Error (see truth) */
    RC_CALL(fmi2DoStep(in->real, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint));
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { RC_CALL(fmi2CancelStep(in->real)); }

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Status *value) {
    RC_CALL(fmi2GetStatus(in->real, s_, value));
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Real *value) {
    RC_CALL(fmi2GetRealStatus(in->real, s_, value));
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Integer *value) {
    RC_CALL(fmi2GetIntegerStatus(in->real, s_, value));
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Boolean *value) {
    RC_CALL(fmi2GetBooleanStatus(in->real, s_, value));
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s_, fmi2String *value) {
    if (value) *value = rc_empty;
    RC_CALL(fmi2GetStringStatus(in->real, s_, value));
}

/* As pythonfmu's binary itself would be when the host unloads the FMU: unloaded with it. A
 * libpython this loader loaded stays: unloading an interpreter is not safe; where pythonfmu
 * started the interpreter, this loader stays too (keep_loaded) and this runs at exit only. In
 * a Python host, pythonfmu's state is reset first, while its binary is surely loaded: glibc
 * may keep the binary to the end (see g_real_finalize), where its own clean-ups would release
 * that state twice. */
__attribute__((destructor)) static void rc_unload(void) {
    if (g_real && g_real_finalize && g_host_python == 1) g_real_finalize();
    g_real_finalize = NULL;
    if (g_real) dlclose(g_real);
    g_real = NULL;
}
