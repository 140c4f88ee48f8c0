"""Tables of the nonlinear mesh: convergence, against the linear mesh, against the torque, the drive cycle."""
from __future__ import annotations

import csv
import json


from .core import g3, made_by, python, run, sci, table

def _md_tables(text: str) -> list[str]:
    """The markdown tables a command printed, in order."""
    out, cur = [], []
    for ln in text.splitlines():
        if ln.startswith("|"):
            cur.append(ln)
        elif cur:
            out.append("\n".join(cur) + "\n")
            cur = []
    if cur:
        out.append("\n".join(cur) + "\n")
    return out


def nonlinear_convergence_table() -> str:
    r = run("nonlinear_convergence", python("benchmarks/bench_nonlinear_convergence.py"), {"OMP_NUM_THREADS": "1"})
    return made_by("OMP_NUM_THREADS=1 python benchmarks/bench_nonlinear_convergence.py", r) + _md_tables(r.stdout)[0]


def nonlinear_vs_linear_table() -> str:
    r = run("nonlinear_vs_linear", python("benchmarks/bench_nonlinear_vs_linear.py"), {"OMP_NUM_THREADS": "1"})
    head = next((ln for ln in r.stdout.splitlines() if ln.startswith("real law: total stiffness")), "")
    tabs = _md_tables(r.stdout)
    note = ""
    if len(tabs) > 1:
        rows = [ln.split("|")[5:7] for ln in tabs[1].splitlines()[2:]]
        worst = max(abs(float(a)) for a, _ in rows)
        note = (f"\nWith the constant-stiffness law (the second table the command prints) the same runs agree to "
                f"{sci(worst, 1)} (combined) and {sci(max(float(b) for _, b in rows), 1)} (worst output).\n")
    return (made_by("OMP_NUM_THREADS=1 python benchmarks/bench_nonlinear_vs_linear.py", r,
                    note=f"; the real law, {head.replace('real law: ', '')}" if head else "")
            + tabs[0] + note)


def mesh_model_table(rpms=(4400.0, 5800.0), waviness=(2.5, 10.0)) -> str:
    """docs/nonlinear.md section 7: linear against nonlinear mesh, order 23, over the torque."""
    cols, rows, last = None, [], None
    for rpm in rpms:
        r = run(f"mesh_model_{rpm:g}", python("examples/mesh_model_comparison.py", "--rpm", f"{rpm:g}",
                                               "--waviness-um", *[f"{w:g}" for w in waviness],
                                               "--out", "{dir}/table.csv"), {"OMP_NUM_THREADS": "1"})
        last = r
        with open(r.dir / "table.csv") as fh:
            data = list(csv.DictReader(fh))
        for w in waviness:
            sel = [d for d in data if float(d["waviness_pp_um"]) == w and d["linear_o23_rms_m_s2"] not in ("", "nan")]
            low = [d for d in sel if float(d["torque_nm"]) <= 50.0]
            high = [d for d in sel if float(d["torque_nm"]) > 50.0]
            cols = cols or [f"{float(d['torque_nm']):g} N.m" for d in low] + (
                [f"{float(high[0]['torque_nm']):g}-{float(high[-1]['torque_nm']):g} N.m"] if high else [])
            cells = []
            for d in low:
                diff, worst, loss = (float(d[k]) for k in ("relative_difference", "worst_output_relative_difference",
                                                           "contact_loss_fraction"))
                cell = f"{100 * diff:+.1f} % ({100 * worst:.1f} %)"
                if loss > 0:
                    cell += f", loss {100 * loss:.1f} %"
                cells.append(cell)
            if high:
                big = max(abs(float(d["relative_difference"])) for d in high)
                worst = max(float(d["worst_output_relative_difference"]) for d in high)
                cells.append(f"<= {100 * big:.1f} % ({100 * worst:.1f} %)")
            rows.append((f"{rpm:g}", f"{w:g} um", *cells))
    cmd = "OMP_NUM_THREADS=1 python examples/mesh_model_comparison.py --rpm R --waviness-um " + " ".join(
        f"{w:g}" for w in waviness)
    return (made_by(cmd, last, note=f", R = {', '.join(f'{r:g}' for r in rpms)}")
            + "Combined linear / nonlinear - 1 of the order-23 RMS, worst output in brackets, contact loss where "
              "there is any.\n\n"
            + table(("rpm", "pinion waviness", *cols), rows))


def cycle_mesh_table() -> str:
    """docs/nonlinear.md section 8: the shipped drive cycle through both meshes."""
    r = run("cycle_mesh_models", python("examples/cycle_mesh_models.py", "--json", "{dir}/cycle.json"),
            {"OMP_NUM_THREADS": "1"})
    d = json.loads((r.dir / "cycle.json").read_text())
    locs = list(d["events"][0]["peak_nonlinear_m_s2"])
    rows = []
    for k, ev in enumerate(d["events"]):
        label = f"{ev['kind']} {ev['time_s']:.3f} s" + (", nonlinear / linear (m/s2)" if k == 0 else "")
        rows.append((label, *(f"{g3(ev['peak_nonlinear_m_s2'][n])} / {g3(ev['peak_linear_m_s2'][n])}" for n in locs)))
    short = [n.replace("housing.", "") for n in locs]
    return (made_by("OMP_NUM_THREADS=1 python examples/cycle_mesh_models.py", r)
            + f"Contact lost (neither flank loaded) {100 * d['contact_loss_fraction']:.2f} % of the "
              f"{d['duration_s']:.2f} s; {d['impact_count']} impacts.\n\n"
            + table(("event", *short), rows))


# ================================================================== slow: DOE
