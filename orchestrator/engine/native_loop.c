/* The master's fixed-step single-pass loop in C (orchestrator/engine/native_loop.py).
 *
 * The same algorithm as the Python loop of orchestrator/engine/master.py (Master.run
 * with _FastIO), for Real links and records only: at every communication
 * point each instance's inputs are gathered from the outputs at t_k (or, for
 * a Gauss-Seidel "live" link from a source that has already stepped, from
 * that source's outputs read right after its step), fmi2SetReal, fmi2DoStep,
 * and at t_{k+1} every instance's outputs are read once with fmi2GetReal.
 * Values are only copied, never computed: a run gives the Python loop's
 * numbers bit for bit. The loop stops at the first status worse than
 * fmi2Warning or the first input that is not finite and reports where; the
 * Python side raises the same CosimError the Python loop would.
 *
 * Needs libc and libm only; called through ctypes with the FMI functions'
 * addresses as FMPy loaded them.
 */
#include <math.h>
#include <stddef.h>

typedef int (*rc_get_real)(void *, const unsigned int *, size_t, double *);
typedef int (*rc_set_real)(void *, const unsigned int *, size_t, const double *);
typedef int (*rc_do_step)(void *, double, double, int);

enum { RC_CALL_SET = 0, RC_CALL_STEP = 1, RC_CALL_GET = 2, RC_CALL_NOT_FINITE = 3 };

#define RC_MAX_INSTANCES 64

typedef struct {
    int n;                      /* instances, in stepping order */
    int jacobi;                 /* 1: every input from t_k, then every step */
    void **comp;                /* fmi2Component per instance */
    void **get, **set, **step;  /* fmi2GetReal, fmi2SetReal, fmi2DoStep per instance */
    const int *read_off;        /* n + 1: instance i reads values[read_off[i] .. read_off[i+1]) */
    const unsigned int *read_vr;/* value references, in the values' layout */
    const int *in_off;          /* n + 1: instance i's inputs in_vr[in_off[i] .. in_off[i+1]) */
    const unsigned int *in_vr;
    const int *in_src;          /* per input: index into values of its source variable */
    const int *in_src_inst;     /* per input: the source instance */
    const int *in_live;         /* per input: 1 if the link reads a stepped source live (Gauss-Seidel) */
    int n_rec;
    const int *rec_src;         /* per recorded column: index into values */
    double *values;             /* the outputs at the communication point (Python's start_values) */
    double *live;               /* outputs read after a step (Gauss-Seidel live links) */
    double *inputs;             /* the inputs set last (per instance, in in_vr's layout) */
} rc_plan;

typedef struct {
    long done;      /* communication steps completed (in and before this call) */
    long k_rec;     /* rows recorded */
    int instance;   /* the failing instance, or -1 */
    int call;       /* RC_CALL_* */
    int status;     /* the FMI status returned */
    double time;    /* the simulation time of the failed call [s] */
} rc_outcome;

static int read_into(const rc_plan *p, int i, double *dst) {
    int a = p->read_off[i], m = p->read_off[i + 1] - a;
    if (m == 0) return 0;
    return ((rc_get_real)p->get[i])(p->comp[i], p->read_vr + a, (size_t)m, dst + a);
}

static int set_inputs(const rc_plan *p, int i, const int *stepped, int *live_read, int live, rc_outcome *o) {
    int a = p->in_off[i], m = p->in_off[i + 1] - a, j, s;
    if (m == 0) return 0;
    for (j = a; j < a + m; j++) {
        s = p->in_src_inst[j];
        if (live && p->in_live[j] && stepped[s]) {
            if (!live_read[s]) {
                int st = read_into(p, s, p->live);
                if (st > 1) {
                    o->instance = s, o->call = RC_CALL_GET, o->status = st;
                    return 1;
                }
                live_read[s] = 1;
            }
            p->inputs[j] = p->live[p->in_src[j]];
        } else {
            p->inputs[j] = p->values[p->in_src[j]];
        }
    }
    for (j = a; j < a + m; j++) {
        if (!isfinite(p->inputs[j])) {
            o->instance = i, o->call = RC_CALL_NOT_FINITE, o->status = 0;
            return 1;
        }
    }
    s = ((rc_set_real)p->set[i])(p->comp[i], p->in_vr + a, (size_t)m, p->inputs + a);
    if (s > 1) {
        o->instance = i, o->call = RC_CALL_SET, o->status = s;
        return 1;
    }
    return 0;
}

/* Steps k = k0 .. k0 + count - 1 from t = t0 + k h; records every
 * record_every-th point (by the count of completed steps) into times and
 * data (row-major, n_rec columns) from row o->k_rec on. Returns 0, or 1 with
 * o->instance, o->call, o->status and o->time set. stop (NULL: none) is
 * read after every completed step: non-zero ends the call there (returning
 * 0, o->done the steps completed). A pythonfmu FMU's Python code runs inside
 * the loop, and with it the host's Ctrl-C handler, which sets *stop: the run
 * then ends after the step it landed in, as the Python loop's does. */
int rc_fixed_steps_until(const rc_plan *p, double t0, double h, long k0, long count, long record_every,
                         double *times, double *data, rc_outcome *o, const volatile int *stop) {
    int stepped[RC_MAX_INSTANCES], live_read[RC_MAX_INSTANCES];
    long k;
    int i, c, st;
    o->instance = -1;
    if (p->n > RC_MAX_INSTANCES) {
        o->call = -1;
        return 1;
    }
    for (k = k0; k < k0 + count; k++) {
        double t = t0 + k * h, t1;
        o->time = t;
        for (i = 0; i < p->n; i++) stepped[i] = live_read[i] = 0;
        if (p->jacobi) {
            for (i = 0; i < p->n; i++)
                if (set_inputs(p, i, stepped, live_read, 0, o)) return 1;
            for (i = 0; i < p->n; i++) {
                st = ((rc_do_step)p->step[i])(p->comp[i], t, h, 1);
                if (st > 1) {
                    o->instance = i, o->call = RC_CALL_STEP, o->status = st;
                    return 1;
                }
                stepped[i] = 1;
            }
        } else {
            for (i = 0; i < p->n; i++) {
                if (set_inputs(p, i, stepped, live_read, 1, o)) return 1;
                st = ((rc_do_step)p->step[i])(p->comp[i], t, h, 1);
                if (st > 1) {
                    o->instance = i, o->call = RC_CALL_STEP, o->status = st;
                    return 1;
                }
                stepped[i] = 1;
            }
        }
        t1 = t0 + (k + 1) * h;
        for (i = 0; i < p->n; i++) {
            if (live_read[i]) {
                int a = p->read_off[i], b = p->read_off[i + 1];
                for (; a < b; a++) p->values[a] = p->live[a];
            } else if ((st = read_into(p, i, p->values)) > 1) {
                o->instance = i, o->call = RC_CALL_GET, o->status = st;
                o->time = t1; /* the read at t_{k+1}; the step counts as done once it is read */
                return 1;
            }
        }
        o->done = k + 1;
        if (o->done % record_every == 0) {
            double *row = data + (size_t)o->k_rec * (size_t)p->n_rec;
            times[o->k_rec] = t1;
            for (c = 0; c < p->n_rec; c++) row[c] = p->values[p->rec_src[c]];
            o->k_rec++;
        }
        if (stop != NULL && *stop) break;
    }
    return 0;
}

/* rc_fixed_steps_until without a stop cell: every step of the chunk. */
int rc_fixed_steps(const rc_plan *p, double t0, double h, long k0, long count, long record_every, double *times,
                   double *data, rc_outcome *o) {
    return rc_fixed_steps_until(p, t0, h, k0, count, record_every, times, data, o, NULL);
}
