/* The mesh-input step of the C core (evr_mesh.c): the coast flank and the nonlinear mesh,
 * reducer_fmu/dynamics/mesh_step.py and nonlinear_mesh.py ported.
 *
 * Below the linear step: evr_core.c dispatches here as dynamics.step does (the nonlinear
 * mesh, or a negative torque in the linear mesh) and hands over the step's propagator;
 * this file reads the model and the instance and calls nothing above it.
 */
#ifndef EVR_MESH_H
#define EVR_MESH_H

#include "evr_instance.h"

#ifdef __cplusplus
extern "C" {
#endif

/* a new propagator's sub-step compliance S and v b1e, from its per-mode coefficients p->sub */
void evr_mesh_substep(const evr_model *m, evr_prop *p);
/* mesh_step.check_torque: the torque checks of either flank and either mesh model (c->msg on refusal) */
int evr_mesh_check_torque(evr_core *c, double torque);
/* mesh_step.initial_state and its outputs (the caller has checked the inputs) */
int evr_mesh_init(evr_core *c, double speed, double torque, double angle, double time);
/* one communication step with propagator p; on a failed contact solve -1 and the state as it was */
int evr_mesh_step(evr_core *c, const evr_prop *p, double speed, double torque);

#ifdef __cplusplus
}
#endif
#endif
