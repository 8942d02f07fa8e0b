"""The recursive plant against the autodiff oracle (`jaxarm.oracle`), term by term."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import RUN_FAST, tree_allclose

import jaxarm as ja
from jaxarm.physics import cholesky_solve


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    return tuple(jnp.asarray(rng.uniform(-2.0, 2.0, (n, 6))) for _ in range(3))


def odd_arm(added_mass_model):
    """An arm unlike the paper's: other diameters, densities, water and tool."""
    base = ja.paper_arm(end_effector_length=0.5, added_mass_model=added_mass_model)
    rng = np.random.default_rng(11)
    return base.replace(
        cylinder_diameter=jnp.asarray(rng.uniform(0.1, 0.4, 7)),
        link_density=1800.0,
        fluid_density=1030.0,
        drag_coefficient=1.2,
        added_mass_coefficient=1.0,
        quadrature_points=5,
    )


ARMS = {  # the paper's (lagrangian) and one unlike it in every parameter (morison)
    "paper": lambda: ja.paper_arm(),
    "odd-morison": lambda: odd_arm("morison"),
}


def relative_error(new, old):
    new, old = np.asarray(new), np.asarray(old)
    return np.abs(new - old).max() / np.abs(old).max()


@pytest.mark.parametrize("name", list(ARMS))
def test_every_plant_term_matches_the_oracle(name):
    arm = ARMS[name]()
    q, qd, v = random_states(40, seed=1)
    new = jax.jit(jax.vmap(lambda *x: ja.plant_terms(arm, *x)))(q, qd, v)
    old = jax.jit(jax.vmap(lambda *x: ja.oracle.plant_terms(arm, *x)))(q, qd, v)
    for field in ja.PlantTerms._fields:
        if getattr(old, field) is None:  # still_drag: only in a current
            assert getattr(new, field) is None, field
            continue
        assert relative_error(getattr(new, field), getattr(old, field)) <= 1e-10, field


def test_public_functions_match_the_oracle():
    arm = ja.paper_arm()
    q, qd, v = (x[0] for x in random_states(1, seed=2))
    pairs = {  # the wrappers that do more than pick a `PlantTerms` field
        "mass_matrix": lambda m: m.mass_matrix(arm, q),
        "coriolis_matrix": lambda m: m.coriolis_matrix(arm, q, qd),
        "hydrodynamic_torque": lambda m: m.hydrodynamic_torque(arm, q, qd, v),
        "forward_dynamics": lambda m: m.forward_dynamics(arm, q, qd, v, 2 * v, v[:3]),
    }
    evaluate = jax.jit(
        lambda module: {name: fn(module) for name, fn in pairs.items()}, static_argnums=0
    )
    new, old = evaluate(ja), evaluate(ja.oracle)
    for name in pairs:
        assert relative_error(new[name], old[name]) <= 1e-10, name


def test_coriolis_is_christoffel_symmetric():
    # Christoffel symbols are symmetric in the two velocities: C(q, x) y = C(q, y) x.
    arm = ja.paper_arm()
    q, x, y = random_states(20, seed=3)
    product = jax.jit(jax.vmap(lambda *a: ja.coriolis_product(arm, *a)))
    cxy, cyx = product(q, x, y), product(q, y, x)
    assert relative_error(cxy, cyx) <= 1e-12


def test_gradient_through_the_arm_matches_the_oracle():
    # Differentiating the recursions gives the same derivative as the oracle's.
    q, qd, v = (x[0] for x in random_states(1, seed=4))

    def loss(module, diameter, density):
        arm = ja.paper_arm().replace(cylinder_diameter=jnp.full(7, diameter), fluid_density=density)
        return jnp.sum(module.forward_dynamics(arm, q, qd, v) ** 2)

    new = jax.jit(jax.grad(lambda *p: loss(ja, *p), argnums=(0, 1)))(0.2, 1025.9)
    old = jax.jit(jax.grad(lambda *p: loss(ja.oracle, *p), argnums=(0, 1)))(0.2, 1025.9)
    for a, b in zip(new, old, strict=True):
        assert np.isfinite(float(a)) and abs(float(a) - float(b)) <= 1e-9 * abs(float(b))


def test_cholesky_solve_matches_lapack():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(50, 6, 6))
    spd = a @ np.swapaxes(a, 1, 2) + 0.1 * np.eye(6)
    b = rng.normal(size=(50, 6))
    x = jax.vmap(cholesky_solve)(jnp.asarray(spd), jnp.asarray(b))
    np.testing.assert_allclose(x, np.linalg.solve(spd, b[..., None])[..., 0], rtol=1e-9)
    assert np.all(np.isnan(np.asarray(cholesky_solve(-jnp.eye(3), jnp.ones(3)))))


def test_recursive_plant_in_float32():
    arm32 = ja.paper_arm(dtype=jnp.float32)
    q, qd, v = random_states(20, seed=6)
    new = jax.jit(jax.vmap(lambda *x: ja.plant_terms(arm32, *x)))(
        *(x.astype(jnp.float32) for x in (q, qd, v))
    )
    old = jax.jit(jax.vmap(lambda *x: ja.oracle.plant_terms(ja.paper_arm(), *x)))(q, qd, v)
    for field in ja.PlantTerms._fields:
        if getattr(old, field) is None:  # still_drag: only in a current
            continue
        assert getattr(new, field).dtype == jnp.float32
        assert relative_error(getattr(new, field), getattr(old, field)) <= 1e-5, field


def test_closed_loop_matches_the_oracle_over_5_s():
    arm = ja.paper_arm()
    cases = ja.stack([ja.paper_case(k) for k in (1, 2, 3, 4, 5)])
    metrics = {}
    for dynamics in ("recursive", "autodiff"):
        config = ja.SimConfig(horizon=5.0, path_duration=1000.0, record=False, dynamics=dynamics)
        reference = ja.make_reference(arm, config)
        # 5 x 2000 steps of the slower oracle: compiled with LLVM's optimisations (helpers)
        run = jax.jit(ja.vmap_simulate(False), static_argnums=3, compiler_options=RUN_FAST)
        metrics[dynamics] = run(arm, cases, reference, config, None, None).metrics
    tree_allclose(metrics["recursive"], metrics["autodiff"], rtol=1e-9)
    assert not np.any(np.asarray(metrics["recursive"].diverged))
