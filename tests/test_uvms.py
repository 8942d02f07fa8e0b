"""The arm on the vehicle in water (`jaxarm.vehicle.uvms_terms`): the paper's arm on the hull
sized for it, against the fixed-base plant with the base held, the dry floating base, an
independent autodiff reference of the water, Galilean invariance and an ideal fluid's energy.

Compiling is most of this file's time: one jitted, vmapped function gives every term and v̇
(`terms_of`), with the arm and the vehicle as arguments (an arm of another static structure,
in a current or not, and each reading of `added_mass_current`, compiles its own program).
"""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import USER_COMPILE, CompileEvents
from jax.scipy.spatial.transform import Rotation

import jaxarm as ja
from jaxarm import vehicle as jv
from jaxarm.physics.spatial import motion_cross

P = ja.physics
STATES = 24
TOLERANCE = 1e-12  # relative, float64


def relative_error(actual, expected) -> float:
    actual, expected = np.asarray(actual), np.asarray(expected)
    return float(np.abs(actual - expected).max() / np.abs(expected).max())


@functools.partial(jax.jit, static_argnames="added_mass_current")
def _terms(arm, vehicle, q, v, t, tau, wrench, thrust, added_mass_current):
    def one(q, v, tau, wrench, thrust):
        terms = jv.uvms_terms(arm, vehicle, q, v, t, added_mass_current=added_mass_current)
        accel = jv.uvms_acceleration(terms, tau, wrench, thrusters=vehicle.thrusters,
                                     thrust=thrust)  # fmt: skip
        derived = dict(inertia=terms.inertia, bias=terms.bias, hydrodynamic=terms.hydrodynamic)
        return terms._asdict() | derived | dict(accel=accel)

    return jax.vmap(one)(q, v, tau, wrench, thrust)


def terms_of(arm, vehicle, q, v, t=0.0, added_mass_current="relative"):
    """Every `UvmsTerms` field and property at the states, and v̇ at random torques,
    base wrenches and thrusts (`FORCES`): one program per arm structure and reading."""
    tau, wrench, thrust = (x[: len(q)] for x in FORCES)
    out = _terms(arm, vehicle, q, v, t, tau, wrench, thrust, added_mass_current)
    return jax.tree.map(np.asarray, out)


_FORCE_RNG = np.random.default_rng(99)
FORCES = (_FORCE_RNG.normal(0, 1e3, (STATES, 6)), _FORCE_RNG.normal(0, 1e3, (STATES, 6)),
          _FORCE_RNG.normal(0, 30, (STATES, 8)))  # fmt: skip


@jax.jit
def _fixed_plant(arm, theta, rates, t):
    return jax.vmap(lambda a, b: ja.plant_terms(arm, a, b, None, t))(theta, rates)


def random_states(count: int, seed: int, held: bool = False):
    """(q, v): random base poses (unit quaternions, either sign) and twists, joint angles
    and rates; `held`: the base at the world's origin and axes, at rest."""
    rng = np.random.default_rng(seed)
    quaternion = rng.normal(size=(count, 4))
    quaternion /= np.linalg.norm(quaternion, axis=1, keepdims=True)
    q = np.concatenate([rng.normal(0, 2, (count, 3)), quaternion,
                        rng.uniform(-math.pi, math.pi, (count, 6))], axis=1)  # fmt: skip
    v = np.concatenate([rng.normal(0, 0.5, (count, 3)), rng.normal(0, 0.3, (count, 3)),
                        rng.normal(0, 1, (count, 6))], axis=1)  # fmt: skip
    if held:
        q[:, :7] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        v[:, :6] = 0.0
    return q, v


@pytest.fixture(scope="module")
def hull():
    return jv.heavy_vehicle_for_paper_arm()


@pytest.fixture(scope="module")
def thrusters():
    """A layout (the BlueROV2 Heavy's: its size plays no part here)."""
    return jv.bluerov2_heavy_thrusters()


@pytest.fixture(scope="module")
def vehicle(hull, thrusters):
    """The arm on top of the hull, its frame 0 tilted on the mount."""
    mount = np.asarray(Rotation.from_rotvec(np.array([0.3, -0.2, 0.5])).as_matrix())
    return jv.make_vehicle(hull, mount, (0.4, -0.2, 0.9), thrusters)


@pytest.fixture(scope="module")
def current_arm(arm):
    """The paper's arm in a steady current, uniform in depth."""
    return arm.replace(current_speed=0.8, current_heading=0.6)


@pytest.fixture(scope="module")
def varying_arm(arm):
    """The paper's arm in a current that varies in time and with depth (z, world)."""
    return arm.replace(current_speed=0.8, current_heading=0.6, current_variation=0.3,
                       current_profile=((-8.0, 0.2), (6.0, 1.0)))  # fmt: skip


WHEN = 7.3  # s, the time the varying current is taken at


# ------------------------------------------------------------------ the base held fixed


def test_a_held_base_is_the_fixed_base_arm(arm, varying_arm, hull, thrusters):
    """Base at the world's origin and axes, at rest, mounted at the identity: the joint
    block of M and of M_A and the joint rows of every term of the bias are the fixed-base
    plant's (mass, added_mass; coriolis, gravity, buoyancy, drag, added_mass_velocity): bit
    for bit in still water, both programs compiled as a user's are (XLA's defaults), and in a
    current that varies in time and with depth (the links' added mass on their own twist
    there, as the fixed-base plant has it: "ignored") to rounding, under the suite's
    programs: their -O0 with the classic emitters splits the two programs' fusions
    differently and leaves some elements an ulp apart (3.2e-16 of the largest entry)."""
    vehicle = jv.make_vehicle(hull, thrusters=thrusters)
    q, v = random_states(STATES, seed=1, held=True)
    fixed = jax.tree.map(np.asarray, _user_fixed_plant(arm, q[:, 7:], v[:, 6:], WHEN))
    terms = jax.tree.map(np.asarray, _user_terms(arm, vehicle, q, v, WHEN, "relative"))
    np.testing.assert_array_equal(terms.mass[:, 6:, 6:], fixed.mass)
    np.testing.assert_array_equal(terms.added_mass[:, 6:, 6:], fixed.added_mass)
    for name in ("coriolis", "gravity", "buoyancy", "drag", "added_mass_velocity"):
        np.testing.assert_array_equal(getattr(terms, name)[:, 6:], getattr(fixed, name),
                                      err_msg=name)  # fmt: skip
    assert np.abs(fixed.drag).max() > 1e3 and np.abs(fixed.buoyancy).max() > 1e3
    fixed = jax.tree.map(np.asarray, _fixed_plant(varying_arm, q[:, 7:], v[:, 6:], WHEN))
    terms = terms_of(varying_arm, vehicle, q, v, WHEN, added_mass_current="ignored")
    error = relative_error(terms["inertia"][:, 6:, 6:], fixed.mass + fixed.added_mass)
    assert error < TOLERANCE, error
    for name in ("coriolis", "gravity", "buoyancy", "drag", "added_mass_velocity"):
        error = relative_error(terms[name][:, 6:], getattr(fixed, name))
        assert error < TOLERANCE, (name, error)


@functools.partial(jax.jit, static_argnums=5, compiler_options=USER_COMPILE)
def _user_terms(arm, vehicle, q, v, t, added_mass_current):
    one = lambda q, v: jv.uvms_terms(arm, vehicle, q, v, t, added_mass_current=added_mass_current)
    return jax.vmap(one)(q, v)


@functools.partial(jax.jit, compiler_options=USER_COMPILE)
def _user_fixed_plant(arm, theta, rates, t):
    return jax.vmap(lambda a, b: ja.plant_terms(arm, a, b, None, t))(theta, rates)


# ---------------------------------------------------------------------- without water


def test_without_water_it_is_the_dry_floating_base(arm, hull, vehicle):
    """A dry arm (no cylinders) on a dry hull (no added mass, damping or volume): M is
    `floating_mass_matrix` exactly and the bias `floating_bias_forces` to rounding (the
    fixed-base sweep's Newton-Euler per link, summed into the base, against the floating
    base's own), on a tilted mount at random states."""
    dry_arm = ja.load_urdf(ja.to_urdf(arm), hydrodynamics=False, dtype=jnp.float64)
    still = dict(linear_damping=np.zeros(6), quadratic_damping=np.zeros(6))
    dry = vehicle._replace(hull=hull.replace(added_mass=np.zeros(6), volume=0.0, **still))
    q, v = random_states(STATES, seed=2)
    terms = terms_of(dry_arm, dry, q, v)
    base = dry.floating_base
    dry_terms = lambda q, v: (P.floating_mass_matrix(dry_arm, base, q),
                              P.floating_bias_forces(dry_arm, base, q, v))  # fmt: skip
    mass, bias = jax.jit(jax.vmap(dry_terms))(q, v)
    assert relative_error(terms["inertia"], mass) < TOLERANCE  # measured 1.8e-16
    assert relative_error(terms["bias"], bias) < TOLERANCE  # measured 2.6e-16
    np.testing.assert_array_equal(terms["buoyancy"], 0.0)
    np.testing.assert_array_equal(terms["drag"], 0.0)
    np.testing.assert_array_equal(terms["added_mass_velocity"], 0.0)


# ---------------------------------------------------- an independent reference of the water


def strip_points(arm, vehicle, q, nodes):
    """(K, P, 3) the world position of every strip point (cylinder k at ξ_p) and (K, 3) the
    cylinders' world axes, from the fixed arm's `link_frames` and the base's pose (scipy's
    quaternion convention, x, y, z, w), nothing of the plant's sweep."""
    base_r = Rotation.from_quat(q[3:7]).as_matrix()
    frames = P.link_frames(arm, q[7:])  # in frame 0
    links = list(arm.cylinder_link)
    rot = vehicle.mount_rotation @ frames[links, :3, :3]  # (K, 3, 3) in the base frame
    origin = vehicle.mount_offset + frames[links, :3, 3] @ vehicle.mount_rotation.T
    span = arm.cylinder_end - arm.cylinder_start
    local = arm.cylinder_start[:, None, :] + nodes[None, :, None] * span[:, None, :]
    in_base = origin[:, None, :] + jnp.einsum("kij,kpj->kpi", rot, local)
    axis = jnp.einsum("kij,kj->ki", rot, span / jnp.linalg.norm(span, axis=-1, keepdims=True))
    return q[:3] + in_base @ base_r.T, axis @ base_r.T


def point_velocities(arm, vehicle, q, v, nodes):
    """(K, P, 3) the strip points' world velocities: d/dε of their positions along
    q ⊕ ε v (`integrate_configuration`, checked against Pinocchio)."""
    position = lambda e: strip_points(arm, vehicle, P.integrate_configuration(q, e * v), nodes)[0]
    return jax.jvp(position, (0.0,), (1.0,))[1]


def water_reference(arm, vehicle, q, v, t):
    """(M + M_A, drag) from the strip points' velocities ṗ_p = J_p v, J_p = ∂ṗ_p/∂v by
    jacfwd, at the arm's Gauss points: M_A the Hessian in v of the fluid's kinetic energy,
    the links' Σ ½ ρ C_M A ∫ |P ṗ|² dℓ (P = 1 - eeᵀ; the quadrature is exact, degree 2 in
    ξ) plus the hull's ½ νᵀ M_A ν; the drag Σ J_pᵀ f_p, f_p = ½ ρ C_D D L w_p |v_n| v_n on
    the normal velocity relative to the current (its depth factor at the point's world
    height), less the accelerating current's push ρ A (1 + C_M) L w_p P a_c, plus the
    hull's D(ν_r) ν_r and push -(M_A (a, 0) + ρ∇ (a, r_b x a)), a = Rᵀ a_c (the current at
    the hull's origin depth). The dry M is `floating_mass_matrix` (checked against
    Pinocchio)."""
    k = len(arm.cylinder_link)
    diameter = arm.cylinder_diameter
    length = jnp.linalg.norm(arm.cylinder_end - arm.cylinder_start, axis=-1)
    area = math.pi * diameter**2 / 4
    added = arm.fluid_density * jnp.broadcast_to(arm.added_mass_coefficient, (k,)) * area * length
    drag = 0.5 * arm.fluid_density * jnp.broadcast_to(arm.drag_coefficient, (k,)) * diameter
    hull = vehicle.hull
    x, w = np.polynomial.legendre.leggauss(arm.quadrature_points)
    nodes, w = jnp.asarray((x + 1) / 2), jnp.asarray(w / 2)
    jac = jax.jacfwd(lambda u: point_velocities(arm, vehicle, q, u, nodes))(v)  # (K, P, 3, m)
    points, axis = strip_points(arm, vehicle, q, nodes)

    def normal(x):  # the part of (K, P, 3) vectors normal to their cylinder's axis
        return x - jnp.sum(x * axis[:, None], -1, keepdims=True) * axis[:, None]

    def energy(u):
        velocity = normal(jnp.einsum("kpim,m->kpi", jac, u))
        links = 0.5 * jnp.sum(added[:, None] * w * jnp.sum(velocity**2, -1))
        return links + 0.5 * u[:6] @ hull.added_mass @ u[:6]

    added_mass = jax.hessian(energy)(jnp.zeros_like(v))

    current, accel = P.current_at(arm, t)  # world frame, at a depth factor of 1
    knots = np.asarray(arm.current_profile)
    factor = jnp.interp(points[..., 2], knots[:, 0], knots[:, 1])[..., None]  # (K, P, 1)
    relative = normal(point_velocities(arm, vehicle, q, v, nodes) - factor * current)
    weight = (drag * length)[:, None] * w
    force = (weight * jnp.linalg.norm(relative, axis=-1))[..., None] * relative
    displaced = (arm.fluid_density * area * length + added)[:, None] * w
    force = force - displaced[..., None] * factor * normal(jnp.broadcast_to(accel, points.shape))
    links = jnp.einsum("kpim,kpi->m", jac, force)

    base_r = Rotation.from_quat(q[3:7]).as_matrix()
    at_hull = jnp.interp(q[2], knots[:, 0], knots[:, 1])
    nu_r = v[:6] - jnp.concatenate([base_r.T @ current * at_hull, jnp.zeros(3)])
    damping = (hull.linear_damping + hull.quadratic_damping * jnp.abs(nu_r)) * nu_r
    a = base_r.T @ accel * at_hull
    volume = hull.fluid_density * hull.volume
    froude_krylov = volume * jnp.concatenate([a, jnp.cross(hull.center_of_buoyancy, a)])
    push = hull.added_mass[:, :3] @ a + froude_krylov
    rigid = P.floating_mass_matrix(arm, vehicle.floating_base, q)
    return rigid + added_mass, links.at[:6].add(damping - push)


def test_the_water_against_autodiff_of_the_fluid(varying_arm, vehicle):
    """M + M_A against the dry floating M plus the Hessian of the fluid's kinetic energy,
    and the drag (with the current's depth profile and its push) against the strips'
    forces through jacfwd Jacobians of their velocities, at random states of base and
    joints in a current varying in time and depth (both are the same in either reading of
    `added_mass_current`); and v̇ solves these terms."""
    q, v = random_states(STATES, seed=3)
    terms = terms_of(varying_arm, vehicle, q, v, WHEN, added_mass_current="ignored")
    reference = jax.jit(jax.vmap(functools.partial(water_reference, varying_arm, vehicle),
                                 (0, 0, None)))  # fmt: skip
    mass, drag = reference(q, v, WHEN)
    assert relative_error(terms["inertia"], mass) < TOLERANCE  # measured 2.3e-16
    assert relative_error(terms["drag"], drag) < TOLERANCE  # measured 3.8e-16
    assert relative_error(terms["added_mass"], mass - terms["mass"]) < 1e-11  # measured 9e-16
    np.testing.assert_array_equal(terms["inertia"], np.swapaxes(terms["inertia"], 1, 2))
    assert np.linalg.eigvalsh(terms["added_mass"]).min() > -1e-9 * np.abs(terms["added_mass"]).max()
    # v̇ = (M + M_A)⁻¹ ((f + B t, n, τ) - b): the forward dynamics solve these terms, the
    # thrusts' wrench added to the base's.
    tau, wrench, thrust = FORCES
    thrusters = vehicle.thrusters  # B = [d_i; r_i x d_i]
    b = np.concatenate([thrusters.direction, np.cross(thrusters.position, thrusters.direction)], 1)
    force = np.concatenate([wrench + thrust @ b, tau], axis=1)
    expected = np.linalg.solve(terms["inertia"], (force - terms["bias"])[..., None])[..., 0]
    assert relative_error(terms["accel"], expected) < 1e-9  # M + M_A's condition ~1e6


# ------------------------------------------------------------------------- relative motion


def test_a_current_on_the_system_at_rest_is_the_system_moving_in_still_water(arm, current_arm,
                                                                              vehicle):  # fmt: skip
    """A uniform current v_c on the system at rest, and the system translating at -v_c in
    still water (base linear velocity -Rᵀ v_c, joints still): the same generalized force,
    drag and added-mass terms on ν_r, at random poses. With the links' added mass on their
    own twist ("ignored") the translating arm feels a Munk moment the one at rest does not."""
    q, _ = random_states(STATES, seed=4)
    rotation = np.asarray(Rotation.from_quat(q[:, 3:7]).as_matrix())
    rest = np.zeros((STATES, 12))
    moving = rest.copy()
    moving[:, :3] = -np.einsum("sji,j->si", rotation, np.asarray(current_arm.current_velocity))
    in_current = terms_of(current_arm, vehicle, q, rest)
    carried = terms_of(arm, vehicle, q, moving)
    assert relative_error(in_current["bias"], carried["bias"]) < TOLERANCE  # measured 6.3e-16
    assert relative_error(in_current["hydrodynamic"], carried["hydrodynamic"]) < 1e-11
    assert np.abs(in_current["added_mass_velocity"]).max() > 1e2  # the Munk moment is there
    ignored = terms_of(current_arm, vehicle, q, rest, added_mass_current="ignored")
    assert relative_error(ignored["added_mass_velocity"], carried["added_mass_velocity"]) > 0.01


# --------------------------------------------------------------------------- ideal fluid

RK4_NODES = np.array([0.0, 0.5, 0.5, 1.0])
RK4_WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0]) / 6


def tangent_rate(u, velocity):
    """u̇ = V + ½ [u, V] + 1/12 [u, [u, V]] for the stage offset u (Munthe-Kaas RK4 on
    SE(3), as tests/test_floating_base.py)."""
    c1w, c1v = motion_cross(u[3:6], u[:3], velocity[3:6], velocity[:3])
    c2w, c2v = motion_cross(u[3:6], u[:3], c1w, c1v)
    return jnp.concatenate([velocity[:3] + c1v / 2 + c2v / 12,
                            velocity[3:6] + c1w / 2 + c2w / 12, velocity[6:]])  # fmt: skip


def test_an_ideal_fluid_conserves_energy_and_impulse(arm, hull, vehicle):
    """No drag, damping, gravity or buoyancy; Kirchhoff's added-mass terms on the hull and
    the links: the passive system's ½ vᵀ (M + M_A) v and its world impulse (the base rows
    of (M + M_A) v, moved to the world: rigid and fluid momentum together) stay constant
    over 3 s of RK4 on SE(3) at h = 5 ms."""
    ideal = arm.replace(gravity=0.0, drag_coefficient=0.0)
    vehicle = vehicle._replace(hull=hull.replace(gravity=0.0, linear_damping=np.zeros(6),
                                                 quadratic_damping=np.zeros(6)))  # fmt: skip
    q0, v0 = (jnp.asarray(x[0]) for x in random_states(1, seed=5))
    h, steps = 0.005, 600
    zero_tau = jnp.zeros(6)

    def invariants(q, v):
        terms = jv.uvms_terms(ideal, vehicle, q, v)
        momentum = terms.inertia[:6] @ v
        rotation = Rotation.from_quat(q[3:7]).as_matrix()
        linear = rotation @ momentum[:3]
        angular = rotation @ momentum[3:] + jnp.cross(q[:3], linear)
        return jnp.concatenate([0.5 * v @ terms.inertia @ v, linear, angular], axis=None)

    def rk4(carry, _):
        q, v = carry

        def stage(previous, node_weight):
            node, weight = node_weight
            (du, dv), (su, sv) = previous
            u, velocity = node * h * du, v + node * h * dv
            du = tangent_rate(u, velocity)
            moved = P.integrate_configuration(q, u)
            dv = jv.uvms_forward_dynamics(ideal, vehicle, moved, velocity, zero_tau)
            return ((du, dv), (su + weight * du, sv + weight * dv)), None

        zero = (jnp.zeros_like(v), jnp.zeros_like(v))
        (_, (su, sv)), _ = jax.lax.scan(stage, (zero, zero), (RK4_NODES, RK4_WEIGHTS))
        q, v = P.integrate_configuration(q, su, h), v + h * sv
        return (q, v), invariants(q, v)

    run = jax.jit(lambda q, v: jax.lax.scan(rk4, (q, v), None, length=steps))
    (q, v), along = jax.tree.map(np.asarray, run(q0, v0))
    start = np.asarray(jax.jit(invariants)(q0, v0))
    energy_drift = np.abs(along[:, 0] - start[0]).max() / start[0]
    impulse_drift = np.abs(along[:, 1:] - start[1:]).max() / np.abs(start[1:]).max()
    # RK4's truncation: measured 5.9e-7, 3.8e-8 and 2.4e-9 at h = 10, 5 and 2.5 ms (h⁴).
    assert energy_drift < 1e-7, energy_drift
    assert impulse_drift < 1e-7, impulse_drift  # measured 4.0e-8
    # It moved: the joints swung and the vehicle turned under their reaction.
    assert np.abs(q[7:] - np.asarray(q0[7:])).max() > 0.5
    assert abs(abs(np.dot(q[3:7], np.asarray(q0[3:7]))) - 1) > 1e-4
    # The water matters: without the links' added mass the same start has other energy.
    assert start[0] > 1.05 * 0.5 * float(v0 @ P.floating_mass_matrix(ideal, vehicle.floating_base,
                                                                     q0) @ v0)  # fmt: skip


# ------------------------------------------------------------------------ the interface


def test_the_vehicle_is_the_hull_and_its_mount(hull, vehicle):
    """One source of the vehicle's mass properties: the floating base is derived from the
    hull, and a new hull moves it."""
    base = vehicle.floating_base
    assert base.mass is hull.mass and base.com is hull.center_of_gravity
    assert base.inertia is hull.inertia and base.mount_offset is vehicle.mount_offset
    heavier = vehicle._replace(hull=hull.replace(mass=2 * hull.mass))
    assert float(heavier.floating_base.mass) == 2 * float(hull.mass)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda a, veh, q, v: jv.uvms_terms(a.replace(fluid_density=1000.0), veh, q, v),
         r"the arm's fluid_density \(1000\) and the hull's \(1025.9\) differ"),
        (lambda a, veh, q, v: jv.uvms_terms(a, veh, q, v, added_mass_current="own"),
         "added_mass_current must be one of"),
        (lambda a, veh, q, v: jv.uvms_terms(a, veh, q[:-1], v), r"shape \(13,\) for 6 joints"),
        (lambda a, veh, q, v: jv.uvms_terms(a, veh, np.where(np.arange(13) < 7, 0.0, q), v),
         "has norm 0"),
        (lambda a, veh, q, v: jv.uvms_forward_dynamics(a, veh, q, v, np.zeros(5)),
         r"tau must have shape \(6,\)"),
        (lambda a, veh, q, v: jv.uvms_forward_dynamics(a, veh._replace(thrusters=None), q, v,
                                                       np.zeros(6), thrust=[1.0]),
         "without thrusters"),
        (lambda a, veh, q, v: jv.uvms_forward_dynamics(a, veh, q, v, np.zeros(6), thrust=[1.0]),
         r"thrust must have shape \(8,\)"),
        (lambda a, veh, q, v: jv.uvms_forward_dynamics(a, veh, q, v, np.zeros(6), np.zeros(3)),
         r"base_wrench must have shape \(6,\)"),
        (lambda a, veh, q, v: jv.make_vehicle(veh.hull, -np.eye(3)), "not a proper rotation"),
    ],
)  # fmt: skip
def test_bad_input_is_refused_in_one_line_before_compiling(arm, vehicle, call, match):
    q, v = (x[0] for x in random_states(1, seed=7))
    with CompileEvents() as events, pytest.raises(ValueError, match=match) as err:
        call(arm, vehicle, q, v)
    assert "\n" not in str(err.value)
    assert not events.compiled
