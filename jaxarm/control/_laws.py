"""The controllers: sliding surfaces (7)-(9), (36)-(37), laws (13) and (24), adaptive laws.

One surface family and one law cover the paper's five cases: the case's gains and
switches (`use_fs`, `use_network`, c₃ = 0, α₁ = 1, k_r = 0, ε_r) select the member.
Every function here is pure and works on one instant of one run.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp

from ..base._smooth import Smoothing, saturation, sig, smooth_abs, smooth_sig
from ..physics._terms import PlantTerms, matvec
from ._cases import Case
from ._wavelet import Wavelet, adaptation, output

if TYPE_CHECKING:
    from ._sliding_mode import ArmControllerState
    from ._state import LoopState


class Surface(NamedTuple):
    """The sliding surface at one instant and what the law and the integrators need.

    Attributes:
        s: (n,) sliding variable s = s_c + c₃ ∫ sig(s_c)^α₃.
        qd_r: (n,) reference velocity θ̇_r = θ̇ - s.
        qdd_r: (n,) reference acceleration θ̈_r.
        d_error: (n,) sig(θ_e)^α₁, the integrand of `ArmControllerState.int_error`.
        d_rate: (n,) sig(θ̇_e)^α₂, the integrand of `ArmControllerState.int_rate`.
        d_surface: (n,) sig(s_c)^α₃, the integrand of `ArmControllerState.int_surface`.
    """

    s: jax.Array
    qd_r: jax.Array
    qdd_r: jax.Array
    d_error: jax.Array
    d_rate: jax.Array
    d_surface: jax.Array


def surface(case: Case, smoothing: Smoothing | None, state: LoopState, t, desired, fs0) -> Surface:
    """The surface family (7)-(9), (36)-(37) at time t.

    Args:
        case: gains and switches.
        smoothing: None for the laws as printed; else sig(x)^α smoothed (tuning).
        state: the loop state (the joints q, q̇ and the controller's surface integrals).
        t: time, s.
        desired: (θ_d, θ̇_d, θ̈_d), each (n,).
        fs0: (n,) f_s(0) = θ̇_e(0) + c₀ θ_e(0).

    Returns:
        `Surface`.
    """
    g = case.gains
    q_d, qd_d, qdd_d = desired
    error, rate = state.q - q_d, state.qd - qd_d
    alpha2 = g.alpha1 / (2 - g.alpha1)
    fs = case.use_fs * fs0 * jnp.exp(-g.phi * t)
    power = sig if smoothing is None else functools.partial(smooth_sig, width=smoothing.sig)
    d_error, d_rate = power(error, g.alpha1), power(rate, alpha2)
    s_c = rate + g.c1 * state.int_error + g.c2 * state.int_rate - fs
    d_surface = power(s_c, g.alpha3)
    s = s_c + g.c3 * state.int_surface
    qdd_r = qdd_d - g.c1 * d_error - g.c2 * d_rate - g.phi * fs - g.c3 * d_surface
    return Surface(s, state.qd - s, qdd_r, d_error, d_rate, d_surface)


def control_torque(
    case: Case,
    smoothing: Smoothing | None,
    terms: PlantTerms,
    state: ArmControllerState,
    sf: Surface,
) -> jax.Array:
    """(n,) τ of law (24); with use_network = 0, k_r = 0 and eps_r > 0 it is law (13).

    Args:
        case: gains, switches and the nominal-model scalings.
        smoothing: None for sat as printed; else tanh everywhere (tuning).
        terms: the controller's model terms at (θ, θ̇, θ̇_r).
        state: the controller's state (δ̂_r, the network, F̂; a `LoopState` reads the same).
        sf: the surface.
    """
    g, n = case.gains, case.nominal
    model = (
        n.mass * matvec(terms.mass, sf.qdd_r)
        + n.coriolis * terms.coriolis_reference
        + n.gravity * terms.gravity
        + n.hydro * terms.hydrodynamic(sf.qdd_r)
    )
    robust = (g.eps_r + state.delta) * saturation(sf.s, g.eta_p, smoothing is not None)
    f_hat = case.use_network * output(state.net, sf.s)
    return model - f_hat - g.k_r * sf.s - robust - terms.joint_torque(state.force)


def velocity_gain(
    case: Case, smoothing: Smoothing | None, state: ArmControllerState, s
) -> jax.Array:
    """(n,) d with ∂τ/∂q̇ ≈ -diag(d): the stiff velocity feedback of laws (13) and (24), at
    the controller's state (its δ̂_r) and the sliding variable s.

    s moves one for one with q̇, and law (24) feeds it back through k_r s and
    (ε_r + δ̂_r) sat(s/η_p), whose slope inside the boundary layer is up to 1/η_p: the
    feedback that limits an explicit step on the light wrist. Left out, as MuJoCo's
    `implicitfast` leaves out the Coriolis terms: the network's ∂f̂/∂s, the model's
    dependence on θ̇ through θ̈_r and θ̇_r. A linearly implicit step is of its order
    with any such approximation; only its stability depends on it.
    """
    g = case.gains
    inside = jnp.tanh(s / g.eta_p)
    slope = (1 - inside * inside) / g.eta_p
    if smoothing is None:  # sat as printed is flat outside the boundary layer
        slope = jnp.where(jnp.abs(s) < g.eta_p, slope, 0.0)
    return g.k_r + (g.eps_r + state.delta) * slope


class AdaptiveRates(NamedTuple):
    """Time derivatives of the adapted estimates.

    Attributes:
        net: `Wavelet` (Ŵ̇, ȧ, ḃ) of (25)-(27), zero without the network.
        delta: () δ̂̇_r of (31).
        force: (3,) F̂̇ of (14).
    """

    net: Wavelet
    delta: jax.Array
    force: jax.Array


def adaptive_rates(
    case: Case, smoothing: Smoothing | None, terms: PlantTerms, state: ArmControllerState, s
) -> AdaptiveRates:
    """The adaptive laws (25)-(27), (31) with its dead zone, and the force estimator (14).

    Args:
        case: gains and switches.
        smoothing: None for the dead zone and ‖s‖₁ as printed; else a smooth |s| and a
            sigmoid edge for the dead zone's jump (tuning).
        terms: the controller's model terms (its Jacobian).
        state: the controller's state (δ̂_r, the network; a `LoopState` reads the same).
        s: (n,) the sliding variable.
    """
    g = case.gains
    if smoothing is None:
        l1 = jnp.sum(jnp.abs(s))
        active = (l1 > g.gamma1).astype(l1.dtype)
    else:
        l1 = jnp.sum(smooth_abs(s, smoothing.abs))
        active = jax.nn.sigmoid((l1 - g.gamma1) / (smoothing.dead_zone * g.gamma1))
    d_delta = active * (g.eta_delta * l1 - g.xi1 * state.delta)
    d_net = jax.tree.map(
        lambda x: case.use_network * x, adaptation(state.net, s, g.eta_w, g.eta_a, g.eta_b)
    )
    return AdaptiveRates(d_net, d_delta, matvec(terms.jacobian, s) / g.force_gain)
