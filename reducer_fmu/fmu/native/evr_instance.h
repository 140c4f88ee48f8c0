/* One instance of the C core: the configured model, its dynamics state, outputs, workspaces
 * and the propagators of the step sizes it has seen (evr_core, evr_prop).
 *
 * Types only: evr_core.c owns and builds them and evr_mesh.c advances them, so both include
 * this and the mesh step (the lower file) sees none of the core's functions.
 *
 * State: pinion angle, time, eta, eta' [, contact, loss time, impacts in the nonlinear mesh].
 * Outputs: the n_acc acceleration rows, then the fixed scalars dte, mesh_force, output_speed,
 * output_torque, mesh_power_loss, ste, mesh_contact, contact_loss_time, impact_count,
 * pinion_angle.
 */
#ifndef EVR_INSTANCE_H
#define EVR_INSTANCE_H

#include "evr_model.h"

#ifdef __cplusplus
extern "C" {
#endif

#define EVR_N_FIXED_OUT 10 /* dte, mesh_force, output_speed, output_torque, mesh_power_loss, ste, mesh_contact,
                             contact_loss_time, impact_count, pinion_angle */
#define EVR_MSG 1024
#define EVR_N_PROPS 8
#define EVR_N_EXTRA 3 /* nonlinear mesh state after eta': contact (+1, 0, -1), contact-loss time (s), impacts */

typedef struct {
    double h_in, h; /* step as received, canonical step */
    int chunks, m;
    double hsub;
    double *Am; /* (4, n): per-mode transition of one chunk */
    double *W;  /* (2, m + 1, n): exact first-order-hold response to unit modal force at sub-step ends */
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
    double *Fm;   /* (m_max + 1, n) workspace: modal force at the sub-step ends */
    double *phi_t; /* (n, na): the model's phi_acc transposed */
    int m_cap;
    evr_prop props[EVR_N_PROPS];
    int n_props, next_prop;
    char msg[EVR_MSG];
} evr_core;

#ifdef __cplusplus
}
#endif
#endif
