"""The ``reducer`` command line: one sub-command per job, each a thin layer over a module.

Sub-commands register here with :func:`_commands`; each entry is
``name -> (module, help)`` where the module has ``add_arguments(parser)`` and
``run(args) -> int``.
"""
from __future__ import annotations

import argparse
import importlib
import sys


def _commands() -> dict[str, tuple[str, str]]:
    return {
        "runup": ("harness.runup.job", "run-up through the FMU: order tracking, resonance table, report (main job)"),
        "excitation": ("harness.jobs.excitation", "mesh excitation: stiffness, STE, friction tables and report"),
        "modes": ("harness.jobs.modes", "modal analysis of the structural model (natural frequencies, mode shapes)"),
        "housing": ("harness.jobs.housing", "housing superelement: build/refresh, mesh and mode summary, export (npz/mtx/op4)"),
        "calibrate": ("harness.jobs.calibrate", "model updating of the structural model against the study's modal table"),
        "orders": ("harness.jobs.orders", "steady-state order response of the model at every speed (no time "
                                         "simulation): the run-up's reference"),
        "doe": ("harness.doe.job", "sensitivity study (Latin hypercube through the FMU, contributions, Pareto charts)"),
        "cycle": ("harness.cycle.job", "drive cycle through the FMU: a speed/torque trace, contact loss and impacts, "
                                       "tip-in/tip-out peaks, spectrograms, orders"),
        "flanks": ("harness.jobs.flanks", "measured flank traces: whole-gear waviness map, fitted components"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reducer", description="EV reducer gear-whine toolchain")
    sub = parser.add_subparsers(dest="command", required=True)
    modules = {}
    for name, (modname, help_text) in _commands().items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=help_text, description=(mod.__doc__ or "").strip().splitlines()[0])
        mod.add_arguments(p)
        modules[name] = mod
    args = parser.parse_args(argv)
    # imported here, not at module level: spawned worker processes re-import the main
    # module, and a module-level import would put the repository's reducer_fmu in every
    # worker ahead of the copy bundled in the FMU
    from reducer_fmu.model.conversion import ModelError

    try:
        return int(modules[args.command].run(args) or 0)
    except ModelError as exc:
        print(f"reducer: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
