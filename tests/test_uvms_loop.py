"""The arm on its vehicle in one closed loop (`jaxarm.sim.simulate_uvms_batch`): a held
vehicle is the fixed-base loop, a free one keeps station through its thrusters while the
arm tracks, and bad input is refused before anything compiles."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import USER_COMPILE

import jaxarm as ja
from jaxarm import vehicle as jv

HORIZON = 0.5


@pytest.fixture(scope="module")
def still_system(arm):
    """The paper's arm (still water) on its trimmed heavy vehicle, case 4 with its
    disturbances on from the start (onset 0.1 s), and the station keeper's gains."""
    hull = jv.heavy_vehicle_for_paper_arm()
    vehicle = jv.make_vehicle(hull, thrusters=jv.heavy_vehicle_thrusters())
    sim = ja.SimConfig(horizon=HORIZON, path_duration=1000.0)
    reference = ja.make_reference(arm, sim)
    case = ja.paper_case(4)
    case = case._replace(disturbance=case.disturbance._replace(onset=jnp.asarray(0.1)))
    start = ja.initial_state(arm, case, reference).q
    vehicle = ja.sim.trimmed_vehicle(arm, vehicle, start)
    gains = ja.sim.station_gains_for(arm, vehicle)
    return vehicle, sim, reference, ja.stack([case]), gains


def test_a_held_vehicle_is_the_fixed_base_loop(arm, still_system):
    """Held ideally still, the vehicle is a fixed base: the joints move by the fixed-base
    plant's pass under the same controller, so the closed loop is the fixed-base loop bit
    for bit, disturbances included (τ_d on the joints, F_ext through the arm's Jacobian):
    every record and every metric. (The whole system's own joint rows at a held state agree
    with that pass to rounding: tests/test_uvms.py.)"""
    vehicle, sim, reference, cases, gains = still_system
    held = ja.sim.UvmsConfig(sim=sim, vehicle_motion="held")
    # both programs as a user compiles them (the suite's -O0 splits their fusions apart,
    # and the two then round an ulp apart here and there)
    on_vehicle = jax.jit(lambda *a: ja.sim.vmap_simulate_uvms(False, False)(*a, held, None),
                         compiler_options=USER_COMPILE)  # fmt: skip
    fixed_base = jax.jit(lambda *a: ja.vmap_simulate(False)(*a, sim, None, None),
                         compiler_options=USER_COMPILE)  # fmt: skip
    out = on_vehicle(arm, vehicle, cases, reference, gains)
    fixed = fixed_base(arm, cases, reference)
    for mine, theirs in (("tool", "position"), ("tau", "tau"), ("f_hat", "f_hat"),
                         ("f_ext", "f_ext"), ("desired", "desired")):  # fmt: skip
        np.testing.assert_array_equal(getattr(out.records, mine), getattr(fixed.records, theirs),
                                      err_msg=mine)  # fmt: skip
    for field in ja.Metrics._fields:
        np.testing.assert_array_equal(getattr(out.metrics, field), getattr(fixed.metrics, field),
                                      err_msg=field)  # fmt: skip
    assert float(out.metrics.vehicle_offset_max[0]) == 0.0
    # mounted off CO, the path moves with frame 0: the same errors (the same program)
    raised = vehicle._replace(mount_offset=jnp.asarray([0.2, -0.1, 0.9]))
    moved = on_vehicle(arm, raised, cases, reference, gains)
    error = np.linalg.norm(np.asarray(moved.records.tool - moved.records.desired), axis=-1)
    fixed_error = np.linalg.norm(
        np.asarray(fixed.records.position - fixed.records.desired), axis=-1
    )
    np.testing.assert_allclose(error, fixed_error, atol=1e-9, rtol=0)


def test_a_free_vehicle_keeps_station_while_the_arm_tracks(arm, still_system):
    """Free, the vehicle moves under the arm's reaction (the arm weighs a quarter of the
    vehicle: its start swings the vehicle) and its station keeper holds it to centimetres
    and milliradians, the attitude on the unit sphere; the arm still tracks: its tool's
    world error within twice the held vehicle's, and not the same (the vehicle's motion
    shows in it)."""
    vehicle, sim, reference, cases, gains = still_system
    free = ja.sim.UvmsConfig(sim=sim)
    held = ja.sim.UvmsConfig(sim=sim, vehicle_motion="held")
    out = ja.sim.simulate_uvms_batch(arm, vehicle, cases, reference, gains, free)
    held = ja.sim.simulate_uvms_batch(arm, vehicle, cases, reference, gains, held)
    m = out.metrics
    assert not bool(m.diverged[0])
    offset = float(m.vehicle_offset_max[0])
    assert 1e-6 < offset < 0.05, offset
    q = np.asarray(out.records.quaternion[0])
    tilt = float(np.max(2 * np.arcsin(np.linalg.norm(q[:, :3], axis=1))))
    assert 0 < tilt < 0.02, tilt
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    moved = np.linalg.norm(np.asarray(out.records.tool[0] - held.records.tool[0]), axis=1)
    assert float(moved.max()) > 1e-4
    assert float(m.tool_error_rms[0]) < 2 * float(held.metrics.tool_error_rms[0])


def test_a_batch_of_vehicles_is_each_vehicle_alone(arm, still_system):
    """A Monte-Carlo over the vehicle: two hulls (added mass scaled by 0.8 and 1.3, each
    trimmed and with gains of its own) in one vmapped batch give each one's run alone (the
    program of the test above), to rounding; and they differ from each other."""
    vehicle, sim, reference, cases, _ = still_system
    free = ja.sim.UvmsConfig(sim=sim)
    start = ja.initial_state(arm, ja.paper_case(4), reference).q
    vehicles, gains, alone = [], [], []
    for scale in (0.8, 1.3):
        hull = vehicle.hull.replace(added_mass=vehicle.hull.added_mass * scale)
        one = ja.sim.trimmed_vehicle(arm, vehicle._replace(hull=hull), start)
        g = ja.sim.station_gains_for(arm, one)
        vehicles.append(one)
        gains.append(g)
        alone.append(ja.sim.simulate_uvms_batch(arm, one, cases, reference, g, free))
    stack = lambda trees: jax.tree.map(lambda *x: jnp.stack(x), *trees)  # noqa: E731
    two = jax.tree.map(lambda x: jnp.concatenate([x, x]), cases)
    both = ja.sim.simulate_uvms_batch(arm, stack(vehicles), two, reference, stack(gains), free)
    for k in range(2):
        np.testing.assert_allclose(both.records.tool[k], alone[k].records.tool[0], rtol=0,
                                   atol=1e-10)  # fmt: skip
    offsets = np.asarray(both.metrics.vehicle_offset_max)
    assert abs(offsets[0] - offsets[1]) > 1e-6 * offsets.max()
    with pytest.raises(ValueError, match="batch sizes differ"):
        ja.sim.simulate_uvms_batch(arm, stack(vehicles), cases, reference, stack(gains), free)


def test_the_arm_on_a_vehicle_refuses_bad_input_before_compiling(arm, still_system):
    vehicle, sim, reference, cases, gains = still_system
    config = ja.sim.UvmsConfig(sim=sim)
    with pytest.raises(ValueError, match="must be a UvmsConfig"):
        ja.sim.simulate_uvms_batch(arm, vehicle, cases, reference, gains, sim)
    with pytest.raises(ValueError, match="must be a jaxarm.vehicle.Vehicle"):
        ja.sim.simulate_uvms_batch(arm, vehicle.hull, cases, reference, gains, config)
    with pytest.raises(ValueError, match="needs a vehicle with thrusters"):
        bare = vehicle._replace(thrusters=None)
        ja.sim.simulate_uvms_batch(arm, bare, cases, reference, gains, config)
    with pytest.raises(ValueError, match="fixed-step"):
        ja.sim.UvmsConfig(sim=ja.SimConfig(integrator="bosh3"))
    with pytest.raises(ValueError, match="UvmsConfig.arm_model"):
        ja.sim.UvmsConfig(arm_model="psychic")


@pytest.mark.long
def test_the_gradient_through_the_arm_on_its_vehicle_matches_central_differences(arm, still_system):
    """Reverse mode through the whole loop (both controllers, the thrusters' lag, the
    attitude on the sphere): the vehicle's mean squared offset in the station keeper's
    stiffness and the tool's mean squared error in the arm's c1, against central
    differences."""
    vehicle, sim, reference, cases, gains = still_system
    config = ja.sim.UvmsConfig(sim=dataclasses.replace(sim, smooth=True, record=True))
    case = jax.tree.map(lambda x: x[0], cases)

    def losses(kp_scale, c1_scale):
        g = gains._replace(kp=gains.kp * kp_scale)
        c = case._replace(gains=case.gains._replace(c1=case.gains.c1 * c1_scale))
        out = ja.sim.simulate_uvms(arm, vehicle, c, reference, g, config)
        r = out.records
        offset = jnp.mean(jnp.sum(r.vehicle_position**2, axis=-1))
        tool = jnp.mean(jnp.sum((r.tool - r.desired) ** 2, axis=-1))
        return offset + tool

    grads = jax.jit(jax.grad(losses, argnums=(0, 1)))(1.0, 1.0)
    f, eps = jax.jit(losses), 1e-4
    for i in range(2):
        hi = [1.0, 1.0]
        lo = [1.0, 1.0]
        hi[i] += eps
        lo[i] -= eps
        central = (f(*hi) - f(*lo)) / (2 * eps)
        assert abs(float(grads[i] - central)) <= 1e-5 * abs(float(central)), (i, grads, central)
