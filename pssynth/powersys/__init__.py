"""Power-system modelling: case data, power flow, devices, DAE, simulation, linearization.

Public API::

    from pssynth.powersys import solve_power_flow, simulate, Fault
    tr = simulate(case, solve_power_flow(case), events=[Fault(bus=6, t_on_s=1.0, duration_s=0.15)])

The names below are imported on first use (``pssynth.powersys.<name>``), so that
importing a light submodule such as :mod:`pssynth.powersys.case` does not import
NumPy, SciPy and Numba.
"""

import sys
import types

_LAZY = {
    "PowerFlowResult": "pssynth.powersys.powerflow",
    "solve_power_flow": "pssynth.powersys.powerflow",
    "Fault": "pssynth.powersys.events", "BranchTrip": "pssynth.powersys.events",
    "LoadStep": "pssynth.powersys.events", "GeneratorTrip": "pssynth.powersys.events",
    "InputStep": "pssynth.powersys.events",
    "PssController": "pssynth.powersys.models.pss",
    "DaeModel": "pssynth.powersys.dae", "JacobianBlocks": "pssynth.powersys.dae",
    "assemble": "pssynth.powersys.dae",
    "Equilibrium": "pssynth.powersys.initialize", "initialize": "pssynth.powersys.initialize",
    "Trajectory": "pssynth.powersys.trajectory",
    "plot_trajectory": "pssynth.powersys.trajectory",
    "simulate": "pssynth.powersys.simulation",
    "LinearModel": "pssynth.powersys.linearize", "linearize": "pssynth.powersys.linearize",
    "linearize_equilibrium": "pssynth.powersys.linearize",
}

__all__ = [
    "PowerFlowResult", "solve_power_flow",
    "Fault", "BranchTrip", "LoadStep", "GeneratorTrip", "InputStep",
    "PssController", "DaeModel", "JacobianBlocks", "assemble",
    "Equilibrium", "initialize", "Trajectory", "plot_trajectory", "simulate",
    "LinearModel", "linearize", "linearize_equilibrium",
]


class _Package(types.ModuleType):
    """This package's module type: keeps ``initialize`` and ``linearize`` the functions.

    When a submodule is first imported the import system binds it as an attribute of its
    package; for the submodules ``initialize`` and ``linearize``, whose public names are
    the functions of the same name, the function is bound instead (as the eager
    ``from ... import`` of these names used to leave it).
    """

    def __setattr__(self, name, value):
        if name in _FUNCTION_OVER_MODULE and isinstance(value, types.ModuleType):
            value = getattr(value, name)
        super().__setattr__(name, value)


_FUNCTION_OVER_MODULE = frozenset({"initialize", "linearize"})
sys.modules[__name__].__class__ = _Package


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pssynth.powersys' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
