"""The sampled-data controller (`SimConfig.control_period`): a zero-order hold whose
error vanishes at first order in the period, a plant integrated between samples to the
same answer by every integrator, and a period too long for the light wrist diverging
under all of them."""

import functools

import numpy as np
import pytest

import jaxarm as ja

FIELDS = ("e_t", "e_f", "peak_torque", "max_error_after_onset")


@functools.cache
def run(**settings):
    """Cases 4 and 2 over 1 s on the paper's arm (each setting compiled once per file)."""
    arm = ja.paper_arm()
    cases = ja.stack([ja.paper_case(4), ja.paper_case(2)])
    config = ja.SimConfig(horizon=1.0, record=False, **settings)
    return ja.simulate_batch(arm, cases, ja.make_reference(arm, config), config).metrics


@pytest.mark.long  # a convergence study (four periods); the hold itself: the tests below
def test_the_hold_error_is_first_order_in_the_period():
    """Against the continuous controller on the same plant steps, the sampled one's
    error halves with the period: a zero-order hold and forward-Euler controller states
    are first order, and nothing else differs."""
    continuous = run(step=0.00125)
    errors = []
    for period in (0.005, 0.0025):
        sampled = run(step=0.00125, control_period=period)
        assert not sampled.diverged.any()
        errors.append(np.abs(np.asarray(sampled.e_t) - np.asarray(continuous.e_t)))
    ratio = errors[0] / errors[1]
    assert np.all(errors[1] > 1e-9)  # the hold is felt
    assert np.all((1.6 < ratio) & (ratio < 2.4)), ratio


def test_every_integrator_integrates_the_plant_between_samples_alike():
    """The plant under a held torque is smooth between samples: RK4, the adaptive pair
    stepping onto every sample, and ROS2 (Heun's method there: nothing fed back) agree."""
    rk4 = run(step=0.00125, control_period=0.005)
    for integrator in ("bosh3", "ros2"):
        step = dict(step=0.00125) if integrator == "ros2" else {}
        adaptive = run(integrator=integrator, control_period=0.005, **step)
        assert not adaptive.integration_limit.any(), integrator
        for name in FIELDS:
            np.testing.assert_allclose(
                getattr(adaptive, name), getattr(rk4, name), rtol=1e-5, err_msg=name
            )


@pytest.mark.parametrize(
    "settings",
    [dict(step=0.01), dict(integrator="bosh3"),
     pytest.param(dict(step=0.0025), marks=pytest.mark.long),
     pytest.param(dict(integrator="ros2", step=0.0025), marks=pytest.mark.long)],
    ids=["rk4", "bosh3", "rk4-finer", "ros2"],
)  # fmt: skip
def test_a_period_too_long_for_the_light_wrist_diverges_under_every_integrator(settings):
    """At 100 Hz the hold destabilises K_r = 30 on the light wrist in the first second
    (it is stable at 200 Hz, above): a physical sampling limit, which RK4 at two steps
    and the adaptive pair report alike."""
    m = run(control_period=0.01, **settings)
    assert m.diverged.all(), settings


@pytest.mark.parametrize(
    "bad, message",
    [
        (dict(control_period=0.0), "SimConfig.control_period must be None or a positive"),
        (dict(control_period=0.03), "control_period=0.03 must divide record_interval"),
        (dict(control_period=0.005), "SimConfig.step=0.01 must divide control_period=0.005"),
    ],
)
def test_bad_periods_are_refused_by_name(bad, message):
    with pytest.raises(ValueError, match=message):
        ja.SimConfig(**bad)
