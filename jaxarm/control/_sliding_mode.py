"""The paper's arm controllers (laws (13) and (24): NTSMC and AWNN-NTSMC with force
estimation) as a `Controller`: the state they own is theirs, apart from the plant's.

    params       `ArmParams`: the `Case` (gains, switches, nominal model) and f_s(0)
    state        `ArmControllerState`: the surface integrals, the network (Ŵ, â, b̂), δ̂_r, F̂
    measurement  `ArmMeasurement`: the joints' q, q̇ and the controller's model, a function
                 (q̇_r, t) -> `PlantTerms` of what it believes the arm to be
    reference    (θ_d, θ̇_d, θ̈_d) at t
    command      τ (n,)

`SlidingModeArm.step` computes the command and the state's rates together (the surface and
the model's terms once); `output` and `rates` are its two halves. Both loops evaluate the
controller through `step` and carry its state as its own: the fixed-base loop
(`jaxarm.sim.simulate`) beside the joints in `LoopState` (`LoopState.controller`), the
arm-on-vehicle loop beside the vehicle's states and the station keeper's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..base._carry import zeros_like_carry
from ..base._smooth import Smoothing
from ._cases import Case, check_case
from ._laws import Surface, adaptive_rates, control_torque, surface
from ._state import LoopState
from ._wavelet import Wavelet


class ArmParams(NamedTuple):
    """The controller's parameters: the `Case` and f_s(0) = θ̇_e(0) + c₀ θ_e(0), (n,)."""

    case: Case
    fs0: jax.Array


class ArmControllerState(NamedTuple):
    """What the controller integrates: ∫ sig(θ_e)^α₁, ∫ sig(θ̇_e)^α₂, ∫ sig(s_c)^α₃ (each
    (n,)), the wavelet network, δ̂_r () and F̂ (3,): `LoopState.controller`."""

    int_error: jax.Array
    int_rate: jax.Array
    int_surface: jax.Array
    net: Wavelet
    delta: jax.Array
    force: jax.Array


class ArmMeasurement(NamedTuple):
    """What the controller reads: the joints (n,) and its model of the arm, (q̇_r, t) ->
    `PlantTerms` at the measured joints (a function: the loop decides what the model knows)."""

    q: jax.Array
    qd: jax.Array
    model: Callable


class ArmStep(NamedTuple):
    """One evaluation of the controller: the command τ, the state's rates, and what the loop
    reports or reuses (the surface, the model's terms)."""

    tau: jax.Array
    rates: ArmControllerState
    surface: Surface
    model: object


@dataclasses.dataclass(frozen=True)
class SlidingModeArm:
    """Laws (13) and (24) with the force estimator (14) and the adaptive laws (25)-(27),
    (31): the case's switches choose among the paper's five (`jaxarm.paper_case`).

    Attributes:
        smoothing: None for the laws as printed, or a `Smoothing` (gradient-based tuning).
    """

    smoothing: Smoothing | None = None

    def check(self, params: ArmParams, batched: bool = False) -> None:
        check_case(params.case)

    def init(self, params: ArmParams, measurement: ArmMeasurement, reference) -> ArmControllerState:
        """The estimates at t = 0 (`jaxarm.sim.initial_state`'s): zero, the network at the
        case's â(0), b̂(0), Ŵ(0), and ∫ sig(θ̇_e)^α₂ at θ_e(0) under `case.literal_pid`."""
        case = params.case
        q = measurement.q
        zeros = zeros_like_carry(q)  # batched like q (see _carry)
        n, m = case.dilation0.shape
        dtype = q.dtype
        net = Wavelet(
            weight=jnp.full((m, n), case.weight0, dtype),
            dilation=case.dilation0,
            translation=jnp.full((n, m), case.translation0, dtype),
        )
        int_rate = zeros + case.literal_pid * (q - reference[0])  # + 0: never -0.0
        return ArmControllerState(zeros, int_rate, zeros, net, zeros[0], zeros[:3])

    def step(self, params: ArmParams, state: ArmControllerState, measurement: ArmMeasurement,
             reference, t) -> ArmStep:  # fmt: skip
        """The command and the state's rates at t, from one surface and one evaluation of
        the measurement's model."""
        case, smoothing = params.case, self.smoothing
        joints = LoopState(measurement.q, measurement.qd, state)  # what the surface reads
        with jax.named_scope("surface"):
            sf = surface(case, smoothing, joints, t, reference, params.fs0)
        model = measurement.model(sf.qd_r, t)
        with jax.named_scope("control_law"):
            tau = control_torque(case, smoothing, model, state, sf)
        with jax.named_scope("adaptive_laws"):
            adapted = adaptive_rates(case, smoothing, model, state, sf.s)
        rates = ArmControllerState(sf.d_error, sf.d_rate, sf.d_surface, adapted.net,
                                   adapted.delta, adapted.force)  # fmt: skip
        return ArmStep(tau, rates, sf, model)

    def output(self, params, state, measurement, reference, t) -> jax.Array:
        return self.step(params, state, measurement, reference, t).tau

    def rates(self, params, state, measurement, reference, t) -> ArmControllerState:
        return self.step(params, state, measurement, reference, t).rates
