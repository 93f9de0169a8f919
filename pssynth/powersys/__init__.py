"""Power-system modelling: case data, power flow, devices, DAE, simulation, linearization."""
