"""Controller gains, nominal models, disturbances: the paper's five cases as values.

Every case is a value of one pytree (`Case`), so cases, gain variants and
disturbance variants stack into one batch and run under one `vmap`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._domain import EXPONENT, NON_NEGATIVE, POSITIVE
from ..base._dtypes import float_dtype
from ..base._enums import PidSurface, parse
from ..physics._arm import PAPER_NUM_JOINTS

NUM_WAVELETS = 5  # m in Section 4
WAVELET_SEED = 0  # seed for a(0) ~ U[0, 1] (the paper draws it, seed not given)


class Gains(NamedTuple):
    """Controller gains (Table 2 names). Scalars unless noted.

    Attributes:
        c0, c1, c2, c3: surface gains; c3 = 0 drops the outer integral of Eq. (7).
        alpha1, alpha3: surface exponents in (0, 1]; α₂ = α₁/(2 - α₁) is derived.
        phi: decay rate φ of f_s(t), 1/s.
        eta_w, eta_a, eta_b: wavelet learning rates.
        eta_delta, xi1, gamma1: δ̂_r law (31): rate, leakage, dead zone.
        force_gain: (3,) diagonal of K_F in Eq. (14).
        k_r: linear feedback gain K_r of Eq. (24) (0 in law (13)).
        eta_p: boundary-layer width of sat, Eq. (32).
        eps_r: fixed robust gain ε_r of law (13) (0 in law (24)).
    """

    c0: jax.Array
    c1: jax.Array
    c2: jax.Array
    c3: jax.Array
    alpha1: jax.Array
    alpha3: jax.Array
    phi: jax.Array
    eta_w: jax.Array
    eta_a: jax.Array
    eta_b: jax.Array
    eta_delta: jax.Array
    xi1: jax.Array
    gamma1: jax.Array
    force_gain: jax.Array
    k_r: jax.Array
    eta_p: jax.Array
    eps_r: jax.Array


class Nominal(NamedTuple):
    """The controller's model as scalings of the plant's: M̂ = mass·M, and so on."""

    mass: jax.Array
    coriolis: jax.Array
    gravity: jax.Array
    hydro: jax.Array


class Disturbance(NamedTuple):
    """τ_d and F_ext, both switched on for t > onset.

    τ_d = torque; F_ext = force + force_amplitude ⊙ sin(frequency t + phase).

    Attributes:
        onset: () switch-on time, s.
        torque: (n,) N m.
        force: (3,) constant part of F_ext, N.
        force_amplitude: (3,) N.
        frequency: () rad/s.
        phase: (3,) rad.
    """

    onset: jax.Array
    torque: jax.Array
    force: jax.Array
    force_amplitude: jax.Array
    frequency: jax.Array
    phase: jax.Array

    def at(self, t, right_limit=False):
        """(τ_d, F_ext) at t; with `right_limit` (a bool, traced or not) their limit from
        the right, which differs at the onset: what a step that starts there integrates."""
        on = ((t > self.onset) | (right_limit & (t >= self.onset))).astype(self.torque.dtype)
        force = self.force + self.force_amplitude * jnp.sin(self.frequency * t + self.phase)
        return on * self.torque, on * force


class Case(NamedTuple):
    """One closed-loop scenario: controller, its model of the plant, the disturbances.

    Attributes:
        gains: `Gains`.
        use_fs: () 1 to subtract f_s(t) in the surface (cases 1, 2, 4, 5), 0 not (case 3).
        use_network: () 1 for the wavelet network of law (24), 0 for law (13).
        nominal: `Nominal` model scalings.
        disturbance: `Disturbance`.
        dilation0: (n, m) â(0); translation0, weight0: () initial b̂, Ŵ entries.
        initial_offset: (3,) added to the initial end-effector position, m.
        literal_pid: () 1 to start ∫sig(θ̇_e)^α₂ at θ_e(0) instead of 0: with case 2's
            α₂ = 1 the surface's C₂ term is then C₂θ_e, Eq. (36) as printed, not
            C₂(θ_e - θ_e(0)) (see `paper_case`'s `pid_surface`); 0 for every other case.
    """

    gains: Gains
    use_fs: jax.Array
    use_network: jax.Array
    nominal: Nominal
    disturbance: Disturbance
    dilation0: jax.Array
    translation0: jax.Array
    weight0: jax.Array
    initial_offset: jax.Array
    literal_pid: jax.Array


# Gains that define a comparison controller: a gains file never changes them.
DEFINING_GAINS = {1: ("k_r", "eta_delta"), 2: ("alpha1", "c3"), 3: ("c3",)}
# Cases that run the same controller (case 5 is case 4 with a 1 % model error).
SAME_CONTROLLER = {1: (1,), 2: (2,), 3: (3,), 4: (4, 5), 5: (4, 5)}


TABLE2 = dict(
    c1=9.0, c2=6.0, alpha1=0.9, c3=2.0, alpha3=0.8, c0=0.01, phi=1.0,
    eta_w=20.0, eta_a=0.02, eta_b=0.01, eta_delta=0.2, xi1=0.5, gamma1=0.03,
    force_gain=(0.006, 0.004, 0.006), k_r=30.0, eta_p=0.1, eps_r=0.0,
)  # fmt: skip

PAPER_TABLE3 = {  # case: (E_x, E_y, E_z, E_t, E_f)
    2: (0.0027, 0.0036, 0.0074, 0.0087, 4.4228),
    3: (0.0018, 0.0012, 0.0069, 0.0073, 4.3417),
    4: (0.0012, 7.5716e-04, 0.0068, 0.0069, 4.3606),
    5: (0.0012, 7.6055e-04, 0.0068, 0.0069, 9.1740),
}
# Where each gain may lie: the one definition for `check_gains`, sweeps and tuning.
GAIN_DOMAINS = {
    name: POSITIVE
    if name in ("c0", "c1", "c2", "phi", "eta_p", "force_gain")
    else EXPONENT
    if name in ("alpha1", "alpha3")
    else NON_NEGATIVE
    for name in Gains._fields
}
CASE_NAMES = {
    1: "NTSMC (13), exact model",
    2: "global PID-SMC + AWNN",
    3: "NTSMC of Jin et al. + AWNN",
    4: "proposed AWNN-NTSMC",
    5: "proposed, 1 % error in G and τ_h",
}


def make_gains(dtype=None, **values) -> Gains:
    """`Gains` from Table 2 with overrides, checked (see `check_gains`)."""
    unknown = set(values) - set(Gains._fields)
    if unknown:
        raise ValueError(f"unknown gain(s) {sorted(unknown)}; known: {list(Gains._fields)}")
    dtype = float_dtype(dtype)
    merged = {**TABLE2, **values}
    gains = Gains(**{k: jnp.asarray(merged[k], dtype) for k in Gains._fields})
    check_gains(gains)
    return gains


def check_gains(gains: Gains) -> None:
    """Raises ValueError naming any gain that is NaN or outside its `GAIN_DOMAINS` entry."""
    for name, value in gains._asdict().items():
        if isinstance(value, jax.core.Tracer):
            continue
        v = np.asarray(value)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"gain {name} is not finite: {v}")
        if name == "force_gain" and v.shape != (3,):
            raise ValueError(
                f"gain force_gain (diagonal of K_F) must have 3 entries, got shape {v.shape}"
            )
        if name != "force_gain" and v.shape != ():
            raise ValueError(f"gain {name} must be a scalar, got shape {v.shape}")
        domain = GAIN_DOMAINS[name]
        if not np.all(domain.contains(v)):
            hint = ": 0 < α < 1, or α = 1 for a linear surface" if domain == EXPONENT else ""
            raise ValueError(f"gain {name} must lie in {domain}{hint}; got {v}")


def _draw_dilation(seed: int, dtype, num_joints: int) -> jax.Array:
    return jax.random.uniform(jax.random.key(seed), (num_joints, NUM_WAVELETS), dtype=dtype)


def paper_case(
    number: int,
    *,
    dtype=None,
    wavelet_seed: int = WAVELET_SEED,
    pid_surface: str = "integral",
    num_joints: int = PAPER_NUM_JOINTS,
    **gain_overrides,
) -> Case:
    """Case 1-5 of Section 4.

    Case 1: law (13), exact model, τ_d = [2,2,2,4,4,4] N m and F_ext = [40,50,0] N
    for t > 50 s, ε_r = 10, K_F = diag(0.001). Cases 2-4: law (24) with the
    global PID surface (2), the NTSM surface of Jin et al. (3) and the proposed
    surface (4), M̂ = 0.9M, Ĉ = 0.9C, τ_d and F_ext of Eqs. (34)-(35). Case 5:
    case 4 with Ĝ = 0.99G and τ̂_h = 0.99τ_h. Gains: Table 2.

    Case 2's surface has two readings. "integral" (default): Eq. (9) with
    α₁ = α₂ = 1 and no outer integral, s = θ̇_e + C₁∫θ_e + C₂∫θ̇_e - f_s, whose
    C₂ term is C₂(θ_e - θ_e(0)). "literal": Eq. (36) as printed,
    s = θ̇_e + C₁∫θ_e + C₂θ_e - f_s; the two differ by the constant C₂θ_e(0).

    Args:
        number: 1 to 5.
        dtype: float dtype.
        wavelet_seed: seed for â(0) ~ U[0, 1].
        pid_surface: case 2's reading, "integral" or "literal" (only for case 2).
        num_joints: the arm's joint count. The paper's τ_d is for its six joints; on
            any other arm it is zero (set `Case.disturbance.torque` for your own),
            and â(0) is drawn for each joint.
        **gain_overrides: replace Table 2 gains (names of `Gains`).

    Returns:
        The case.
    """
    if isinstance(number, bool) or number not in CASE_NAMES:
        raise ValueError(f"unknown case {number!r}: the paper has cases 1 to 5")
    pid_surface = parse(PidSurface, pid_surface, "pid_surface")
    if pid_surface == "literal" and number != 2:
        raise ValueError(f"pid_surface='literal' reads case 2's surface, not case {number}'s")
    if isinstance(num_joints, bool) or not isinstance(num_joints, int) or num_joints < 1:
        raise ValueError(f"num_joints must be a positive integer, got {num_joints!r}")
    dtype = float_dtype(dtype)
    arr = lambda x: jnp.asarray(x, dtype)
    paper_size = num_joints == PAPER_NUM_JOINTS
    gains = dict(TABLE2)
    use_fs, use_network = 1.0, 1.0
    nominal = Nominal(arr(0.9), arr(0.9), arr(1.0), arr(1.0))
    disturbance = Disturbance(
        onset=arr(50.0),
        torque=arr([20, 20, 20, 30, 30, 30] if paper_size else [0] * num_joints),
        force=arr([0, 0, 0]),
        force_amplitude=arr([50, 30, 40]),
        frequency=arr(0.1),
        phase=arr([0, np.pi / 2, 0]),
    )
    if number == 1:
        gains.update(eps_r=10.0, k_r=0.0, force_gain=(0.001, 0.001, 0.001), eta_delta=0.0)
        use_network = 0.0
        nominal = Nominal(arr(1.0), arr(1.0), arr(1.0), arr(1.0))
        disturbance = disturbance._replace(
            torque=arr([2, 2, 2, 4, 4, 4] if paper_size else [0] * num_joints),
            force=arr([40, 50, 0]),
            force_amplitude=arr([0, 0, 0]),
        )
    elif number == 2:
        gains.update(alpha1=1.0, c3=0.0)  # linear PID surface
    elif number == 3:
        gains.update(c3=0.0)
        use_fs = 0.0
    elif number == 5:
        nominal = nominal._replace(gravity=arr(0.99), hydro=arr(0.99))
    gains.update(gain_overrides)
    return Case(
        gains=make_gains(dtype, **gains),
        use_fs=arr(use_fs),
        use_network=arr(use_network),
        nominal=nominal,
        disturbance=disturbance,
        dilation0=_draw_dilation(wavelet_seed, dtype, num_joints),
        translation0=arr(0.2),
        weight0=arr(0.2),
        initial_offset=arr([0, 0, 0]),
        literal_pid=arr(1.0 if pid_surface == "literal" else 0.0),
    )


class TunedGains(NamedTuple):
    """Gains tuned for one controller (what `jaxarm tune` writes to gains.json).

    Attributes:
        controller: the paper case they were tuned for.
        gains: Table 2 names -> values.
        station: the station keeper's tuned `PIDGains` fields (on a vehicle), or None.
    """

    controller: int
    gains: dict
    station: dict | None = None


def gains_for(number: int, tuned: TunedGains | None) -> dict:
    """The Table 2 overrides case `number` takes from `tuned`: all of them when it runs
    the controller they were tuned for (cases 4 and 5 run one controller), none otherwise.

    Raises:
        ValueError: if `tuned` would change a gain that defines the case (case 2's
            α₁ = 1 and c₃ = 0, case 3's c₃ = 0, law (13)'s K_r = η_δ = 0).
    """
    if tuned is None or number not in SAME_CONTROLLER[tuned.controller]:
        return {}
    unknown = set(tuned.gains) - set(Gains._fields)
    if unknown:
        raise ValueError(f"unknown gain(s) {sorted(unknown)}; known: {list(Gains._fields)}")
    own = paper_case(number).gains  # the defining values, in the default dtype
    for name in DEFINING_GAINS.get(number, ()):
        if name in tuned.gains and not np.array_equal(
            np.asarray(tuned.gains[name], float), np.asarray(getattr(own, name))
        ):
            raise ValueError(
                f"gains for case {tuned.controller} set {name} = {tuned.gains[name]}, but "
                f"{name} = {float(getattr(own, name)):g} defines case {number} "
                f"({CASE_NAMES[number]})"
            )
    return {k: v for k, v in tuned.gains.items() if k not in DEFINING_GAINS.get(number, ())}


def paper_cases(
    numbers,
    tuned: TunedGains | None = None,
    *,
    dtype=None,
    wavelet_seed: int = WAVELET_SEED,
    num_joints: int = PAPER_NUM_JOINTS,
) -> list[Case]:
    """The paper's cases `numbers`, the controller `tuned` is for with its tuned gains.

    Args:
        numbers: paper cases, each 1 to 5.
        tuned: gains tuned for one controller (None: Table 2 for all).
        dtype: float dtype.
        wavelet_seed: seed for â(0).
        num_joints: the arm's joint count (see `paper_case`).

    Returns:
        One `Case` per number, in order.
    """
    return [
        paper_case(
            c, dtype=dtype, wavelet_seed=wavelet_seed, num_joints=num_joints, **gains_for(c, tuned)
        )
        for c in numbers
    ]


def check_gains_reach(tuned: TunedGains | None, numbers) -> None:
    """Refuses gains tuned for a controller that none of the cases `numbers` runs: they
    would be ignored without a word.

    Raises:
        ValueError: naming the gains' controller and the cases run.
    """
    if tuned is None:
        return
    reached = SAME_CONTROLLER[tuned.controller]
    if not set(reached) & set(numbers):
        raise ValueError(
            f"the gains are tuned for case {tuned.controller} ({CASE_NAMES[tuned.controller]}),"
            f" which none of the cases run ({', '.join(map(str, numbers))}) uses: run case(s) "
            f"{', '.join(map(str, reached))} too, or leave the gains out"
        )


def _case_shapes(case: Case) -> dict[str, tuple]:
    """Case field -> its shape after any batch axes, n joints and m wavelets as the case's
    own disturbance torque and â(0) have them."""
    n, m = case.disturbance.torque.shape[-1:], case.dilation0.shape[-1:]
    gains = {f"gains.{g}": (3,) if g == "force_gain" else () for g in Gains._fields}
    nominal = {f"nominal.{k}": () for k in Nominal._fields}
    disturbance = dict(onset=(), torque=n, force=(3,), force_amplitude=(3,), frequency=(),
                       phase=(3,))  # fmt: skip
    return {
        **gains, "use_fs": (), "use_network": (), **nominal,
        **{f"disturbance.{k}": v for k, v in disturbance.items()},
        "dilation0": (*n, *m), "translation0": (), "weight0": (), "initial_offset": (3,),
        "literal_pid": (),
    }  # fmt: skip


def check_case(case: Case) -> None:
    """Raises ValueError, in one line naming the field, unless every field of `case` ends
    in its shape (any batch axes before it): initial_offset, the forces, the phases and
    force_gain 3 numbers, the disturbance torque n, â(0) (n, m) (n and m as the torque and
    â(0) have them; `check_joint_counts` compares n with the arm's), the rest scalars.
    A traced case is checked by its shapes alone."""
    if not isinstance(case, Case):
        raise ValueError(f"a Case is needed (from paper_case), got {type(case).__name__}")
    for name, core in _case_shapes(case).items():
        value = case
        for part in name.split("."):
            value = getattr(value, part)
        shape = np.shape(value)
        if len(shape) < len(core) or shape[len(shape) - len(core) :] != core:
            raise ValueError(f"Case.{name} must end in shape {core} (after any batch axes), "
                             f"got {shape}")  # fmt: skip
