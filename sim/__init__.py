"""hopperflow's DEM engine: spheres with the paper's contact model, walls, Gear integration.

Public API (the names other code relies on, docs/design.md)::

    model = sim.ContactModel()
    walls = [sim.Plane(point=(0, 0, 0), normal=(0, 0, 1)),
             sim.Cone(alpha_deg=60.0, orifice_diameter=0.04, height=0.6)]
    s = sim.Simulation(position, radius, model, walls=walls, dt=1e-6, integrator="gear4")
    s.run(n_steps)
"""
from .errors import SimulationError
from .model import ContactModel, WallContact
from .walls import Plane, Cone, Disk, Cylinder, AxisymmetricWall
from .simulation import Simulation, INTEGRATORS

__all__ = ["ContactModel", "WallContact", "Plane", "Cone", "Disk", "Cylinder", "AxisymmetricWall",
           "Simulation", "SimulationError", "INTEGRATORS"]
__version__ = "0.1.0"
