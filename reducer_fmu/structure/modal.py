"""Modal analysis of the assembled reducer with the mean mesh stiffness (method.md eq. 39).

``K phi = w^2 M phi`` is solved by :func:`scipy.linalg.eigh` on the dense symmetric
pair (K, M) (180 DOF: milliseconds; once per process per pair, :mod:`.eigen`). The modes are mass-normalised,
``Phi^T M Phi = I`` and ``Phi^T K Phi = diag(w^2)``; a rigid-body mode (|w^2| below
``rigid_tol`` times the largest) is reported at 0 Hz.

Each mode gets a short description of its dominant motion from the distribution of
its modal *kinetic energy* over DOF groups: for mass-normalised ``phi`` the fractions
``e_j = phi_j (M phi)_j`` sum to 1; they are summed over the groups of
:data:`GROUPS` (per shaft: bending in the xz plane = x and thy, bending in the yz
plane = y and thx, axial = z, torsion = thz; the housing: its master nodes' DOF, in the
reducer form every superelement DOF; the driveline's rotor and wheel angles). The
description names the largest group, adds the next one when it holds more than
:data:`SECOND_SHARE` of the energy, and appends "+ mesh" when the mesh spring stores
more than :data:`MESH_SHARE` of the modal strain energy ``phi^T K_mesh phi / w^2``
(torsional/mesh modes). For example "input shaft bending Y", "gear torsion/mesh"
(torsion with the mesh spring storing > MESH_SHARE), "drivetrain torsion" (the gear
train turning against the bearings' k_rr with the mesh nearly rigid).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .eigen import generalized_eigh
from .global_assembly import Structure

# (label, shaft-or-housing group, local DOF indices)
GROUPS = (
    ("input shaft bending X", "input shaft", (0, 4)),
    ("input shaft bending Y", "input shaft", (1, 3)),
    ("input shaft axial", "input shaft", (2,)),
    ("input shaft torsion", "input shaft", (5,)),
    ("output shaft bending X", "output shaft", (0, 4)),
    ("output shaft bending Y", "output shaft", (1, 3)),
    ("output shaft axial", "output shaft", (2,)),
    ("output shaft torsion", "output shaft", (5,)),
    ("housing", "housing", (0, 1, 2, 3, 4, 5)),
    ("differential", "differential", (0, 1, 2, 3, 4, 5)),  # the vehicle's case on its carrier bearings
    ("driveline", "driveline", None),
)
SECOND_SHARE = 0.25
MESH_SHARE = 0.30


@dataclass(frozen=True, eq=False)
class ModalResult:
    """Natural frequencies and mass-normalised modes of a :class:`Structure`.

    Attributes
    ----------
    omega2 : (n,) eigenvalues w^2 (rad^2/s^2), ascending (rigid modes clipped to 0).
    frequencies_hz : (n,) natural frequencies f = w / (2 pi) (Hz).
    Phi : (n_dof, n) mass-normalised mode shapes (columns).
    energy : (n, len(GROUPS)) modal kinetic-energy fraction per DOF group.
    mesh_energy : (n,) share of the modal strain energy in the mesh spring (0 for rigid modes).
    descriptions : tuple of str, one per mode.
    """

    omega2: np.ndarray
    frequencies_hz: np.ndarray
    Phi: np.ndarray
    energy: np.ndarray
    mesh_energy: np.ndarray
    descriptions: tuple
    housing_elastic: np.ndarray | None = None  # share of the housing's kinetic energy in its own modes

    def table(self, n: int | None = None) -> list[dict]:
        """``[{"order", "frequency_hz", "description"}, ...]`` for the first ``n`` modes (order from 1)."""
        n = len(self.frequencies_hz) if n is None else min(n, len(self.frequencies_hz))
        return [{"order": i + 1, "frequency_hz": float(self.frequencies_hz[i]),
                 "description": self.descriptions[i]} for i in range(n)]


def residual_response(modal, keep: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Static response (n_dof, k) of the modes not in ``keep`` (bool, n) to the forces ``Q`` (n_dof, k).

    ``modal``: a :class:`ModalResult` (or anything with its ``Phi`` and ``omega2``). Their static
    modal sum ``Phi_d (Phi_d^T Q) / w_d^2``: the truncated modes' residual compliance, without
    the cancellation of the full static solution minus the kept modes' part (the reducer form's
    soft driveline makes K ill-conditioned, ~1e13).
    """
    drop = ~np.asarray(keep, dtype=bool)
    Phi_d = modal.Phi[:, drop]
    return Phi_d @ ((Phi_d.T @ Q) / modal.omega2[drop][:, None])


def group_dofs(structure: Structure) -> list[np.ndarray]:
    """Global DOF indices of each group of :data:`GROUPS` (the reducer form's housing group is
    every superelement DOF; a group the structure lacks is empty)."""
    out = []
    extra = getattr(structure, "dof_groups", {}) or {}
    for _, group, local in GROUPS:
        if group in extra:
            out.append(np.asarray(extra[group], dtype=np.int64))
        elif group in structure.node_groups and local is not None:
            nodes = structure.node_groups[group]
            out.append((6 * nodes[:, None] + np.asarray(local)[None, :]).ravel())
        else:
            out.append(np.zeros(0, dtype=np.int64))
    return out


def describe(energy_row: np.ndarray, mesh_share: float, rigid: bool = False,
             housing_elastic: float | None = None) -> str:
    """Description of one mode from its group energy fractions and mesh strain-energy share.

    ``housing_elastic``: the share of the housing's kinetic energy in its own (fixed-
    interface) modes; with it the housing is named "housing wall" (> 0.5: the walls
    deform) or "housing on mounts" (the housing moves nearly rigidly on its mounts).
    """
    labels = [g[0] for g in GROUPS]
    order = np.argsort(energy_row)[::-1]
    first = labels[order[0]]
    if first == "driveline" and not rigid:
        text = "driveline torsion"
        if energy_row[order[1]] > SECOND_SHARE:
            text += f" + {labels[order[1]]}"
        return text
    if first == "housing" and housing_elastic is not None:
        first = "housing wall" if housing_elastic > 0.5 else "housing on mounts"
        labels = [first if x == "housing" else x for x in labels]
    elif housing_elastic is not None:
        name = "housing wall" if housing_elastic > 0.5 else "housing on mounts"
        labels = [name if x == "housing" else x for x in labels]
    torsion = {"input shaft torsion", "output shaft torsion"}
    if rigid:
        if energy_row[[labels.index(t) for t in torsion]].sum() > 0.5:
            return "rigid drivetrain rotation"
        return "rigid body"
    if first in torsion and (mesh_share > MESH_SHARE
                             or energy_row[[labels.index(t) for t in torsion]].sum() > 0.6):
        # the gear train turning against the mesh spring, or as a whole against the
        # torsional restraint (bearing k_rr) with the mesh nearly rigid
        text = "gear torsion/mesh" if mesh_share > MESH_SHARE else "drivetrain torsion"
        second = labels[order[1]]
        if second not in torsion and energy_row[order[1]] > SECOND_SHARE:
            text += f" + {second}"
        return text
    text = first
    if energy_row[order[1]] > SECOND_SHARE:
        text += f" + {labels[order[1]]}"
    if mesh_share > MESH_SHARE:
        text += " + mesh"
    return text


def housing_elastic_share(se, Phi, local: bool = False) -> np.ndarray:
    """Per mode, the share of the housing's kinetic energy that is not rigid-body motion.

    ``se`` is the placed superelement, ``Phi`` global mode shapes (``local``: in the
    superelement's own DOF order, e.g. the housing alone). The rigid part is the
    mass-weighted projection of the housing's motion on its 6 rigid-body motions (which
    the constraint modes hold exactly: each interface node's rigid motion, modal
    coordinates 0): ``E_rigid = a^T (R^T M R)^-1 a``, ``a = R^T M phi``.
    """
    R = np.zeros((se.n_dof, 6))
    row = 0
    for nd in se.nodes:
        x = np.asarray(nd.xyz)
        block = np.zeros((nd.n_dof, 6))
        block[:3, :3] = np.eye(3)
        block[:3, 3:] = -np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])
        if nd.n_dof == 6:
            block[3:, 3:] = np.eye(3)
        R[row:row + nd.n_dof] = block
        row += nd.n_dof
    P = Phi if local else Phi[se.global_dofs]
    MP = se.M @ P
    total = np.einsum("im,im->m", P, MP)
    a = R.T @ MP
    rigid = np.einsum("im,im->m", a, np.linalg.solve(R.T @ se.M @ R, a))
    return np.clip(1.0 - rigid / np.maximum(total, 1e-300), 0.0, 1.0)


def modal_analysis(structure: Structure, n_modes: int | None = None, rigid_tol: float = 1e-10) -> ModalResult:
    """Natural frequencies, mass-normalised modes and descriptions (eq. 39).

    Parameters
    ----------
    structure : Structure
        From :func:`reducer_fmu.structure.assembly.build_structure` (mean mesh stiffness in K).
    n_modes : int or None
        Keep the lowest ``n_modes`` (None: all).
    rigid_tol : float
        Eigenvalues with ``|w^2| < rigid_tol max(w^2)`` are rigid-body modes (0 Hz).
    """
    K, M = structure.K, structure.M
    w2, Phi = generalized_eigh(K, M)  # all modes: the largest sets the rigid-mode scale
    rigid = np.abs(w2) < rigid_tol * float(np.abs(w2).max())
    if n_modes is not None:
        w2, Phi, rigid = w2[:n_modes], Phi[:, :n_modes], rigid[:n_modes]
    w2 = np.where(rigid, 0.0, w2)
    if np.any(w2 < 0):
        raise ValueError(f"negative eigenvalue {w2.min():.6g}: K is indefinite")
    freq = np.sqrt(w2) / (2.0 * np.pi)

    MPhi = M @ Phi
    ke = Phi * MPhi  # per-DOF kinetic energy fractions, columns sum to 1
    energy = np.stack([ke[d].sum(axis=0) for d in group_dofs(structure)], axis=1)
    # the mesh spring's strain energy over the DOFs it couples only (12 of ~500: the full
    # three-operand einsum is an n^2 loop per mode, 0.18 CPU-s on the default reducer; the
    # terms dropped are exact zeros, so the sum differs from the full one in rounding only)
    K_mesh = structure.K_mesh
    on = np.flatnonzero(np.any(K_mesh != 0.0, axis=0) | np.any(K_mesh != 0.0, axis=1))
    strain_mesh = np.einsum("im,ij,jm->m", Phi[on], K_mesh[np.ix_(on, on)], Phi[on])
    mesh = np.where(rigid, 0.0, strain_mesh / np.where(rigid, 1.0, w2))
    se = getattr(structure, "superelement", None)
    elastic = None if se is None else housing_elastic_share(se, Phi)
    desc = tuple(describe(energy[i], mesh[i], bool(rigid[i]), None if elastic is None else float(elastic[i]))
                 for i in range(len(w2)))
    return ModalResult(omega2=w2, frequencies_hz=freq, Phi=Phi, energy=energy, mesh_energy=mesh,
                       descriptions=desc, housing_elastic=elastic)


def plot_mode(structure: Structure, result: ModalResult, mode: int, path, title: str | None = None):
    """Mode-shape plot of mode ``mode`` (1-based order) to a PNG file ``path``.

    Panels: the deformed shaft centre lines and housing seats in 3-D, the x and y
    displacements along z (both shafts and the seats), and the kinetic-energy share
    per DOF group. Displacements are scaled to 10 % of the centre distance.
    Returns the path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    i = int(mode) - 1
    if not 0 <= i < result.Phi.shape[1]:
        raise ValueError(f"mode {mode} out of range 1..{result.Phi.shape[1]}")
    phi = result.Phi[:, i]
    X = structure.coordinates
    u = phi[:6 * X.shape[0]].reshape(-1, 6)[:, :3]  # node DOFs come first (both forms)
    scale = 0.1 * structure.geometry.a / max(np.abs(u).max(), 1e-300)
    Y = X + scale * u
    mm = 1e3

    fig = plt.figure(figsize=(12, 8))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    colours = {"input shaft": "C0", "output shaft": "C1", "housing": "C2"}
    for name, nodes in structure.node_groups.items():
        style = "o" if name == "housing" else "-o"
        ax3.plot(*(X[nodes] * mm).T, style, color=colours[name], alpha=0.25, ms=3)
        ax3.plot(*(Y[nodes] * mm).T, style, color=colours[name], ms=3, label=name)
    for b, s in zip(structure.bearing_nodes, structure.seat_nodes):
        ax3.plot(*(Y[[b, s]] * mm).T, ":", color="k", lw=0.8)
    span = np.ptp(np.vstack([X, Y]) * mm, axis=0)
    ax3.set_box_aspect(np.maximum(span, 0.2 * span.max()))
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)")
    ax3.legend(fontsize=7)
    for k, (comp, label) in enumerate(((0, "x"), (1, "y"))):
        ax = fig.add_subplot(2, 2, 2 + k)
        for name, nodes in structure.node_groups.items():
            style = "s" if name == "housing" else "-o"
            ax.plot(X[nodes, 2] * mm, u[nodes, comp], style, color=colours[name], ms=3, label=name)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel("z (mm)")
        ax.set_ylabel(f"{label} displacement (mass-normalised, m/sqrt(kg))")
        ax.legend(fontsize=7)
    ax = fig.add_subplot(2, 2, 4)
    ax.barh([g[0] for g in GROUPS], result.energy[i], color="C7")
    ax.set_xlabel("share of modal kinetic energy")
    ax.invert_yaxis()
    ax.tick_params(axis="y", labelsize=7)
    fig.suptitle(title or f"mode {mode}: {result.frequencies_hz[i]:.1f} Hz, {result.descriptions[i]} "
                          f"(mesh strain-energy share {result.mesh_energy[i]:.2f})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
