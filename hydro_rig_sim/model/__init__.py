"""
The rig's plant model: plain Python + numba, no ROS.

One file per component, each citing the paper's equation:
bulk_modulus.py (3), pipe.py (1, 4), chamber.py (2 + cavitation), piston.py (5, 6, 7),
friction.py (stiction, F1-F3: friction_model 1), valves.py (PRV, BDCV), prv.py (dynamic PRV,
P1-P3), plant.py (assembled right-hand side), integrator.py (W-method, impact events,
stick-slip), state.py (state and sample layout), rig.py (stateful facade), reference.py
(scipy Radau reference).
"""
from hydro_rig_sim.errors import ModelDivergedError, ParameterError
from hydro_rig_sim.model.parameters import RigParameters
from hydro_rig_sim.model.plant import Contact
from hydro_rig_sim.model.rig import Rig
from hydro_rig_sim.model.state import Impact, RigState

__all__ = ['Contact', 'Impact', 'ModelDivergedError', 'ParameterError', 'Rig', 'RigParameters',
           'RigState']
