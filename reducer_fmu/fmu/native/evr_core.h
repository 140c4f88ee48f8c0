/* Numerical core of the reducer FMU in C: the model read from its resource file (evr_model.c)
 * and one communication step (evr_core.c: reducer_fmu/dynamics/forced_response.py ported; docs/fmu.md
 * describes the file).
 *
 * Generic in the model's sizes (CONTRACTS C1): n_modes modes with per-mode omega, zeta;
 * n_channels excitation columns (a named channel may have several), each a modal force
 * vector and a periodic table over (pinion angle x torque x speed), and the index of the
 * switch parameter (its channel) that turns it on or off; n_acc acceleration output rows; the fixed scalar
 * outputs dte, mesh_force, output_speed, output_torque, mesh_power_loss, ste, mesh_contact,
 * contact_loss_time, impact_count, pinion_angle; optionally the mesh input (the coast flank's
 * tables, both flanks' contact laws: evr_mesh.c). Every number comes from the resource file: adding a channel or an
 * output row changes the file, not this code.
 *
 * Units: SI (rad, rad/s, N.m, m, N, W, s).
 */
#ifndef EVR_CORE_H
#define EVR_CORE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32)
#define EVR_API __declspec(dllexport)
#else
#define EVR_API __attribute__((visibility("default")))
#endif

#define EVR_MAGIC "EVRCORE3"
#define EVR_MAGIC_FAMILY "EVRCORE" /* older versions are named in the refusal */
#define EVR_END_MAGIC "EVREND01"
#define EVR_N_SCALARS 12
#define EVR_N_COEF 5 /* per channel column: approach, mesh_force, ste, switch, switch group */
#define EVR_VAR_FIELDS 7
#define EVR_N_FIXED_OUT 10 /* dte, mesh_force, output_speed, output_torque, mesh_power_loss, ste, mesh_contact,
                             contact_loss_time, impact_count, pinion_angle */
#define EVR_MSG 1024
#define EVR_N_PROPS 8
#define EVR_N_EXTRA 3 /* nonlinear mesh state after eta': contact (+1, 0, -1), contact-loss time (s), impacts */
#define EVR_NEWTON_MAX 60

/* kinds of variables in the resource's variable table */
enum { EVR_INPUT = 0, EVR_OUTPUT = 1, EVR_PARAM_GAIN = 2, EVR_PARAM_DAMPING = 3, EVR_PARAM_SWITCH = 4,
       EVR_CONSTANT = 5, EVR_STATUS = 6, EVR_PARAM_MESH = 7 /* Boolean nonlinear_mesh */ };

typedef struct {
    double vr, type, kind, index, start, min, max; /* min/max NaN: none; type 0 Real, 1 Integer, 2 Boolean */
} evr_var;

typedef struct {
    int n, nc, na, nt, ns, nang, nd, nvars;
    char guid[65];
    double k_n, c_n, cb, rb1, ratio, d_angle, period, gain0, cutoff_hz, max_step, max_sub, top_speed;
    const double *omega, *zeta0, *v, *phi_acc, *damp0, *damp_sens, *torque, *speed, *ste_mean, *loss;
    const double *gamma, *coef, *table; /* per column: gamma (n), coef (EVR_N_COEF), table (nt*ns*nang) */
    const evr_var *vars;
    const char **names;
    const char **reasons; /* (nt*ns): why a table column is outside the linear model, "" when valid */
    double *block; /* owned copy of the numbers */
    char *name_block, *reason_block;
    /* the mesh-input block (reducer_fmu/dynamics/nonlinear_mesh.py; has_mesh 0: the linear drive flank only) */
    int has_mesh, has_law, has_coast, mesh_model0, n_x, n_cx, nmax_d, nmax_c;
    double backlash_t, law_dangle, law_period, torque_lo;
    const double *mgamma, *mv, *mr, *r_x;              /* (3, n), (2, n), (2, 3), (2, n_x) */
    const double *eps_d, *ck_d, *cke_d, *eps_c, *ck_c, *cke_c; /* contact laws (nang, nmax [+ 1]) */
    const double *c_ste_mean, *c_loss, *c_ste, *r_cx, *c_cols; /* coast tables; per coast column:
                                                                  gamma (n), group (1), table (nt*ns*nang) */
    double *mesh_block;
} evr_model;

typedef struct {
    double h_in, h; /* step as received, canonical step */
    int chunks, m;
    double hsub;
    double *Am; /* (n, 4): per-mode transition of one chunk */
    double *W;  /* (n, 2, m + 1): exact first-order-hold response to unit modal force at sub-step ends */
    double *sub; /* mesh input (n, 8): a00 a01 a10 a11 b0e b1e b0v b1v of one sub-step; NULL without */
    double *vb1e; /* (2, n): v * b1e */
    double S[4]; /* the sub-step's 2 x 2 compliance: approaches per unit [a, b] at its end */
} evr_prop;

typedef struct {
    const evr_model *m;
    double gain, c_n; /* excitation gain, mesh damping coefficient (N s/m) */
    double *sw;   /* (nc) column switches (a switch parameter sets every column of its group) */
    double *dp;   /* (nd) damping parameters */
    double *zeta; /* (n) */
    double *gg;   /* (nc, n): modal force per unit table value = gain * switch * gamma */
    double *x;    /* (2 + 2n [+ EVR_N_EXTRA]): pinion angle, time, eta, eta' [, contact, loss time, impacts] */
    int nonlinear; /* mesh model: 0 linear (coast through the mesh input), 1 nonlinear */
    double *mws;  /* mesh-step workspace */
    double *x_keep; /* the state before a mesh step (restored when its contact solve fails) */
    double *y;    /* (na + EVR_N_FIXED_OUT) outputs */
    double *u;    /* (nc, m_max + 1) workspace */
    double *F;    /* (m_max + 1) workspace */
    double *F_end, *u_end; /* (n), (nc): modal force and table values at the step end */
    int m_cap;
    evr_prop props[EVR_N_PROPS];
    int n_props, next_prop;
    char msg[EVR_MSG];
} evr_core;

EVR_API evr_model *evr_model_parse(const unsigned char *buf, size_t len, char *err, size_t errlen);
EVR_API evr_model *evr_model_load(const char *path, char *err, size_t errlen);
EVR_API void evr_model_free(evr_model *m);
EVR_API double evr_model_default_switch(const evr_model *m, int channel);
/* the switch group (switch parameter index) of column c */
EVR_API int evr_model_switch_group(const evr_model *m, int c);
/* column c's blocks in the model: gamma (n), [approach, mesh_force, ste, switch, group] (5), table */
const double *evr_channel_gamma(const evr_model *m, int c);
const double *evr_channel_coef(const evr_model *m, int c);
const double *evr_channel_table(const evr_model *m, int c);
/* coast column c's blocks: gamma (n), group (1), table */
const double *evr_coast_gamma(const evr_model *m, int c);
int evr_coast_group(const evr_model *m, int c);
const double *evr_coast_table(const evr_model *m, int c);

/* evr_mesh.c: the mesh-input steps (coast flank, nonlinear mesh), reducer_fmu/dynamics/mesh_step.py */
void evr_mesh_substep(const evr_model *m, evr_prop *p);
int evr_mesh_init(evr_core *c, double speed, double torque, double angle, double time);
int evr_mesh_step(evr_core *c, const evr_prop *p, double speed, double torque);
int evr_mesh_check_torque(evr_core *c, double torque);
void evr_columns(const evr_model *m, double torque, double speed, int rows[4], double w[4]);
double evr_scalar_at(const evr_model *m, const double *table, double angle, const int rows[4], const double w[4]);
double evr_blend(const evr_model *m, const double *table, const int rows[4], const double w[4], long k);

EVR_API evr_core *evr_core_new(const evr_model *m);
EVR_API void evr_core_free(evr_core *c);
/* gain, switches (nc) and damping parameters (nd); NULL arrays keep the model's values */
EVR_API int evr_core_configure(evr_core *c, double gain, const double *sw, const double *dp);
EVR_API int evr_core_init(evr_core *c, double speed, double torque, double angle, double time);
EVR_API int evr_core_step(evr_core *c, double h, double speed, double torque);
EVR_API int evr_core_check_inputs(evr_core *c, double speed, double torque);
EVR_API int evr_core_state_size(const evr_core *c);
EVR_API int evr_core_output_size(const evr_core *c);
EVR_API double *evr_core_state(evr_core *c);
EVR_API double *evr_core_outputs(evr_core *c);
EVR_API const char *evr_core_message(const evr_core *c);
EVR_API double evr_canonical_step(double h);
/* mesh model: 0 linear, 1 nonlinear (needs the contact law); changes the state size; call before init */
EVR_API int evr_core_set_mesh_model(evr_core *c, int nonlinear);
EVR_API int evr_core_mesh_model(const evr_core *c);
/* the first table column, read with a non-zero weight at (speed, torque), that is flagged outside
 * the linear model (m->reasons), or -1 */
EVR_API int evr_core_flagged_column(const evr_core *c, double speed, double torque);

#ifdef __cplusplus
}
#endif
#endif
