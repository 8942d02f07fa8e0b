import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarm as ja


def test_paper_arm_geometry():
    arm = ja.paper_arm()
    # The notes: at q = 0 the end effector is at (5, 0, -6.2) m.
    np.testing.assert_allclose(
        ja.forward_kinematics(arm, jnp.zeros(6))[:3, 3], [5, 0, -6.2], atol=1e-12
    )
    lengths = np.linalg.norm(np.asarray(arm.cylinder_end - arm.cylinder_start), axis=1)
    np.testing.assert_allclose(sorted(lengths), sorted([0.3, 5.0, 0.7, 6.4, 0.7, 0.995, 0.3]))


def test_link_inertia_closed_form():
    arm = ja.paper_arm()
    inertia = ja.link_inertia(arm)
    r = 0.1
    mass3 = 2700 * np.pi * r**2 * 6.4  # forearm: one solid cylinder along -y3
    np.testing.assert_allclose(inertia.mass[2], mass3)
    np.testing.assert_allclose(inertia.com[2], [0, -3.2, 0], atol=1e-12)
    expected = np.diag(
        [mass3 * (3 * r**2 + 6.4**2) / 12, mass3 * r**2 / 2, mass3 * (3 * r**2 + 6.4**2) / 12]
    )
    np.testing.assert_allclose(inertia.inertia[2], expected, atol=1e-9)


@pytest.mark.parametrize(
    "change, field",
    [
        (dict(joint_offset=np.zeros((6, 2))), "joint_offset"),
        (dict(joint_rotation=np.zeros((5, 3, 3))), "joint_rotation"),
        (dict(joint_rotation=np.tile(np.diag([1.0, 1.0, -1.0]), (6, 1, 1))), "joint_rotation"),
        (dict(link_mass=np.ones(6)), "link_com"),
        (
            dict(
                link_mass=np.ones(6),
                link_com=np.zeros((6, 3)),
                link_inertia=-np.tile(np.eye(3), (6, 1, 1)),
            ),
            "link_inertia",
        ),
        (dict(joint_names=("a",) * 6), "joint_names"),
        (dict(joint_limits=[(1.0, -1.0)] * 6), "joint_limits"),
        (dict(link_density=0.0), "link_density"),
        (dict(fluid_density=-1.0), "fluid_density"),
        (dict(cylinder_diameter=np.full(7, np.nan)), "cylinder_diameter"),
        (dict(cylinder_diameter=np.array([0.2] * 6 + [0.0])), "cylinder_diameter"),
        (dict(drag_coefficient=-0.1), "drag_coefficient"),
        (dict(quadrature_points=0), "quadrature_points"),
        (dict(added_mass_model="potential"), "added_mass_model"),
        (dict(cylinder_link=(0, 1, 1, 2, 3, 4, 4)), "cylinder_link"),
    ],
)
def test_bad_arm_is_refused_naming_the_field(change, field):
    with pytest.raises(ValueError, match=field):
        ja.paper_arm().replace(**change)


def test_zero_length_cylinder_is_refused():
    arm = ja.paper_arm()
    with pytest.raises(ValueError, match="length"):
        arm.replace(cylinder_end=arm.cylinder_start)


def test_arm_is_a_pytree_that_vmaps():
    base = ja.paper_arm()
    diameters = jnp.array([0.1, 0.2, 0.3])

    def forearm_mass(d):
        return ja.link_inertia(base.replace(cylinder_diameter=jnp.full(7, d))).mass[2]

    masses = jax.jit(jax.vmap(forearm_mass))(diameters)
    np.testing.assert_allclose(masses / masses[1], (diameters / 0.2) ** 2)
