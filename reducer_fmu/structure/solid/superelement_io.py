"""Read and write reduced housings (superelements) from/for FE codes: .npz, .mtx, Nastran OP4.

Every format carries the same content (:mod:`.superelement`): K and M (SI) on the DOF
order "interface nodes, each x y z [thx thy thz], then the modal coordinates", and an
**interface map** saying which rows are which:

``.npz`` (one file): arrays ``K``, ``M`` (dense), ``node_names``, ``node_kinds``
    (seat/mount/sensor), ``node_xyz`` (n, 3) m, ``node_ndof`` (6 or 3), ``n_modal``;
    optional ``reduction``, ``omega_fixed`` (rad/s), ``E_ref``, ``rho_ref``,
    ``input_hash``, ``info`` (JSON).
``.mtx`` (Matrix Market, dense or sparse, general or symmetric): the stiffness file,
    the mass file, and the interface map as JSON next to the stiffness file:
    ``<stem>.interface.json``.
``.op4`` (Nastran OUTPUT4, formatted, :mod:`.op4`): matrices ``KAA`` and ``MAA`` in one
    file (or ``KHH``/``MHH``, or the mass in its own file), and ``<stem>.interface.json``.

Interface map JSON::

    {"format": "reducer-fmu superelement v1", "units": "SI", "reduction": "craig_bampton",
     "nodes": [{"name": "input_left", "kind": "seat", "xyz_m": [0, 0, -0.045], "dofs": 6}, ...],
     "modal_coordinates": 180}

Checks on reading (each error names the file): readable, the matrices present, square,
of the size the map gives, finite, symmetric (``max |A - A^T| / max |A| <= 1e-6``), K
positive semi-definite and M positive definite (to the same relative allowance), the
4 seats present with 6 DOF, kinds known, sensors with 3 or 6 DOF, names unique.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp

from .superelement import FORMAT, KINDS, SEAT_NAMES, InterfaceNode, Superelement

SYMMETRY_RTOL = 1e-6
FORMATS = ("npz", "mtx", "op4")


class SuperelementError(ValueError):
    """A superelement file is malformed; the message names the file."""


def interface_path(stiffness_path) -> Path:
    p = Path(stiffness_path)
    return p.with_name(p.stem + ".interface.json")


# ------------------------------------------------------------------------ reading
def _dense(a):
    return a.toarray() if sp.issparse(a) else np.asarray(a)


def _read_interface(path: Path) -> dict:
    if not path.exists():
        raise SuperelementError(f"{path}: missing interface map (which rows are seats, mounts, sensors and "
                                f"modal coordinates); write it as JSON, see reducer_fmu.structure.solid.superelement_io")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SuperelementError(f"{path}: cannot read the interface map: {exc}") from None
    if not isinstance(data, dict) or "nodes" not in data:
        raise SuperelementError(f"{path}: the interface map needs a \"nodes\" list")
    try:
        nodes = [(str(n["name"]), str(n["kind"]), [float(v) for v in n["xyz_m"]], int(n["dofs"]))
                 for n in data["nodes"]]
        n_modal = int(data.get("modal_coordinates", 0))
    except (KeyError, TypeError, ValueError) as exc:
        raise SuperelementError(f"{path}: each node needs name, kind, xyz_m (3 values) and dofs ({exc})") from None
    return {"nodes": nodes, "n_modal": n_modal, "reduction": str(data.get("reduction", "unknown"))}


def _read_op4(path: Path, names) -> np.ndarray:
    from .op4 import OP4Error, read_op4

    try:
        mats = read_op4(path)
    except (OP4Error, OSError) as exc:
        raise SuperelementError(f"cannot read as Nastran OP4: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - any parser failure is a malformed file
        raise SuperelementError(f"{path}: cannot read as Nastran OP4: {exc}") from None
    for name in names:
        if name in mats:
            return mats[name]
    if len(mats) == 1:
        return next(iter(mats.values()))
    raise SuperelementError(f"{path}: no matrix {' or '.join(names)} (matrices: {', '.join(mats) or 'none'})")


def _read_mtx(path: Path) -> np.ndarray:
    try:
        return _dense(scipy.io.mmread(str(path))).astype(float)
    except Exception as exc:  # noqa: BLE001
        raise SuperelementError(f"{path}: cannot read as Matrix Market: {exc}") from None


def read_superelement(path, mass_path=None) -> Superelement:
    """Read a superelement (module docstring); raise :class:`SuperelementError` naming the file."""
    path = Path(path)
    if not path.exists():
        raise SuperelementError(f"{path}: no such file")
    suffix = path.suffix.lower()
    extra = {}
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                files = set(z.files)
                need = {"K", "M", "node_names", "node_kinds", "node_xyz", "node_ndof", "n_modal"}
                if not need <= files:
                    raise SuperelementError(f"{path}: missing array(s) {', '.join(sorted(need - files))} "
                                            f"(K, M and the interface map)")
                K, M = np.asarray(z["K"], dtype=float), np.asarray(z["M"], dtype=float)
                nodes = [(str(a), str(b), list(map(float, c)), int(d)) for a, b, c, d in
                         zip(z["node_names"], z["node_kinds"], np.asarray(z["node_xyz"]).reshape(-1, 3),
                             z["node_ndof"])]
                meta = {"n_modal": int(z["n_modal"]),
                        "reduction": str(z["reduction"]) if "reduction" in files else "unknown"}
                for key in ("omega_fixed", "E_ref", "rho_ref"):
                    if key in files:
                        extra[key] = np.asarray(z[key], dtype=float) if key == "omega_fixed" else float(z[key])
                if "input_hash" in files:
                    extra["input_hash"] = str(z["input_hash"])
                if "info" in files:
                    extra["info"] = json.loads(str(z["info"]))
        except SuperelementError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise SuperelementError(f"{path}: cannot read the superelement: {exc}") from None
        meta["nodes"] = nodes
        pK = pM = path
    elif suffix in (".mtx", ".op4"):
        meta = _read_interface(interface_path(path))
        pK = path
        if suffix == ".mtx":
            if mass_path is None:
                raise SuperelementError(f"{path}: a .mtx stiffness needs its mass file ([housing].mass_file)")
            pM = Path(mass_path)
            K, M = _read_mtx(pK), _read_mtx(pM)
        else:
            K = _read_op4(pK, ("KAA", "KHH", "K"))
            pM = Path(mass_path) if mass_path else pK
            M = _read_op4(pM, ("MAA", "MHH", "M"))
    else:
        raise SuperelementError(f"{path}: unsupported superelement file {suffix!r} (use .npz, .mtx or .op4)")
    return _validated(K, M, meta, pK, pM, extra)


def _check_matrix(a, n, path, name, definite):
    from reducer_fmu.structure.housing_files import _check_matrix as check

    return check(a, path, name, SYMMETRY_RTOL, definite, n=n,
                 size_text=f"{n} x {n} (the interface map's DOF + modal coordinates)", error=SuperelementError)


def _validated(K, M, meta, pK, pM, extra) -> Superelement:
    nodes = []
    seen = set()
    for name, kind, xyz, ndof in meta["nodes"]:
        if name in seen:
            raise SuperelementError(f"{pK}: interface node {name!r} appears twice")
        seen.add(name)
        if kind not in KINDS:
            raise SuperelementError(f"{pK}: interface node {name!r}: kind must be one of {', '.join(KINDS)}, got {kind!r}")
        if len(xyz) != 3 or not np.all(np.isfinite(xyz)):
            raise SuperelementError(f"{pK}: interface node {name!r}: xyz_m must be 3 finite values")
        if ndof not in ((3, 6) if kind == "sensor" else (6,)):
            raise SuperelementError(f"{pK}: interface node {name!r} ({kind}) cannot have {ndof} DOF")
        nodes.append(InterfaceNode(name, kind, tuple(xyz), ndof))
    missing = [s for s in SEAT_NAMES if s not in {n.name for n in nodes if n.kind == "seat"}]
    if missing:
        raise SuperelementError(f"{pK}: interface map has no seat node(s) {', '.join(missing)}")
    if meta["n_modal"] < 0:
        raise SuperelementError(f"{pK}: modal_coordinates must be >= 0")
    n = sum(nd.n_dof for nd in nodes) + meta["n_modal"]
    K = _check_matrix(np.asarray(K, dtype=float), n, pK, "stiffness K", definite=False)
    M = _check_matrix(np.asarray(M, dtype=float), n, pM, "mass M", definite=True)
    return Superelement(K=K, M=M, nodes=tuple(nodes), n_modal=meta["n_modal"], reduction=meta["reduction"],
                        **extra)


# ------------------------------------------------------------------------ writing
def save_npz(se: Superelement, path) -> Path:
    """Write ``se`` as one .npz (atomically: temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
    np.savez_compressed(
        tmp, format=np.str_(FORMAT), K=se.K, M=se.M,
        node_names=np.array([n.name for n in se.nodes], dtype=str),
        node_kinds=np.array([n.kind for n in se.nodes], dtype=str),
        node_xyz=np.array([n.xyz for n in se.nodes], dtype=float).reshape(-1, 3),
        node_ndof=np.array([n.n_dof for n in se.nodes], dtype=np.int64),
        n_modal=np.int64(se.n_modal), reduction=np.str_(se.reduction), omega_fixed=se.omega_fixed,
        E_ref=np.float64(se.E_ref), rho_ref=np.float64(se.rho_ref), input_hash=np.str_(se.input_hash),
        info=np.str_(json.dumps(se.info, sort_keys=True)))
    os.replace(tmp, path)
    return path


def stored_hash(path) -> str | None:
    """The input hash recorded in a superelement .npz, or None if unreadable."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return str(z["input_hash"]) if "input_hash" in z.files else None
    except Exception:  # noqa: BLE001 - any unreadable file is simply not a cache hit
        return None


def interface_map(se: Superelement) -> dict:
    return {"format": FORMAT, "units": "SI", "reduction": se.reduction,
            "nodes": [{"name": n.name, "kind": n.kind, "xyz_m": list(n.xyz), "dofs": n.n_dof} for n in se.nodes],
            "modal_coordinates": se.n_modal,
            "fixed_interface_frequencies_hz": (se.omega_fixed / (2 * np.pi)).tolist(),
            "input_hash": se.input_hash}


def write_superelement(se: Superelement, path, fmt: str | None = None) -> list[Path]:
    """Write ``se`` to ``path`` in ``fmt`` (npz/mtx/op4, default from the suffix); return the files.

    mtx: ``path`` is the stiffness, the mass goes to ``<stem>.M.mtx``; mtx and op4 write
    ``<stem>.interface.json`` beside. OP4 is written formatted (ASCII), double precision.
    """
    path = Path(path)
    fmt = (fmt or path.suffix.lstrip(".")).lower()
    if fmt not in FORMATS:
        raise ValueError(f"superelement format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "npz":
        return [save_npz(se, path)]
    files = []
    if fmt == "mtx":
        pM = path.with_name(path.stem + ".M.mtx")
        scipy.io.mmwrite(str(path), np.asarray(se.K), precision=17)
        scipy.io.mmwrite(str(pM), np.asarray(se.M), precision=17)
        files += [path, pM]
    else:
        from .op4 import write_op4

        write_op4(path, {"KAA": se.K, "MAA": se.M})
        files.append(path)
    ip = interface_path(path)
    ip.write_text(json.dumps(interface_map(se), indent=1), encoding="utf-8")
    return files + [ip]
