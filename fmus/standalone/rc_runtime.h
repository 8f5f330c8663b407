/*
 * rc_runtime.h -- types shared by the generic runtime (rc_runtime.c) and the model data
 * that orchestrator/fmubuild/standalone.py generates for one standalone FMU (rc_model.h, rc_model.c).
 *
 * The runtime knows no physics: it steps a linear state space exactly for a polynomial
 * input extension (the numbers come from ridecomfort_core, written by the generator), or
 * evaluates a road (harmonic, sweep, or profiles: half-sine bumps and tables).
 */
#ifndef RC_RUNTIME_H
#define RC_RUNTIME_H

enum { RC_REAL = 0, RC_INTEGER = 1, RC_BOOLEAN = 2, RC_STRING = 3 };
enum { RC_PARAMETER = 0, RC_INPUT = 1, RC_OUTPUT = 2 };

/* one FMI variable; value reference = position in RC_VARIABLES */
typedef struct {
    const char *name;
    int type;      /* RC_REAL ... RC_STRING */
    int causality; /* RC_PARAMETER, RC_INPUT, RC_OUTPUT */
    int slot;      /* input: raw input index; output: output row; parameter: -1 */
    const char *unit;
    double real_value;        /* Real parameter: its fixed value; Real input: its start value */
    int int_value;            /* Integer or Boolean parameter: its fixed value */
    const char *string_value; /* String parameter: its fixed value */
    const char *text;         /* the value as the export wrote it (for messages) */
} rc_variable;

/* an output that flags another one going negative (a linear tyre pulling on the road): out = 1 if y[src] < 0
   else 0; the first time, per instance, a warning "<what> at t = <t> s, <quantity> <y[src]><rest>" is logged */
typedef struct {
    int out, src;
    const char *what, *quantity, *rest;
} rc_indicator;

/* one track of a road profile: a half-sine bump or a table (see ridecomfort_core.road) */
typedef struct {
    int table;      /* 0: BumpProfile, 1: TabulatedProfile */
    double height;  /* bump [m] */
    double length;  /* bump [m] */
    double position; /* bump [m] */
    double k;       /* bump: pi / length [1/m] */
    int cubic;      /* table: 0 linear, 1 cubic Hermite through z and m */
    int periodic;
    int uniform;
    int n_intervals;
    double x0, x1, dx, period; /* [m] */
    long x_at, z_at, m_at;     /* where knots [m], elevation [m], slope [m/m] start in the table (m: -1 for linear) */
    const double *x, *z, *m;   /* the same, set when the instance has loaded the table */
} rc_profile;

enum { RC_HARMONIC = 1, RC_SWEEP = 2, RC_PROFILE = 3 };

typedef struct {
    int mode;
    double rear_delay; /* harmonic, sweep [s] */
    /* harmonic */
    double amplitude, w, pr; /* [m], [rad/s], [rad] */
    /* sweep */
    int log_law;
    double f0, f1, duration, r, phi_end;
    /* profile */
    double speed, wheelbase, start_position, fade_in;
    int fused; /* both tracks periodic cubic tables on one grid: the core's fused evaluation */
    rc_profile left, right;
} rc_road;

#endif
