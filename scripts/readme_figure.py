"""The README's picture: order 23 at one housing location from a run-up's own files, small.

Run: ``python scripts/readme_figure.py [RUN_DIR] [--location output_bearing] [--out docs/img/order_cut_23.png]``

RUN_DIR is the folder of ``reducer runup models/ev_reducer.toml --out RUN_DIR`` (default
results/runup). The cuts and their steady-state references are read back from the run's
``order_cuts.uff`` (harness.output.read_uff), the peaks from ``resonances.json``,
and drawn for the three directions of one location as the run-up's order-cut figure draws them
(run-up over the steady state, the two largest peaks marked), saved as a palette PNG of a few
tens of kB.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def order_sets(uff_path: Path, order: float, channels: list[str]) -> dict:
    """``{channel: (rpm, amplitude, steady_rpm, steady_amplitude)}`` of one order from an order_cuts.uff."""
    import pyuff

    uff = pyuff.UFF(str(uff_path))
    want = {}
    tag = f"order {order:g} ("
    sets = uff.read_sets(list(range(uff.get_n_sets())))
    for s in sets:
        name, title = s["id2"].strip(), s["id1"]
        if name in channels and title.startswith(tag):
            kind = "steady" if title.endswith("steady state") else "cut"
            want.setdefault(name, {})[kind] = (np.asarray(s["x"]), np.asarray(s["data"]))
    missing = [c for c in channels if c not in want or len(want[c]) < 2]
    if missing:
        raise SystemExit(f"{uff_path}: no order {order:g} cut of {missing}")
    return want


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", nargs="?", type=Path, default=Path("results/runup"))
    ap.add_argument("--location", default="output_bearing", help="bearing seat or sensor (default output_bearing)")
    ap.add_argument("--order", type=float, default=23.0)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "order_cut_23.png")
    a = ap.parse_args(argv)

    res = json.loads((a.run / "resonances.json").read_text())
    sec = next(s for s in res["orders"] if abs(s["order"] - a.order) < 1e-9)
    rows = [c for c in sec["channels"] if c["seat"] == a.location]
    if len(rows) != 3:
        raise SystemExit(f"{a.run}/resonances.json: no location {a.location!r}")
    names = [c["channel"] for c in rows]
    data = order_sets(a.run / "order_cuts.uff", a.order, names)
    rpm = data[names[0]]["cut"][0]
    amp = np.column_stack([data[n]["cut"][1] for n in names])
    steady = (data[names[0]]["steady"][0], np.column_stack([data[n]["steady"][1] for n in names]))
    pk = [(i, p) for i, c in enumerate(rows) for p in c["peaks"]]
    peaks = SimpleNamespace(channel=np.array([i for i, _ in pk]), rpm=np.array([p["rpm"] for _, p in pk]),
                            amplitude=np.array([p["amplitude_m_per_s2"] for _, p in pk]),
                            frequency_hz=np.array([p["excitation_hz"] for _, p in pk]))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.3), sharex=True)
    for i, (ax, c) in enumerate(zip(axes, rows)):
        ax.plot(steady[0], steady[1][:, i], color="0.72", lw=3.0, label="steady state (reducer orders)")
        ax.plot(rpm, amp[:, i], color="C0", lw=1.1, label="run-up through the FMU")
        sel = peaks.channel == i
        top = np.argsort(peaks.amplitude[sel])[::-1][:2]
        for r, y, f in zip(peaks.rpm[sel][top], peaks.amplitude[sel][top], peaks.frequency_hz[sel][top]):
            ax.plot(r, y, "v", color="C3", ms=4)
            ax.annotate(f"{r:.0f} rpm\n{f:.0f} Hz", (r, y), xytext=(4, 2), textcoords="offset points", fontsize=7)
        ax.set_title(f"{a.location} {c['direction']}", fontsize=9)
        ax.set_xlim(res["rpm_from"], res["rpm_to"])
        ax.set_ylim(0, 1.25 * max(amp[:, i].max(), steady[1][:, i].max()))
        ax.set_xlabel("pinion speed (rpm)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"order {a.order:g}, {res['scaling'].upper()} (m/s2)", fontsize=8)
    axes[2].legend(fontsize=7, loc="upper left", frameon=False)
    fig.suptitle(f"Order {a.order:g} ({sec['label']}) of the housing acceleration at {a.location}: run-up "
                 f"{res['rpm_from']:g} -> {res['rpm_to']:g} rpm at {res['torque_Nm']:g} N.m", fontsize=10)
    fig.tight_layout()
    tmp = a.out.with_suffix(".full.png")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    from PIL import Image

    img = Image.open(tmp).convert("RGB")
    img.quantize(colors=64, method=Image.Quantize.MEDIANCUT).save(a.out, optimize=True)
    tmp.unlink()
    print(f"wrote {a.out} ({a.out.stat().st_size / 1e3:.0f} kB) from {a.run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
