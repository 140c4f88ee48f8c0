/* The FMU state of the native reducer FMU (evr_state.c): fmi2GetFMUstate, fmi2SetFMUstate,
 * fmi2FreeFMUstate and their serialisation (fmi2SerializedFMUstateSize, fmi2SerializeFMUstate,
 * fmi2DeSerializeFMUstate), declared by the standard in fmi2_api.h.
 *
 * Above the FMI layer's instance (evr_fmi2.h): a state is taken from and restored into an
 * instance_t, and its refusals go to the instance's logger; nothing calls into the state.
 *
 * Serialised: EVR_STATE_MAGIC, GUID (64 bytes), int32 nx, ny, nc, nd, status, refused,
 * initialised, then float64 gain, switches (nc), damping (nd), x (nx), y (ny), speed, torque.
 * The GUID and the sizes come first so that a state of another build or configuration is
 * refused before any number is read.
 */
#ifndef EVR_STATE_H
#define EVR_STATE_H

#include "evr_fmi2.h"

#define EVR_STATE_MAGIC "EVRSTAT1"

#endif
