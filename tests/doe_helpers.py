"""The DOE tests' shared constants: the FMU parameters a study's factors map to and the default
model's pinion teeth and mesh angle."""
from __future__ import annotations

import math

FMU_PARAMS = {"Ra": "Real", "waviness_pp": "Real", "waviness_angle": "Real", "waviness_waves_per_rev": "Integer",
              "mesh_damping_ratio": "Real", "cutoff_frequency": "Real"}
Z1 = 23
MESH_ANGLE = 2 * math.pi / Z1
