import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarm as ja


@pytest.fixture(scope="module")
def arm():
    return ja.paper_arm()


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


def test_morison_and_lagrangian_share_m_a_and_differ_in_velocity_terms(arm):
    morison = ja.paper_arm(added_mass_model="morison")
    rng = np.random.default_rng(6)
    q, qd = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    np.testing.assert_allclose(ja.added_mass_matrix(morison, q), ja.added_mass_matrix(arm, q))
    lag = ja.added_mass_velocity_torque(arm, q, qd)
    mor = ja.added_mass_velocity_torque(morison, q, qd)
    assert float(jnp.abs(lag - mor).max()) > 1e-3 * float(jnp.abs(lag).max())

    # Morison's term is Σ μ Jᵀ P a_n at q̈ = 0: check a_n by finite differences of v_n.
    def strip_terms(q_):
        s = ja._hydro.strips(morison, ja.link_frames(morison, q_))
        return s, jnp.einsum("nij,j->ni", s.jacobian, qd)

    eps = 1e-6
    s, _ = strip_terms(q)
    accel = (strip_terms(q + eps * qd)[1] - strip_terms(q - eps * qd)[1]) / (2 * eps)
    mu = 1025.9 * 0.8 * s.area * s.weight
    fd = jnp.einsum("n,nij,njk,nk->i", mu, jnp.swapaxes(s.jacobian, 1, 2), s.normal_projector, accel)
    np.testing.assert_allclose(mor, fd, rtol=1e-6, atol=1e-6)


def test_lagrangian_added_mass_velocity_is_christoffel_of_m_a(arm):
    # Independent route: d/dt(∂T/∂q̇) - ∂T/∂q at q̈ = 0 for T = ½ q̇ᵀ M_A(q) q̇.
    rng = np.random.default_rng(7)
    q, qd = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    kinetic = lambda q_, qd_: 0.5 * qd_ @ ja.added_mass_matrix(arm, q_) @ qd_  # noqa: E731
    dt_dqd = jax.jvp(lambda q_: jax.grad(kinetic, 1)(q_, qd), (q,), (qd,))[1]
    expected = dt_dqd - jax.grad(kinetic, 0)(q, qd)
    np.testing.assert_allclose(ja.added_mass_velocity_torque(arm, q, qd), expected, rtol=1e-9)
