import jax
import jax.numpy as jnp
import numpy as np

import jaxarm as ja


def test_added_mass_is_the_acceleration_part(arm):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd, qdd = (jnp.asarray(rng.normal(size=6)) for _ in range(3))
        tau_h = jax.jit(ja.hydrodynamic_torque)
        diff = tau_h(arm, q, qd, qdd) - tau_h(arm, q, qd, 0 * qdd)
        np.testing.assert_allclose(diff, ja.added_mass_matrix(arm, q) @ qdd, rtol=1e-10, atol=1e-8)


def test_added_mass_matrix_is_symmetric_psd(arm):
    q = jnp.asarray(np.random.default_rng(1).normal(size=6))
    ma = np.asarray(ja.added_mass_matrix(arm, q))
    np.testing.assert_allclose(ma, ma.T, atol=1e-9)
    assert np.linalg.eigvalsh(ma).min() > -1e-9


def test_drag_on_a_spinning_link_matches_closed_form(arm):
    # Spinning joint 5 alone: link 5 (0.995 m) and the tool (0.3 m) stick out radially
    # from its axis in one line, so the water resists with (1/8) rho C_D D L^4 w|w|.
    q = jnp.asarray(np.random.default_rng(2).normal(size=6))
    length = 0.995 + 0.3
    for omega in (-0.7, 0.3, 1.9):
        qd = jnp.zeros(6).at[4].set(omega)
        expected = 1.025_9e3 * 1.05 * 0.2 * length**4 * omega * abs(omega) / 8
        np.testing.assert_allclose(ja.drag_torque(arm, q, qd)[4], expected, rtol=1e-12)


def test_drag_quadrature_converges():
    # Away from closed forms, more strips must change the answer less and less.
    q = jnp.asarray(np.random.default_rng(3).normal(size=6))
    qd = jnp.asarray(np.random.default_rng(4).normal(size=6))
    values = [ja.drag_torque(ja.paper_arm(quadrature_points=n), q, qd) for n in (2, 4, 8, 32)]
    errors = [float(jnp.abs(v - values[-1]).max()) for v in values[:-1]]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-3 * float(jnp.abs(values[-1]).max())


def test_buoyancy_is_scaled_negative_gravity(arm):
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = jnp.asarray(rng.normal(size=6))
        np.testing.assert_allclose(
            ja.buoyancy_torque(arm, q), -(1025.9 / 2700) * ja.gravity(arm, q), rtol=1e-10, atol=1e-8
        )


def strip_reference(arm, q, qd, points=6):
    """Independent strips: each Gauss point's position, Jacobian (jacfwd) and bias
    acceleration (second jvp of its position), cylinder by cylinder."""
    nodes, weights = np.polynomial.legendre.leggauss(points)
    out = []
    for k, link in enumerate(arm.cylinder_link):
        start, end = arm.cylinder_start[k], arm.cylinder_end[k]
        length = float(jnp.linalg.norm(end - start))
        area = np.pi * float(arm.cylinder_diameter[k]) ** 2 / 4
        for xi, w in zip((nodes + 1) / 2, weights / 2, strict=True):
            local = start + xi * (end - start)

            def position(q_, local=local, link=link):
                frame = ja.link_frames(arm, q_)[link]
                return frame[:3, :3] @ local + frame[:3, 3]

            jac = jax.jacfwd(position)(q)
            bias = jax.jvp(lambda q_, p=position: jax.jvp(p, (q_,), (qd,))[1], (q,), (qd,))[1]
            frame = ja.link_frames(arm, q)[link]
            axis = frame[:3, :3] @ (end - start) / length
            proj = jnp.eye(3) - jnp.outer(axis, axis)
            out.append((w * length, area, jac, proj, bias))
    return out


def test_added_mass_matrix_equals_strip_quadrature(arm):
    rng = np.random.default_rng(8)
    q, qd = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    expected = sum(
        1025.9 * 0.8 * area * w * jac.T @ proj @ jac
        for w, area, jac, proj, _ in strip_reference(arm, q, qd)
    )
    np.testing.assert_allclose(ja.added_mass_matrix(arm, q), expected, rtol=1e-10, atol=1e-8)


def test_morison_and_lagrangian_share_m_a_and_differ_in_velocity_terms(arm):
    morison = ja.paper_arm(added_mass_model="morison")
    rng = np.random.default_rng(6)
    q, qd = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    np.testing.assert_allclose(ja.added_mass_matrix(morison, q), ja.added_mass_matrix(arm, q))
    lag = ja.added_mass_velocity_torque(arm, q, qd)
    mor = ja.added_mass_velocity_torque(morison, q, qd)
    assert float(jnp.abs(lag - mor).max()) > 1e-3 * float(jnp.abs(lag).max())
    # Morison's term is the strips' force on their normal acceleration at q̈ = 0.
    expected = sum(
        1025.9 * 0.8 * area * w * jac.T @ proj @ bias
        for w, area, jac, proj, bias in strip_reference(morison, q, qd)
    )
    np.testing.assert_allclose(mor, expected, rtol=1e-9, atol=1e-8)


def test_drag_equals_independent_strips(arm):
    rng = np.random.default_rng(9)
    q, qd = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    expected = 0
    for w, area, jac, proj, _ in strip_reference(arm, q, qd, points=arm.quadrature_points):
        vn = proj @ jac @ qd
        diameter = np.sqrt(4 * area / np.pi)
        expected = expected + jac.T @ (
            0.5 * 1025.9 * 1.05 * diameter * w * jnp.linalg.norm(vn) * vn
        )
    np.testing.assert_allclose(ja.drag_torque(arm, q, qd), expected, rtol=1e-10, atol=1e-8)


def test_lagrangian_added_mass_velocity_is_christoffel_of_m_a(arm):
    # Independent route: d/dt(∂T/∂q̇) - ∂T/∂q at q̈ = 0 for T = ½ q̇ᵀ M_A(q) q̇.
    rng = np.random.default_rng(7)
    q, qd = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    kinetic = lambda q_, qd_: 0.5 * qd_ @ ja.added_mass_matrix(arm, q_) @ qd_
    dt_dqd = jax.jvp(lambda q_: jax.grad(kinetic, 1)(q_, qd), (q,), (qd,))[1]
    expected = dt_dqd - jax.grad(kinetic, 0)(q, qd)
    # Joint 6 turns the tool about its own axis, which moves no water: its entry is 0
    # up to rounding (1e-14 against 4e3), where a relative bound alone cannot hold.
    scale = float(jnp.abs(expected).max())
    np.testing.assert_allclose(
        ja.added_mass_velocity_torque(arm, q, qd), expected, rtol=1e-9, atol=1e-12 * scale
    )
