"""Power-system modelling: case data, power flow, devices, DAE, simulation, linearization.

Public API::

    from pssynth.powersys import solve_power_flow, simulate, Fault
    tr = simulate(case, solve_power_flow(case), events=[Fault(bus=6, t_on_s=1.0, duration_s=0.15)])
"""

from pssynth.powersys.powerflow import PowerFlowResult, solve_power_flow
from pssynth.powersys.events import BranchTrip, Fault, GeneratorTrip, InputStep, LoadStep
from pssynth.powersys.models.pss import PssController
from pssynth.powersys.dae import DaeModel, JacobianBlocks, assemble
from pssynth.powersys.initialize import Equilibrium, initialize
from pssynth.powersys.trajectory import Trajectory, plot_trajectory
from pssynth.powersys.simulation import simulate
from pssynth.powersys.linearize import LinearModel, linearize, linearize_equilibrium

__all__ = [
    "PowerFlowResult", "solve_power_flow",
    "Fault", "BranchTrip", "LoadStep", "GeneratorTrip", "InputStep",
    "PssController", "DaeModel", "JacobianBlocks", "assemble",
    "Equilibrium", "initialize", "Trajectory", "plot_trajectory", "simulate",
    "LinearModel", "linearize", "linearize_equilibrium",
]
