/* The C core (evr_core.h): one instance, the propagator of a step size and the linear step of
 * the drive flank, reducer_fmu/dynamics/forced_response.py (method.md eqs. 38-42) in C.
 *
 * The step follows dynamics.step exactly: a communication step h is canonicalised to 12
 * significant digits, split into `chunks` equal chunks when it spans more than 256 table
 * increments at the tables' top speed, and each chunk into m equal sub-steps of at most
 * one table increment; the excitation of every channel is read at the m + 1 sub-step
 * angles (periodic-linear in angle, bilinear in torque and speed, clamped at the table
 * edges) and each mode is propagated exactly for the piecewise-linear modal force
 * (exact first-order hold, reducer_fmu/dynamics/integrators.py exact_coefficients,
 * ported below with the same three branches). The propagator of a step size is built at
 * its first use and cached, so any constant (or varying) step works.
 *
 * The model and its table reads are evr_model.c's (the resource file; layout in docs/fmu.md,
 * "The native FMU's resource file").
 *
 * Dispatch as dynamics.step: the linear drive flank steps here in one pass of the propagator;
 * the nonlinear mesh (evr_core_set_mesh_model) and a negative torque (the coast flank) step
 * through the mesh input in evr_mesh.c, with the same propagator's per-sub-step coefficients.
 */
#include "evr_core.h"
#include "evr_mesh.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SERIES_TERMS 26
#define PHI2_TERMS 20
#define TWO_PI 6.283185307179586

/* ------------------------------------------------------------------ instance */
evr_core *evr_core_new(const evr_model *m) {
    evr_core *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->m = m;
    c->sw = calloc(m->nc, sizeof(double));
    c->dp = calloc(m->nd ? m->nd : 1, sizeof(double));
    c->zeta = calloc(m->n, sizeof(double));
    c->gg = calloc((size_t)m->nc * m->n, sizeof(double));
    c->x = calloc(2 + 2 * (size_t)m->n + EVR_N_EXTRA, sizeof(double));
    c->x_keep = calloc(2 + 2 * (size_t)m->n + EVR_N_EXTRA, sizeof(double));
    c->nonlinear = m->mesh_model0;
    /* mesh workspace of the start of a step: (1 + columns) + 1 + 5 n, grown with the propagators */
    c->mws = calloc(2 + (size_t)(m->nc > m->n_cx ? m->nc : m->n_cx) + 5 * (size_t)m->n, sizeof(double));
    c->y = calloc((size_t)m->na + EVR_N_FIXED_OUT, sizeof(double));
    c->F_end = calloc(m->n, sizeof(double));
    c->u_end = calloc(m->nc, sizeof(double));
    c->phi_t = malloc(((size_t)m->na * m->n + 1) * sizeof(double));
    if (!c->sw || !c->dp || !c->zeta || !c->gg || !c->x || !c->y || !c->F_end || !c->u_end || !c->x_keep || !c->mws
        || !c->phi_t) {
        evr_core_free(c);
        return NULL;
    }
    for (int i = 0; i < m->n; i++) /* phi_acc transposed: the output sums run along contiguous rows */
        for (int r = 0; r < m->na; r++) c->phi_t[(size_t)i * m->na + r] = m->phi_acc[(size_t)r * m->n + i];
    for (int k = 0; k < m->nc; k++) c->sw[k] = evr_channel_coef(m, k)[3];
    for (int k = 0; k < m->nd; k++) c->dp[k] = m->damp0[k];
    if (evr_core_configure(c, m->gain0, NULL, NULL) != 0) {
        evr_core_free(c);
        return NULL;
    }
    return c;
}

static void clear_props(evr_core *c) {
    for (int i = 0; i < c->n_props; i++) {
        free(c->props[i].Am);
        free(c->props[i].W);
        free(c->props[i].sub);
        free(c->props[i].vb1e);
    }
    memset(c->props, 0, sizeof c->props);
    c->n_props = c->next_prop = 0;
}

void evr_core_free(evr_core *c) {
    if (!c) return;
    clear_props(c);
    free(c->sw); free(c->dp); free(c->zeta); free(c->gg); free(c->x); free(c->y); free(c->u); free(c->F);
    free(c->F_end); free(c->u_end); free(c->mws); free(c->x_keep); free(c->phi_t); free(c->Fm);
    free(c);
}

int evr_core_configure(evr_core *c, double gain, const double *sw, const double *dp) {
    const evr_model *m = c->m;
    if (!(gain >= 0.0) || !isfinite(gain)) {
        snprintf(c->msg, EVR_MSG, "parameter excitation_gain must be finite and >= 0 (1 physical, 0 none), got %.17g",
                 gain);
        return -1;
    }
    if (sw) memcpy(c->sw, sw, m->nc * sizeof(double));
    if (dp) memcpy(c->dp, dp, m->nd * sizeof(double));
    for (int i = 0; i < m->n; i++) {
        /* zeta is affine in the damping parameters (Rayleigh target ratios, mesh damping):
           the build's ratios plus the exported sensitivities times the change */
        double z = m->zeta0[i];
        for (int k = 0; k < m->nd; k++) {
            if (c->dp[k] != m->damp0[k]) z += m->damp_sens[(size_t)k * (m->n + 1) + i] * (c->dp[k] - m->damp0[k]);
        }
        if (!(z >= 0.0) || !isfinite(z)) {
            snprintf(c->msg, EVR_MSG, "the damping parameters give a negative damping ratio %.6g for mode %d "
                     "(%.1f Hz)", z, i + 1, m->omega[i] / TWO_PI);
            return -1;
        }
        c->zeta[i] = z;
    }
    double c_n = m->c_n; /* the mesh damper enters the mesh force directly */
    for (int k = 0; k < m->nd; k++) {
        if (c->dp[k] != m->damp0[k]) c_n += m->damp_sens[(size_t)k * (m->n + 1) + m->n] * (c->dp[k] - m->damp0[k]);
    }
    c->c_n = c_n;
    c->gain = gain;
    for (int k = 0; k < m->nc; k++) {
        const double *g = evr_channel_gamma(m, k);
        for (int i = 0; i < m->n; i++) c->gg[(size_t)k * m->n + i] = gain * c->sw[k] * g[i];
    }
    clear_props(c);
    return 0;
}

/* ------------------------------------------------------------------ exact FOH coefficients */
static double phi1(double z) { return expm1(z) / z; }

static double phi2(double z) {
    if (fabs(z) < 1.0) {
        double acc = 0.0;
        for (int k = PHI2_TERMS + 2; k > 1; k--) acc = (1.0 + z * acc) / k;
        return acc;
    }
    return (phi1(z) - 1.0) / z;
}

/* y, g, gd, s, r of one mass-normalised SDOF after a step h (integrators._sdof_functions) */
static void sdof(double w, double zeta, double h, double out[5]) {
    double tau = w * h;
    double rho = tau * fmax(1.0, 2.0 * zeta);
    double y, g, gd, s, r;
    double q2 = (zeta - 1.0) * (zeta + 1.0);
    if (rho < 1.0) {
        double t = tau, z2 = 2.0 * zeta * tau;
        double c_prev = 0.0, cc = 1.0, sg = 0.0, sgd = 0.0, ss = 0.0, sr = 0.0;
        for (int n = 1; n <= SERIES_TERMS; n++) {
            sg += cc;
            sgd += n * cc;
            ss += cc / (n + 1);
            sr += cc / ((double)(n + 1) * (n + 2));
            double next = (-z2 * n * cc - t * t * c_prev) / ((double)n * (n + 1));
            c_prev = cc;
            cc = next;
        }
        g = h * sg;
        gd = sgd;
        s = h * h * ss;
        r = h * h * h * sr;
        y = 1.0 - t * t * ss;
    } else if (q2 > 0.0 && tau * sqrt(q2) >= 0.25) {
        double q = sqrt(q2);
        double l1 = -w / (zeta + q), l2 = -w * (zeta + q), dl = 2.0 * w * q;
        double z1 = l1 * h, zz2 = l2 * h, e1 = exp(z1), e2 = exp(zz2);
        g = (e1 - e2) / dl;
        gd = (l1 * e1 - l2 * e2) / dl;
        y = (l1 * e2 - l2 * e1) / dl;
        s = h * (phi1(z1) - phi1(zz2)) / dl;
        r = h * h * (phi2(z1) - phi2(zz2)) / dl;
    } else {
        double sig = zeta * w, S = h, C = 1.0;
        if (q2 < 0.0) {
            double wd = w * sqrt(-q2);
            S = sin(wd * h) / wd;
            C = cos(wd * h);
        } else if (q2 > 0.0) {
            double kd = w * sqrt(q2);
            S = sinh(kd * h) / kd;
            C = cosh(kd * h);
        }
        double e = exp(-sig * h);
        g = e * S;
        y = e * (C + sig * S);
        s = (1.0 - y) / (w * w);
        gd = e * (C - sig * S);
        r = (h - g - 2.0 * sig * s) / (w * w);
    }
    out[0] = y; out[1] = g; out[2] = gd; out[3] = s; out[4] = r;
}

void evr_core_transition(double w, double zeta, double t, double A[4]) {
    double f[5];
    sdof(w, zeta, t, f);
    A[0] = f[0]; A[1] = f[1]; A[2] = -w * w * f[1]; A[3] = f[2];
}

double evr_canonical_step(double h) {
    /* hosts' steps jitter in the last bits ((n+1)h - nh); 12 digits make the propagator,
       and so a replay after a state restore, independent of that history */
    char text[64];
    snprintf(text, sizeof text, "%.12g", h);
    return strtod(text, NULL);
}

static int sub_steps(const evr_model *m, double h) {
    double v = ceil(m->top_speed * h / m->d_angle - 1e-9);
    return v < 1.0 ? 1 : (int)v;
}

static evr_prop *propagator(evr_core *c, double h_in) {
    const evr_model *m = c->m;
    for (int i = 0; i < c->n_props; i++) {
        if (c->props[i].h_in == h_in) return &c->props[i];
    }
    double h = evr_canonical_step(h_in);
    int m_total = sub_steps(m, h);
    int m_max = (int)m->max_sub;
    int chunks = m_total > m_max ? (m_total + m_max - 1) / m_max : 1;
    double hsub = h / chunks;
    int ms = sub_steps(m, hsub);
    size_t n = m->n;
    double *Am = malloc(n * 4 * sizeof(double));
    double *W = calloc(n * 2 * (size_t)(ms + 1), sizeof(double));
    double *P = malloc((size_t)(ms + 1) * 4 * sizeof(double));
    double *sub = m->has_mesh ? malloc(n * 8 * sizeof(double)) : NULL;
    double *vb1e = m->has_mesh ? malloc(n * 2 * sizeof(double)) : NULL;
    if (!Am || !W || !P || (m->has_mesh && (!sub || !vb1e))) {
        free(Am); free(W); free(P); free(sub); free(vb1e);
        snprintf(c->msg, EVR_MSG, "out of memory for the propagator of a %.6g s step", h);
        return NULL;
    }
    for (size_t i = 0; i < n; i++) {
        double f[5];
        double hs = hsub / ms;
        sdof(m->omega[i], c->zeta[i], hs, f);
        double y = f[0], g = f[1], gd = f[2], s = f[3], r = f[4], w2 = m->omega[i] * m->omega[i];
        double A[4] = {y, g, -w2 * g, gd};
        double b0[2] = {s - r / hs, g - s / hs}, b1[2] = {r / hs, s / hs};
        if (sub) { /* one sub-step's first-order hold for the mesh-input step: a00 a01 a10 a11 b0e b1e b0v b1v */
            double q[8] = {A[0], A[1], A[2], A[3], b0[0], b1[0], b0[1], b1[1]};
            memcpy(sub + 8 * i, q, sizeof q);
        }
        /* powers P_k = A^k */
        P[0] = 1.0; P[1] = 0.0; P[2] = 0.0; P[3] = 1.0;
        for (int k = 0; k < ms; k++) {
            const double *Q = P + 4 * k;
            double *R = P + 4 * (k + 1);
            R[0] = A[0] * Q[0] + A[1] * Q[2];
            R[1] = A[0] * Q[1] + A[1] * Q[3];
            R[2] = A[2] * Q[0] + A[3] * Q[2];
            R[3] = A[2] * Q[1] + A[3] * Q[3];
        }
        for (int q = 0; q < 4; q++) Am[q * n + i] = P[4 * ms + q];
        double *Wi = W + i; /* element [s][j] of mode i at Wi[(s (m + 1) + j) n] */
        for (int j = 0; j < ms; j++) { /* sub-step j contributes A^(m-1-j) (b0 u_j + b1 u_{j+1}) */
            const double *Q = P + 4 * (ms - 1 - j);
            Wi[j * n] += Q[0] * b0[0] + Q[1] * b0[1];
            Wi[((ms + 1) + j) * n] += Q[2] * b0[0] + Q[3] * b0[1];
            Wi[(j + 1) * n] += Q[0] * b1[0] + Q[1] * b1[1];
            Wi[((ms + 1) + j + 1) * n] += Q[2] * b1[0] + Q[3] * b1[1];
        }
    }
    free(P);
    if (ms + 1 > c->m_cap) {
        double *u = realloc(c->u, (size_t)m->nc * (ms + 1) * sizeof(double));
        if (u) c->u = u;
        double *F = realloc(c->F, (size_t)(ms + 1) * sizeof(double));
        if (F) c->F = F;
        int ncol = m->nc > m->n_cx + 1 ? m->nc : m->n_cx + 1;
        double *ws = realloc(c->mws, ((size_t)(ncol + 1) * (ms + 1) + 5 * n) * sizeof(double));
        if (ws) c->mws = ws;
        double *Fm = realloc(c->Fm, (size_t)(ms + 1) * n * sizeof(double));
        if (Fm) c->Fm = Fm;
        if (!u || !F || !ws || !Fm) {
            free(Am); free(W); free(sub); free(vb1e);
            snprintf(c->msg, EVR_MSG, "out of memory for a %.6g s step", h);
            return NULL;
        }
        c->m_cap = ms + 1;
    }
    evr_prop *p;
    if (c->n_props < EVR_N_PROPS) {
        p = &c->props[c->n_props++];
    } else {
        p = &c->props[c->next_prop];
        c->next_prop = (c->next_prop + 1) % EVR_N_PROPS;
        free(p->Am);
        free(p->W);
        free(p->sub);
        free(p->vb1e);
    }
    p->h_in = h_in; p->h = h; p->chunks = chunks; p->m = ms; p->hsub = hsub; p->Am = Am; p->W = W;
    p->sub = sub; p->vb1e = vb1e;
    if (sub) evr_mesh_substep(m, p);
    return p;
}

/* ------------------------------------------------------------------ validity */
/* the flagged column the point reads (the flank in contact at |T|: coast columns are offset by nt*ns), or -1 */
int evr_core_flagged_column(const evr_core *c, double speed, double torque) {
    int rows[4];
    double w[4];
    const int off = torque < 0.0 ? c->m->nt * c->m->ns : 0;
    evr_columns(c->m, fabs(torque), speed, rows, w);
    for (int k = 0; k < 4; k++)
        if (w[k] > 0.0 && c->m->reasons[off + rows[k]][0] != '\0') return off + rows[k];
    return -1;
}

/* ------------------------------------------------------------------ inputs */
int evr_core_check_inputs(evr_core *c, double speed, double torque) {
    const evr_model *m = c->m;
    const double rpm = 60.0 / TWO_PI;
    if (!isfinite(speed)) {
        snprintf(c->msg, EVR_MSG, "motor_speed is not finite (%s)", isnan(speed) ? "nan" : (speed > 0 ? "inf" : "-inf"));
        return -1;
    }
    if (!isfinite(torque)) {
        snprintf(c->msg, EVR_MSG, "motor_torque is not finite (%s)",
                 isnan(torque) ? "nan" : (torque > 0 ? "inf" : "-inf"));
        return -1;
    }
    if (speed < 0.0) {
        snprintf(c->msg, EVR_MSG, "motor_speed %.6g rad/s is negative: reverse rotation is not modelled", speed);
        return -1;
    }
    if (speed > m->top_speed * (1 + 1e-12)) {
        snprintf(c->msg, EVR_MSG, "motor_speed %.6g rad/s (%.1f rpm) is above the excitation tables' top speed %.1f rpm",
                 speed, speed * rpm, m->top_speed * rpm);
        return -1;
    }
    if (c->nonlinear || torque <= 0.0) return evr_mesh_check_torque(c, torque); /* mesh_step.check_torque */
    double lo = m->torque[0], hi = m->torque[m->nt - 1];
    if (torque < lo * (1 - 1e-12) || torque > hi * (1 + 1e-12)) {
        char hint[200] = "";
        if (torque < lo)
            snprintf(hint, sizeof hint, "; below %g N.m the flanks may part, which the linear mesh does not model: "
                     "the nonlinear mesh (nonlinear_mesh = true) goes through zero torque", lo);
        snprintf(c->msg, EVR_MSG, "motor_torque %.6g N.m is outside the excitation tables (%g - %g N.m); "
                 "widen [tables].torque_nm and rebuild%s", torque, lo, hi, hint);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------ outputs */
static void fixed_outputs(evr_core *c, const double *x, double speed, double torque, const double *u_end,
                          const double *F_end, const int rows[4], const double w[4]) {
    const evr_model *m = c->m;
    int n = m->n;
    const double *eta = x + 2, *etad = x + 2 + n;
    double *y = c->y;
    for (int r = 0; r < m->na; r++) y[r] = 0.0;
    double approach = 0.0, rate = 0.0;
    for (int i = 0; i < n; i++) {
        double acc = F_end[i] - 2.0 * c->zeta[i] * m->omega[i] * etad[i] - m->omega[i] * m->omega[i] * eta[i];
        const double *ph = c->phi_t + (size_t)i * m->na;
        for (int r = 0; r < m->na; r++) y[r] += ph[r] * acc;
        approach += m->v[i] * eta[i];
        rate += m->v[i] * etad[i];
    }
    double force_direct = 0.0, ste = 0.0;
    for (int k = 0; k < m->nc; k++) {
        const double *cf = evr_channel_coef(m, k);
        double g = c->gain * c->sw[k];
        approach += g * cf[0] * u_end[k];
        force_direct += g * cf[1] * u_end[k];
        ste += cf[2] * u_end[k];
    }
    double ste_mean = w[0] * m->ste_mean[rows[0]] + w[1] * m->ste_mean[rows[1]] + w[2] * m->ste_mean[rows[2]]
                      + w[3] * m->ste_mean[rows[3]];
    double *f = y + m->na;
    f[0] = ste_mean + approach / m->cb;
    f[1] = torque / (m->rb1 * m->cb) + m->k_n * approach + force_direct + c->c_n * rate;
    double out_speed = speed / m->ratio;
    double loss = speed > 0.0 ? evr_scalar_at(m, m->loss, x[0], rows, w) : 0.0;
    f[2] = out_speed;
    f[3] = speed > 0.0 ? (torque * speed - loss) / out_speed : torque * m->ratio;
    f[4] = loss;
    f[5] = ste_mean + ste;
    f[6] = 1.0; /* the linear drive-flank model: the drive flank in contact, no contact loss counted */
    f[7] = 0.0;
    f[8] = 0.0;
    f[9] = x[0];
}

int evr_core_init(evr_core *c, double speed, double torque, double angle, double time) {
    const evr_model *m = c->m;
    if (evr_core_check_inputs(c, speed, torque)) return -1;
    if (c->nonlinear || torque < 0.0) return evr_mesh_init(c, speed, torque, angle, time);
    int rows[4];
    double w[4];
    evr_columns(m, torque, speed, rows, w);
    int n = m->n;
    double *x = c->x;
    x[0] = angle;
    x[1] = time;
    double *u = c->u_end, *F = c->F_end;
    for (int k = 0; k < m->nc; k++) u[k] = evr_scalar_at(m, evr_channel_table(m, k), angle, rows, w);
    /* quasi-static start: eta = f / omega^2, no velocity (dynamics.initial_state) */
    for (int i = 0; i < n; i++) {
        double f = 0.0;
        for (int k = 0; k < m->nc; k++) f += c->gg[(size_t)k * n + i] * u[k];
        F[i] = f;
        x[2 + i] = f / (m->omega[i] * m->omega[i]);
        x[2 + n + i] = 0.0;
    }
    fixed_outputs(c, x, speed, torque, u, F, rows, w);
    return 0;
}

int evr_core_step(evr_core *c, double h, double speed, double torque) {
    const evr_model *m = c->m;
    if (!(h > 0.0 && h <= m->max_step)) {
        snprintf(c->msg, EVR_MSG, "communication step %.17g s must be > 0 and <= %g s", h, m->max_step);
        return -1;
    }
    if (evr_core_check_inputs(c, speed, torque)) return -1;
#ifdef EVR_NULL_STEP
    /* benchmarks/bench_fmu.py's null native FMU: the same interface and input checks, no step */
    return 0;
#endif
    evr_prop *p = propagator(c, h);
    if (!p) return -1;
    if (c->nonlinear || torque < 0.0) return evr_mesh_step(c, p, speed, torque); /* as dynamics.step */
    int rows[4];
    double w[4];
    evr_columns(m, torque, speed, rows, w);
    int n = m->n, ms = p->m, nc = m->nc;
    double *x = c->x;
    double *eta = x + 2, *etad = x + 2 + n;
    double *u = c->u;
    double *F_end = c->F_end, *u_end = c->u_end;
    for (int chunk = 0; chunk < p->chunks; chunk++) {
        double phi0 = x[0];
        double dphi = speed * p->hsub / ms;
        double a0 = fmod(phi0, m->period) / m->d_angle;
        long i0 = (long)a0;
        double frac = a0 - i0;
        for (int k = 0; k < nc; k++) {
            const double *table = evr_channel_table(m, k);
            for (int j = 0; j <= ms; j++) {
                double angle = phi0 + dphi * (double)j;
                double rel = (angle - phi0) / m->d_angle + frac;
                long q = (long)floor(rel);
                double f0 = evr_blend(m, table, rows, w, i0 + q), f1 = evr_blend(m, table, rows, w, i0 + q + 1);
                u[(size_t)k * (ms + 1) + j] = (f1 - f0) * (rel - (double)q) + f0;
            }
            u_end[k] = u[(size_t)k * (ms + 1) + ms];
        }
        /* the loops run along the modes (contiguous, vectorised); each sum keeps its order (k, then j),
           so the values are those of one mode at a time to the last bit */
        double *Fm = c->Fm; /* (m + 1, n): modal force at the sub-step ends */
        for (size_t q = 0; q < (size_t)(ms + 1) * n; q++) Fm[q] = 0.0;
        for (int k = 0; k < nc; k++) {
            const double *g = c->gg + (size_t)k * n;
            for (int j = 0; j <= ms; j++) {
                double ukj = u[(size_t)k * (ms + 1) + j], *Fj = Fm + (size_t)j * n;
                for (int i = 0; i < n; i++) Fj[i] += g[i] * ukj;
            }
        }
        const double *A = p->Am, *W = p->W;
        for (int i = 0; i < n; i++) {
            double e0 = eta[i], ed0 = etad[i];
            eta[i] = A[i] * e0 + A[n + i] * ed0;
            etad[i] = A[2 * n + i] * e0 + A[3 * n + i] * ed0;
        }
        for (int j = 0; j <= ms; j++) {
            const double *Fj = Fm + (size_t)j * n, *Wj = W + (size_t)j * n, *Wdj = W + (size_t)(ms + 1 + j) * n;
            for (int i = 0; i < n; i++) {
                eta[i] += Wj[i] * Fj[i];
                etad[i] += Wdj[i] * Fj[i];
            }
        }
        memcpy(F_end, Fm + (size_t)ms * n, n * sizeof(double));
        x[0] = phi0 + dphi * (double)ms;
        x[1] += p->hsub;
    }
    fixed_outputs(c, x, speed, torque, u_end, F_end, rows, w);
    return 0;
}

int evr_core_state_size(const evr_core *c) { return 2 + 2 * c->m->n + (c->nonlinear ? EVR_N_EXTRA : 0); }

int evr_core_set_mesh_model(evr_core *c, int nonlinear) {
    if (nonlinear && !c->m->has_law) {
        snprintf(c->msg, EVR_MSG, "the nonlinear mesh needs the contact law, which this model's resource file does "
                 "not carry (a model without the reducer form's driveline, or tables without the contact arrays)");
        return -1;
    }
    c->nonlinear = nonlinear ? 1 : 0;
    return 0;
}

int evr_core_mesh_model(const evr_core *c) { return c->nonlinear; }
int evr_core_output_size(const evr_core *c) { return c->m->na + EVR_N_FIXED_OUT; }
double *evr_core_state(evr_core *c) { return c->x; }
double *evr_core_outputs(evr_core *c) { return c->y; }
const char *evr_core_message(const evr_core *c) { return c->msg; }
