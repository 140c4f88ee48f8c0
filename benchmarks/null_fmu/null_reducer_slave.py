"""Null reducer slave: the product FMU's interface with a ``do_step`` that does nothing.

Baseline for the FMU speed benchmark: the cost of one communication step through
pythonfmu and the host (set 2 inputs, ``fmi2DoStep``, get 17 outputs) with no physics, so
that the real FMU's cost can be quoted as a ratio to it. Inputs, outputs, units and
ModelStructure are those the product declares (SI on the interface; rpm and um are
display units only).

The script name ``null_reducer_slave`` must stay unique among the pythonfmu FMUs a host
loads: pythonfmu imports the slave as a top-level module, and a second FMU with the same
script name silently runs the first one's code.
"""
import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

SEATS = ("input_left", "input_right", "output_left", "output_right")
AXES = ("ax", "ay", "az")
ACCELERATIONS = tuple(f"housing.{seat}.{axis}" for seat in SEATS for axis in AXES)
SCALAR_OUTPUTS = ("dte", "mesh_force", "output_speed", "output_torque", "mesh_power_loss")
OUTPUTS = ACCELERATIONS + SCALAR_OUTPUTS
INPUTS = ("motor_speed", "motor_torque")


def interface_table():
    """Metadata of the product interface, for ``fmi_description.annotate_model_description``.

    Outputs are computed in ``do_step`` only, so at a communication point they depend on
    no input (``dependencies=()``), and in initialization mode they are the zero initial
    state (``initial_dependencies=()``).
    """
    from reducer_fmu.fmu.description import VariableMeta

    table = {
        "motor_speed": VariableMeta(unit="rad/s", display_unit="rpm", nominal=500.0,
                                    description="input shaft (motor) speed"),
        "motor_torque": VariableMeta(unit="N.m", nominal=50.0,
                                     description="input shaft (motor) torque"),
    }
    for name in ACCELERATIONS:
        _, seat, axis = name.split(".")
        table[name] = VariableMeta(
            unit="m/s2", dependencies=(), initial_dependencies=(),
            description=f"housing acceleration at bearing seat {seat}, global {axis[1]} axis")
    scalar = {
        "dte": ("m", "um", "dynamic transmission error on the line of action"),
        "mesh_force": ("N", None, "dynamic mesh force along the line of action"),
        "output_speed": ("rad/s", "rpm", "output shaft speed"),
        "output_torque": ("N.m", None, "output shaft torque"),
        "mesh_power_loss": ("W", None, "mesh friction power loss"),
    }
    for name, (unit, display, text) in scalar.items():
        table[name] = VariableMeta(unit=unit, display_unit=display, description=text,
                                   dependencies=(), initial_dependencies=())
    return table


class NullReducerSlave(Fmi2Slave):

    author = "reducer-fmu"
    description = "Null reducer FMU: product interface, do_step does nothing (benchmark baseline)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.1, step_size=5e-5)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        try:
            # the product FMU's guard of pythonfmu 0.7's exit-time fault (docs/fmu.md): with two
            # pythonfmu FMUs in one host, each library needs its own, or the host aborts at exit
            from reducer_fmu.fmu.pythonfmu_exit import guard_exit

            guard_exit(self.resources, type(self).__name__)
        except ImportError:
            pass
        self.motor_speed = 0.0
        self.motor_torque = 0.0
        self._out = np.zeros(len(OUTPUTS))
        for name in INPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous))
        for i, name in enumerate(OUTPUTS):
            # dotted names are not attribute paths here: nested=False and an explicit getter
            self.register_variable(
                Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                     getter=lambda i=i: self._out[i]),
                nested=False)

    def to_xml(self, model_options=dict()):
        # imported here: to_xml runs at build time only, so the FMU does not need the package
        from reducer_fmu.fmu.cosim_capabilities import CoSimCapabilities, set_cosimulation_capabilities
        from reducer_fmu.fmu.description import annotate_model_description
        root = super().to_xml(model_options)
        annotate_model_description(root, interface_table())
        return set_cosimulation_capabilities(root, CoSimCapabilities(variable_step=True))

    def do_step(self, current_time, step_size):
        return True
