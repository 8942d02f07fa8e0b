import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarm as ja

pin = pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def pin_model(arm):
    model = pin.buildModelFromXML(ja.to_urdf(arm))
    return model, model.createData()


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (n, 6)), rng.uniform(-1.5, 1.5, (n, 6))


def test_mass_matrix_and_bias_match_pinocchio(arm, pin_model):
    model, data = pin_model
    qs, qds = random_states(120)
    mass = jax.jit(jax.vmap(lambda q: ja.mass_matrix(arm, q)))(qs)
    bias = jax.jit(
        jax.vmap(lambda q, qd: ja.coriolis_matrix(arm, q, qd) @ qd + ja.gravity(arm, q))
    )(qs, qds)
    for q, qd, m, b in zip(qs, qds, np.asarray(mass), np.asarray(bias), strict=True):
        m_pin = pin.crba(model, data, q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        b_pin = pin.nonLinearEffects(model, data, q, qd)
        assert np.abs(m - m_pin).max() <= 1e-9 * np.abs(m_pin).max()
        assert np.abs(b - b_pin).max() <= 1e-9 * np.abs(b_pin).max()


def test_coriolis_matrix_matches_pinocchio(arm, pin_model):
    # Pinocchio's computeCoriolisMatrix is Christoffel-consistent too: the same C, not
    # only the same C q̇.
    model, data = pin_model
    qs, qds = random_states(20, seed=8)
    ours = jax.jit(jax.vmap(lambda q, qd: ja.coriolis_matrix(arm, q, qd)))(qs, qds)
    for q, qd, c in zip(qs, qds, np.asarray(ours), strict=True):
        c_pin = pin.computeCoriolisMatrix(model, data, q, qd)
        assert np.abs(c - c_pin).max() <= 1e-9 * np.abs(c_pin).max()


def test_kinematics_match_pinocchio(arm, pin_model):
    model, data = pin_model
    qs, _ = random_states(20, seed=1)
    for q in qs:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        pose = data.oMi[6]
        ours = np.asarray(ja.forward_kinematics(arm, jnp.asarray(q)))
        np.testing.assert_allclose(ours[:3, 3], pose.translation, atol=1e-10)
        np.testing.assert_allclose(ours[:3, :3], pose.rotation, atol=1e-10)
        j_pin = pin.getJointJacobian(model, data, 6, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(ja.geometric_jacobian(arm, jnp.asarray(q)), j_pin, atol=1e-10)


def test_mdot_minus_2c_is_skew(arm):
    qs, qds = random_states(50, seed=2)

    def skew_part(q, qd):
        mdot = jax.jvp(lambda q_: ja.mass_matrix(arm, q_), (q,), (qd,))[1]
        n = mdot - 2 * ja.coriolis_matrix(arm, q, qd)
        return n + n.T, jnp.abs(mdot).max()

    sym, scale = jax.jit(jax.vmap(skew_part))(qs, qds)
    assert np.abs(sym).max() <= 1e-9 * max(1.0, float(scale.max()))


def test_jacobian_dot_qdot_matches_finite_difference(arm):
    rng = np.random.default_rng(3)
    q, qd = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    eps = 1e-6
    jac = lambda q_: ja.geometric_jacobian(arm, q_)
    fd = (jac(q + eps * qd) - jac(q - eps * qd)) @ qd / (2 * eps)
    np.testing.assert_allclose(ja.jacobian_dot_qdot(arm, q, qd), fd, atol=1e-6)


def test_position_jacobian_is_derivative_of_fk(arm):
    q = jnp.asarray(np.random.default_rng(4).normal(size=6))
    auto = jax.jacfwd(lambda q_: ja.forward_kinematics(arm, q_)[:3, 3])(q)
    np.testing.assert_allclose(ja.position_jacobian(arm, q), auto, atol=1e-12)


def test_vmap_equals_loop_and_no_recompile(arm):
    qs, qds = random_states(1000, seed=5)
    tau = jnp.zeros(6)
    traces = []

    def fd(q, qd):
        traces.append(1)
        return ja.forward_dynamics(arm, q, qd, tau)

    single = jax.jit(fd)
    batched = jax.jit(jax.vmap(fd))(qs, qds)
    looped = np.stack([np.asarray(single(q, qd)) for q, qd in zip(qs, qds, strict=True)])
    np.testing.assert_allclose(batched, looped, rtol=1e-10, atol=1e-10)
    assert len(traces) == 2  # once for the batch, once for the single function


def test_float32_runs_in_float32_and_agrees(arm):
    arm32 = ja.paper_arm(dtype=jnp.float32)
    qs, qds = random_states(10, seed=6)
    f = lambda a, q, qd: ja.forward_dynamics(a, q, qd, jnp.zeros(6, q.dtype))
    out32 = jax.jit(jax.vmap(lambda q, qd: f(arm32, q, qd)))(
        qs.astype(np.float32), qds.astype(np.float32)
    )
    out64 = jax.jit(jax.vmap(lambda q, qd: f(arm, q, qd)))(qs, qds)
    assert out32.dtype == jnp.float32
    np.testing.assert_allclose(out32, out64, rtol=2e-2, atol=2e-3 * np.abs(out64).max())


def test_gradients_are_finite_at_rest(arm):
    # |v_n| v_n is C1 at v_n = 0; the gradient there must be 0, not NaN.
    def loss(diameter, q, qd):
        a = arm.replace(cylinder_diameter=jnp.full(7, diameter))
        return jnp.sum(ja.forward_dynamics(a, q, qd, jnp.ones(6)) ** 2)

    q = jnp.asarray(np.random.default_rng(7).normal(size=6))
    grads = jax.jit(jax.grad(loss, argnums=(0, 1, 2)))(0.2, q, jnp.zeros(6))
    assert all(bool(jnp.all(jnp.isfinite(g))) for g in grads)
    rest = jnp.zeros(6)
    for jacobian in (jax.jacfwd, jax.jacrev):  # ∂τ_drag/∂q̇ = 0 at rest, both modes
        d_drag = jax.jit(jacobian(lambda qd: ja.drag_torque(arm, q, qd)))(rest)
        assert bool(jnp.all(jnp.isfinite(d_drag)))
        np.testing.assert_array_equal(d_drag, np.zeros((6, 6)))
