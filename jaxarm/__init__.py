"""jaxarm: a differentiable, batched simulator of a 6-DOF underwater manipulator."""

from ._arm import Arm as Arm
from ._arm import make_arm as make_arm
from ._arm import paper_arm as paper_arm
from ._dynamics import LinkInertia as LinkInertia
from ._dynamics import christoffel_product as christoffel_product
from ._dynamics import coriolis_matrix as coriolis_matrix
from ._dynamics import coriolis_product as coriolis_product
from ._dynamics import gravity as gravity
from ._dynamics import link_inertia as link_inertia
from ._dynamics import mass_matrix as mass_matrix
from ._hydro import added_mass_matrix as added_mass_matrix
from ._hydro import added_mass_velocity_torque as added_mass_velocity_torque
from ._hydro import buoyancy_torque as buoyancy_torque
from ._hydro import drag_torque as drag_torque
from ._hydro import hydrodynamic_torque as hydrodynamic_torque
from ._kinematics import IKResult as IKResult
from ._kinematics import forward_kinematics as forward_kinematics
from ._kinematics import geometric_jacobian as geometric_jacobian
from ._kinematics import inverse_kinematics as inverse_kinematics
from ._kinematics import jacobian_dot_qdot as jacobian_dot_qdot
from ._kinematics import link_frames as link_frames
from ._kinematics import position_jacobian as position_jacobian
from ._plant import PlantTerms as PlantTerms
from ._plant import forward_dynamics as forward_dynamics
from ._plant import plant_terms as plant_terms
from ._plant import rk4_step as rk4_step
from ._urdf import to_urdf as to_urdf

__version__ = "0.1.0"
