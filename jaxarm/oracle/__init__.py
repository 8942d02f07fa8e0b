"""The first, slower implementation of the plant, kept as the test oracle.

M and M_A are assembled from per-link and per-cylinder Jacobians, and the velocity
terms come from the Christoffel symbols of those matrices by automatic
differentiation (a linearization and a reverse pass per evaluation). It agrees with
Pinocchio to 1e-15 and conserves energy; the package's own functions
(`jaxarm.plant_terms`, `jaxarm.mass_matrix`, ...) use the recursive algorithms and
are tested against these, term by term. Select it in a closed loop with
`SimConfig(dynamics="autodiff")`. `adaptation_by_vjp` is the adaptive laws
(25)-(27) with the network's derivatives by autodiff, the oracle of the closed form
the controller uses.
"""

from ..base._enums import Dynamics as _Dynamics
from ..physics._terms import register_plant as _register_plant
from ._adaptation import adaptation_by_vjp as adaptation_by_vjp
from ._dynamics import christoffel_product as christoffel_product
from ._dynamics import coriolis_matrix as coriolis_matrix
from ._dynamics import coriolis_product as coriolis_product
from ._dynamics import gravity as gravity
from ._dynamics import mass_matrix as mass_matrix
from ._hydro import added_mass_matrix as added_mass_matrix
from ._hydro import added_mass_velocity_torque as added_mass_velocity_torque
from ._hydro import buoyancy_torque as buoyancy_torque
from ._hydro import drag_torque as drag_torque
from ._hydro import hydrodynamic_torque as hydrodynamic_torque
from ._plant import forward_dynamics as forward_dynamics
from ._plant import plant_terms as plant_terms

__all__ = [
    "adaptation_by_vjp",
    "added_mass_matrix",
    "added_mass_velocity_torque",
    "buoyancy_torque",
    "christoffel_product",
    "coriolis_matrix",
    "coriolis_product",
    "drag_torque",
    "forward_dynamics",
    "gravity",
    "hydrodynamic_torque",
    "mass_matrix",
    "plant_terms",
]

# SimConfig(dynamics="autodiff") runs this plant; the simulator finds it by name.
_register_plant(
    _Dynamics.AUTODIFF, lambda arm: lambda q, qd, v, t=None: plant_terms(arm, q, qd, v, t)
)
