"""The water per cylinder: its own drag and added-mass coefficients, and flooded links.

A flooded cylinder carries the water inside it: checked against Pinocchio on the Panda
with that water added to its links' bodies by Pinocchio's own cylinder inertia, and on
the paper's arm against the closed form (a flooded link of density ρ_l is, in every
term, a solid one of density ρ_l + ρ_w: same buoyancy, drag and added mass, and the
water's mass and weight on top of the link's). Per-cylinder coefficients: the strip
forces are linear in C_D and C_M, so the arm-wide terms are the sums over cylinders of
the terms with one cylinder's coefficient on and the others off.
"""

import tomllib
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_urdf_arms import (
    PANDA,
    _cylinders_along_the_links,
    chain_only,
    random_states,
    relative_error,
    robot_file,
)

import jaxarm as ja
from jaxarm import oracle

pin = pytest.importorskip("pinocchio")


def terms_at(arm, q, qd, v=None):
    v = np.zeros_like(qd) if v is None else v
    return jax.jit(jax.vmap(lambda q, qd, v: ja.plant_terms(arm, q, qd, v)))(q, qd, v)


def _z_onto(axis):
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def test_flooded_links_carry_their_water_as_pinocchio_adds_it():
    path, tip = PANDA
    path = robot_file(path)
    bodies = _cylinders_along_the_links(path, tip)
    flooded = {link: [c._replace(flooded=True) for c in cs] for link, cs in bodies.items()}
    arm = ja.load_urdf(path, tip=tip, cylinders=flooded, dtype=jnp.float64)
    solid = ja.load_urdf(path, tip=tip, cylinders=bodies, dtype=jnp.float64)
    assert arm.cylinder_flooded == (True,) * 7 and solid.cylinder_flooded == (False,) * 7

    # Pinocchio's Panda, each link given a solid cylinder of water in its own frame.
    model = pin.buildModelFromXML(chain_only(path, tip))
    rho = float(arm.fluid_density)
    for link, (c,) in bodies.items():
        start, end = np.asarray(c.start), np.asarray(c.end)
        length, radius = np.linalg.norm(end - start), c.diameter / 2
        water = pin.Inertia.FromCylinder(rho * np.pi * radius**2 * length, radius, length)
        place = pin.SE3(_z_onto(end - start), (start + end) / 2)
        joint = model.frames[model.getFrameId(link)].parentJoint
        model.inertias[joint] = model.inertias[joint] + place.act(water)
    data = model.createData()

    q, qd, _ = random_states(7, seed=11)
    q, qd = q[:30], qd[:30]
    flooded_terms, solid_terms = terms_at(arm, q, qd), terms_at(solid, q, qd)
    for i in range(len(q)):
        mass = pin.crba(model, data, q[i])
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.nonLinearEffects(model, data, q[i], qd[i])
        assert relative_error(flooded_terms.mass[i], mass) < 1e-9, i
        bias_here = flooded_terms.coriolis[i] + flooded_terms.gravity[i]
        assert relative_error(bias_here, bias) < 1e-9, i
    # The outside of a flooded cylinder meets the water as a solid one's does.
    for field in ("added_mass", "buoyancy", "drag", "added_mass_velocity"):
        np.testing.assert_array_equal(getattr(flooded_terms, field), getattr(solid_terms, field))
    assert relative_error(flooded_terms.mass, solid_terms.mass) > 1e-3  # the water counts


def test_a_flooded_paper_arm_is_a_solid_one_as_dense_as_link_and_water():
    arm = ja.paper_arm(dtype=jnp.float64)
    k = len(arm.cylinder_link)
    flooded = arm.replace(cylinder_flooded=[True] * k)
    dense = arm.replace(link_density=arm.link_density + arm.fluid_density)
    q, qd, v = random_states(6, seed=5)
    a, b = terms_at(flooded, q[:20], qd[:20], v[:20]), terms_at(dense, q[:20], qd[:20], v[:20])
    for field in a._fields:
        if getattr(b, field) is not None:
            assert relative_error(getattr(a, field), getattr(b, field)) < 1e-13, field
    # One flooded cylinder moves only its own link's mass properties.
    one = ja.link_inertia(arm.replace(cylinder_flooded=[False] * (k - 1) + [True]))
    dry = ja.link_inertia(arm)
    np.testing.assert_array_equal(one.mass[:-1], dry.mass[:-1])
    assert float(one.mass[-1] - dry.mass[-1]) == pytest.approx(
        float(arm.fluid_density * np.pi * 0.1**2 * 0.3), rel=1e-12
    )


def test_per_cylinder_coefficients_add_up_to_the_arm_wide_ones():
    arm = ja.paper_arm(dtype=jnp.float64)
    k = len(arm.cylinder_link)
    q, qd, v = random_states(6, seed=9)
    q, qd, v = q[:10], qd[:10], v[:10]
    whole = terms_at(arm, q, qd, v)
    drag, added, velocity = 0.0, 0.0, 0.0
    for i in range(k):
        on = np.eye(k)[i]
        part = terms_at(arm.replace(drag_coefficient=1.05 * on, added_mass_coefficient=0.8 * on),
                        q, qd, v)  # fmt: skip
        drag, added = drag + part.drag, added + part.added_mass
        velocity = velocity + part.added_mass_velocity
    assert relative_error(drag, whole.drag) < 1e-13
    assert relative_error(added, whole.added_mass) < 1e-13
    assert relative_error(velocity, whole.added_mass_velocity) < 1e-13


def test_the_recursive_plant_matches_the_oracle_with_per_cylinder_water():
    rng = np.random.default_rng(1)
    arm = ja.paper_arm(dtype=jnp.float64)
    k = len(arm.cylinder_link)
    arm = arm.replace(
        drag_coefficient=rng.uniform(0.5, 1.5, k),
        added_mass_coefficient=rng.uniform(0.3, 1.2, k),
        cylinder_flooded=[bool(x) for x in rng.integers(0, 2, k)],
        current_speed=0.4,
        current_heading=0.7,
    )
    q, qd, v = random_states(6, seed=2)
    fast = terms_at(arm, q[:20], qd[:20], v[:20])
    slow = jax.jit(jax.vmap(lambda q, qd, v: oracle.plant_terms(arm, q, qd, v)))(
        q[:20], qd[:20], v[:20]
    )
    for field in fast._fields:
        assert relative_error(getattr(fast, field), getattr(slow, field)) < 1e-10, field


def test_to_urdf_writes_the_dry_links_and_says_what_it_left_out():
    arm = ja.paper_arm(dtype=jnp.float64)
    k = len(arm.cylinder_link)
    wet = arm.replace(cylinder_flooded=[True] * k, drag_coefficient=np.full(k, 1.2))
    with pytest.warns(UserWarning, match="drag_coefficient, cylinder_flooded"):
        text = ja.to_urdf(wet)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ja.to_urdf(arm) == text  # the same geometry and dry inertias
    again = ja.load_urdf(text, dtype=jnp.float64)
    q, qd, v = random_states(6, seed=4)
    a, b = terms_at(again, q[:5], qd[:5], v[:5]), terms_at(arm, q[:5], qd[:5], v[:5])
    assert relative_error(a.mass, b.mass) < 1e-13


def panda_scene(cylinders: str) -> str:
    """A sweep config's [arm] (the Panda, these cylinder tables) and a short [path]."""
    path, tip = PANDA
    return f"""
[arm]
urdf = "{robot_file(path)}"
tip = "{tip}"
{cylinders}
[path]
segments = [{{ line = {{ start = [0.4, 0, 0.4], end = [0.45, 0, 0.4] }} }}]
initial_guess_deg = [0, -17, 0, -126, 0, 115, 46]  # the IK reaches the tool-down pose from it
"""


LINK2 = """
[[arm.cylinders.panda_link2]]
start = [0, 0, 0]
end = [0, -0.3, 0]
diameter = 0.1
"""


def test_toml_cylinders_take_their_own_coefficients_and_flooding(tmp_path):
    from jaxarm.variants._scene import parse_scene

    text = panda_scene(
        LINK2
        + """drag_coefficient = 1.3
flooded = true

[[arm.cylinders.panda_link4]]
start = [0, 0, -0.1]
end = [0, 0, 0.1]
diameter = 0.1
added_mass_coefficient = 0.5
"""
    )
    scene = parse_scene(tomllib.loads(text), str(tmp_path / "study.toml"))
    arm = scene.arm(jnp.float64)
    assert arm.cylinder_flooded == (True, False)
    np.testing.assert_array_equal(arm.drag_coefficient, [1.3, 1.05])
    np.testing.assert_array_equal(arm.added_mass_coefficient, [0.8, 0.5])


@pytest.mark.parametrize(
    "extra, message",
    [
        ("flooded = 1", r"arm\.cylinders\.panda_link2\[0\]\.flooded must be true or false"),
        ("drag_coefficient = -1.0", r"\.drag_coefficient must be non-negative"),
        ("lift_coefficient = 1.0", r"lift_coefficient"),
    ],
)
def test_bad_cylinder_options_are_refused_naming_them(tmp_path, extra, message):
    from jaxarm.variants._scene import parse_scene

    text = panda_scene(LINK2 + extra + "\n")
    with pytest.raises(ValueError, match=message) as err:
        parse_scene(tomllib.loads(text), str(tmp_path / "study.toml"))
    assert "\n" not in str(err.value)


def test_bad_per_cylinder_fields_are_refused():
    arm = ja.paper_arm()
    with pytest.raises(ValueError, match=r"Arm\.drag_coefficient must have shape \(7,\)"):
        arm.replace(drag_coefficient=[1.0, 1.0])
    with pytest.raises(ValueError, match=r"Arm\.cylinder_flooded must be 7 booleans"):
        arm.replace(cylinder_flooded=[True])
    with pytest.raises(ValueError, match=r"Arm\.added_mass_coefficient must be non-negative"):
        arm.replace(added_mass_coefficient=[0.8] * 6 + [-0.1])
