"""A current whose speed varies in time: a first-order Gauss-Markov process.

The process's statistics against its definition (variance σ², autocorrelation
exp(-|s|/τ) up to the bandwidth's cut), its acceleration against finite differences,
the accelerating current's push against the closed form -Σ J_cᵀ ρ V (1 + C_M) P a on
an arm at rest (both plants), and a sweep that gives each variant its own realization.
"""

import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import tree_allclose

import jaxarm as ja
from jaxarm import oracle
from jaxarm.physics._current import current_law

SIGMA, TAU = 0.2, 8.0  # m/s, s


def varying_arm(**kw):
    return ja.paper_arm(dtype=jnp.float64).replace(
        current_speed=0.5, current_heading=0.4, current_variation=SIGMA,
        current_time_constant=TAU, **kw,
    )  # fmt: skip


def speeds(arm, draws, times):
    """(len(draws), len(times)) the current's speed variation δ(t) for each realization."""

    def one(d):
        law = current_law(arm.replace(current_draws=d))
        return jax.vmap(lambda t: law.at(t)[0] @ law.direction - law.speed)(times)

    return np.asarray(jax.jit(jax.vmap(one))(draws))


@pytest.mark.parametrize("bandwidth", [None, 10.0], ids=["default-bandwidth", "wide"])
def test_the_variation_has_the_gauss_markov_variance_and_autocorrelation(bandwidth):
    """Variance σ² and the autocorrelation of the spectrum cut at the bandwidth; with
    ω_c τ = 80 that is exp(-|s|/τ) to 0.03 (the default's ω_c τ = 8 here keeps 92 % of
    the spectrum and correlates more at short lags)."""
    arm = varying_arm(current_bandwidth=bandwidth)
    count = 20000
    draws = jnp.asarray(np.random.default_rng(0).random((count, 2, 32)))
    lags = np.array([0.0, TAU / 4, TAU, 2 * TAU])
    start = 13.0  # stationary: any instant
    delta = speeds(arm, draws, jnp.asarray(start + lags))
    assert abs(delta[:, 0].mean()) < 4 * SIGMA / np.sqrt(count)
    assert delta[:, 0].var() == pytest.approx(SIGMA**2, rel=0.05)
    band = float(arm.current_bandwidth)
    # The exact autocorrelation of the spectrum cut at the bandwidth: E[cos ω s] under the
    # Cauchy density 2τ / (π (1 + ω²τ²)) on [0, ω_c], normalised.
    omega = np.linspace(0.0, band, 200_001)
    density = 1 / (1 + (omega * TAU) ** 2)
    for i, s in enumerate(lags[1:], start=1):
        measured = np.mean(delta[:, 0] * delta[:, i]) / SIGMA**2
        exact = np.trapezoid(np.cos(omega * s) * density, omega) / np.trapezoid(density, omega)
        assert measured == pytest.approx(exact, abs=0.03), (s, measured, exact)
        if bandwidth is not None:
            assert measured == pytest.approx(np.exp(-s / TAU), abs=0.03), (s, measured)


def test_the_current_acceleration_is_the_derivative_of_its_velocity():
    arm = varying_arm(current_seed=4)
    law = current_law(arm)
    times = jnp.linspace(0.0, 30.0, 7)
    h = 1e-5
    for t in times:
        velocity, acceleration = law.at(t)
        ahead, behind = law.at(t + h)[0], law.at(t - h)[0]
        np.testing.assert_allclose(acceleration, (ahead - behind) / (2 * h), rtol=1e-6, atol=1e-12)
    assert float(jnp.abs(law.at(3.0)[1]).max()) > 1e-4  # it does vary


@pytest.mark.parametrize("plant", [ja.plant_terms, oracle.plant_terms], ids=["recursive", "oracle"])
def test_an_accelerating_current_pushes_with_the_displaced_and_added_mass(plant):
    arm = varying_arm(current_seed=2)
    law = current_law(arm)
    q = jnp.asarray(np.random.default_rng(1).uniform(-2, 2, 6))
    zero = jnp.zeros(6)
    t = 5.0
    velocity, accel = (np.asarray(x) for x in law.at(t))
    # The same velocity held steady: the drag alone; the difference is the push.
    steady = arm.replace(current_variation=None, current_speed=float(velocity @ law.direction))
    push = np.asarray(plant(arm, q, zero, None, t).drag - plant(steady, q, zero).drag)

    def centres(q_):
        frames = ja.link_frames(arm, q_)
        rot = jnp.stack([frames[i, :3, :3] for i in arm.cylinder_link])
        origin = jnp.stack([frames[i, :3, 3] for i in arm.cylinder_link])
        middle = 0.5 * (arm.cylinder_start + arm.cylinder_end)
        return jnp.einsum("kij,kj->ki", rot, middle) + origin, jnp.einsum(
            "kij,kj->ki", rot, arm.cylinder_end - arm.cylinder_start
        )

    jac = np.asarray(jax.jacfwd(lambda q_: centres(q_)[0])(q))  # (K, 3, 6)
    axis = np.asarray(centres(q)[1])
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    volume = (
        np.pi
        * np.asarray(arm.cylinder_diameter) ** 2
        / 4
        * np.linalg.norm(np.asarray(arm.cylinder_end - arm.cylinder_start), axis=-1)
    )
    mass = float(arm.fluid_density) * volume * (1 + float(arm.added_mass_coefficient))
    normal = accel[None, :] - (axis @ accel)[:, None] * axis
    expected = -np.einsum("kij,ki->j", jac, mass[:, None] * normal)
    np.testing.assert_allclose(push, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    assert np.abs(expected).max() > 1.0  # newtons-metres: a real push


def test_a_variation_of_zero_is_the_steady_current():
    steady = ja.paper_arm(dtype=jnp.float64).replace(current_speed=0.5, current_heading=0.4)
    still_varying = steady.replace(current_variation=0.0)
    rng = np.random.default_rng(3)
    q, qd = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    a, b = ja.plant_terms(steady, q, qd), ja.plant_terms(still_varying, q, qd, None, 7.0)
    for field in a._fields:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_the_closed_loop_feels_the_variation_in_time(arm, tuning_setup):
    """The loop hands the plant the time: a varying current moves the run, a zero
    variation does not, and the controller's default model stays in still water."""
    config, reference = tuning_setup(1.0)
    case = ja.paper_case(4)
    run = jax.jit(ja.simulate, static_argnums=3)
    steady = arm.replace(current_speed=0.5)
    zero = run(steady.replace(current_variation=0.0), case, reference, config, None)
    base = run(steady, case, reference, config, None)
    tree_allclose(zero.metrics, base.metrics, rtol=1e-12, atol=1e-15)
    varied = run(steady.replace(current_variation=0.3, current_time_constant=1.0), case,
                 reference, config, None)  # fmt: skip
    assert abs(float(varied.metrics.e_t) - float(base.metrics.e_t)) > 1e-6 * float(base.metrics.e_t)


def test_a_sweep_gives_each_variant_its_own_realization_under_every_controller():
    text = """
[sweep]
name = "varying"
controllers = [2, 4]
variants = 3
[params]
current_speed = { dist = "fixed", value = 0.4 }
current_variation = { dist = "uniform", low = 0.05, high = 0.2 }
current_time_constant = { dist = "fixed", value = 5.0 }
"""
    config = ja.variants.parse_sweep_config(tomllib.loads(text))
    variants = ja.variants.make_variants(config, seed=7, dtype=jnp.float64)
    batch = ja.variants.variant_batch(variants, np.arange(6))
    draws = np.asarray(batch.arm.current_draws)
    np.testing.assert_array_equal(draws[0], draws[1])  # variant 0 under cases 2 and 4
    assert not np.array_equal(draws[0], draws[2])
    np.testing.assert_array_equal(batch.arm.current_variation, batch.values["current_variation"])
    # The first runs of a longer sweep are those of a shorter one, realization and all.
    again = ja.variants.variant_batch(variants, np.arange(2, 4))
    np.testing.assert_array_equal(np.asarray(again.arm.current_draws), draws[2:4])
    assert float(batch.model_arm.current_variation) == 0.0  # the controller: steady, still


@pytest.mark.parametrize(
    "fields, message",
    [
        (dict(current_variation=0.1), "current_variation given without current_speed"),
        (dict(current_speed=0.2, current_time_constant=3.0), "current_time_constant given without"),
        (dict(current_speed=0.2, current_variation=-0.1), "current_variation must be non-negative"),
        (dict(current_speed=0.2, current_variation=0.1, current_time_constant=0.0), "positive"),
        (dict(current_speed=0.2, current_variation=0.1, current_draws=np.ones((2, 4))), "in .0, 1"),
        (dict(current_speed=0.2, current_variation=0.1, current_seed=-1), "current_seed"),
    ],
)
def test_bad_current_variations_are_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        ja.paper_arm(**fields)
