/*
 * rc_evaluator.h -- the ISO 2631-1 evaluator of a standalone FMU (included by rc_runtime.c when
 * rc_model.h defines RC_EVALUATOR).
 *
 * The C twin of ridecomfort_core.iso2631_meter: samples on the grid t0 + k / RC_EV_FS from the
 * communication points (the straight line between two of them), each channel weighted by the
 * second-order sections the generator designed at export (ridecomfort_core.iso2631.design_sos,
 * the offline evaluation's filter at that rate), and the running sums of a_w, VDV, the peak and
 * the linear running r.m.s. over RC_EV_WINDOW samples with its maximum (MTVV). The operations and
 * their order are the Python meter's, so the two agree to rounding. Everything an instance keeps
 * is in rc_eval_state, a part of the FMU state.
 *
 * The generator defines: RC_EV_CHANNELS, RC_EV_SECTIONS (the most sections of any channel),
 * RC_EV_WINDOW, RC_EV_DISCARD (samples), RC_EV_FS [Hz], RC_EV_HEALTH (1 at the seat surface),
 * RC_EV_EXPOSURE_H, and the tables RC_EV_SOS (channel x section x {b0 b1 b2 a1 a2}),
 * RC_EV_NSEC, RC_EV_INPUT (raw input slot), RC_EV_AXIS (0..5: the axis's block of outputs),
 * RC_EV_K (comfort factor), RC_EV_KH (health factor, < 0: none), RC_EV_COMFORT_LOWER[6],
 * RC_EV_LIMITS[9] (B.1 lower, upper, hours; VDV zone lower, upper; A(8) action, limit; VDV action,
 * limit: see the generator).
 */
#ifndef RC_EVALUATOR_H
#define RC_EVALUATOR_H

#include <math.h>

typedef struct {
    double z[RC_EV_SECTIONS][2];
    long long seen, n;
    double s2, s4, peak, last, win_sum, mtvv;
    double ring[RC_EV_WINDOW];
} rc_ev_channel;

typedef struct {
    int started;
    long long k; /* next sample index */
    double t0, t_prev;
    double v_prev[RC_EV_CHANNELS];
    rc_ev_channel ch[RC_EV_CHANNELS];
} rc_eval_state;

static void ev_push(rc_ev_channel *c, int j, double x) {
    int s, i;
    double y = x;
    for (s = 0; s < RC_EV_NSEC[j]; s++) { /* transposed direct form II, as SosFilter.step */
        const double *q = RC_EV_SOS + ((size_t)j * RC_EV_SECTIONS + s) * 5;
        double xin = y;
        y = q[0] * xin + c->z[s][0];
        c->z[s][0] = q[1] * xin - q[3] * y + c->z[s][1];
        c->z[s][1] = q[2] * xin - q[4] * y;
    }
    c->last = y;
    c->seen++;
    if (c->seen <= RC_EV_DISCARD) return;
    {
        double y2 = y * y, a = fabs(y);
        c->s2 += y2;
        c->s4 += y2 * y2;
        if (a > c->peak) c->peak = a;
        i = (int)(c->n % RC_EV_WINDOW);
        c->win_sum += y2 - c->ring[i];
        c->ring[i] = y2;
        c->n++;
        if (i == RC_EV_WINDOW - 1) { /* once per window: the sum afresh (the Python meter uses math.fsum) */
            double sum = 0.0, comp = 0.0;
            int m;
            for (m = 0; m < RC_EV_WINDOW; m++) { /* Neumaier's compensated sum */
                double v = c->ring[m], t = sum + v;
                comp += fabs(sum) >= fabs(v) ? (sum - t) + v : (v - t) + sum;
                sum = t;
            }
            c->win_sum = sum + comp;
        }
        if (c->n >= RC_EV_WINDOW) {
            double r = sqrt((c->win_sum > 0.0 ? c->win_sum : 0.0) / RC_EV_WINDOW);
            if (r > c->mtvv) c->mtvv = r;
        }
    }
}

/* the samples of the grid times in (t_prev, t] (the first call: [t0, t]) from the inputs u at t */
static void ev_step(rc_eval_state *e, const double *u, double t) {
    double v[RC_EV_CHANNELS];
    long long last;
    int j;
    for (j = 0; j < RC_EV_CHANNELS; j++) v[j] = u[RC_EV_INPUT[j]];
    if (!e->started) {
        e->started = 1;
        e->t0 = e->t_prev = t;
        e->k = 0;
        for (j = 0; j < RC_EV_CHANNELS; j++) e->v_prev[j] = v[j];
    }
    last = (long long)floor((t - e->t0) * RC_EV_FS + 1e-9);
    if (last == e->k && fabs(e->t0 + (double)e->k / RC_EV_FS - t) <= 1e-9 / RC_EV_FS) {
        for (j = 0; j < RC_EV_CHANNELS; j++) ev_push(&e->ch[j], j, v[j]); /* one sample, at t itself */
        e->k++;
    } else {
        double span = t - e->t_prev;
        while (e->k <= last) {
            double tk = e->t0 + (double)e->k / RC_EV_FS;
            double w = span > 0 ? (tk - e->t_prev) / span : 1.0;
            w = w < 0.0 ? 0.0 : w > 1.0 ? 1.0 : w;
            for (j = 0; j < RC_EV_CHANNELS; j++)
                ev_push(&e->ch[j], j, span > 0 ? e->v_prev[j] + w * (v[j] - e->v_prev[j]) : v[j]);
            e->k++;
        }
    }
    e->t_prev = t;
    for (j = 0; j < RC_EV_CHANNELS; j++) e->v_prev[j] = v[j];
}

static int ev_zone(double value, double lower, double upper) {
    if (!isfinite(value)) return -1;
    if (value < lower) return 0;
    return value <= upper ? 1 : 2;
}

/* every output in port order: 6 per axis (weighted, aw, running rms, mtvv, vdv, crest factor) for
   x y z rx ry rz, then a_v, comfort_class, evaluated_time, health_applicable, a_v_health,
   health_zone, health_zone_vdv, A8, daily_vdv and the four flags (Integer and Boolean as 0/1) */
static void ev_outputs(const rc_eval_state *e, double *y) {
    double a_v2 = 0.0, duration = 0.0, kaw = -1.0, kvdv = -1.0, h2 = 0.0, a_v;
    int j, cls = 0, any_h = 0;
    for (j = 0; j < RC_N_OUTPUTS; j++) y[j] = 0.0;
    for (j = 0; j < RC_EV_CHANNELS; j++) {
        const rc_ev_channel *c = &e->ch[j];
        double *o = y + 6 * RC_EV_AXIS[j];
        double aw = c->n ? sqrt(c->s2 / (double)c->n) : 0.0;
        double vdv = pow(c->s4 / RC_EV_FS, 0.25);
        long long m = c->n < RC_EV_WINDOW ? c->n : RC_EV_WINDOW;
        o[0] = c->last;
        o[1] = aw;
        o[2] = m ? sqrt((c->win_sum > 0.0 ? c->win_sum : 0.0) / (double)m) : 0.0;
        o[3] = c->mtvv;
        o[4] = vdv;
        o[5] = aw > 0 ? c->peak / aw : 0.0;
        a_v2 += (RC_EV_K[j] * aw) * (RC_EV_K[j] * aw);
        if (RC_EV_KH[j] >= 0) {
            double ka = RC_EV_KH[j] * aw, kv = RC_EV_KH[j] * vdv;
            any_h = 1;
            h2 += ka * ka;
            if (ka > kaw) kaw = ka;
            if (kv > kvdv) kvdv = kv;
        }
        duration = (double)c->n / RC_EV_FS;
    }
    a_v = sqrt(a_v2);
    for (j = 0; j < 6; j++)
        if (a_v >= RC_EV_COMFORT_LOWER[j]) cls = j;
    y[36] = a_v;
    y[37] = isfinite(a_v) ? cls : -1;
    y[38] = duration;
    y[39] = RC_EV_HEALTH;
    y[41] = y[42] = -1;
    if (RC_EV_HEALTH && any_h && duration > 0) {
        double T = RC_EV_EXPOSURE_H, s = sqrt(RC_EV_LIMITS[2] / T);
        double a8 = kaw * sqrt(T / 8.0), vdv_t = kvdv * pow(T * 3600.0 / duration, 0.25);
        y[40] = sqrt(h2);
        y[41] = ev_zone(kaw, RC_EV_LIMITS[0] * s, RC_EV_LIMITS[1] * s);
        y[42] = ev_zone(vdv_t, RC_EV_LIMITS[3], RC_EV_LIMITS[4]);
        y[43] = a8;
        y[44] = vdv_t;
        y[45] = a8 > RC_EV_LIMITS[5];
        y[46] = a8 > RC_EV_LIMITS[6];
        y[47] = vdv_t > RC_EV_LIMITS[7];
        y[48] = vdv_t > RC_EV_LIMITS[8];
    }
}

#endif
