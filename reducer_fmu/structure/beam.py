"""3-D Timoshenko beam elements for the shafts and the housing frame (method.md section 7).

Element convention (shared by every element of :mod:`reducer_fmu.structure`):

* A node has 6 DOF in the order ``[x, y, z, thx, thy, thz]`` (m, m, m, rad, rad, rad),
  all in the **global** frame. The assembly maps DOF ``i`` of node ``n`` to ``6 n + i``.
* An element knows its ``nodes`` (tuple of node ids) and returns its own matrices
  ``M()``, ``K()``, ``C()`` of size ``6 len(nodes)``, ordered node by node as in
  ``nodes``; ``dof_map()`` gives the matching global DOF indices.
* Rotations are right-handed small rotations: a rotation ``thy`` about +y tilts the
  +z axis towards +x, so along a beam on the local z axis ``du/dz = thy`` and
  ``dv/dz = -thx`` in the Euler-Bernoulli limit.

The beam itself: a hollow circular section (:mod:`.beam_section`: area, second moments,
eq. 28, and the shear coefficient) and the Timoshenko matrices in the local frame turned
to the global one (:mod:`.beam_matrices`). A stepped shaft's nodes and elements:
:mod:`.stepped_shaft`.

Gyroscopic coupling of spinning shafts is not included (the study's modal analysis,
eq. 39, is of the non-rotating system). Rayleigh damping (eq. 29) is applied by the
assembly, so ``C()`` of a beam is zero.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .beam_matrices import local_matrices, rotation_matrix, to_global
from .beam_section import SHEAR_MODELS, section_properties, shear_coefficient


@dataclass(frozen=True, eq=False)
class BeamElement:
    """Two-node 3-D Timoshenko beam with a hollow circular section.

    Parameters
    ----------
    nodes : (int, int)
        Node ids (i, j); the element axis points from i to j.
    length : float
        Element length L (m).
    outer_diameter, inner_diameter : float
        Section D and d (m), ``0 <= d < D`` (eq. 28).
    E, nu, rho : float
        Young's modulus (Pa), Poisson's ratio, density (kg/m^3). G = E / (2 (1 + nu)).
    axis : (3,) tuple
        Direction of the element axis in the global frame (normalised on creation).
    reference : (3,) tuple or None
        Vector fixing the local x axis (see :func:`rotation_matrix`). The section is
        circular, so it only fixes how local results are labelled.
    shear_model : {"hutchinson", "cowper"}
        Shear coefficient formula (:func:`shear_coefficient`).

    Matrices are 12 x 12 in the global frame, DOF ``[x y z thx thy thz]`` of node i
    then node j (module docstring).
    """

    nodes: tuple
    length: float
    outer_diameter: float
    inner_diameter: float
    E: float
    nu: float
    rho: float
    axis: tuple = (0.0, 0.0, 1.0)
    reference: tuple | None = None
    shear_model: str = "hutchinson"

    def __post_init__(self):
        nodes = tuple(int(n) for n in self.nodes)
        if len(nodes) != 2 or nodes[0] == nodes[1] or min(nodes) < 0:
            raise ValueError(f"a beam needs two distinct non-negative node ids, got {self.nodes!r}")
        object.__setattr__(self, "nodes", nodes)
        for name in ("length", "outer_diameter", "E"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"beam {nodes}: {name} must be finite and > 0, got {v!r}")
        if not (0.0 <= self.inner_diameter < self.outer_diameter):
            raise ValueError(f"beam {nodes}: need 0 <= inner_diameter < outer_diameter, "
                             f"got d={self.inner_diameter!r}, D={self.outer_diameter!r}")
        if not (-1.0 < self.nu < 0.5):
            raise ValueError(f"beam {nodes}: Poisson's ratio must be in (-1, 0.5), got {self.nu!r}")
        if not (np.isfinite(self.rho) and self.rho >= 0):
            raise ValueError(f"beam {nodes}: density must be finite and >= 0, got {self.rho!r}")
        if self.shear_model not in SHEAR_MODELS:
            raise ValueError(f"beam {nodes}: shear_model must be one of {SHEAR_MODELS}")
        R = rotation_matrix(self.axis, self.reference)  # validates axis and reference
        object.__setattr__(self, "axis", tuple(float(v) for v in R[2]))
        if self.reference is not None:
            object.__setattr__(self, "reference", tuple(float(v) for v in self.reference))

    @classmethod
    def from_points(cls, nodes, point_i, point_j, outer_diameter, inner_diameter, E, nu, rho,
                    reference=None, shear_model="hutchinson"):
        """Beam between two points (m): length and axis from ``point_j - point_i``."""
        v = np.asarray(point_j, dtype=float) - np.asarray(point_i, dtype=float)
        L = float(np.linalg.norm(v))
        if not L > 0:
            raise ValueError(f"beam {tuple(nodes)}: its end points coincide")
        return cls(tuple(nodes), L, outer_diameter, inner_diameter, E, nu, rho,
                   axis=tuple(v / L), reference=reference, shear_model=shear_model)

    # section and material
    @property
    def A(self) -> float:
        """Cross-section area (m^2)."""
        return float(section_properties(self.outer_diameter, self.inner_diameter)[0])

    @property
    def I(self) -> float:  # noqa: E743 - the standard symbol
        """Second moment of area about a transverse axis (m^4), eq. 28."""
        return float(section_properties(self.outer_diameter, self.inner_diameter)[1])

    @property
    def J(self) -> float:
        """Polar second moment (m^4), eq. 28."""
        return float(section_properties(self.outer_diameter, self.inner_diameter)[2])

    @property
    def G(self) -> float:
        """Shear modulus (Pa)."""
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def kappa(self) -> float:
        """Shear coefficient (-)."""
        return float(shear_coefficient(self.outer_diameter, self.inner_diameter, self.nu,
                                       self.shear_model))

    @property
    def phi(self) -> float:
        """Shear-deformation parameter 12 E I / (kappa G A L^2) (-)."""
        return 12.0 * self.E * self.I / (self.kappa * self.G * self.A * self.length**2)

    @property
    def mass(self) -> float:
        """Element mass rho A L (kg)."""
        return self.rho * self.A * self.length

    @property
    def rotation(self) -> np.ndarray:
        """Global-to-local rotation (3 x 3), rows = local axes."""
        return rotation_matrix(self.axis, self.reference)

    # matrices
    def local_matrices(self):
        """(M, K) in the local frame, 12 x 12 (see :func:`local_matrices`)."""
        return local_matrices(self.length, self.A, self.I, self.J, self.E, self.G,
                              self.rho, self.kappa)

    def M(self) -> np.ndarray:
        """Consistent mass matrix, 12 x 12, global frame (kg, kg.m, kg.m^2)."""
        return to_global(self.local_matrices()[0], self.rotation)

    def K(self) -> np.ndarray:
        """Stiffness matrix, 12 x 12, global frame (N/m, N/rad, N.m/rad)."""
        return to_global(self.local_matrices()[1], self.rotation)

    def C(self) -> np.ndarray:
        """No element damping (Rayleigh damping is global, eq. 29): zeros 12 x 12."""
        return np.zeros((12, 12))

    def dof_map(self) -> np.ndarray:
        """Global DOF indices ``6 n + i`` of the element matrices, shape (12,)."""
        return (6 * np.asarray(self.nodes)[:, None] + np.arange(6)).ravel()


@dataclass(frozen=True, eq=False)
class ShaftElement(BeamElement):
    """Shaft element: a :class:`BeamElement` along global z (local frame = global).

    ``ShaftElement(nodes, length, outer_diameter, inner_diameter, E, nu, rho,
    shear_model="hutchinson")``; node j lies at +z of node i.
    """

    axis: tuple = field(default=(0.0, 0.0, 1.0), init=False)
    reference: tuple | None = field(default=(1.0, 0.0, 0.0), init=False)
