"""Water currents: strip theory on the velocity relative to the water."""

import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import RUN_FAST, tree_allclose

import jaxarm as ja
from jaxarm import oracle

SPEED, HEADING = 0.8, 0.6  # m/s, rad
PROFILE = ((-10.0, 0.2), (0.0, 0.6), (5.0, 1.0))  # weaker at depth (z up, base frame)


def current_arm(profile=None, **kw):
    return ja.paper_arm(dtype=jnp.float64, **kw).replace(
        current_speed=SPEED, current_heading=HEADING, current_profile=profile
    )


def test_an_arm_at_rest_in_a_current_feels_the_closed_form_drag():
    """At q̇ = 0 each strip sees the uniform current u: its normal part u_n is the same
    along the cylinder, so the drag is ½ ρ C_D D L |u_n| u_n at the cylinder's centre."""
    arm = current_arm()
    q = jnp.asarray(np.random.default_rng(0).uniform(-2, 2, 6))
    frames = np.asarray(ja.link_frames(arm, q))
    current = np.asarray(arm.current_velocity)
    expected = np.zeros(6)
    for k, link in enumerate(arm.cylinder_link):
        rot, origin = frames[link, :3, :3], frames[link, :3, 3]
        start = rot @ np.asarray(arm.cylinder_start[k]) + origin
        end = rot @ np.asarray(arm.cylinder_end[k]) + origin
        length = np.linalg.norm(end - start)
        axis = (end - start) / length
        u_n = current - (current @ axis) * axis
        force = 0.5 * 1025.9 * 1.05 * 0.2 * length * np.linalg.norm(u_n) * u_n
        centre = (start + end) / 2
        for j in range(link + 1):  # the force at the centre, on every joint inboard
            z, o = frames[j, :3, 2], frames[j, :3, 3]
            expected[j] -= np.cross(z, centre - o) @ force  # τ_h: what the water takes
    for drag in (ja.drag_torque(arm, q, jnp.zeros(6)), oracle.drag_torque(arm, q, jnp.zeros(6))):
        np.testing.assert_allclose(drag, expected, rtol=1e-12, atol=1e-9)


def test_a_current_is_the_arm_moving_the_other_way_in_still_water():
    """Galilean, per cylinder: the drag at (q, q̇) in a current u equals the drag in still
    water of strips whose velocities are shifted by -u (the plant's own drag wrench)."""
    from jaxarm.physics import _strips as rec

    arm = current_arm()
    sp = ja.spatial_arm(arm)
    rng = np.random.default_rng(1)
    w, v = (jnp.asarray(rng.normal(size=(6, 3))) for _ in range(2))
    frames = ja.link_frames(arm, jnp.asarray(rng.uniform(-2, 2, 6)))
    water = jnp.einsum("lji,j->li", frames[:, :3, :3], arm.current_velocity)  # Rᵀu per link
    moving = rec._drag_wrench(sp.cylinders, sp.cylinder_link, w, v, rec._Water(water, None, None))
    shifted = rec._drag_wrench(sp.cylinders, sp.cylinder_link, w, v - water)
    tree_allclose(moving, shifted, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("profile", [None, PROFILE], ids=["uniform", "depth-profile"])
def test_the_recursive_plant_in_a_current_matches_the_oracle(profile):
    arm = current_arm(profile)
    rng = np.random.default_rng(2)
    q, qd, v = (jnp.asarray(rng.uniform(-2, 2, (8, 6))) for _ in range(3))
    fast = jax.jit(jax.vmap(lambda q, qd, v: ja.plant_terms(arm, q, qd, v)))(q, qd, v)
    slow = jax.jit(jax.vmap(lambda q, qd, v: oracle.plant_terms(arm, q, qd, v)))(q, qd, v)
    tree_allclose(fast, slow, rtol=1e-10, atol=1e-9)
    still = jax.jit(jax.vmap(lambda q, qd: ja.plant_terms(ja.paper_arm(dtype=jnp.float64), q, qd)))
    np.testing.assert_allclose(fast.still_drag, still(q, qd).drag, rtol=1e-13, atol=1e-10)
    assert np.abs(np.asarray(fast.drag - fast.still_drag)).max() > 1.0  # the current is felt


def test_a_current_of_speed_zero_is_still_water_bit_for_bit():
    still = ja.paper_arm(dtype=jnp.float64)
    zero = still.replace(current_speed=0.0, current_heading=1.0, current_profile=PROFILE)
    rng = np.random.default_rng(3)
    q, qd = (jnp.asarray(rng.uniform(-2, 2, 6)) for _ in range(2))
    a, b = ja.plant_terms(still, q, qd), ja.plant_terms(zero, q, qd)
    assert np.array_equal(a.drag, b.drag) and np.array_equal(b.drag, b.still_drag)
    assert np.array_equal(a.mass, b.mass) and np.array_equal(a.buoyancy, b.buoyancy)


def test_a_passive_arm_settles_where_drag_balances_gravity_and_buoyancy():
    """A near-neutral arm, unactuated, in a strong current: it drifts to rest, and there
    the drag torque of the current balances gravity and buoyancy."""
    arm = ja.paper_arm(dtype=jnp.float64, link_density=1100.0).replace(
        current_speed=1.0, current_heading=0.0
    )
    zero = jnp.zeros(6)

    def rates(x):
        return jnp.concatenate([x[6:], ja.forward_dynamics(arm, x[:6], x[6:], zero)])

    def rk4(x, _):
        h = 0.01
        k1 = rates(x)
        k2 = rates(x + h / 2 * k1)
        k3 = rates(x + h / 2 * k2)
        k4 = rates(x + h * k3)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), None

    start = jnp.concatenate([jnp.asarray([0.3, 0.6, -0.4, 0.2, 0.5, 0.1]), zero])
    settle = jax.jit(
        lambda x: jax.lax.scan(rk4, x, None, length=20_000)[0], compiler_options=RUN_FAST
    )  # 40 000 steps: optimised (see helpers)
    end = settle(settle(start))  # 400 s
    q, qd = end[:6], end[6:]
    terms = ja.plant_terms(arm, q, jnp.zeros(6))
    weight = np.abs(np.asarray(terms.gravity)).max()
    residual = np.asarray(terms.gravity + terms.buoyancy + terms.drag)
    assert np.abs(np.asarray(qd)).max() < 1e-3, qd
    assert np.abs(residual).max() < 1e-3 * weight, (residual, weight)
    assert np.abs(np.asarray(terms.drag)).max() > 1e-2 * weight  # the current holds it


def test_the_controller_models_still_water_unless_told(arm, tuning_setup):
    """model_arm=None: the controller's model is the plant in still water, exactly."""
    config, reference = tuning_setup(0.5)
    plant = arm.replace(current_speed=SPEED, current_heading=HEADING)
    case = ja.paper_case(4)
    run = jax.jit(ja.simulate, static_argnums=3)
    default = ja.simulate_jit(plant, case, reference, config)
    unaware = run(plant, case, reference, config, plant.replace(current_speed=0.0))
    aware = run(plant, case, reference, config, plant)
    tree_allclose(default.metrics, unaware.metrics, rtol=1e-12, atol=1e-15)
    # A controller that knows the current cancels its drag: another run.
    e_t, known = float(default.metrics.e_t), float(aware.metrics.e_t)
    assert abs(e_t - known) > 1e-6 * e_t, (e_t, known)


def test_a_sweep_draws_the_current_into_the_plants_only():
    text = """
[sweep]
name = "currents"
controllers = [4]
variants = 5
[sim]
horizon = 1.0
[params]
current_speed = { dist = "uniform", low = 0.0, high = 1.5 }
current_heading = { dist = "uniform", low = -3.14, high = 3.14 }
"""
    config = ja.variants.parse_sweep_config(tomllib.loads(text))
    variants = ja.variants.make_variants(config, seed=0)
    batch = ja.variants.variant_batch(variants, np.arange(5))
    np.testing.assert_array_equal(batch.arm.current_speed, batch.values["current_speed"])
    np.testing.assert_array_equal(batch.arm.current_heading, batch.values["current_heading"])
    assert len(set(np.asarray(batch.arm.current_speed).tolist())) == 5
    assert float(batch.model_arm.current_speed) == 0.0  # the controller: still water
