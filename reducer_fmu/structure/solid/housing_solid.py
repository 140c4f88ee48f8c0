"""Geometry and mesh of the built-in die-cast reducer housing (solid FE, method.md eq. 36).

The housing is a parametric thin-walled aluminium casting around the two shafts:

* a rectangular box whose cavity clears both gear tip circles by ``cavity_margin`` (side
  walls, top and bottom of thickness ``wall_thickness``);
* two end walls (thickness ``end_wall_thickness``), the left one (smaller z) centred on
  the mean axial position of the two left seats, the right one likewise;
* a bearing boss around each seat: a cylinder of radius ``bore radius +
  boss_wall_thickness`` over the seat width, fused with its end wall, and the bore (the
  bearing outer ring's seat) cut through it;
* four round mounting pads (diameter ``foot_size``, ``foot_height`` below the bottom
  wall) at the corners of the bottom face; each is bolted to the subframe/motor housing
  and its face is the clamped area (a rigid coupling to the mount node at its centre).

Frames: the geometry is built in a housing frame (mm inside gmsh) with the input axis
at the origin, the output axis at ``(a, 0)`` on local x, local z = global z (the gear
plane is z = 0) and local y = z x (local x); "bottom" is local -y. Points are returned in
the global frame (m): ``X = centre_in + R(g) x_local``, ``g`` the output shaft's mounting
angle.

Meshing: gmsh (OpenCASCADE kernel) with linear tetrahedra of target size
``element_size`` (smaller near curvature); the FE module lifts them to quadratic
tetrahedra (straight-sided; the bores are faceted at the element size). gmsh runs
single-threaded with a fixed algorithm, so a given gmsh version meshes one geometry to
the same mesh every time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SEAT_NAMES = ("input_left", "input_right", "output_left", "output_right")
FOOT_NAMES = ("foot_in_left", "foot_in_right", "foot_out_left", "foot_out_right")


@dataclass(frozen=True)
class SolidHousingGeometry:
    """Dimensions of the built-in housing (SI, m; module docstring).

    ``seats`` (4, 3): seat centres (global), seat order; ``bore_radius``, ``seat_width``
    (4,): per seat. ``tip_radius_input``/``_output``: gear tip radii around each axis.
    ``origin`` (3,) the input axis on the gear plane, ``angle`` the output axis direction
    (rad, from global x about z).
    """

    seats: tuple
    bore_radius: tuple
    seat_width: tuple
    tip_radius_input: float
    tip_radius_output: float
    wall_thickness: float
    end_wall_thickness: float
    boss_wall_thickness: float
    cavity_margin: float
    foot_size: float
    foot_height: float
    element_size: float
    origin: tuple = (0.0, 0.0, 0.0)
    angle: float = 0.0

    # ------------------------------------------------------------ derived (local frame, m)
    @property
    def rotation(self) -> np.ndarray:
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_local(self, X) -> np.ndarray:
        return (np.asarray(X, dtype=float) - np.asarray(self.origin)) @ self.rotation

    def to_global(self, x) -> np.ndarray:
        return np.asarray(x, dtype=float) @ self.rotation.T + np.asarray(self.origin)

    @property
    def local_seats(self) -> np.ndarray:
        return self.to_local(np.asarray(self.seats))

    @property
    def centre_distance(self) -> float:
        s = self.local_seats
        return float(s[2:, 0].mean() - s[:2, 0].mean())

    def cavity(self) -> tuple:
        """(x0, x1, y_half, z0, z1) of the inner cavity, local frame (m)."""
        s = self.local_seats
        a = self.centre_distance
        m = self.cavity_margin
        r_boss = np.asarray(self.bore_radius) + self.boss_wall_thickness
        x0 = -max(self.tip_radius_input + m, r_boss[0], r_boss[1])
        x1 = a + max(self.tip_radius_output + m, r_boss[2], r_boss[3])
        y = max(self.tip_radius_input, self.tip_radius_output) + m
        y = max(y, float(r_boss.max()))
        zl = 0.5 * (s[0, 2] + s[2, 2])
        zr = 0.5 * (s[1, 2] + s[3, 2])
        te = self.end_wall_thickness
        return x0, x1, y, zl + te / 2, zr - te / 2

    def outer(self) -> tuple:
        """(x0, x1, y_half, z0, z1) of the outer box, local frame (m)."""
        x0, x1, y, z0, z1 = self.cavity()
        t, te = self.wall_thickness, self.end_wall_thickness
        return x0 - t, x1 + t, y + t, z0 - te, z1 + te

    def foot_centres(self) -> np.ndarray:
        """(4, 3) centres of the pads' bolted faces (global, m), in :data:`FOOT_NAMES` order."""
        x0, x1, y, z0, z1 = self.outer()
        f = self.foot_size / 2
        yb = -y - self.foot_height
        local = np.array([(x0 + f, yb, z0 + f), (x0 + f, yb, z1 - f), (x1 - f, yb, z0 + f), (x1 - f, yb, z1 - f)])
        return self.to_global(local)

    def check(self) -> None:
        """Raise ValueError if the dimensions cannot make a housing."""
        x0, x1, y, z0, z1 = self.cavity()
        s = self.local_seats
        if not z1 > z0:
            raise ValueError("housing: the end walls overlap (seat spacing smaller than the end-wall thickness)")
        for k, name in enumerate(SEAT_NAMES):
            zc, w = s[k, 2], self.seat_width[k]
            left = k in (0, 2)
            zw0, zw1 = (z0 - self.end_wall_thickness, z0) if left else (z1, z1 + self.end_wall_thickness)
            if not (zc - w / 2 <= zw0 + 1e-9 and zc + w / 2 >= zw1 - 1e-9):
                raise ValueError(f"housing: the {name} bore ({(zc - w / 2) * 1e3:.1f} .. {(zc + w / 2) * 1e3:.1f} mm) "
                                 f"must span its end wall ({zw0 * 1e3:.1f} .. {zw1 * 1e3:.1f} mm): widen the seat "
                                 f"or thin the end wall")
        if self.foot_size > min(x1 - x0, z1 - z0) / 2:
            raise ValueError("housing: the mounting pads are larger than half the bottom face")

    # ------------------------------------------------------------ surface predicates (global points)
    def on_bore(self, k: int, X, tol: float) -> np.ndarray:
        """Points (n, 3) on the cylindrical bore surface of seat ``k`` (within ``tol`` m)."""
        x = self.to_local(X)
        c = self.local_seats[k]
        r = np.hypot(x[:, 0] - c[0], x[:, 1] - c[1])
        w = self.seat_width[k]
        return (np.abs(r - self.bore_radius[k]) < tol) & (np.abs(x[:, 2] - c[2]) <= w / 2 + tol)

    def on_foot_patch(self, k: int, X, tol: float) -> np.ndarray:
        """Points on the bolted face of foot ``k`` (the pad's face)."""
        x = self.to_local(X)
        c = self.to_local(self.foot_centres()[k])
        return (np.abs(x[:, 1] - c[1]) < tol) & (np.hypot(x[:, 0] - c[0], x[:, 2] - c[2])
                                                 <= self.foot_size / 2 + tol)


def mesh_housing(geom: SolidHousingGeometry):
    """Mesh the housing with gmsh: ``(points (n, 3) global m, tets (T, 4) int)``.

    Raises ValueError for impossible dimensions and RuntimeError if gmsh fails.
    """
    geom.check()
    import gmsh  # imported here: only building a new housing needs it

    mm = 1e3
    x0, x1, y, z0, z1 = (v * mm for v in geom.cavity())
    X0, X1, Y, Z0, Z1 = (v * mm for v in geom.outer())
    seats = geom.local_seats * mm
    own = not gmsh.isInitialized()
    if own:
        gmsh.initialize(["-noenv"], readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)
        gmsh.model.add("reducer_housing")
        occ = gmsh.model.occ
        outer = occ.addBox(X0, -Y, Z0, X1 - X0, 2 * Y, Z1 - Z0)
        cav = occ.addBox(x0, -y, z0, x1 - x0, 2 * y, z1 - z0)
        body, _ = occ.cut([(3, outer)], [(3, cav)])
        tools = []
        for k in range(4):
            r, w = geom.bore_radius[k] * mm, geom.seat_width[k] * mm
            cx, cy, cz = seats[k]
            tools.append((3, occ.addCylinder(cx, cy, cz - w / 2, 0, 0, w, r + geom.boss_wall_thickness * mm)))
        f, h = geom.foot_size * mm, geom.foot_height * mm
        for xc in (X0 + f / 2, X1 - f / 2):
            for zc in (Z0 + f / 2, Z1 - f / 2):
                tools.append((3, occ.addCylinder(xc, -Y - h, zc, 0, h + 1.0, 0, f / 2)))
        body, _ = occ.fuse(body, tools)
        bores = []
        for k in range(4):
            r, w = geom.bore_radius[k] * mm, geom.seat_width[k] * mm
            cx, cy, cz = seats[k]
            bores.append((3, occ.addCylinder(cx, cy, cz - w / 2 - 1.0, 0, 0, w + 2.0, r)))
        body, _ = occ.cut(body, bores)
        occ.synchronize()
        hs = geom.element_size * mm
        gmsh.option.setNumber("Mesh.MeshSizeMax", hs)
        gmsh.option.setNumber("Mesh.MeshSizeMin", hs / 3)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 12)
        gmsh.model.mesh.generate(3)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        etags, conn = gmsh.model.mesh.getElementsByType(4)
        if len(etags) == 0:
            raise RuntimeError("gmsh produced no tetrahedra for the housing")
    finally:
        if own:
            gmsh.finalize()
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)
    tets = index[conn.astype(np.int64)].reshape(-1, 4)
    used = np.unique(tets)
    remap = np.full(tags.size, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    local = coords.reshape(-1, 3)[used] / mm
    return geom.to_global(local), remap[tets]
