"""The passive arm in an ideal fluid conserves energy; with drag it only loses it."""

import jax
import jax.numpy as jnp
import numpy as np

import jaxarm as ja


def potential(arm, q):
    """Gravity minus buoyancy potential, from positions alone (no Jacobians)."""
    frames = ja.link_frames(arm, q)
    inertia = ja.link_inertia(arm)
    com_z = jnp.einsum("lj,lj->l", frames[:, 2, :3], inertia.com) + frames[:, 2, 3]
    links = list(arm.cylinder_link)
    centre = 0.5 * (arm.cylinder_start + arm.cylinder_end)
    centre_z = jnp.einsum("kj,kj->k", frames[links, 2, :3], centre) + frames[links, 2, 3]
    length = jnp.linalg.norm(arm.cylinder_end - arm.cylinder_start, axis=1)
    volume = jnp.pi * arm.cylinder_diameter**2 / 4 * length
    return arm.gravity * (inertia.mass @ com_z - arm.fluid_density * volume @ centre_z)


def energy(arm, q, qd):
    inertia = ja.mass_matrix(arm, q) + ja.added_mass_matrix(arm, q)
    return 0.5 * qd @ inertia @ qd + potential(arm, q), 0.5 * qd @ inertia @ qd


def simulate(arm, q0, qd0, h=1e-3, steps=10_000):
    def f(t, x):
        q, qd = x
        return qd, ja.forward_dynamics(arm, q, qd, jnp.zeros(6))

    def step(x, _):
        x = ja.rk4_step(f, x, h, (0.0, 0.0, 0.0))
        return x, energy(arm, *x)

    @jax.jit
    def run(q0, qd0):
        return jax.lax.scan(step, (q0, qd0), None, length=steps)[1]

    return run(q0, qd0)


def test_passive_arm_conserves_energy_without_drag():
    arm = ja.paper_arm(drag_coefficient=0.0)
    q0 = jnp.radians(jnp.array([10.0, 40.0, 20.0, 30.0, 50.0, 0.0]))
    qd0 = jnp.array([0.1, -0.2, 0.3, 0.5, -0.4, 1.0])
    e0, _ = energy(arm, q0, qd0)
    total, kinetic = simulate(arm, q0, qd0)
    drift = float(jnp.abs(total - e0).max())
    assert float(kinetic.max()) > 1e3  # the arm really swings
    assert drift < 1e-6 * float(jnp.abs(e0))
    assert drift < 1e-6 * float(kinetic.max())


def test_drag_only_removes_energy():
    arm = ja.paper_arm()
    q0 = jnp.radians(jnp.array([10.0, 40.0, 20.0, 30.0, 50.0, 0.0]))
    qd0 = jnp.array([0.1, -0.2, 0.3, 0.5, -0.4, 1.0])
    total, kinetic = simulate(arm, q0, qd0, h=2e-3, steps=2_500)
    rise = np.diff(np.asarray(total))
    assert rise.max() <= 1e-9 * float(kinetic.max())
    assert float(total[-1]) < float(total[0]) - 1.0  # and drag does remove some
