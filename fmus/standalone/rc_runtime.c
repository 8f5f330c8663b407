/*
 * rc_runtime.c -- the generic runtime of a ridecomfort standalone FMU (FMI 2.0 co-simulation).
 *
 * Generated beside it by orchestrator/fmubuild/standalone.py: rc_model.h (sizes, identity, RC_LINEAR or
 * RC_ROAD) and rc_model.c (the variables and the numbers of one model for the parameter values
 * it was exported with). Nothing here is physics:
 *
 * - RC_LINEAR: x' = A x + B w stepped exactly for the input extension of
 *   ridecomfort_core.stepping.ExactLinearStepper: per communication step h (after a step
 *   h_prev) the step matrix comes from one Van Loan exponential expm([[A, B, 0..], [0, 0, I ..],
 *   ..] h) (Pade 13 with scaling and squaring, as ridecomfort_core.linear.expm) and the maps
 *   W_j(h_prev) of InputExtension.maps, written by the generator at h_prev = 1 with the integer
 *   power of h_prev of each entry (W_j(h_prev) = W_j(1) h_prev^p, Hermite polynomials scale so;
 *   the generator checks it against the core). Matrices are cached per (h, h_prev); a steady
 *   step is one product z <- M z of z = [x, u_prev, u_k]. Outputs y = C [x, u] are computed when
 *   read; read after a step and before the next fmi2SetReal they use the inputs extrapolated to
 *   the end of the step, as the Python FMUs do.
 * - RC_TYRES (a vehicle with unilateral tyres, ridecomfort_core.tyre.UnilateralTyreStepper): after the
 *   linear step, every wheel's load at the step's start and at RC_CHECKS sample times of the step from one
 *   more product (a matrix per (h, h_prev) beside the step matrix); where none is negative and no wheel is in the air the linear
 *   step stands. Otherwise the step is taken again as TyreRegimes.advance does: in the regime of the wheels
 *   in the air (decided first from the loads at the start: in tension off the road, gap closed landed; bit c of RC_REG_A / RC_REG_B's index for wheel c; inputs the stepper's and a preload),
 *   sampled at the step's sample times through that regime's Van Loan matrices (computed when first met,
 *   kept per regime and sample), the first change of sign located by Illinois regula falsi on one-off
 *   exponentials of the state and the input polynomial, the polynomial re-expanded there and the rest of
 *   the step sampled likewise in the new regime. The outputs of a wheel in the air lose its linear tyre
 *   force (RC_TYRE_FY); lift_off_<w> and airborne_time_<w> are the contact state.
 * - RC_ROAD: the road's elevation and rate at the four wheels at the FMU's time, evaluated with
 *   the same operations in the same order as ridecomfort_core.road (bit for bit on x86-64).
 *   Tabulated profiles (ISO 8608, measured) are in resources/rc_road_table.bin (raw doubles,
 *   checked against the count and FNV-1a hash in rc_model.c), read by fmi2Instantiate.
 *
 * Parameters are fixed at export and declared as local constants (RC_PARAMETER here): setting
 * one to its exported value is accepted as a no-op (before initialisation), any other value is
 * refused with fmi2Error and a message saying how to export the FMU for that value. A NaN or
 * infinite input, a refused value or an unusable FMU state put the instance in its error state:
 * every later step refused until fmi2Reset, and every Real output reads NaN, so a host that
 * discards statuses never records plausible numbers. A refused call returns fmi2Error from the
 * first fmi2DoStep on; before it (instantiation to initialisation) it returns fmi2OK and the
 * first step returns fmi2Error, as pythonfmu's own binary and the native loader answer: OSP
 * libcosim makes the calls of initialisation in threads that catch nothing, and an fmi2Error
 * there aborts the host's process (the refusal is logged either way). A step size that is not a
 * positive finite number returns fmi2Discard and leaves the instance usable.
 *
 * Needs libc and libm only. Build: cc -shared -fPIC -O2 -ffp-contract=off -fvisibility=hidden
 * -I. -o <modelIdentifier>.so rc_runtime.c rc_model.c -lm; for Windows with MinGW-w64:
 * x86_64-w64-mingw32-gcc -shared -O3 -ffp-contract=off -D__USE_MINGW_ANSI_STDIO=1 -static-libgcc
 * -I. -o <modelIdentifier>.dll rc_runtime.c rc_model.c
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "rc_model.h"
#ifdef RC_EVALUATOR
#include "rc_evaluator.h"
#endif

/* --- portable Linux binaries: the glibc 2.17 floor ---------------------------------------------------
 * glibc 2.29 gave exp, log, log2 and pow new symbol versions (2.38 did the same for fmod); a binary
 * linked on a newer glibc then refuses to load on an older one (RHEL 8 has 2.28, manylinux2014 2.17).
 * Binding the calls to their first x86-64 versions (GLIBC_2.2.5) keeps every symbol this runtime uses
 * at or below GLIBC_2.17; on glibc >= 2.29 those versions are wrappers around the same functions.
 * Only with -DRC_GLIBC_2_17 (the export's compile command, which links -lm): a versioned reference
 * needs libm on the link line, and a build that leaves libm to the host (fmpy compile's CMake) is
 * for the machine it runs on anyway. */
#if defined(RC_GLIBC_2_17) && defined(__linux__) && defined(__x86_64__) && defined(__GLIBC__)
__asm__(".symver exp,exp@GLIBC_2.2.5");
__asm__(".symver log,log@GLIBC_2.2.5");
__asm__(".symver log2,log2@GLIBC_2.2.5");
__asm__(".symver pow,pow@GLIBC_2.2.5");
__asm__(".symver fmod,fmod@GLIBC_2.2.5");
#endif

#define RC_MSG 600

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#if defined(_MSC_VER)
#define restrict __restrict
#endif
#if defined(__GNUC__)
#define RC_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define RC_PRINTF(a, b)
#endif

/* --- FMU state (everything fmi2GetFMUstate saves) ------------------------------------------ */

typedef struct {
    double time;
    double u[RC_N_INPUTS > 0 ? RC_N_INPUTS : 1];
    int initialised;
    int in_init;
    int failed;
    int after_step; /* outputs use the inputs extrapolated to the end of the last step */
    int stepped;    /* fmi2DoStep was called: refusals return fmi2Error (before: fmi2OK, see the header) */
    char failed_msg[RC_MSG];
#ifdef RC_LINEAR
    double z[2][RC_NZ]; /* [x, u_prev, u_k] */
    int cur;            /* index of the current buffer */
    double h;           /* the last step's size */
    int has_h;
    double fast_h;      /* the step the steady product is armed for */
    int armed;
    double t_next;
    int has_prev;
    int has_setup;      /* a setup step was taken: its key and end */
    double setup_h, setup_hp;
    int setup_hp_none;
    double setup_end;
#endif
#ifdef RC_TYRES
    int air;                     /* the wheels in the air: bit c for wheel c (the regime) */
    double air_time[RC_NC];      /* each wheel's time in the air so far [s] */
    long tyre_events;            /* lift-offs and touch-downs so far */
#endif
#ifdef RC_EVALUATOR
    rc_eval_state ev; /* filters, sums, running window and sample clock (rc_evaluator.h) */
#endif
} rc_dynamic;

#define RC_STATE_MAGIC "ridecomfort-standalone-state/1"

#ifdef RC_LINEAR
#define RC_CACHE 8
typedef struct {
    int used;
    double h, hp;
    int hp_none;
    double Mx[RC_N * RC_NZ]; /* column-major: x rows of the step map over [x, u_prev, u_k] */
    double Ez[RC_K * RC_NZ]; /* column-major: raw inputs at the end of the step */
#ifdef RC_TYRES
    double P[(RC_CHECKS + 1) * RC_NC * RC_NZ]; /* column-major: every wheel's dynamic load at the step's start and
                                                  sample times */
    double Pd[(RC_CHECKS + 1) * RC_NC * RC_NZ]; /* the same loads' rates (UnilateralTyreStepper._rate_matrix) */
    double Wm[(RC_DEG + 1) * RC_M * 2 * RC_K]; /* the maps W_j(h_prev), rows x [u_k, u_prev] */
#endif
} rc_matrices;
#endif

#ifdef RC_TYRES
/* the unilateral tyres (ridecomfort_core.tyre.TyreRegimes): one linear regime per set of wheels in the air,
   inputs the stepper's and a preload (always 1); a regime's state and loads at a sample time of the step,
   over the stacked vector s = [x, W_0, 1, W_1, 0, ..., W_deg, 0] of the input polynomial's coefficients */
#define RC_MP (RC_M + 1)
#define RC_NS (RC_N + (RC_DEG + 1) * RC_MP)
/* every regime's matrices at the sample times of one step size, entry air RC_CHECKS + i - 1 for sample i:
   8 x 2^nc entries (full car: 128, 1.1 MB) */
#define RC_REG_CACHE (RC_CHECKS << RC_NC)
typedef struct {
    int used;
    double tau;
    double X[RC_N * RC_NS];  /* column-major: the state at tau */
    double L[RC_NC * RC_NS]; /* column-major: the linear tyres' dynamic loads at tau */
} rc_regime_step;
#endif

typedef struct {
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
    rc_dynamic d;
    int error_noted; /* a call refused in the error state was logged (once until fmi2Reset) */
    int y_valid; /* road: y holds the outputs; linear: xu holds [x, u] for them */
    double y[RC_N_OUTPUTS];
#ifdef RC_LINEAR
    double xu[RC_N + RC_K];
    int lifted[RC_N_INDICATORS > 0 ? RC_N_INDICATORS : 1]; /* indicators whose warning was logged */
#endif
#ifdef RC_ROAD
    rc_road road;   /* RC_ROAD_MODEL with the table pointers of this instance */
    double *table;  /* the profile table (RC_TABLE_DOUBLES values), or NULL */
#endif
#ifdef RC_LINEAR
    rc_matrices *cache; /* RC_CACHE entries */
    int next_slot;
    int steady;         /* cache index of the armed steady matrices, -1 none */
    int setup;          /* cache index of the last setup step's matrices, -1 none */
    double *work;       /* expm workspace */
#endif
#ifdef RC_TYRES
    rc_regime_step *regimes; /* RC_REG_CACHE entries, allocated when a wheel first nears lifting off */
    double air_load[RC_NC];  /* outputs: the linear tyres' total loads at xu (of the wheels in the air) */
#endif
} rc_instance;

/* --- logging ----------------------------------------------------------------------------------- */

static void rc_log(rc_instance *c, fmi2Status status, const char *category, const char *fmt, ...) RC_PRINTF(4, 5);

static void rc_log(rc_instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char msg[2 * RC_MSG], esc[4 * RC_MSG];
    va_list ap;
    size_t i, j = 0;
    if (c == NULL) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (c->logger == NULL) {
        fprintf(stderr, "[%s] %s: %s\n", c->name ? c->name : "", category, msg);
        return;
    }
    for (i = 0; msg[i] && j + 2 < sizeof esc; i++) { /* the logger takes a format string: double every % */
        if (msg[i] == '%') esc[j++] = '%';
        esc[j++] = msg[i];
    }
    esc[j] = 0;
    if (!c->logging_on) { /* the host asked for quiet: only errors, and to stderr too (a host that turns
                             logging off may also ignore statuses, as the Ecos CLI does) */
        if (status < fmi2Error) return;
        fprintf(stderr, "[%s] %s: %s\n", c->name ? c->name : "", category, msg);
        fflush(stderr);
    }
    c->logger(c->env, c->name, status, category, esc);
}

/* an error that puts the instance in its error state (the first one is kept as the reason) */
static fmi2Status rc_fail(rc_instance *c, const char *msg) {
    if (!c->d.failed) {
        c->d.failed = 1;
        snprintf(c->d.failed_msg, sizeof c->d.failed_msg, "%s", msg);
    }
    rc_log(c, fmi2Error, "logStatusError", "%s", msg);
    return c->d.stepped ? fmi2Error : fmi2OK;
}

static int rc_bad_instance(fmi2Component c) { return c == NULL; }

/* An instance that cannot start says why on stderr as well as through the logger: a host may drop the
   messages of an instance that fmi2Instantiate did not return, or discard statuses (rc_log already
   writes errors to stderr when there is no logger or the host turned logging off). */
static void rc_cannot_start(rc_instance *c, const char *fmt, ...) RC_PRINTF(2, 3);

static void rc_cannot_start(rc_instance *c, const char *fmt, ...) {
    char msg[2 * RC_MSG];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (c->logger != NULL && c->logging_on) {
        fprintf(stderr, "[%s] logStatusError: %s\n", c->name ? c->name : "", msg);
        fflush(stderr);
    }
    rc_log(c, fmi2Error, "logStatusError", "%s", msg);
}

/* A call refused because the instance is in its error state: logged the first time after the error
   (the reason was logged when it happened), quiet after that until fmi2Reset, so that a host that
   ignores statuses and steps on gets one line, not one per step. fmi2GetReal then reads every Real
   output as NaN, never a plausible number. */
static fmi2Status rc_error_state(rc_instance *c, const char *what, double t) {
    char first[RC_MSG / 2];
    size_t n;
    fmi2Status refused = c->d.stepped ? fmi2Error : fmi2OK;
    if (c->error_noted) return refused;
    c->error_noted = 1;
    n = strcspn(c->d.failed_msg, "\n");
    snprintf(first, sizeof first, "%.*s", (int)(n < sizeof first - 1 ? n : sizeof first - 1), c->d.failed_msg);
    if (isfinite(t))
        rc_log(c, fmi2Error, "logStatusError",
               "%s at t = %.17g s refused: the instance is in the error state after: %s (fmi2Reset to start "
               "again; every Real output reads NaN until then)",
               what, t, first);
    else
        rc_log(c, fmi2Error, "logStatusError",
               "%s refused: the instance is in the error state after: %s (fmi2Reset to start again; every Real "
               "output reads NaN until then)",
               what, first);
    return refused;
}

/* --- linear algebra (small dense matrices, row-major unless noted) ------------------------------- */

#ifdef RC_LINEAR

static void mat_mul(int n, const double *a, const double *b, double *out) {
    int i, j, k;
    for (i = 0; i < n * n; i++) out[i] = 0.0;
    for (i = 0; i < n; i++)
        for (k = 0; k < n; k++) {
            double aik = a[i * n + k];
            if (aik == 0.0) continue;
            for (j = 0; j < n; j++) out[i * n + j] += aik * b[k * n + j];
        }
}

/* solve P X = Q in place (Q <- X), LU with partial pivoting; P is destroyed; 0 on success */
static int mat_solve(int n, double *p, double *q) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int piv = k;
        double best = fabs(p[k * n + k]);
        for (i = k + 1; i < n; i++)
            if (fabs(p[i * n + k]) > best) best = fabs(p[i * n + k]), piv = i;
        if (best == 0.0) return -1;
        if (piv != k)
            for (j = 0; j < n; j++) {
                double t = p[k * n + j];
                p[k * n + j] = p[piv * n + j], p[piv * n + j] = t;
                t = q[k * n + j];
                q[k * n + j] = q[piv * n + j], q[piv * n + j] = t;
            }
        for (i = k + 1; i < n; i++) {
            double f = p[i * n + k] / p[k * n + k];
            if (f == 0.0) continue;
            for (j = k; j < n; j++) p[i * n + j] -= f * p[k * n + j];
            for (j = 0; j < n; j++) q[i * n + j] -= f * q[k * n + j];
        }
    }
    for (k = n - 1; k >= 0; k--)
        for (j = 0; j < n; j++) {
            double s = q[k * n + j];
            for (i = k + 1; i < n; i++) s -= p[k * n + i] * q[i * n + j];
            q[k * n + j] = s / p[k * n + k];
        }
    return 0;
}

static const double PADE13[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                  1187353796428800.0,  129060195264000.0,   10559470521600.0,
                                  670442572800.0,      33522128640.0,       1323241920.0,
                                  40840800.0,          960960.0,            16380.0,
                                  182.0,               1.0};
#define THETA13 5.371920351148152

/* a <- expm(a), n x n; work holds 8 n^2 doubles. The algorithm of ridecomfort_core.linear.expm. */
static int expm(int n, double *a, double *work) {
    int i, j, s = 0;
    double norm = 0.0, scale;
    const double *b = PADE13;
    double *A2 = work, *A4 = work + n * n, *A6 = work + 2 * n * n, *U = work + 3 * n * n;
    double *V = work + 4 * n * n, *T = work + 5 * n * n, *P = work + 6 * n * n, *Q = work + 7 * n * n;
    for (j = 0; j < n; j++) {
        double col = 0.0;
        for (i = 0; i < n; i++) col += fabs(a[i * n + j]);
        if (col > norm) norm = col;
    }
    if (norm > THETA13) s = (int)ceil(log2(norm / THETA13));
    if (s < 0) s = 0;
    scale = ldexp(1.0, -s);
    for (i = 0; i < n * n; i++) a[i] *= scale;
    mat_mul(n, a, a, A2);
    mat_mul(n, A2, A2, A4);
    mat_mul(n, A4, A2, A6);
    /* U = A (A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I) */
    for (i = 0; i < n * n; i++) T[i] = b[13] * A6[i] + b[11] * A4[i] + b[9] * A2[i];
    mat_mul(n, A6, T, P);
    for (i = 0; i < n * n; i++) P[i] += b[7] * A6[i] + b[5] * A4[i] + b[3] * A2[i];
    for (i = 0; i < n; i++) P[i * n + i] += b[1];
    mat_mul(n, a, P, U);
    /* V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I */
    for (i = 0; i < n * n; i++) T[i] = b[12] * A6[i] + b[10] * A4[i] + b[8] * A2[i];
    mat_mul(n, A6, T, V);
    for (i = 0; i < n * n; i++) V[i] += b[6] * A6[i] + b[4] * A4[i] + b[2] * A2[i];
    for (i = 0; i < n; i++) V[i * n + i] += b[0];
    for (i = 0; i < n * n; i++) P[i] = V[i] - U[i], Q[i] = V[i] + U[i];
    if (mat_solve(n, P, Q) != 0) return -1;
    for (; s > 0; s--) {
        mat_mul(n, Q, Q, T);
        memcpy(Q, T, sizeof(double) * n * n);
    }
    memcpy(a, Q, sizeof(double) * n * n);
    return 0;
}

static double ipow(double x, int p) {
    double r = 1.0;
    int q = p < 0 ? -p : p;
    while (q--) r *= x;
    return p < 0 ? 1.0 / r : r;
}

/* the j-th map of InputExtension.maps at h_prev (hp_none: no history, the Taylor maps):
   rows x 2K, columns [u_k, u_prev] */
static void extension_map(const double *unit, const signed char *pw, const double *taylor, int rows, int j,
                          double hp, int hp_none, double *out) {
    int i, size = rows * 2 * RC_K;
    const double *src = (hp_none ? taylor : unit) + (size_t)j * size;
    const signed char *p = pw + (size_t)j * size;
    for (i = 0; i < size; i++) out[i] = hp_none || src[i] == 0.0 ? src[i] : src[i] * ipow(hp, p[i]);
}

/* the largest Van Loan matrix an instance makes (the tyres' regimes have one input more, the preload) */
#ifdef RC_TYRES
#define RC_NB_MAX RC_NS
#else
#define RC_NB_MAX (RC_N + (RC_DEG + 1) * RC_M)
#endif

/* expm([[A, B, 0 ..], [0, 0, I ..], .., [0 .. 0]] tau) (PolynomialInputStepper) of x' = A x + B w, mi inputs
   (A n x n, B n x mi, row-major); returns the exponential (nb x nb, nb = n + (deg + 1) mi, row-major, in the
   instance's workspace) or NULL */
static double *van_loan(rc_instance *c, const double *A, const double *B, int mi, double tau) {
    const int n = RC_N, d = RC_DEG + 1, nb = RC_N + (RC_DEG + 1) * mi;
    double *big = c->work + 8 * RC_NB_MAX * RC_NB_MAX;
    int i, j;
    memset(big, 0, sizeof(double) * nb * nb);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) big[i * nb + j] = A[i * n + j] * tau;
        for (j = 0; j < mi; j++) big[i * nb + n + j] = B[i * mi + j] * tau;
    }
    for (j = 0; j + 1 < d; j++)
        for (i = 0; i < mi; i++) big[(n + j * mi + i) * nb + n + (j + 1) * mi + i] = tau;
    return expm(nb, big, c->work) != 0 ? NULL : big;
}

#ifdef RC_TYRES
static const double FACTORIAL[6] = {1.0, 1.0, 2.0, 6.0, 24.0, 120.0};

/* UnilateralTyreStepper._sample_matrix: every wheel's dynamic tyre force at the step's start (with this
   step's inputs there) and the RC_CHECKS sample times tau_i = h i / RC_CHECKS of the step in the
   all-contact model, one matrix over the start buffer z = [x, u_prev, u_k] (column-major, rows
   sample-major: i RC_NC + wheel, i = 0 the start) */
static int sample_matrix(rc_instance *c, rc_matrices *e, double h) {
    const int n = RC_N, m = RC_M, k = RC_K, d = RC_DEG + 1, nb = RC_N + (RC_DEG + 1) * RC_M;
    const int rows = (RC_CHECKS + 1) * RC_NC;
    double G[RC_N * 2 * RC_K], w[RC_M * 2 * RC_K], wd[RC_M * 2 * RC_K], Lw[RC_NC * 2 * RC_K], X[RC_N * RC_NZ];
    double xd[RC_N];
    int i, j, q, r, s, wh;
    for (s = 0; s <= RC_CHECKS; s++) {
        const double tau = h * s / RC_CHECKS;
        const double *big = s ? van_loan(c, RC_A, RC_B, RC_M, tau) : NULL; /* the start: the state itself */
        if (s && big == NULL) return -1;
        memset(G, 0, sizeof G);
        memset(w, 0, sizeof w);
        memset(wd, 0, sizeof wd);
        for (j = 0; j < d; j++) {
            const double *Wj = e->Wm + (size_t)j * m * 2 * k, tj = pow(tau, j) / FACTORIAL[j];
            for (i = 0; i < n && s; i++)
                for (q = 0; q < m; q++) {
                    double g = big[i * nb + n + j * m + q];
                    if (g == 0.0) continue;
                    for (r = 0; r < 2 * k; r++) G[i * 2 * k + r] += g * Wj[q * 2 * k + r];
                }
            for (i = 0; i < m * 2 * k; i++) w[i] += Wj[i] * tj; /* the inputs at tau */
            if (j) {                                            /* and their rates */
                const double tj1 = pow(tau, j - 1) / FACTORIAL[j - 1];
                for (i = 0; i < m * 2 * k; i++) wd[i] += Wj[i] * tj1;
            }
        }
        for (i = 0; i < n; i++) { /* X = [Phi, G over the slots]: the state at tau */
            for (j = 0; j < n; j++) X[j * n + i] = s ? big[i * nb + j] : (double)(i == j);
            for (j = 0; j < k; j++) {
                X[(n + j) * n + i] = G[i * 2 * k + k + j];     /* u_prev */
                X[(n + k + j) * n + i] = G[i * 2 * k + j];     /* u_k */
            }
        }
        for (wh = 0; wh < RC_NC; wh++)
            for (r = 0; r < 2 * k; r++) {
                double v = 0.0;
                for (q = 0; q < m; q++) v += RC_TYRE_LW[wh * m + q] * w[q * 2 * k + r];
                Lw[wh * 2 * k + r] = v;
            }
        for (wh = 0; wh < RC_NC; wh++) {
            const int row = s * RC_NC + wh;
            for (j = 0; j < RC_NZ; j++) {
                double v = 0.0;
                for (i = 0; i < n; i++) v += RC_TYRE_LX[wh * n + i] * X[j * n + i];
                if (j >= n + k) v += Lw[wh * 2 * k + (j - n - k)];
                else if (j >= n) v += Lw[wh * 2 * k + k + (j - n)];
                e->P[(size_t)j * rows + row] = v;
            }
        }
        /* the rates: load_x (A X + B w(tau)) + load_w w'(tau), column by column of the start buffer */
        for (j = 0; j < RC_NZ; j++) {
            const int slot = j >= n + k ? j - n - k : j >= n ? k + (j - n) : -1; /* the column in w: u_k, u_prev */
            for (i = 0; i < n; i++) {
                double v = 0.0;
                for (r = 0; r < n; r++) v += RC_A[i * n + r] * X[j * n + r];
                if (slot >= 0)
                    for (q = 0; q < m; q++) v += RC_B[i * m + q] * w[q * 2 * k + slot];
                xd[i] = v;
            }
            for (wh = 0; wh < RC_NC; wh++) {
                double v = 0.0;
                for (i = 0; i < n; i++) v += RC_TYRE_LX[wh * n + i] * xd[i];
                if (slot >= 0)
                    for (q = 0; q < m; q++) v += RC_TYRE_LW[wh * m + q] * wd[q * 2 * k + slot];
                e->Pd[(size_t)j * rows + s * RC_NC + wh] = v;
            }
        }
    }
    return 0;
}
#endif

/* step and end-of-step matrices for (h, h_prev), computed into cache entry e */
static int compute_matrices(rc_instance *c, rc_matrices *e, double h, double hp, int hp_none) {
    const int n = RC_N, m = RC_M, d = RC_DEG + 1, nb = RC_N + (RC_DEG + 1) * RC_M, k = RC_K;
    double *big;
    double W[RC_M * 2 * RC_K], R[RC_K * 2 * RC_K], G[RC_N * 2 * RC_K], Ek[RC_K * 2 * RC_K];
    int i, j, q, r;
    double fact = 1.0, hj = 1.0;
    big = van_loan(c, RC_A, RC_B, RC_M, h);
    if (big == NULL) return -1;
    /* G = sum_j Gamma_j W_j (n x 2k), E = sum_j R_j h^j / j! (k x 2k) */
    memset(G, 0, sizeof G);
    memset(Ek, 0, sizeof Ek);
    for (j = 0; j < d; j++) {
        extension_map(RC_W_UNIT, RC_W_POW, RC_W_TAYLOR, m, j, hp, hp_none, W);
#ifdef RC_TYRES
        memcpy(e->Wm + (size_t)j * m * 2 * k, W, sizeof W);
#endif
        for (i = 0; i < n; i++)
            for (q = 0; q < m; q++) {
                double g = big[i * nb + n + j * m + q];
                if (g == 0.0) continue;
                for (r = 0; r < 2 * k; r++) G[i * 2 * k + r] += g * W[q * 2 * k + r];
            }
        if (j > 0) fact *= j, hj *= h;
        extension_map(RC_R_UNIT, RC_R_POW, RC_R_TAYLOR, k, j, hp, hp_none, R);
        for (i = 0; i < k * 2 * k; i++) Ek[i] += R[i] * hj / fact;
    }
    /* column-major over z = [x, u_prev, u_k] */
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) e->Mx[j * n + i] = big[i * nb + j];
        for (j = 0; j < k; j++) {
            e->Mx[(n + j) * n + i] = G[i * 2 * k + k + j];     /* u_prev */
            e->Mx[(n + k + j) * n + i] = G[i * 2 * k + j];     /* u_k */
        }
    }
    for (i = 0; i < k; i++) {
        for (j = 0; j < n; j++) e->Ez[j * k + i] = 0.0;
        for (j = 0; j < k; j++) {
            e->Ez[(n + j) * k + i] = Ek[i * 2 * k + k + j];
            e->Ez[(n + k + j) * k + i] = Ek[i * 2 * k + j];
        }
    }
#ifdef RC_TYRES
    if (sample_matrix(c, e, h) != 0) return -1;
#endif
    e->used = 1;
    e->h = h;
    e->hp = hp;
    e->hp_none = hp_none;
    return 0;
}

static int same_key(const rc_matrices *e, double h, double hp, int hp_none) {
    return e->used && e->h == h && e->hp_none == hp_none && (hp_none || e->hp == hp);
}

/* The matrices of a step size are a function of (h, h_prev) and of this binary's model data alone, so
   every instance in the process may take the ones another computed: a sweep's worker that keeps the
   library loaded runs case after case on one vehicle export and computes the step matrices (for the
   unilateral tyre, eight Van Loan exponentials more) once, not per case. RC_SHARED entries, the first
   keys met; a copy, under a spin lock (instances may step in threads: OSP libcosim). GCC and Clang
   (MinGW included) only; elsewhere every instance computes its own. */
#if defined(__GNUC__)
#define RC_SHARED 8
static rc_matrices *rc_shared;
static int rc_shared_n, rc_shared_lock;
static void shared_lock(void) {
    while (__atomic_exchange_n(&rc_shared_lock, 1, __ATOMIC_ACQUIRE)) {
    }
}
static void shared_unlock(void) { __atomic_store_n(&rc_shared_lock, 0, __ATOMIC_RELEASE); }
__attribute__((destructor)) static void shared_free(void) { free(rc_shared); }

/* copy the shared entry for the key into e: 1 if there was one */
static int shared_take(rc_matrices *e, double h, double hp, int hp_none) {
    int i, found = 0;
    shared_lock();
    for (i = 0; i < rc_shared_n && !found; i++)
        if (same_key(&rc_shared[i], h, hp, hp_none)) memcpy(e, &rc_shared[i], sizeof *e), found = 1;
    shared_unlock();
    return found;
}

static void shared_give(const rc_matrices *e) {
    int i, known = 0;
    shared_lock();
    if (rc_shared == NULL) rc_shared = calloc(RC_SHARED, sizeof *rc_shared);
    for (i = 0; i < rc_shared_n; i++) known |= same_key(&rc_shared[i], e->h, e->hp, e->hp_none);
    if (rc_shared != NULL && !known && rc_shared_n < RC_SHARED) memcpy(&rc_shared[rc_shared_n++], e, sizeof *e);
    shared_unlock();
}
#else
static int shared_take(rc_matrices *e, double h, double hp, int hp_none) { return 0; }
static void shared_give(const rc_matrices *e) {}
#endif

/* cache index of the matrices for (h, h_prev), computed if needed; -1 on failure */
static int matrices(rc_instance *c, double h, double hp, int hp_none) {
    int i, slot;
    for (i = 0; i < RC_CACHE; i++)
        if (same_key(&c->cache[i], h, hp, hp_none)) return i;
    for (i = 0; i < RC_CACHE; i++) { /* a free slot, else one that is neither armed nor the last setup */
        slot = (c->next_slot + i) % RC_CACHE;
        if (slot != c->steady && slot != c->setup) break;
    }
    c->next_slot = (slot + 1) % RC_CACHE;
    if (shared_take(&c->cache[slot], h, hp, hp_none)) return slot;
    if (compute_matrices(c, &c->cache[slot], h, hp, hp_none) != 0) return -1;
    shared_give(&c->cache[slot]);
    return slot;
}

/* y <- Mx z (column-major, n rows) */
static void mat_vec_cm(int rows, int cols, const double *restrict M, const double *restrict z, double *restrict y) {
    int i, j;
    for (i = 0; i < rows; i++) y[i] = 0.0;
    for (j = 0; j < cols; j++) {
        const double zj = z[j];
        const double *restrict col = M + (size_t)j * rows;
        if (zj == 0.0) continue;
        for (i = 0; i < rows; i++) y[i] += col[i] * zj;
    }
}

#ifdef RC_TYRES
/* --- the unilateral tyres (ridecomfort_core.tyre.TyreRegimes.advance, step for step) ----------------- */

enum { RC_STEP_OK = 0, RC_STEP_MATRICES = -1, RC_STEP_EVENTS = -2, RC_STEP_MEMORY = -3 };

/* the stacked vector [x, W_0, 1, W_1, 0, ..., W_deg, 0] the regimes' step matrices multiply */
static void stacked(const double *x, double W[][RC_M], double *s) {
    int j;
    memcpy(s, x, sizeof(double) * RC_N);
    for (j = 0; j <= RC_DEG; j++) {
        memcpy(s + RC_N + j * RC_MP, W[j], sizeof(double) * RC_M);
        s[RC_N + j * RC_MP + RC_M] = j == 0 ? 1.0 : 0.0;
    }
}

/* TyreRegimes._matrices: the state and the loads at tau, the step's sample `sample` (1 .. RC_CHECKS), of regime
   `air` over the stacked vector, kept per regime and sample (made again for another step size); NULL on
   failure */
static const rc_regime_step *regime_step(rc_instance *c, int air, int sample, double tau) {
    const int n = RC_N, m = RC_M, nb = RC_NS;
    rc_regime_step *e;
    const double *big;
    int i, j, q, w;
    if (c->regimes == NULL) {
        c->regimes = calloc(RC_REG_CACHE, sizeof(rc_regime_step));
        if (c->regimes == NULL) return NULL;
    }
    e = &c->regimes[air * RC_CHECKS + sample - 1];
    if (e->used && e->tau == tau) return e;
    e->used = 0;
    big = van_loan(c, RC_REG_A + (size_t)air * n * n, RC_REG_B + (size_t)air * n * RC_MP, RC_MP, tau);
    if (big == NULL) return NULL;
    for (i = 0; i < n; i++)
        for (j = 0; j < RC_NS; j++) e->X[j * n + i] = big[i * nb + j];
    for (w = 0; w < RC_NC; w++)
        for (j = 0; j < RC_NS; j++) {
            double v = 0.0;
            for (i = 0; i < n; i++) v += RC_TYRE_LX[w * n + i] * e->X[j * n + i];
            e->L[j * RC_NC + w] = v;
        }
    for (j = 0; j <= RC_DEG; j++) { /* the inputs' own part: load_w tau^j / j! */
        const double tj = pow(tau, j) / FACTORIAL[j];
        for (w = 0; w < RC_NC; w++)
            for (q = 0; q < m; q++) e->L[(RC_N + j * RC_MP + q) * RC_NC + w] += RC_TYRE_LW[w * m + q] * tj;
    }
    e->tau = tau;
    e->used = 1;
    return e;
}

/* TyreRegimes._propagate_once: the exact state at tau from x in regime `air` for the input polynomial W,
   through one exponential of z' = [[A, b], [0, N]] z, z = [x, p_0 .. p_deg], p_j = tau^j / j!; 0 on success */
static int propagate_once(rc_instance *c, int air, double tau, const double *x, double W[][RC_M], double *out) {
    const int n = RC_N, m = RC_M, d = RC_DEG + 1, nz = RC_N + RC_DEG + 1;
    const double *A = RC_REG_A + (size_t)air * n * n, *B = RC_REG_B + (size_t)air * n * RC_MP;
    double *Z = c->work + 8 * RC_NB_MAX * RC_NB_MAX;
    int i, j, q;
    memset(Z, 0, sizeof(double) * nz * nz);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) Z[i * nz + j] = A[i * n + j];
        for (j = 0; j < d; j++) {
            double v = 0.0;
            for (q = 0; q < m; q++) v += B[i * RC_MP + q] * W[j][q];
            Z[i * nz + n + j] = v;
        }
        Z[i * nz + n] += B[i * RC_MP + m]; /* the preload */
    }
    for (j = 1; j < d; j++) Z[(n + j) * nz + n + j - 1] = 1.0;
    for (i = 0; i < nz * nz; i++) Z[i] *= tau;
    if (expm(nz, Z, c->work) != 0) return -1;
    for (i = 0; i < n; i++) {
        double v = 0.0;
        for (j = 0; j < n; j++) v += Z[i * nz + j] * x[j];
        out[i] = v + Z[i * nz + n];
    }
    return 0;
}

/* TyreRegimes._margin: per wheel its load (on the road) or minus it (in the air), at state x and tau */
static void margins(const double *x, double W[][RC_M], double tau, int air, double *g) {
    double w[RC_M];
    int j, q, k;
    for (q = 0; q < RC_M; q++) w[q] = 0.0;
    for (j = 0; j <= RC_DEG; j++) {
        const double tj = pow(tau, j) / FACTORIAL[j];
        for (q = 0; q < RC_M; q++) w[q] += W[j][q] * tj;
    }
    for (k = 0; k < RC_NC; k++) {
        double a = 0.0, b = 0.0, L;
        for (j = 0; j < RC_N; j++) a += RC_TYRE_LX[k * RC_N + j] * x[j];
        for (q = 0; q < RC_M; q++) b += RC_TYRE_LW[k * RC_M + q] * w[q];
        L = RC_TYRE_W[k] + a + b;
        g[k] = (air >> k) & 1 ? -L : L;
    }
}

static double least(const double *g) {
    double v = g[0];
    int k;
    for (k = 1; k < RC_NC; k++)
        if (g[k] < v) v = g[k];
    return v;
}

/* TyreRegimes._rate: the time derivative of the margins at state x (tau of W) in regime air */
static void margin_rates(const double *x, double W[][RC_M], double tau, int air, double *dg) {
    const double *A = RC_REG_A + (size_t)air * RC_N * RC_N, *B = RC_REG_B + (size_t)air * RC_N * RC_MP;
    double w[RC_M], wd[RC_M], xd[RC_N];
    int i, j, q, k;
    for (q = 0; q < RC_M; q++) w[q] = wd[q] = 0.0;
    for (j = 0; j <= RC_DEG; j++) {
        const double tj = pow(tau, j) / FACTORIAL[j];
        for (q = 0; q < RC_M; q++) w[q] += W[j][q] * tj;
        if (j) {
            const double tj1 = pow(tau, j - 1) / FACTORIAL[j - 1];
            for (q = 0; q < RC_M; q++) wd[q] += W[j][q] * tj1;
        }
    }
    for (i = 0; i < RC_N; i++) {
        double v = B[i * RC_MP + RC_M]; /* the preload */
        for (j = 0; j < RC_N; j++) v += A[i * RC_N + j] * x[j];
        for (q = 0; q < RC_M; q++) v += B[i * RC_MP + q] * w[q];
        xd[i] = v;
    }
    for (k = 0; k < RC_NC; k++) {
        double v = 0.0;
        for (i = 0; i < RC_N; i++) v += RC_TYRE_LX[k * RC_N + i] * xd[i];
        for (q = 0; q < RC_M; q++) v += RC_TYRE_LW[k * RC_M + q] * wd[q];
        dg[k] = (air >> k) & 1 ? -v : v;
    }
}

/* tyre._cubic_min: the least value over s in [0, 1] of the cubic with values g0, g1 and slopes d0, d1 (per
   unit s) at its ends */
static double cubic_min(double g0, double d0, double g1, double d1) {
    const double c2 = 3 * (g1 - g0) - 2 * d0 - d1, c3 = 2 * (g0 - g1) + d0 + d1;
    const double a = 3 * c3, b = 2 * c2; /* the slope a s^2 + b s + d0 */
    double least = g0 < g1 ? g0 : g1, roots[2];
    int nr = 0, i;
    if (a != 0.0) {
        const double disc = b * b - 4 * a * d0;
        if (disc >= 0) {
            const double sq = sqrt(disc), qq = -0.5 * (b + (b >= 0 ? sq : -sq));
            if (qq != 0.0) roots[nr++] = qq / a, roots[nr++] = d0 / qq;
            else roots[nr++] = 0.0;
        }
    } else if (b != 0.0) {
        roots[nr++] = -d0 / b;
    }
    for (i = 0; i < nr; i++) {
        const double s = roots[i];
        if (s > 0.0 && s < 1.0) {
            const double v = g0 + s * (d0 + s * (c2 + s * c3));
            if (v < least) least = v;
        }
    }
    return least;
}

/* TyreRegimes._hidden_dip: a change of regime between the samples a and b (margins ga, gb non-negative, rates
   da, db) that neither sees; 1 with *at, xt, gt at a time where some margin is negative (the earliest of the
   wheels whose margin dips), 0 if none, negative on failure */
static int hidden_dip(rc_instance *c, int air, const double *x, double W[][RC_M], double a, const double *ga,
                      const double *da, double b, const double *gb, const double *db, double *at, double *xt,
                      double *gt) {
    const double dt = b - a;
    double xc[RC_N], gc[RC_NC], dc[RC_NC];
    int k, found = 0, it, i;
    for (k = 0; k < RC_NC; k++) {
        double lo = a, hi = b, flo = da[k], fhi = db[k];
        int side = 0;
        if (!(fmin(ga[k], gb[k]) < RC_DIP_GUARD * RC_TYRE_W[k] && da[k] < 0 && db[k] > 0)) continue;
        if (cubic_min(ga[k], da[k] * dt, gb[k], db[k] * dt) >= RC_DIP_SCREEN * RC_TYRE_W[k]) continue;
        for (it = 0; it < 200; it++) { /* the margin's least value: its rate's zero (Illinois regula falsi) */
            double t = (lo * fhi - hi * flo) / (fhi - flo), fc;
            int neg = 0;
            if (!(lo < t && t < hi)) t = 0.5 * (lo + hi);
            if (propagate_once(c, air, t, x, W, xc) != 0) return RC_STEP_MATRICES;
            margins(xc, W, t, air, gc);
            for (i = 0; i < RC_NC; i++) neg |= gc[i] < 0;
            if (neg) { /* inside the flight (or the touch): the event is before t */
                if (!found || t < *at) {
                    *at = t;
                    memcpy(xt, xc, sizeof xc);
                    memcpy(gt, gc, sizeof gc);
                }
                found = 1;
                break;
            }
            margin_rates(xc, W, t, air, dc);
            fc = dc[k];
            if (fc < 0) {
                lo = t, flo = fc;
                if (side == 1) fhi *= 0.5;
                side = 1;
            } else {
                hi = t, fhi = fc;
                if (side == -1) flo *= 0.5;
                side = -1;
            }
            if (hi - lo <= RC_TIME_TOL) break;
        }
    }
    return found;
}

/* the polynomial's coefficients about tau later (TyreRegimes' _shift) */
static void shift(double W[][RC_M], double tau) {
    double out[RC_DEG + 1][RC_M];
    int i, j, q;
    for (j = 0; j <= RC_DEG; j++)
        for (q = 0; q < RC_M; q++) {
            double v = 0.0;
            for (i = j; i <= RC_DEG; i++) v += W[i][q] * (pow(tau, i - j) / FACTORIAL[i - j]);
            out[j][q] = v;
        }
    memcpy(W, out, sizeof out);
}

/* TyreRegimes._locate: the first change of regime in (a, b] by Illinois regula falsi on the least margin;
   xb, gb: the state and margins at b on entry, just past the change on return; *at its time; cached: a is
   the step's sample sample_a */
static int locate(rc_instance *c, int air, const double *x, double W[][RC_M], double a, double b, double *xb,
                  double *gb, int cached, int sample_a, double *at) {
    double xa[RC_N], ga[RC_NC], xc[RC_N], gc[RC_NC], fa, fb;
    int side = 0, it;
    if (a > 0) {
        if (cached) {
            double s[RC_NS];
            const rc_regime_step *e = regime_step(c, air, sample_a, a);
            if (e == NULL) return RC_STEP_MATRICES;
            stacked(x, W, s);
            mat_vec_cm(RC_N, RC_NS, e->X, s, xa);
        } else if (propagate_once(c, air, a, x, W, xa) != 0) {
            return RC_STEP_MATRICES;
        }
        margins(xa, W, a, air, ga);
    } else {
        margins(x, W, 0.0, air, ga);
    }
    fa = least(ga);
    fb = least(gb);
    for (it = 0; it < 200; it++) {
        double t, fc;
        if (b - a <= RC_TIME_TOL || least(gb) >= -RC_LOAD_TOL) break; /* the true margin, not a halved one */
        t = fb != fa ? (a * fb - b * fa) / (fb - fa) : 0.5 * (a + b);
        if (!(a < t && t < b)) t = 0.5 * (a + b);
        if (propagate_once(c, air, t, x, W, xc) != 0) return RC_STEP_MATRICES;
        margins(xc, W, t, air, gc);
        fc = least(gc);
        if (fc < 0) {
            b = t, fb = fc;
            memcpy(xb, xc, sizeof xc);
            memcpy(gb, gc, sizeof gc);
            if (side == -1) fa *= 0.5;
            side = -1;
        } else {
            a = t, fa = fc;
            if (side == 1) fb *= 0.5;
            side = 1;
        }
    }
    *at = b;
    return RC_STEP_OK;
}

/* TyreRegimes.advance: x over h from the regime c->d.air for the input polynomial W (coefficients at the
   start), through every lift-off and touch-down on the way; the wheels' time in the air added to in_air */
static int advance(rc_instance *c, double *x, double W[][RC_M], double h, double *in_air) {
    rc_dynamic *d = &c->d;
    int air = d->air, events = 0, k;
    double t0 = 0.0, g0[RC_NC];
    /* the contact at the start, from the load there with this step's inputs: a wheel in tension leaves the
       road at once, a wheel in the air whose gap is closed lands at once (beyond the event location's
       tolerance: a wheel just landed or lifted by it stays so) */
    margins(x, W, 0.0, air, g0);
    for (k = 0; k < RC_NC; k++)
        if (g0[k] < -RC_LOAD_TOL) air ^= 1 << k, events++;
    for (;;) {
        const double rest = h - t0;
        const int whole = t0 == 0.0; /* the step's own sample times: cached matrices; after an event: one-off */
        const int checks = whole ? RC_CHECKS : (int)fmax(1.0, ceil(RC_CHECKS * rest / h - 1e-9));
        double s[RC_NS], g[RC_NC], xi[RC_N], prev = 0.0, tau = 0.0, b;
        double g_prev[RC_NC], x_prev[RC_N], d_prev[RC_NC], dr[RC_NC], xt[RC_N], gt[RC_NC];
        const rc_regime_step *e = NULL;
        int i, hit = 0, flip = 0, r, have_x = 0, have_xp = 1, have_dp = 0, dip = 0;
        if (whole) stacked(x, W, s);
        margins(x, W, 0.0, air, g_prev);
        memcpy(x_prev, x, sizeof x_prev);
        for (i = 1; i <= checks && !hit; i++) {
            int guard = 0;
            tau = i == checks ? rest : rest * i / checks;
            have_x = !whole;
            if (whole) { /* the loads first, from one small product; the state only where needed */
                double L[RC_NC];
                e = regime_step(c, air, i, tau);
                if (e == NULL) return c->regimes == NULL ? RC_STEP_MEMORY : RC_STEP_MATRICES;
                mat_vec_cm(RC_NC, RC_NS, e->L, s, L);
                for (k = 0; k < RC_NC; k++) {
                    const double load = RC_TYRE_W[k] + L[k];
                    g[k] = (air >> k) & 1 ? -load : load;
                }
            } else {
                if (propagate_once(c, air, tau, x, W, xi) != 0) return RC_STEP_MATRICES;
                margins(xi, W, tau, air, g);
            }
            for (k = 0; k < RC_NC; k++) hit |= g[k] < 0;
            if (hit) break;
            for (k = 0; k < RC_NC; k++) guard |= fmin(g[k], g_prev[k]) < RC_DIP_GUARD * RC_TYRE_W[k];
            if (guard) { /* a dip between the samples? (TyreRegimes._hidden_dip) */
                if (!have_x) mat_vec_cm(RC_N, RC_NS, e->X, s, xi), have_x = 1;
                if (!have_xp) {
                    const rc_regime_step *ep = regime_step(c, air, i - 1, prev);
                    if (ep == NULL) return RC_STEP_MATRICES;
                    mat_vec_cm(RC_N, RC_NS, ep->X, s, x_prev);
                }
                if (!have_dp) margin_rates(x_prev, W, prev, air, d_prev);
                margin_rates(xi, W, tau, air, dr);
                dip = hidden_dip(c, air, x, W, prev, g_prev, d_prev, tau, g, dr, &b, xt, gt);
                if (dip < 0) return dip;
                if (dip) { /* the change lies in (prev, b]: located there as any other */
                    tau = b;
                    memcpy(xi, xt, sizeof xt);
                    memcpy(g, gt, sizeof gt);
                    hit = 1;
                    break;
                }
            }
            prev = tau;
            memcpy(g_prev, g, sizeof g);
            if (have_x) memcpy(x_prev, xi, sizeof xi);
            have_xp = have_x;
            if (guard) memcpy(d_prev, dr, sizeof dr);
            have_dp = guard;
        }
        if (whole && !have_x) mat_vec_cm(RC_N, RC_NS, e->X, s, xi);
        if (!hit) {
            for (k = 0; k < RC_NC; k++)
                if ((air >> k) & 1) in_air[k] += rest;
            memcpy(x, xi, sizeof xi);
            d->air = air;
            d->tyre_events += events;
            return RC_STEP_OK;
        }
        r = locate(c, air, x, W, prev, tau, xi, g, whole, i - 1, &b); /* prev: the step's sample i - 1 */
        if (r != RC_STEP_OK) return r;
        for (k = 0; k < RC_NC; k++) {
            if ((air >> k) & 1) in_air[k] += b;
            if (g[k] < 0) flip |= 1 << k, events++;
        }
        air ^= flip;
        memcpy(x, xi, sizeof xi);
        shift(W, b);
        t0 += b;
        if (events > RC_MAX_EVENTS) return RC_STEP_EVENTS;
        if (h - t0 <= RC_TIME_TOL) {
            for (k = 0; k < RC_NC; k++)
                if ((air >> k) & 1) in_air[k] += h - t0;
            d->air = air;
            d->tyre_events += events;
            return RC_STEP_OK;
        }
    }
}

/* UnilateralTyreStepper.step after the linear step from the start buffer z (into nxt) with the matrices
   of cache entry idx: that step stands while every wheel is on the road and every sampled load is
   positive (bit for bit the linear tyre); else the step is taken again through the regimes */
static int tyre_step(rc_instance *c, int idx, const double *z, double *nxt, double h) {
    const rc_matrices *e = &c->cache[idx];
    const int m = RC_M, k = RC_K;
    double W[RC_DEG + 1][RC_M], x[RC_N], in_air[RC_NC];
    int j, q, r;
    if (!c->d.air) {
        double loads[(RC_CHECKS + 1) * RC_NC];
        int low = 0, near = 0;
        mat_vec_cm((RC_CHECKS + 1) * RC_NC, RC_NZ, e->P, z, loads);
        for (r = 0; r < (RC_CHECKS + 1) * RC_NC; r++) near |= loads[r] < (RC_DIP_GUARD - 1.0) * RC_TYRE_W[r % RC_NC];
        if (!near) return RC_STEP_OK; /* every load well clear of zero: one comparison per load */
        for (r = 0; r < RC_NC; r++) low |= loads[r] < -RC_TYRE_W[r] - RC_LOAD_TOL; /* the start: as advance */
        for (r = RC_NC; r < (RC_CHECKS + 1) * RC_NC; r++) low |= loads[r] < -RC_TYRE_W[r % RC_NC];
        if (!low) { /* UnilateralTyreStepper._dip_suspected: the cubic screen on the road */
            double rates[(RC_CHECKS + 1) * RC_NC];
            const double dt = h / RC_CHECKS;
            int i2, w2, suspect = 0;
            mat_vec_cm((RC_CHECKS + 1) * RC_NC, RC_NZ, e->Pd, z, rates);
            for (w2 = 0; w2 < RC_NC && !suspect; w2++)
                for (i2 = 0; i2 < RC_CHECKS && !suspect; i2++) {
                    const double L0 = RC_TYRE_W[w2] + loads[i2 * RC_NC + w2], L1 = RC_TYRE_W[w2] + loads[(i2 + 1) * RC_NC + w2];
                    const double R0 = rates[i2 * RC_NC + w2], R1 = rates[(i2 + 1) * RC_NC + w2];
                    if (fmin(L0, L1) < RC_DIP_GUARD * RC_TYRE_W[w2] && R0 < 0 && R1 > 0)
                        suspect = cubic_min(L0, R0 * dt, L1, R1 * dt) < RC_DIP_SCREEN * RC_TYRE_W[w2];
                }
            if (!suspect) return RC_STEP_OK;
        }
    }
    for (j = 0; j <= RC_DEG; j++) /* the stepper inputs' derivatives at the start: W_j [u_k, u_prev] */
        for (q = 0; q < m; q++) {
            const double *row = e->Wm + ((size_t)j * m + q) * 2 * k;
            double v = 0.0;
            for (r = 0; r < k; r++) v += row[r] * z[RC_N + k + r];
            for (r = 0; r < k; r++) v += row[k + r] * z[RC_N + r];
            W[j][q] = v;
        }
    memcpy(x, z, sizeof x);
    for (r = 0; r < RC_NC; r++) in_air[r] = 0.0;
    r = advance(c, x, W, h, in_air);
    if (r != RC_STEP_OK) return r;
    memcpy(nxt, x, sizeof x);
    for (r = 0; r < RC_NC; r++) c->d.air_time[r] = c->d.air_time[r] + in_air[r];
    return RC_STEP_OK;
}
#endif /* RC_TYRES */

static int step_setup(rc_instance *c, double t, double h) {
    rc_dynamic *d = &c->d;
    double hp = 0.0;
    int hp_none = 1, idx;
    if (RC_HERMITE && d->has_prev && fabs(t - d->t_next) <= 1e-9 * fmax(1.0, fabs(t))) {
        hp = d->h;
        hp_none = 0;
        if (!(hp > 0)) {
            hp_none = 1;
        } else if (fabs(hp - h) <= 1e-9 * h) {
            hp = h;
        } else { /* a cache key that rounding noise does not change */
            char buf[40];
            snprintf(buf, sizeof buf, "%.12g", hp);
            hp = strtod(buf, NULL);
        }
    }
    idx = matrices(c, h, hp, hp_none);
    if (idx < 0) return -1;
    if (hp_none) memset(d->z[d->cur] + RC_N, 0, sizeof(double) * RC_K); /* no history */
    if (!RC_HERMITE || (!hp_none && hp == h)) {
        c->steady = idx;
        d->armed = 1;
        d->fast_h = h;
    } else {
        d->armed = 0;
    }
    d->h = h;
    d->has_h = 1;
    d->has_prev = 1;
    c->setup = idx;
    d->has_setup = 1;
    d->setup_h = h;
    d->setup_hp = hp;
    d->setup_hp_none = hp_none;
    d->setup_end = t + h;
    return idx;
}

/* ExactLinearStepper.step: advance from t to t + h with the inputs u at t */
static int linear_step(rc_instance *c, double t, double h) {
    rc_dynamic *d = &c->d;
    double *cur = d->z[d->cur], *nxt = d->z[1 - d->cur];
    int idx;
    memcpy(cur + RC_N + RC_K, d->u, sizeof(double) * RC_K);
    if (d->armed && h == d->fast_h && -1e-9 <= t - d->t_next && t - d->t_next <= 1e-9) {
        idx = c->steady;
    } else {
        idx = step_setup(c, t, h);
        if (idx < 0) return -1;
    }
    mat_vec_cm(RC_N, RC_NZ, c->cache[idx].Mx, cur, nxt);
    memcpy(nxt + RC_N, cur + RC_N + RC_K, sizeof(double) * RC_K); /* u_prev <- u_k */
    memcpy(nxt + RC_N + RC_K, cur + RC_N + RC_K, sizeof(double) * RC_K);
#ifdef RC_TYRES
    {
        int r = tyre_step(c, idx, cur, nxt, h);
        if (r != 0) return r;
    }
#endif
    d->cur = 1 - d->cur;
    d->t_next = t + h;
    return 0;
}

/* the matrices a restored state refers to */
static int relink_matrices(rc_instance *c) {
    rc_dynamic *d = &c->d;
    c->steady = c->setup = -1;
    if (d->armed) {
        c->steady = matrices(c, d->fast_h, d->fast_h, !RC_HERMITE);
        if (c->steady < 0) return -1;
    }
    if (d->has_setup) {
        c->setup = matrices(c, d->setup_h, d->setup_hp, d->setup_hp_none);
        if (c->setup < 0) return -1;
    }
    return 0;
}

/* xu = [x, u]: u the inputs as set, or extrapolated to the end of the last step when read after it */
static void build_xu(rc_instance *c) {
    rc_dynamic *d = &c->d;
    memcpy(c->xu, d->z[d->cur], sizeof(double) * RC_N);
    if (d->after_step && d->has_setup) {
        int idx = (d->t_next == d->setup_end || c->steady < 0) ? c->setup : c->steady;
        mat_vec_cm(RC_K, RC_NZ, c->cache[idx].Ez, d->z[1 - d->cur], c->xu + RC_N);
    } else {
        memcpy(c->xu + RC_N, d->u, sizeof(double) * RC_K);
    }
}

#endif /* RC_LINEAR */

/* --- road (ridecomfort_core.road, operation for operation) --------------------------------------- */

#ifdef RC_ROAD

static double py_mod(double x, double p) { /* Python's float x % p */
    double r = fmod(x, p);
    if (r != 0.0) {
        if ((p < 0) != (r < 0)) r += p;
    } else {
        r = copysign(0.0, p);
    }
    return r;
}

static void piece(const rc_profile *p, int i, double s, double h, double *z, double *dz) {
    double z0 = p->z[i], z1 = p->z[i + 1];
    if (!p->cubic) {
        *z = z0 + (z1 - z0) * s;
        *dz = (z1 - z0) / h;
    } else {
        double m0 = p->m[i] * h, m1 = p->m[i + 1] * h, s2 = s * s, s3 = s2 * s;
        *z = (2 * s3 - 3 * s2 + 1) * z0 + (s3 - 2 * s2 + s) * m0 + (3 * s2 - 2 * s3) * z1 + (s3 - s2) * m1;
        *dz = ((6 * s2 - 6 * s) * (z0 - z1) + (3 * s2 - 4 * s + 1) * m0 + (3 * s2 - 2 * s) * m1) / h;
    }
}

/* SpatialProfile.at: (z, dz/dx) at road distance x */
static void profile_at(const rc_profile *p, double x, double *z, double *dz) {
    double u;
    int i;
    if (!p->table) {
        double s = x - p->position, a;
        if (s < 0.0 || s > p->length) {
            *z = 0.0, *dz = 0.0;
            return;
        }
        a = p->k * s;
        *z = p->height * sin(a);
        *dz = p->height * p->k * cos(a);
        return;
    }
    if (p->periodic) {
        u = py_mod(x - p->x0, p->period) / p->dx;
    } else {
        if (x <= p->x0) {
            *z = p->z[0], *dz = 0.0;
            return;
        }
        if (x >= p->x1) {
            *z = p->z[p->n_intervals], *dz = 0.0;
            return;
        }
        if (p->uniform) {
            u = (x - p->x0) / p->dx;
        } else { /* searchsorted(x, side="right") - 1 */
            int lo = 0, hi = p->n_intervals + 1;
            while (lo < hi) {
                int mid = (lo + hi) / 2;
                if (p->x[mid] <= x) lo = mid + 1;
                else hi = mid;
            }
            i = lo - 1;
            piece(p, i, (x - p->x[i]) / (p->x[i + 1] - p->x[i]), p->x[i + 1] - p->x[i], z, dz);
            return;
        }
    }
    i = (int)u;
    if (i >= p->n_intervals) i = p->n_intervals - 1;
    piece(p, i, u - i, p->dx, z, dz);
}

/* one cubic coefficient row of ridecomfort_core.road._cubic_coefficients, evaluated at s */
static void fused_at(const rc_profile *p, int i, double s, double v, double *z, double *rate) {
    double h = p->dx, z0 = p->z[i], z1 = p->z[i + 1];
    double m0 = p->m[i] * h, m1 = p->m[i + 1] * h;
    double a0 = z0, a1 = m0, a2 = 3 * (z1 - z0) - 2 * m0 - m1, a3 = 2 * (z0 - z1) + m0 + m1;
    *z = a0 + s * (a1 + s * (a2 + s * a3));
    *rate = v * (a1 + s * (2 * a2 + 3 * s * a3)) / h;
}

static void road_window(const rc_road *r, double x, double *w, double *dw) {
    double u = (x - r->start_position) / r->fade_in;
    if (u <= 0.0) {
        *w = 0.0, *dw = 0.0;
    } else if (u >= 1.0) {
        *w = 1.0, *dw = 0.0;
    } else {
        *w = u * u * (3.0 - 2.0 * u);
        *dw = 6.0 * u * (1.0 - u) / r->fade_in;
    }
}

static void time_signal(const rc_road *r, double t, int right, double *z, double *v) {
    if (r->mode == RC_HARMONIC) {
        double a = r->w * t + (right ? r->pr : 0.0);
        *z = r->amplitude * sin(a);
        *v = r->amplitude * r->w * cos(a);
        return;
    }
    { /* sweep */
        double T = r->duration, phi, f;
        if (t < 0.0) {
            *z = 0.0, *v = 0.0;
            return;
        }
        if (t >= T) {
            phi = r->phi_end + 2 * M_PI * r->f1 * (t - T);
            f = r->f1;
        } else if (!r->log_law) {
            phi = 2 * M_PI * (r->f0 * t + 0.5 * (r->f1 - r->f0) * t * t / T);
            f = r->f0 + (r->f1 - r->f0) * t / T;
        } else {
            double e = exp(r->r * t / T);
            phi = 2 * M_PI * r->f0 * T / r->r * (e - 1.0);
            f = r->f0 * e;
        }
        *z = r->amplitude * sin(phi);
        *v = r->amplitude * 2 * M_PI * f * cos(phi);
    }
}

/* RoadInput.values(t): z_fl, z_fr, z_rl, z_rr, v_fl, v_fr, v_rl, v_rr */
static void road_values(const rc_road *r, double t, double *y) {
    if (r->mode != RC_PROFILE) {
        double tr = t - r->rear_delay;
        time_signal(r, t, 0, &y[0], &y[4]);
        time_signal(r, t, 1, &y[1], &y[5]);
        time_signal(r, tr, 0, &y[2], &y[6]);
        time_signal(r, tr, 1, &y[3], &y[7]);
        return;
    }
    {
        double v = r->speed, xf = r->start_position + v * t, xr = xf - r->wheelbase;
        if (r->fused) {
            const rc_profile *p = &r->left;
            double xs[2];
            int a;
            xs[0] = xf, xs[1] = xr;
            for (a = 0; a < 2; a++) {
                double u = py_mod(xs[a] - p->x0, p->period) / p->dx, s;
                int i = (int)u;
                if (i >= p->n_intervals) i = p->n_intervals - 1;
                s = u - i;
                fused_at(&r->left, i, s, v, &y[2 * a], &y[4 + 2 * a]);
                fused_at(&r->right, i, s, v, &y[2 * a + 1], &y[4 + 2 * a + 1]);
            }
        } else {
            double s[4];
            profile_at(&r->left, xf, &y[0], &s[0]);
            profile_at(&r->right, xf, &y[1], &s[1]);
            profile_at(&r->left, xr, &y[2], &s[2]);
            profile_at(&r->right, xr, &y[3], &s[3]);
            y[4] = v * s[0], y[5] = v * s[1], y[6] = v * s[2], y[7] = v * s[3];
        }
        if (r->fade_in != 0.0) {
            double wf, dwf, wr, dwr;
            road_window(r, xf, &wf, &dwf);
            road_window(r, xf - r->wheelbase, &wr, &dwr);
            y[4] = wf * y[4] + v * dwf * y[0];
            y[5] = wf * y[5] + v * dwf * y[1];
            y[6] = wr * y[6] + v * dwr * y[2];
            y[7] = wr * y[7] + v * dwr * y[3];
            y[0] = wf * y[0], y[1] = wf * y[1], y[2] = wr * y[2], y[3] = wr * y[3];
        }
    }
}

#endif /* RC_ROAD */

/* --- instance helpers ------------------------------------------------------------------------------ */

static void reset_dynamic(rc_instance *c) {
    int i;
    memset(&c->d, 0, sizeof c->d);
    c->error_noted = 0;
    for (i = 0; i < RC_N_VARIABLES; i++)
        if (RC_VARIABLES[i].causality == RC_INPUT) c->d.u[RC_VARIABLES[i].slot] = RC_VARIABLES[i].real_value;
    c->y_valid = 0;
#ifdef RC_LINEAR
    memset(c->lifted, 0, sizeof c->lifted);
    c->d.t_next = NAN; /* comparisons with NaN are false: the first step takes the setup path */
    c->steady = c->setup = -1;
#endif
}

static void overflow(rc_instance *c) {
    char msg[RC_MSG];
    if (c->d.failed) return;
    snprintf(msg, sizeof msg,
             "outputs at t = %.17g s: the model's outputs are no longer finite (overflow): inputs or "
             "parameters far outside the model's range",
             c->d.time);
    rc_fail(c, msg);
}

#ifdef RC_LINEAR
/* y = C [x, u] + y0 of one row */
static double affine_row(const rc_instance *c, int slot) {
    const double *row = RC_CY + (size_t)slot * (RC_N + RC_K);
    double y = 0.0;
    int j;
    for (j = 0; j < RC_N + RC_K; j++) y += row[j] * c->xu[j];
    return y + RC_Y0[slot];
}

#ifdef RC_TYRES
/* the linear tyres' total loads at xu (TyreRegimes.loads; summed as affine_row, so that a wheel in the air
   carries exactly 0) */
static void tyre_loads(rc_instance *c) {
    int k, j;
    for (k = 0; k < RC_NC; k++) {
        double v = 0.0;
        for (j = 0; j < RC_N; j++) v += RC_TYRE_LX[k * RC_N + j] * c->xu[j];
        for (j = 0; j < RC_K; j++) v += RC_TYRE_LU[k * RC_K + j] * c->xu[RC_N + j];
        c->air_load[k] = v + RC_TYRE_W[k];
    }
}
#endif

/* indicator k's source went negative (value v) for the first time: a warning (a linear tyre pulling on the
   road) */
static void indicator_fired(rc_instance *c, int k, double v) {
    const rc_indicator *ind = &RC_INDICATORS[k];
    c->lifted[k] = 1;
    rc_log(c, fmi2Warning, "logStatusWarning", "%s at t = %.6g s, %s %.6g%s", ind->what, c->d.time, ind->quantity, v,
           ind->rest);
}
#endif

/* output row `slot` (port order) at the instance's time */
static double output_value(rc_instance *c, int slot) {
    double y;
    if (!c->d.initialised && !c->d.in_init) return 0.0; /* before initialisation: nothing to compute yet */
#ifdef RC_LINEAR
    {
        int k;
        if (!c->y_valid) {
            build_xu(c);
            c->y_valid = 1;
            for (k = 0; k < RC_N_INDICATORS; k++) { /* the outputs' warnings, as the Python engine gives them */
                double v = affine_row(c, RC_INDICATORS[k].src);
                if (v < 0.0 && !c->lifted[k]) indicator_fired(c, k, v);
            }
#ifdef RC_TYRES
            if (c->d.air) tyre_loads(c);
#endif
        }
        for (k = 0; k < RC_N_INDICATORS; k++)
            if (RC_INDICATORS[k].out == slot) return affine_row(c, RC_INDICATORS[k].src) < 0.0 ? 1.0 : 0.0;
#ifdef RC_TYRES
        for (k = 0; k < RC_NC; k++) { /* the contact state, not a row of the linear model */
            if (RC_TYRE_FLAG[k] == slot) return (c->d.air >> k) & 1 ? 1.0 : 0.0;
            if (RC_TYRE_AIR[k] == slot) return c->d.air_time[k];
        }
#endif
        y = affine_row(c, slot);
#ifdef RC_TYRES
        if (c->d.air) /* a wheel in the air: the linear tyre's force taken off again (TyreContacts.force_y) */
            for (k = 0; k < RC_NC; k++)
                if ((c->d.air >> k) & 1) y -= RC_TYRE_FY[slot * RC_NC + k] * c->air_load[k];
#endif
    }
#elif defined(RC_EVALUATOR)
    if (!c->y_valid) {
        ev_outputs(&c->d.ev, c->y);
        c->y_valid = 1;
    }
    y = c->y[slot];
#else
    if (!c->y_valid) {
        road_values(&c->road, c->d.time, c->y);
        c->y_valid = 1;
    }
    y = c->y[slot];
#endif
    if (!isfinite(y)) overflow(c);
    return y;
}

static int check_vr(rc_instance *c, fmi2ValueReference vr, int type, const char *call) {
    static const char *names[] = {"Real", "Integer", "Boolean", "String"};
    if (vr >= RC_N_VARIABLES || RC_VARIABLES[vr].type != type) {
        char msg[RC_MSG];
        snprintf(msg, sizeof msg, "%s(%u): value reference %u is not a %s variable of this FMU", call, vr, vr,
                 names[type]);
        rc_fail(c, msg);
        return 0;
    }
    return 1;
}

/* a value for a fixed parameter: its exported value is accepted before initialisation, any other refused */
static fmi2Status set_parameter(rc_instance *c, fmi2ValueReference vr, const char *call, int same,
                                const char *given) {
    const rc_variable *v = &RC_VARIABLES[vr];
    char msg[RC_MSG];
    if (v->causality == RC_OUTPUT) {
        snprintf(msg, sizeof msg, "%s(%s): %s is an output and cannot be set", call, v->name, v->name);
        return rc_fail(c, msg);
    }
    if (c->d.initialised) {
        snprintf(msg, sizeof msg,
                 "%s(%s): parameter %s is fixed and cannot be changed after initialisation (reset first)", call,
                 v->name, v->name);
        return rc_fail(c, msg);
    }
    if (same) return fmi2OK;
    snprintf(msg, sizeof msg,
             "%s(%s): parameter %s = %s refused: this standalone FMU was exported with %s = %s%s%s, fixed at "
             "export; export it for the value you need: %s",
             call, v->name, v->name, given, v->name, v->text, v->unit[0] ? " " : "", v->unit, RC_REEXPORT);
    return rc_fail(c, msg);
}

/* --- the road table (resources/rc_road_table.bin) --------------------------------------------------- */

#ifdef RC_ROAD

/* the folder a resource location names: file:///p, file:/p, file://localhost/p (every %XX decoded), or
   a plain path; 0 on success */
static int resource_folder(const char *uri, char *out, size_t n) {
    const char *p = uri;
    size_t j = 0;
    if (uri == NULL || !*uri) return -1;
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file:///", 8) == 0) p += 7;
    else if (strncmp(p, "file://", 7) == 0) return -1; /* a remote host */
    else if (strncmp(p, "file:/", 6) == 0) p += 5;
#ifdef _WIN32
    if (p[0] == '/' && p[1] && p[2] == ':') p++; /* /C:/... */
#endif
    for (; *p && j + 1 < n; p++) {
        int hi, lo;
        if (*p == '%' && p[1] && p[2] && sscanf(p + 1, "%1x%1x", &hi, &lo) == 2) {
            out[j++] = (char)(hi * 16 + lo);
            p += 2;
        } else {
            out[j++] = *p;
        }
    }
    out[j] = 0;
    return *p ? -1 : 0;
}

/* FNV-1a over 64-bit words (the generator computes the same) */
static unsigned long long fnv1a(const double *v, size_t n) {
    unsigned long long h = 1469598103934665603ULL, w;
    size_t i;
    for (i = 0; i < n; i++) {
        memcpy(&w, &v[i], sizeof w);
        h = (h ^ w) * 1099511628211ULL;
    }
    return h;
}

/* read the table into c->table and point the profiles at it; 0 on success (else logged) */
static int load_table(rc_instance *c, const char *location) {
    char folder[4096], path[4200];
    FILE *f;
    size_t n = (size_t)RC_TABLE_DOUBLES, got;
    c->road = RC_ROAD_MODEL;
    if (n == 0) return 0;
    if (resource_folder(location, folder, sizeof folder) != 0) {
        rc_cannot_start(c,
               "fmi2Instantiate: the resource location %s is not a local folder (the road table is in "
               "resources/rc_road_table.bin)",
               location ? location : "(null)");
        return -1;
    }
    snprintf(path, sizeof path, "%s%src_road_table.bin", folder,
             folder[0] && folder[strlen(folder) - 1] != '/' ? "/" : "");
    c->table = malloc(sizeof(double) * n);
    f = fopen(path, "rb");
    if (c->table == NULL || f == NULL) {
        rc_cannot_start(c, "fmi2Instantiate: cannot read the road table %s", path);
        if (f) fclose(f);
        return -1;
    }
    got = fread(c->table, sizeof(double), n, f);
    if (got != n || fgetc(f) != EOF || fnv1a(c->table, n) != RC_TABLE_FNV) {
        fclose(f);
        rc_cannot_start(c,
               "fmi2Instantiate: the road table %s is not this FMU's (%lu doubles and their FNV-1a hash expected)",
               path, (unsigned long)n);
        return -1;
    }
    fclose(f);
    {
        rc_profile *p[2];
        int i;
        p[0] = &c->road.left, p[1] = &c->road.right;
        for (i = 0; i < 2; i++) {
            if (!p[i]->table) continue;
            p[i]->x = c->table + p[i]->x_at;
            p[i]->z = c->table + p[i]->z_at;
            p[i]->m = p[i]->m_at >= 0 ? c->table + p[i]->m_at : NULL;
        }
    }
    return 0;
}

#endif /* RC_ROAD */

/* --- FMI 2.0 functions ----------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]) {
    (void)n, (void)categories;
    if (rc_bad_instance(c)) return fmi2Error;
    ((rc_instance *)c)->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    rc_instance *c;
    (void)visible, (void)fmuResourceLocation; /* read by the road only */
    if (functions == NULL) return NULL;
    c = calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    c->logger = functions->logger;
    c->env = functions->componentEnvironment;
    c->logging_on = loggingOn;
    {
        const char *nm = instanceName ? instanceName : "";
        c->name = malloc(strlen(nm) + 1);
        if (c->name != NULL) memcpy(c->name, nm, strlen(nm) + 1);
    }
    if (fmuType != fmi2CoSimulation) {
        rc_cannot_start(c, "fmi2Instantiate: %s is a co-simulation FMU only", RC_MODEL_NAME);
        goto fail;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, RC_GUID) != 0) {
        rc_cannot_start(c, "fmi2Instantiate: GUID %s does not match this FMU's %s", fmuGUID ? fmuGUID : "(null)",
                        RC_GUID);
        goto fail;
    }
#ifdef RC_LINEAR
    {
        const int nb = RC_NB_MAX;
        c->cache = calloc(RC_CACHE, sizeof(rc_matrices));
        c->work = malloc(sizeof(double) * 9 * nb * nb);
        if (c->cache == NULL || c->work == NULL) {
            rc_cannot_start(c, "fmi2Instantiate: out of memory");
            goto fail;
        }
    }
#endif
#ifdef RC_ROAD
    if (load_table(c, fmuResourceLocation) != 0) goto fail;
#endif
    if (c->name == NULL) goto fail;
    reset_dynamic(c);
    return c;
fail:
#ifdef RC_LINEAR
    free(c->cache);
    free(c->work);
#endif
#ifdef RC_TYRES
    free(c->regimes);
#endif
#ifdef RC_ROAD
    free(c->table);
#endif
    free(c->name);
    free(c);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c) {
    rc_instance *i = c;
    if (i == NULL) return;
#ifdef RC_ROAD
    free(i->table);
#endif
#ifdef RC_LINEAR
    free(i->cache);
    free(i->work);
#endif
#ifdef RC_TYRES
    free(i->regimes);
#endif
    free(i->name);
    free(i);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    rc_instance *i = c;
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (rc_bad_instance(c)) return fmi2Error;
    if (!isfinite(startTime)) {
        char msg[RC_MSG];
        snprintf(msg, sizeof msg, "fmi2SetupExperiment: start time %g is not a finite number of seconds", startTime);
        return rc_fail(i, msg);
    }
    i->d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (rc_bad_instance(c)) return fmi2Error;
    ((rc_instance *)c)->d.in_init = 1;
    ((rc_instance *)c)->y_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    rc_instance *i = c;
    if (rc_bad_instance(c)) return fmi2Error;
    i->d.in_init = 0;
    i->d.initialised = 1;
    i->y_valid = 0;
    if (i->d.failed) { /* a master that ignored the refused fmi2Set* (Ecos does) learns it here */
        char first[RC_MSG / 2];
        size_t n = strcspn(i->d.failed_msg, "\n");
        snprintf(first, sizeof first, "%.*s", (int)(n < sizeof first - 1 ? n : sizeof first - 1), i->d.failed_msg);
        i->error_noted = 1;
        rc_cannot_start(i,
                        "fmi2ExitInitializationMode refused: the instance is in the error state after: %s (fmi2Reset "
                        "to start again; every Real output reads NaN until then)",
                        first);
        return fmi2OK; /* fmi2Error from the first step on (the header: libcosim) */
    }
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { return rc_bad_instance(c) ? fmi2Error : fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    if (rc_bad_instance(c)) return fmi2Error;
    reset_dynamic(c);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    rc_instance *i = c;
    size_t k;
    fmi2Status status = fmi2OK;
    if (rc_bad_instance(c)) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        const rc_variable *v;
        if (!check_vr(i, vr[k], RC_REAL, "fmi2GetReal")) {
            value[k] = 0.0;
            status = fmi2Error;
            continue;
        }
        v = &RC_VARIABLES[vr[k]];
        if (v->causality == RC_OUTPUT && i->d.failed) { /* never a plausible number after an error */
            value[k] = NAN;
            status = rc_error_state(i, "fmi2GetReal", NAN);
        } else if (v->causality == RC_OUTPUT) {
            value[k] = output_value(i, v->slot);
        } else if (v->causality == RC_INPUT) {
            value[k] = i->d.u[v->slot];
        } else {
            value[k] = v->real_value;
        }
    }
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    if (rc_bad_instance(c)) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (!check_vr(c, vr[k], RC_INTEGER, "fmi2GetInteger")) {
            value[k] = 0, status = fmi2Error;
            continue;
        }
        value[k] = RC_VARIABLES[vr[k]].causality == RC_OUTPUT ? (fmi2Integer)output_value(c, RC_VARIABLES[vr[k]].slot)
                                                               : RC_VARIABLES[vr[k]].int_value;
    }
    return status;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    if (rc_bad_instance(c)) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (!check_vr(c, vr[k], RC_BOOLEAN, "fmi2GetBoolean")) {
            value[k] = fmi2False, status = fmi2Error;
            continue;
        }
        if (RC_VARIABLES[vr[k]].causality == RC_OUTPUT)
            value[k] = output_value(c, RC_VARIABLES[vr[k]].slot) != 0.0 ? fmi2True : fmi2False;
        else
            value[k] = RC_VARIABLES[vr[k]].int_value ? fmi2True : fmi2False;
    }
    return status;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    if (rc_bad_instance(c)) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (!check_vr(c, vr[k], RC_STRING, "fmi2GetString")) {
            value[k] = "", status = fmi2Error;
            continue;
        }
        value[k] = RC_VARIABLES[vr[k]].string_value;
    }
    return status;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    rc_instance *i = c;
    size_t k;
    fmi2Status status = fmi2OK;
    if (rc_bad_instance(c)) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        const rc_variable *v;
        char msg[RC_MSG];
        if (!check_vr(i, vr[k], RC_REAL, "fmi2SetReal")) {
            status = fmi2Error;
            continue;
        }
        v = &RC_VARIABLES[vr[k]];
        if (v->causality == RC_INPUT) {
            if (!isfinite(value[k])) {
                snprintf(msg, sizeof msg, "fmi2SetReal(%s): input %s = %g is not a finite number of %s", v->name,
                         v->name, value[k], v->unit);
                status = rc_fail(i, msg);
                continue;
            }
            i->d.u[v->slot] = value[k];
            i->d.after_step = 0;
            i->y_valid = 0;
        } else {
            char given[40];
            snprintf(given, sizeof given, "%.17g", value[k]);
            if (set_parameter(i, vr[k], "fmi2SetReal", value[k] == v->real_value, given) != fmi2OK)
                status = fmi2Error;
        }
    }
    return status;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    if (rc_bad_instance(c)) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        char given[24];
        if (!check_vr(c, vr[k], RC_INTEGER, "fmi2SetInteger")) {
            status = fmi2Error;
            continue;
        }
        snprintf(given, sizeof given, "%d", value[k]);
        if (set_parameter(c, vr[k], "fmi2SetInteger", value[k] == RC_VARIABLES[vr[k]].int_value, given) != fmi2OK)
            status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    if (rc_bad_instance(c)) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (!check_vr(c, vr[k], RC_BOOLEAN, "fmi2SetBoolean")) {
            status = fmi2Error;
            continue;
        }
        if (set_parameter(c, vr[k], "fmi2SetBoolean", (value[k] != 0) == (RC_VARIABLES[vr[k]].int_value != 0),
                          value[k] ? "true" : "false") != fmi2OK)
            status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    if (rc_bad_instance(c)) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        char given[RC_MSG / 3];
        const char *s = value[k] ? value[k] : "";
        if (!check_vr(c, vr[k], RC_STRING, "fmi2SetString")) {
            status = fmi2Error;
            continue;
        }
        snprintf(given, sizeof given, "'%s'", s);
        if (set_parameter(c, vr[k], "fmi2SetString", strcmp(s, RC_VARIABLES[vr[k]].string_value) == 0, given) !=
            fmi2OK)
            status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    rc_instance *i = c;
    char msg[RC_MSG];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (rc_bad_instance(c)) return fmi2Error;
    i->d.stepped = 1;
    if (i->d.failed) return rc_error_state(i, "doStep", t);
    if (!(isfinite(h) && h > 0)) {
        rc_log(i, fmi2Error, "logStatusError",
               "doStep refused: communication step size must be a positive finite number of seconds, got %g", h);
        return fmi2Discard;
    }
    if (!isfinite(t)) {
        rc_log(i, fmi2Error, "logStatusError", "doStep refused: current time %g is not finite", t);
        return fmi2Discard;
    }
    if (!i->d.initialised) {
        rc_log(i, fmi2Error, "logStatusError", "doStep refused: call fmi2ExitInitializationMode first");
        return fmi2Discard;
    }
#ifdef RC_LINEAR
    switch (linear_step(i, t, h)) {
    case 0:
        break;
#ifdef RC_TYRES
    case RC_STEP_EVENTS:
        snprintf(msg, sizeof msg,
                 "doStep at t = %.17g s: the tyres changed contact more than %d times within one step of %g s (a "
                 "wheel grazing the road?): take a shorter step",
                 t, RC_MAX_EVENTS, h);
        return rc_fail(i, msg);
    case RC_STEP_MEMORY:
        snprintf(msg, sizeof msg, "doStep at t = %.17g s: out of memory for the tyres' step matrices", t);
        return rc_fail(i, msg);
#endif
    default:
        snprintf(msg, sizeof msg, "doStep at t = %.17g s: the step matrices for h = %.17g s cannot be computed", t,
                 h);
        return rc_fail(i, msg);
    }
#else
    (void)msg;
#endif
#ifdef RC_EVALUATOR
    ev_step(&i->d.ev, i->d.u, t);
#endif
    i->d.time = t + h;
    i->d.after_step = 1;
    i->y_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    rc_log(c, fmi2Error, "logStatusError", "fmi2CancelStep: steps are never asynchronous here");
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component c, const char *call) {
    rc_log(c, fmi2Discard, "logStatusDiscard", "%s: no asynchronous step status to report", call);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetStringStatus");
}

static fmi2Status unsupported(fmi2Component c, const char *call) {
    if (rc_bad_instance(c)) return fmi2Error;
    rc_log(c, fmi2Error, "logStatusError", "%s is not supported by this FMU (see its model description)", call);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

/* --- FMU state ----------------------------------------------------------------------------------------- */

typedef struct {
    char magic[32];
    char guid[64];
    unsigned long size;
    rc_dynamic d;
} rc_saved;

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    rc_instance *i = c;
    rc_saved *s;
    if (rc_bad_instance(c) || state == NULL) return fmi2Error;
    s = *state != NULL ? *state : calloc(1, sizeof *s);
    if (s == NULL) return rc_fail(i, "fmi2GetFMUstate: out of memory");
    memset(s, 0, sizeof *s);
    snprintf(s->magic, sizeof s->magic, "%s", RC_STATE_MAGIC);
    snprintf(s->guid, sizeof s->guid, "%s", RC_GUID);
    s->size = sizeof(rc_dynamic);
    s->d = i->d;
    *state = s;
    return fmi2OK;
}

static fmi2Status restore(rc_instance *i, const rc_saved *s, const char *call) {
    char msg[RC_MSG];
    if (s == NULL) {
        snprintf(msg, sizeof msg, "%s: no FMU state given", call);
        return rc_fail(i, msg);
    }
    if (strncmp(s->magic, RC_STATE_MAGIC, sizeof s->magic) != 0) {
        snprintf(msg, sizeof msg, "%s: not an FMU state of this FMU (expected format %s)", call, RC_STATE_MAGIC);
        return rc_fail(i, msg);
    }
    if (strncmp(s->guid, RC_GUID, sizeof s->guid) != 0 || s->size != sizeof(rc_dynamic)) {
        snprintf(msg, sizeof msg, "%s: the FMU state belongs to another FMU or export (GUID %.40s, this one %s)",
                 call, s->guid, RC_GUID);
        return rc_fail(i, msg);
    }
    i->d = s->d;
    i->error_noted = 0; /* a later error in the restored state is noted again */
    i->y_valid = 0;
#ifdef RC_LINEAR
    if (relink_matrices(i) != 0) {
        snprintf(msg, sizeof msg, "%s: the step matrices of the state cannot be computed", call);
        return rc_fail(i, msg);
    }
#endif
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (rc_bad_instance(c)) return fmi2Error;
    return restore(c, state, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (state != NULL) {
        free(*state);
        *state = NULL;
    }
    return rc_bad_instance(c) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    if (rc_bad_instance(c) || size == NULL) return fmi2Error;
    *size = sizeof(rc_saved);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte data[], size_t size) {
    if (rc_bad_instance(c)) return fmi2Error;
    if (state == NULL || size < sizeof(rc_saved))
        return rc_fail(c, "fmi2SerializeFMUstate: no state, or a buffer smaller than fmi2SerializedFMUstateSize");
    memcpy(data, state, sizeof(rc_saved));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte data[], size_t size, fmi2FMUstate *state) {
    rc_instance *i = c;
    rc_saved *s;
    char msg[RC_MSG];
    if (rc_bad_instance(c) || state == NULL) return fmi2Error;
    if (data == NULL || size != sizeof(rc_saved)) {
        snprintf(msg, sizeof msg,
                 "fmi2DeSerializeFMUstate: %lu bytes are not a serialised state of this FMU (%lu bytes expected)",
                 (unsigned long)size, (unsigned long)sizeof(rc_saved));
        return rc_fail(i, msg);
    }
    s = calloc(1, sizeof *s);
    if (s == NULL) return rc_fail(i, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(s, data, sizeof *s);
    if (strncmp(s->magic, RC_STATE_MAGIC, sizeof s->magic) != 0 || strncmp(s->guid, RC_GUID, sizeof s->guid) != 0) {
        free(s);
        snprintf(msg, sizeof msg, "fmi2DeSerializeFMUstate: the bytes are not a serialised state of this FMU (%s)",
                 RC_GUID);
        return rc_fail(i, msg);
    }
    s->d.failed_msg[RC_MSG - 1] = 0;
    *state = s;
    return fmi2OK;
}
