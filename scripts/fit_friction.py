#!/usr/bin/env python3
"""Least-squares fit of the study's friction regression (eqs. 2-3) to Xu et al. 2007.

The study identifies b0..b9 of

    mu = exp(f) b0 Ph^b1 |SR|^b2 Ve^b3 eta0^b4 R^b5                       (eq. 2)
    f  = b6 + b7 ln(h/Ra) + b8 exp(-|SR| Ph eta0) + b9 ln(eta0 Ve)        (eq. 3)

(Ph GPa, eta0 mPa.s, Ve m/s, R m, h/Ra dimensionless) "from numerical regression"
but prints no values. This script identifies them against the closest published
model, Xu, Kahraman et al. 2007 (method.md section 3; reducer_fmu.excitation.friction.mu_xu2007),
over the operating envelope of the model's gear pair:

* input speed 500 - 10000 rpm (log-spaced), input torque 10 - 300 N.m (log-spaced);
* positions along the whole active path of contact (uniform in s, s = 0 excluded:
  ln|SR| is -inf there and both models give mu = 0 exactly);
* flank roughness Ra 0.4 - 1.6 um (the study's DOE range), both flanks equal;
* dynamic viscosity 0.5 - 2 x the model's eta0 (about +/-15 C of oil temperature).
  The study's envelope does not vary eta0; without this band ln(eta0) would be a
  constant column and b4 would be unidentifiable (absorbed in b6). With it the fit
  carries Xu's viscosity trend, so the coefficients stay usable if [lubricant] changes.
* load per unit length from the input torque: F_n = T / (rb1 cos(beta_b)) over the
  mean total contact-line length b eps_alpha / cos(beta_b); Ph (Hertz) and h
  (Dowson-Toyoda central) from reducer_fmu.excitation.friction at each point.

Eq. 2 is linear in ln mu. It is over-parametrised, and the fit fixes two coefficients:

* b0 = 1: b0 and exp(b6) are one factor (ln b0 + b6); b6 carries it.
* b9 = 0: ln(eta0 Ve) = ln(eta0) + ln(Ve) is exactly the sum of the b4 and b3
  columns, so only b3 + b9 and b4 + b9 are identifiable; b9 = 0 puts the effect in
  b3 and b4. The remaining 8-column design (b1..b8) is checked to have full rank.

Fit quality reported: RMS of ln(mu_fit / mu_xu) and max |mu_fit / mu_xu - 1| over the
fitting grid, over its points at the model's own eta0 only (the study's envelope), and
without the neighbourhood |SR| < 0.05 of the pitch point, where mu -> 0 in both.

Usage::

    python scripts/fit_friction.py [models/ev_reducer.toml] [--write]

``--write`` rewrites only the ``regression_coefficients = [...]`` line of the model
file (comments and everything else untouched). Re-run after changing [pair],
[material] or [lubricant].
"""
from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from reducer_fmu.excitation import friction  # noqa: E402
from reducer_fmu.excitation.geometry import pair_geometry  # noqa: E402
from reducer_fmu.model.schema import load_model  # noqa: E402
from reducer_fmu.model.units import RPM, UM  # noqa: E402

DEFAULT_MODEL = ROOT / "models" / "ev_reducer.toml"
SR_NEAR_PITCH = 0.05  # quality is also reported without |SR| < this (mu -> 0 there, errors irrelevant)


@dataclass(frozen=True)
class Envelope:
    """Operating envelope of the fit (file units at the edge, as labelled)."""

    speed_rpm: tuple[float, float] = (500.0, 10000.0)
    torque_nm: tuple[float, float] = (10.0, 300.0)
    ra_um: tuple[float, float] = (0.4, 1.6)
    eta_factor: tuple[float, float] = (0.5, 2.0)
    n_speed: int = 9
    n_torque: int = 9
    n_ra: int = 7
    n_eta: int = 5  # odd: the middle value is the model's eta0 exactly
    n_positions: int = 60


def envelope_samples(model, env: Envelope = Envelope()) -> dict:
    """Contact states over the envelope, flattened; SI arrays of equal length.

    Keys: ``ph`` (Pa), ``sr``, ``ve`` (m/s), ``eta0`` (Pa.s), ``r`` (m), ``h`` (m),
    ``ra`` (m), plus ``nominal_eta`` (bool: eta0 equals the model's).
    """
    g = pair_geometry(model.pair)
    speeds = np.geomspace(*env.speed_rpm, env.n_speed) * RPM
    torques = np.geomspace(*env.torque_nm, env.n_torque)
    ras = np.linspace(*env.ra_um, env.n_ra) * UM
    etas = model.lubricant.eta0 * np.geomspace(*env.eta_factor, env.n_eta)
    # midpoints of equal segments of the active path; drop an exact pitch point
    edges = np.linspace(g.s_start, g.s_end, env.n_positions + 1)
    s = 0.5 * (edges[1:] + edges[:-1])
    s = s[s != 0.0]

    w = friction.load_per_length(friction.normal_force(g, torques), friction.mean_contact_length(g))
    kin = {k: [] for k in ("ve", "sr", "r")}
    for omega in speeds:  # 9 speeds: kinematics is already vectorised over s
        k = friction.kinematics(g, s, omega)
        for name in kin:
            kin[name].append(k[name])
    ve = np.asarray(kin["ve"])[:, None, None, None, :]  # (speed, torque, ra, eta, s)
    sr = np.asarray(kin["sr"])[:, None, None, None, :]
    r = np.asarray(kin["r"])[:, None, None, None, :]
    w = w[None, :, None, None, None]
    ra = ras[None, None, :, None, None]
    eta = etas[None, None, None, :, None]
    lub = [type(model.lubricant)(eta0=float(e), alpha_pv=model.lubricant.alpha_pv) for e in etas]
    h = np.stack([friction.film_thickness(ve, r, w, model.material, lb)[:, :, :, 0, :] for lb in lub],
                 axis=3)
    ph = friction.hertz_pressure(w, r, model.material)
    shape = np.broadcast_shapes(ve.shape, w.shape, ra.shape, eta.shape)
    out = {name: np.broadcast_to(v, shape).ravel()
           for name, v in (("ph", ph), ("sr", sr), ("ve", ve), ("eta0", eta), ("r", r), ("h", h),
                           ("ra", ra))}
    out["nominal_eta"] = np.isclose(out["eta0"], model.lubricant.eta0, rtol=1e-12)
    return out


def xu_reference(samples: dict) -> np.ndarray:
    """Xu et al. 2007 friction coefficient at the samples."""
    return friction.mu_xu2007(samples["ph"], samples["sr"], samples["ve"], samples["eta0"],
                              samples["r"], samples["ra"])


def regression(coeffs, samples: dict) -> np.ndarray:
    """Eqs. 2-3 with ``coeffs`` (b0..b9) at the samples."""
    return friction.mu_regression(coeffs, samples["ph"], samples["sr"], samples["ve"],
                                  samples["eta0"], samples["r"], samples["h"], samples["ra"])


def fit(samples: dict, mu_ref: np.ndarray) -> tuple[np.ndarray, dict]:
    """Least squares on ln mu with b0 = 1 and b9 = 0 fixed (module docstring).

    Returns ``(b0..b9, info)``; ``info`` has the rank, singular values and condition
    number of the 8-column design (b1..b8).
    """
    x = friction.regression_design(samples["ph"], samples["sr"], samples["ve"], samples["eta0"],
                                   samples["r"], samples["h"], samples["ra"])
    free = x[:, :8]  # b1..b8; column 9 (b9) = column 3 + column 4, fixed at b9 = 0
    # column scaling so the rank test and the conditioning are about the model, not units
    scale = np.linalg.norm(free, axis=0)
    sol, _, rank, sv = np.linalg.lstsq(free / scale, np.log(mu_ref), rcond=None)
    if rank < free.shape[1]:
        raise RuntimeError(f"design matrix rank {rank} < {free.shape[1]}: envelope too narrow")
    coeffs = np.concatenate([[1.0], sol / scale, [0.0]])
    return coeffs, {"rank": int(rank), "singular_values": sv, "condition": float(sv[0] / sv[-1])}


def fit_quality(coeffs, samples: dict, mu_ref: np.ndarray, mask=None) -> dict:
    """RMS of ln(mu_fit / mu_ref) and max |mu_fit / mu_ref - 1| (over ``mask`` if given)."""
    ratio = regression(coeffs, samples) / mu_ref
    if mask is not None:
        ratio = ratio[mask]
    return {"rms_log": float(np.sqrt(np.mean(np.log(ratio) ** 2))),
            "max_rel": float(np.max(np.abs(ratio - 1.0))), "n": int(ratio.size)}


_LINE = re.compile(r"^(?P<head>regression_coefficients\s*=\s*)\[[^\]\n]*\](?P<tail>[^\n]*)$",
                   re.MULTILINE)


def format_coefficients(coeffs) -> str:
    """TOML array text of ``coeffs``: 10 significant digits, always written as TOML floats."""
    def one(c: float) -> str:
        txt = f"{float(c):.10g}"
        return txt if any(ch in txt for ch in ".en") else txt + ".0"
    return "[" + ", ".join(one(c) for c in coeffs) + "]"


def rewrite_coefficients(text: str, coeffs) -> str:
    """``text`` with only the ``regression_coefficients = [...]`` line replaced."""
    new, n = _LINE.subn(lambda m: m["head"] + format_coefficients(coeffs) + m["tail"], text)
    if n != 1:
        raise ValueError(f"expected exactly one single-line 'regression_coefficients = [...]', found {n}")
    return new


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default=str(DEFAULT_MODEL), help="model file (TOML)")
    ap.add_argument("--write", action="store_true",
                    help="rewrite the regression_coefficients line of the model file")
    args = ap.parse_args(argv)

    model = load_model(args.model)
    samples = envelope_samples(model)
    mu_ref = xu_reference(samples)
    coeffs, info = fit(samples, mu_ref)
    q_all = fit_quality(coeffs, samples, mu_ref)
    q_nom = fit_quality(coeffs, samples, mu_ref, samples["nominal_eta"])
    q_far = fit_quality(coeffs, samples, mu_ref, np.abs(samples["sr"]) >= SR_NEAR_PITCH)

    names = [f"b{i}" for i in range(10)]
    print(f"model: {args.model}")
    print(f"fit of eqs. 2-3 to Xu 2007 over {q_all['n']} points "
          f"(design rank {info['rank']}/8, condition {info['condition']:.3g}; b0 = 1, b9 = 0 fixed)")
    for n, c in zip(names, coeffs):
        print(f"  {n} = {c:+.10g}")
    print(f"  mu_xu range {mu_ref.min():.3g} .. {mu_ref.max():.3g}")
    print(f"quality, whole grid:        RMS ln error {q_all['rms_log']:.4f}, "
          f"max relative error {q_all['max_rel']:.3f}")
    print(f"quality, model's eta0 only: RMS ln error {q_nom['rms_log']:.4f}, "
          f"max relative error {q_nom['max_rel']:.3f} ({q_nom['n']} points)")
    print(f"quality, |SR| >= {SR_NEAR_PITCH:g}:       RMS ln error {q_far['rms_log']:.4f}, "
          f"max relative error {q_far['max_rel']:.3f} ({q_far['n']} points)")
    print(f"regression_coefficients = {format_coefficients(coeffs)}")
    if args.write:
        path = Path(args.model)
        path.write_text(rewrite_coefficients(path.read_text(encoding="utf-8"), coeffs), encoding="utf-8")
        load_model(path)  # the rewritten file must still validate
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
