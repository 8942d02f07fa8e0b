"""The paper's arm controller as a `Controller` (`jaxarm.control.SlidingModeArm`): the same
torque and rates as the fixed-base loop's own evaluation, and its state is its own."""

import jax
import jax.numpy as jnp
import numpy as np

import jaxarm as ja
from jaxarm.control import ArmControllerState, ArmMeasurement, ArmParams, SlidingModeArm


def test_the_arm_controller_is_the_loops_own_law(arm):
    """At the start of case 4 (and 0.3 s on, disturbances on), the controller's command and
    rates equal the closed loop's evaluation (`loop_dynamics`: its τ signal and its
    derivative's controller fields), bit for bit, and `init` is `initial_state`'s."""
    config = ja.SimConfig(horizon=0.5, path_duration=1000.0)
    reference = ja.make_reference(arm, config)
    case = ja.paper_case(4)
    state = ja.initial_state(arm, case, reference)
    fs0 = (state.qd - reference.qd[0]) + case.gains.c0 * (state.q - reference.q[0])
    controller = SlidingModeArm()
    params = ArmParams(case, fs0)
    assert isinstance(controller, ja.control.Controller)
    desired0 = (reference.q[0], reference.qd[0], reference.qdd[0])
    init = controller.init(params, ArmMeasurement(state.q, state.qd, None), desired0)
    expected0 = jax.tree.leaves(state.controller)
    for a, b in zip(jax.tree.leaves(init), expected0, strict=True):
        np.testing.assert_array_equal(a, b)
    for k in (0, 60):
        x = state._replace(qd=state.qd + 0.01 * k)  # a state with the joints moving
        desired = (reference.q[k], reference.qd[k], reference.qdd[k])
        u = (reference.time[k], desired)
        derivative, signals = ja.loop_dynamics(arm, case, config, fs0, u, x)
        model = lambda qd_r, t, x=x: ja.physics.plant_terms(arm, x.q, x.qd, qd_r, t).still_water()  # noqa: E731
        measured = ArmMeasurement(x.q, x.qd, model)
        step = controller.step(params, x.controller, measured, desired,
                               reference.time[k])  # fmt: skip
        np.testing.assert_array_equal(step.tau, signals.tau)
        expected = derivative.controller
        for a, b in zip(jax.tree.leaves(step.rates), jax.tree.leaves(expected), strict=True):
            np.testing.assert_array_equal(a, b)
        assert float(jnp.max(jnp.abs(step.tau))) > 0


def test_the_fixed_base_loop_is_the_controller_on_the_plant(arm):
    """`loop_dynamics` is `SlidingModeArm.step` on the plant: its derivative is (q̇, the
    plant's q̈ under the step's τ, the step's rates), bit for bit, in a current the
    controller's model does not know, with the plant's still water for its model (model_arm
    None: the plant's pass serves both) and with a model arm of its own. The state's leaves
    are the joints', then the controller's, which it reads through too."""
    config = ja.SimConfig(horizon=0.5, path_duration=1000.0)
    reference = ja.make_reference(arm, config)
    plant = arm.replace(current_speed=0.8, current_heading=0.6)
    case = ja.paper_case(4)
    state = ja.initial_state(plant, case, reference)
    own = state.controller
    assert isinstance(own, ArmControllerState)
    fields = [state.q, state.qd, own.int_error, own.int_rate, own.int_surface, *own.net,
              own.delta, own.force]  # fmt: skip
    assert all(a is b for a, b in zip(jax.tree.leaves(state), fields, strict=True))
    read = (state.int_error, state.int_rate, state.int_surface, state.net, state.delta,
            state.force)  # fmt: skip
    assert all(a is b for a, b in zip(read, own, strict=True))
    fs0 = (state.qd - reference.qd[0]) + case.gains.c0 * (state.q - reference.q[0])
    k = 60  # 0.3 s: the disturbances on
    t, desired = reference.time[k], (reference.q[k], reference.qd[k], reference.qdd[k])
    x = state._replace(qd=state.qd + 0.3)
    params, controller = ArmParams(case, fs0), SlidingModeArm()
    for model_arm in (None, arm):
        derivative, signals = ja.loop_dynamics(plant, case, config, fs0, (t, desired), x,
                                               model_arm=model_arm)  # fmt: skip

        def believed(qd_r, t, model_arm=model_arm):
            """The controller's model: the plant in still water, or the model arm."""
            if model_arm is None:
                return ja.physics.plant_terms(plant, x.q, x.qd, qd_r, t).still_water()
            return ja.physics.plant_terms(model_arm, x.q, x.qd, qd_r, t)

        step = controller.step(params, x.controller, ArmMeasurement(x.q, x.qd, believed),
                               desired, t)  # fmt: skip
        terms = ja.physics.plant_terms(plant, x.q, x.qd, step.surface.qd_r, t)
        qdd = ja.physics.acceleration(terms, step.tau, *case.disturbance.at(t))
        assert isinstance(derivative, ja.LoopState)
        np.testing.assert_array_equal(derivative.q, x.qd)
        np.testing.assert_array_equal(derivative.qd, qdd)
        np.testing.assert_array_equal(signals.tau, step.tau)
        np.testing.assert_array_equal(signals.position, terms.position)
        for a, b in zip(jax.tree.leaves(derivative.controller), jax.tree.leaves(step.rates),
                        strict=True):  # fmt: skip
            np.testing.assert_array_equal(a, b)
        # the plant feels the current the controller's model leaves out
        unfelt = ja.physics.acceleration(terms.still_water(), step.tau, *case.disturbance.at(t))
        assert float(jnp.max(jnp.abs(qdd - unfelt))) > 1e-6
