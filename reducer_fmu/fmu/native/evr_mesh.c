/* The mesh-input step (evr_mesh.h): the mesh force as an input to the modal model, in C, for the
 * coast flank and the nonlinear mesh.
 *
 * A port of reducer_fmu/dynamics/nonlinear_mesh.py (MeshInput, solve_contact, advance, static_state),
 * reducer_fmu/excitation/contact_law.py (FlankLaw.row/at, ContactLaw.position) and the table reads and
 * outputs of reducer_fmu/dynamics/mesh_step.py; those modules are the specification and their
 * docstrings the theory (docs/fmu.md). Operation for operation the same arithmetic, so the
 * numbers equal numpy's to rounding (tests/test_native_mesh.py).
 *
 * The contact laws and their Newton solve are evr_contact.c. Per sub-step end the approaches delta = D + S [a, b] (S the sub-step's 2 x 2 compliance,
 * evr_prop.S) are solved with the flanks' laws a(delta_d), b(delta_c) by Newton's method;
 * the laws are piecewise linear, so Newton ends on the right piece. Modes: the exact
 * first-order hold of one sub-step (evr_prop.sub, built with the linear propagator).
 *
 * Modes of use (evr_core.c dispatches like dynamics.step): nonlinear mesh (both flanks'
 * per-slice contact laws with backlash, the torque on the rotor), or the linear mesh with a
 * negative torque (the coast flank's mean spring about its static state).
 *
 * Units: SI.
 */
#include "evr_mesh.h"

#include "evr_contact.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* the sub-step's S and v b1e from its per-mode coefficients (nonlinear_mesh.sub_step) */
void evr_mesh_substep(const evr_model *m, evr_prop *p) {
    int n = m->n;
    for (int r = 0; r < 2; r++)
        for (int i = 0; i < n; i++) p->vb1e[(size_t)r * n + i] = m->mv[(size_t)r * n + i] * p->sub[8 * (size_t)i + 5];
    for (int r = 0; r < 2; r++) {
        for (int j = 0; j < 2; j++) {
            double s = 0.0;
            for (int i = 0; i < n; i++) s += p->vb1e[(size_t)r * n + i] * m->mgamma[(size_t)j * n + i];
            p->S[2 * r + j] = s + m->mr[3 * r + j];
        }
    }
}

/* ------------------------------------------------------------------ inputs */
int evr_mesh_check_torque(evr_core *c, double torque) {
    const evr_model *m = c->m;
    double lo = m->torque[0], hi = m->torque[m->nt - 1], mag = fabs(torque);
    /* numpy's linear model has a mesh input only with the coast flank's tables */
    if (torque <= 0.0 && !c->nonlinear && !m->has_coast) {
        snprintf(c->msg, EVR_MSG, "motor_torque %.6g N.m <= 0: the excitation tables have no coast flank (rebuild "
                 "them) and the linear mesh does not go through zero torque", torque);
        return -1;
    }
    if (mag > hi * (1 + 1e-12)) {
        snprintf(c->msg, EVR_MSG, "motor_torque %.6g N.m is outside the excitation tables (+/- %g N.m); widen "
                 "[tables].torque_nm and rebuild", torque, hi);
        return -1;
    }
    if (torque < 0.0 && !m->has_coast) {
        snprintf(c->msg, EVR_MSG, "motor_torque %.6g N.m < 0 (coast flank) but the excitation tables have no coast "
                 "flank: rebuild them", torque);
        return -1;
    }
    if (!c->nonlinear && mag < lo * (1 - 1e-12)) {
        snprintf(c->msg, EVR_MSG, "motor_torque %.6g N.m: |T| is below the excitation tables' %g N.m, where the "
                 "flanks may part, which the linear mesh does not model: the nonlinear mesh (nonlinear_mesh = true) "
                 "goes through zero torque", torque, lo);
        return -1;
    }
    return 0;
}

typedef struct {
    int coast, ncol;
    const double *ste_mean, *loss, *rx;
    int rows[4];
    double w[4];
} flank_tables;

static const double *col_table(const evr_model *m, const flank_tables *ft, int k) {
    if (k == 0) return ft->coast ? m->c_ste : evr_channel_table(m, 0);
    return ft->coast ? evr_coast_table(m, k - 1) : evr_channel_table(m, k);
}

static const double *col_gamma(const evr_model *m, const flank_tables *ft, int k) {
    return ft->coast ? evr_coast_gamma(m, k) : evr_channel_gamma(m, k + 1);
}

/* mesh_step._flank and the rows of _read */
static void flank_of(const evr_core *c, double speed, double torque, flank_tables *ft) {
    const evr_model *m = c->m;
    ft->coast = torque < 0.0;
    ft->ncol = ft->coast ? m->n_cx : m->n_x;
    ft->ste_mean = ft->coast ? m->c_ste_mean : m->ste_mean;
    ft->loss = ft->coast ? m->c_loss : m->loss;
    ft->rx = ft->coast ? m->r_cx : m->r_x;
    double mag = fabs(torque);
    evr_columns(m, mag > m->torque[0] ? mag : m->torque[0], speed, ft->rows, ft->w);
}

/* the flank's columns at the ms + 1 sub-step angles (mesh_step._read and _inputs):
   u (1 + ncol, ms + 1): the TE row raw, the further columns scaled by gain, switch and the
   below-T_min factor; e_c (ms + 1) the coast STE along the normal */
static void read_inputs(const evr_core *c, const flank_tables *ft, double phi0, double dphi, int ms, double torque,
                        double *u, double *e_c) {
    const evr_model *m = c->m;
    double a0 = fmod(phi0, m->period) / m->d_angle;
    long i0 = (long)a0;
    double frac = a0 - i0;
    double mag = fabs(torque), ratio = mag / m->torque[0];
    double scale = c->gain * (c->nonlinear || ratio >= 1.0 ? 1.0 : ratio); /* nonlinear: per f_nom, see scaled() */
    double te = m->cb * c->gain * evr_model_group_switch(m, c->sw, 0);
    for (int k = 0; k <= ft->ncol; k++) {
        const double *table = col_table(m, ft, k);
        double sw = 1.0;
        if (k > 0) sw = ft->coast ? evr_model_group_switch(m, c->sw, evr_coast_group(m, k - 1)) : c->sw[k];
        double *uk = u + (size_t)k * (ms + 1);
        for (int j = 0; j <= ms; j++) {
            double angle = phi0 + dphi * (double)j;
            double rel = (angle - phi0) / m->d_angle + frac;
            long q = (long)rel;
            double f0 = evr_blend(m, table, ft->rows, ft->w, i0 + q), f1 = evr_blend(m, table, ft->rows, ft->w, i0 + q + 1);
            double v = f0 + (rel - (double)q) * (f1 - f0);
            uk[j] = k == 0 ? v : v * scale * sw;
        }
    }
    for (int j = 0; j <= ms; j++) e_c[j] = te * u[j];
}

/* fk = gamma_T T (n), rk = r[:, 2] T (2); the columns per unit scale: fx = sum_k u_k gx_k (n), rx = r_x u (2),
   at sub-step j */
static void known_forces(const evr_core *c, const flank_tables *ft, const double *u, int ms, int j, double T,
                         double *fk, double rk[2], double *fx, double rx[2]) {
    const evr_model *m = c->m;
    int n = m->n;
    const double *gT = m->mgamma + 2 * (size_t)n;
    for (int i = 0; i < n; i++) { fk[i] = gT[i] * T; fx[i] = 0.0; }
    for (int k = 0; k < ft->ncol; k++) {
        double uk = u[(size_t)(k + 1) * (ms + 1) + j];
        const double *g = col_gamma(m, ft, k);
        for (int i = 0; i < n; i++) fx[i] += uk * g[i];
    }
    for (int r = 0; r < 2; r++) {
        double s = 0.0;
        for (int k = 0; k < ft->ncol; k++) s += ft->rx[(size_t)r * ft->ncol + k] * u[(size_t)(k + 1) * (ms + 1) + j];
        rk[r] = m->mr[3 * r + 2] * T;
        rx[r] = s;
    }
}

/* nonlinear_mesh._scaled: delta = D + S [a, b] + qx s with s = F / f_nom folded into D, S (in place);
   f_nom <= 0: s = 1 (the linear coast) */
static void scaled(double D[2], double S[4], const double qx[2], double f_nom, int coast, double k_n) {
    if (!(f_nom > 0.0)) { D[0] += qx[0]; D[1] += qx[1]; return; }
    int col = coast ? 1 : 0;
    S[col] -= qx[0] / f_nom;
    S[2 + col] -= qx[1] / f_nom;
    if (coast) return;
    double m00 = 1.0 - k_n / f_nom * qx[0], m10 = -k_n / f_nom * qx[1]; /* M = [[m00, 0], [m10, 1]] */
    double d0 = D[0] / m00, s0 = S[0] / m00, s1 = S[1] / m00;
    D[1] -= m10 * d0; S[2] -= m10 * s0; S[3] -= m10 * s1;
    D[0] = d0; S[0] = s0; S[1] = s1;
}

/* nonlinear_mesh.column_scale */
static double column_scale(double k_n, const double delta[2], double a, double b, double f_nom, int coast) {
    if (!(f_nom > 0.0)) return 1.0;
    return (coast ? -b : k_n * delta[0] - a) / f_nom;
}

static double dot(const double *a, const double *b, int n) {
    double s = 0.0;
    for (int i = 0; i < n; i++) s += a[i] * b[i];
    return s;
}

/* mesh_step._outputs */
static void mesh_outputs(evr_core *c, const flank_tables *ft, const double *f, const double delta[2], double f_d,
                         double f_c, double speed, double torque, double du) {
    const evr_model *m = c->m;
    int n = m->n;
    const double *x = c->x, *eta = x + 2, *etad = x + 2 + n;
    double *y = c->y;
    for (int r = 0; r < m->na; r++) y[r] = 0.0;
    for (int i = 0; i < n; i++) {
        double acc = f[i] - 2.0 * c->zeta[i] * m->omega[i] * etad[i] - m->omega[i] * m->omega[i] * eta[i];
        const double *ph = c->phi_t + (size_t)i * m->na; /* phi_acc transposed: the same sums, contiguous */
        for (int r = 0; r < m->na; r++) y[r] += ph[r] * acc;
    }
    double cb = m->cb, jt = m->backlash_t;
    const int *rows = ft->rows;
    const double *w = ft->w;
    double mean = w[0] * ft->ste_mean[rows[0]] + w[1] * ft->ste_mean[rows[1]] + w[2] * ft->ste_mean[rows[2]]
                  + w[3] * ft->ste_mean[rows[3]];
    double rate = dot(m->mv, etad, n);
    double *o = y + m->na;
    if (c->nonlinear) {
        o[0] = delta[0] / cb;
        o[1] = f_d - f_c + c->c_n * rate;
    } else { /* linear coast: the vibration about the static coast deflection */
        o[0] = -(jt + mean + delta[1] / cb);
        o[1] = -(fabs(torque) / (m->rb1 * cb) + f_c) + c->c_n * rate;
    }
    if (c->nonlinear) { /* the law's own static TE (ContactLaw.static_te): consistent with dte */
        laws_t L;
        evr_laws_at(c->m, c->nonlinear, x[0], 0.0, &L);
        double load = torque / m->rb1, xs = 0.0;
        if (load >= 0.0) evr_approach_for(&L.d, L.n_pos, L.p, L.w, load, &xs);
        else if (evr_approach_for(&L.c, L.n_pos, L.p, L.w, -load, &xs) == 0) xs = -(jt + xs);
        o[5] = xs;
    } else {
        o[5] = -(jt + mean + du);
    }
    double out_speed = speed / m->ratio;
    double loss = speed > 0.0 ? evr_scalar_at(m, ft->loss, x[0], rows, w) : 0.0;
    if (fabs(torque) < m->torque[0]) loss *= fabs(torque) / m->torque[0];
    o[2] = out_speed;
    o[3] = speed > 0.0 ? (torque * speed - loss) / out_speed : torque * m->ratio;
    o[4] = loss;
    if (c->nonlinear) {
        const double *extra = x + 2 + 2 * (size_t)n;
        o[6] = extra[0]; o[7] = extra[1]; o[8] = extra[2];
    } else {
        o[6] = torque < 0.0 ? -1.0 : 1.0; o[7] = 0.0; o[8] = 0.0;
    }
    o[9] = x[0];
}

/* one communication step (chunk) of ms sub-steps (nonlinear_mesh.advance); ms = 0 (p NULL): the
   outputs of the state at its own angle (mesh_step.outputs). Writes the outputs when `out`. */
static int advance(evr_core *c, const evr_prop *p, int ms, double hs, double speed, double torque, int out) {
    const evr_model *m = c->m;
    int n = m->n;
    double *x = c->x, *eta = x + 2, *etad = x + 2 + n;
    flank_tables ft;
    flank_of(c, speed, torque, &ft);
    double *u = c->mws, *e_c = u + (size_t)(1 + ft.ncol) * (ms + 1);
    double *f = e_c + (ms + 1), *fk = f + n, *pe = fk + n, *pv = pe + n, *fx = pv + n;
    double phi0 = x[0], dphi = speed * hs / (ms ? ms : 1);
    read_inputs(c, &ft, phi0, dphi, ms, torque, u, e_c);
    double T = c->nonlinear ? torque : 0.0;
    const double *g0 = m->mgamma, *g1 = m->mgamma + n;
    double rk[2], rx[2], qx[2], D[2], delta[2], a, b, sc;
    /* mesh_step._inputs: the columns act per the normal force f_nom of the table torque, scaled by the flank's */
    double mag = fabs(torque), f_nom = c->nonlinear ? (mag > m->torque[0] ? mag : m->torque[0]) / (m->rb1 * m->cb) : 0.0;
    int coast = torque < 0.0;
    laws_t L;
    /* the step start: the laws at the state's approaches (the residual modes respond at once) */
    known_forces(c, &ft, u, ms, 0, T, fk, rk, fx, rx);
    evr_laws_at(c->m, c->nonlinear, phi0, e_c[0], &L);
    D[0] = dot(m->mv, eta, n) + rk[0];
    D[1] = dot(m->mv + n, eta, n) + rk[1];
    double S0[4] = {m->mr[0], m->mr[1], m->mr[3], m->mr[4]};
    scaled(D, S0, rx, f_nom, coast, m->k_n);
    if (evr_solve_contact(c->msg, EVR_MSG, &L, D, S0, NULL, delta, &a, &b)) return -1;
    sc = column_scale(m->k_n, delta, a, b, f_nom, coast);
    for (int i = 0; i < n; i++) f[i] = fk[i] + sc * fx[i] + a * g0[i] + b * g1[i];
    double f_c = -b, f_d = c->nonlinear ? m->k_n * delta[0] - a : 0.0;
    double contact = 0.0, loss_time = 0.0, impacts = 0.0, *extra = x + 2 + 2 * (size_t)n;
    if (c->nonlinear) { contact = extra[0]; loss_time = extra[1]; impacts = extra[2]; }
    for (int j = 1; j <= ms; j++) {
        const double *s = p->sub;
        for (int i = 0; i < n; i++) {
            const double *q = s + 8 * (size_t)i;
            pe[i] = q[0] * eta[i] + q[1] * etad[i] + q[4] * f[i];
            pv[i] = q[2] * eta[i] + q[3] * etad[i] + q[6] * f[i];
        }
        known_forces(c, &ft, u, ms, j, T, fk, rk, fx, rx);
        D[0] = dot(m->mv, pe, n) + dot(p->vb1e, fk, n) + rk[0];
        D[1] = dot(m->mv + n, pe, n) + dot(p->vb1e + n, fk, n) + rk[1];
        qx[0] = dot(p->vb1e, fx, n) + rx[0];
        qx[1] = dot(p->vb1e + n, fx, n) + rx[1];
        double Sj[4] = {p->S[0], p->S[1], p->S[2], p->S[3]};
        scaled(D, Sj, qx, f_nom, coast, m->k_n);
        evr_laws_at(c->m, c->nonlinear, phi0 + dphi * (double)j, e_c[j], &L);
        double guess[2] = {delta[0], delta[1]};
        if (evr_solve_contact(c->msg, EVR_MSG, &L, D, Sj, guess, delta, &a, &b)) return -1;
        sc = column_scale(m->k_n, delta, a, b, f_nom, coast);
        for (int i = 0; i < n; i++) {
            const double *q = s + 8 * (size_t)i;
            f[i] = fk[i] + sc * fx[i] + a * g0[i] + b * g1[i];
            eta[i] = pe[i] + q[5] * f[i];
            etad[i] = pv[i] + q[7] * f[i];
        }
        f_c = -b;
        if (c->nonlinear) {
            f_d = m->k_n * delta[0] - a;
            double now = f_d > 0.0 ? 1.0 : (f_c > 0.0 ? -1.0 : 0.0);
            if (now == 0.0) loss_time += hs / ms;
            else if (contact == 0.0) impacts += 1.0;
            contact = now;
        }
    }
    if (c->nonlinear) { extra[0] = contact; extra[1] = loss_time; extra[2] = impacts; }
    x[0] = phi0 + dphi * (double)ms;
    if (out) mesh_outputs(c, &ft, f, delta, f_d, f_c, speed, torque, u[ms]);
    return 0;
}

int evr_mesh_step(evr_core *c, const evr_prop *p, double speed, double torque) {
    size_t nx = 2 + 2 * (size_t)c->m->n + EVR_N_EXTRA;
    memcpy(c->x_keep, c->x, nx * sizeof(double)); /* a failed contact solve leaves the state as it was */
    for (int chunk = 0; chunk < p->chunks; chunk++) {
        if (advance(c, p, p->m, p->hsub, speed, torque, chunk == p->chunks - 1)) {
            memcpy(c->x, c->x_keep, nx * sizeof(double));
            return -1;
        }
        c->x[1] += p->hsub;
    }
    return 0;
}

/* mesh_step.initial_state (static_state) and the state's outputs (mesh_step.outputs) */
int evr_mesh_init(evr_core *c, double speed, double torque, double angle, double time) {
    const evr_model *m = c->m;
    int n = m->n;
    double *x = c->x, *eta = x + 2, *etad = x + 2 + n;
    flank_tables ft;
    flank_of(c, speed, torque, &ft);
    double *u = c->mws, *e_c = u + (1 + ft.ncol), *f = e_c + 1, *fk = f + n, *inv = fk + n, *fx = inv + n;
    read_inputs(c, &ft, angle, 0.0, 0, torque, u, e_c);
    double T = c->nonlinear ? torque : 0.0;
    for (int i = 0; i < n; i++) inv[i] = 1.0 / (m->omega[i] * m->omega[i]);
    double rk[2], rx[2], qx[2];
    known_forces(c, &ft, u, 0, 0, T, fk, rk, fx, rx);
    double mag = fabs(torque), f_nom = c->nonlinear ? (mag > m->torque[0] ? mag : m->torque[0]) / (m->rb1 * m->cb) : 0.0;
    double D[2], S[4], delta[2], a, b, sc = 1.0;
    for (int r = 0; r < 2; r++) {
        double s = 0.0, sx = 0.0;
        for (int i = 0; i < n; i++) { s += m->mv[(size_t)r * n + i] * (fk[i] * inv[i]); sx += m->mv[(size_t)r * n + i] * (fx[i] * inv[i]); }
        D[r] = s + m->mr[3 * r + 2] * T;
        qx[r] = sx + rx[r];
        for (int j = 0; j < 2; j++) {
            double sj = 0.0;
            for (int i = 0; i < n; i++) sj += m->mv[(size_t)r * n + i] * inv[i] * m->mgamma[(size_t)j * n + i];
            S[2 * r + j] = sj + m->mr[3 * r + j];
        }
    }
    laws_t L;
    evr_laws_at(c->m, c->nonlinear, angle, e_c[0], &L);
    double guess[2], *g = NULL;
    int zero = 0;
    if (c->nonlinear) { /* nonlinear_mesh.static_state: from the loaded flank's side */
        const flank_t *fl = T >= 0.0 ? &L.d : &L.c;
        int p0 = L.p, p1 = (L.p + 1) % L.n_pos;
        const double *e0 = fl->eps + (size_t)p0 * fl->nmax, *e1 = fl->eps + (size_t)p1 * fl->nmax;
        double cb = m->cb;
        if (T == 0.0) { /* the drive flanks touch, unloaded */
            double d = cb * fmin(e0[0], e1[0]);
            a = m->k_n * d;
            b = 0.0;
            double s = 0.0;
            for (int i = 0; i < n; i++) {
                double f = fk[i] + a * m->mgamma[i];
                s += m->mv[(size_t)n + i] * (f * inv[i]);
            }
            delta[0] = d;
            delta[1] = s + m->mr[3] * a + D[1];
            sc = 0.0; /* no flank force: no columns */
            zero = 1;
        } else {
            double k0 = fl->ck[(size_t)p0 * (fl->nmax + 1) + fl->nmax], k1 = fl->ck[(size_t)p1 * (fl->nmax + 1) + fl->nmax];
            double load = cb * m->k_n * fabs(D[0]);
            double x0 = fmax(e0[fl->nmax - 1], e1[fl->nmax - 1]) + 1.5 * load / fmin(k0, k1);
            if (T > 0.0) { guess[0] = cb * x0; guess[1] = -cb * x0; }
            else { guess[0] = -cb * (x0 + m->backlash_t); guess[1] = cb * (x0 + m->backlash_t); }
            g = guess;
        }
    }
    if (!zero) {
        int coast = torque < 0.0;
        scaled(D, S, qx, f_nom, coast, m->k_n);
        if (evr_solve_contact(c->msg, EVR_MSG, &L, D, S, g, delta, &a, &b)) return -1;
        sc = column_scale(m->k_n, delta, a, b, f_nom, coast);
    }
    x[0] = angle;
    x[1] = time;
    for (int i = 0; i < n; i++) {
        eta[i] = (fk[i] + sc * fx[i] + a * m->mgamma[i] + b * m->mgamma[n + i]) * inv[i];
        etad[i] = 0.0;
    }
    double *extra = x + 2 + 2 * (size_t)n;
    extra[0] = extra[1] = extra[2] = 0.0;
    if (c->nonlinear) { /* mesh_step._contact_of */
        double P_d, k_d, P_c, k_c;
        evr_flank_at(&L.d, L.n_pos, L.p, L.w, delta[0] / m->cb, &P_d, &k_d);
        evr_flank_at(&L.c, L.n_pos, L.p, L.w, delta[1] / m->cb - m->backlash_t, &P_c, &k_c);
        extra[0] = P_d > 0.0 ? 1.0 : (P_c > 0.0 ? -1.0 : 0.0);
    }
    return advance(c, NULL, 0, 0.0, speed, torque, 1);
}
