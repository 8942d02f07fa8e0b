"""The closed loop of Section 4: the paper's qualitative results and bad input."""

import dataclasses
import io
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import CompileEvents, tree_allclose

import jaxarm as ja

BAD_INPUT = [
    (lambda: ja.paper_case(6), "unknown case"),
    (lambda: ja.paper_case(4, alpha1=1.5), "alpha1"),
    (lambda: ja.paper_case(4, alpha3=0.0), "alpha3"),
    (lambda: ja.paper_case(4, k_r=-1.0), "k_r"),
    (lambda: ja.paper_case(4, force_gain=(0.006, 0.0, 0.006)), "force_gain"),
    (lambda: ja.paper_case(4, c1=0.0), "c1"),
    (lambda: ja.paper_case(4, kr=3.0), "unknown gain"),
    (lambda: ja.SimConfig(step=0.03), "must divide"),
    (lambda: ja.SimConfig(horizon=10.01), "must divide"),
    (lambda: ja.SimConfig(step=-0.01), "step"),
    (lambda: ja.SimConfig(time_law="cubic"), "time_law"),
    (lambda: ja.SimConfig(smoothing=0.1), "smoothing"),
]


@pytest.mark.parametrize(("make", "named"), BAD_INPUT)
def test_bad_input_is_refused_before_compiling(make, named):
    with pytest.raises(ValueError, match=named):
        make()


def test_path_outside_the_workspace_is_refused(arm):
    far = ja.make_path([("line", (10.72, 0, 1), (30.0, 0, 1))])
    with pytest.raises(ValueError, match="leaves the workspace"):
        ja.make_reference(arm, ja.SimConfig(horizon=10.0, path_duration=None), far)


def test_path_checks_continuity():
    with pytest.raises(ValueError, match="starts"):
        ja.make_path([("line", (0, 0, 0), (1, 0, 0)), ("line", (2, 0, 0), (3, 0, 0))])
    with pytest.raises(ValueError, match="unknown kind"):
        ja.make_path([("spline", (0, 0, 0), (1, 0, 0))])


def test_paper_path_points():
    path = ja.paper_path()
    np.testing.assert_allclose(path.length(), 16 + 2 * np.pi)
    checkpoints = {0.0: (10.72, 0, 1), 4 + np.pi / 2: (9.72, -5, 1), 8 + np.pi: (8.72, 0, 1),
                   12 + 1.5 * np.pi: (7.72, 5, 1), 16 + 2 * np.pi: (6.72, 0, 1)}  # fmt: skip
    for sigma, point in checkpoints.items():
        np.testing.assert_allclose(path.point(jnp.asarray(sigma)), point, atol=1e-12)


@pytest.mark.parametrize("law", tuple(ja.base.TimeLaw))
def test_after_the_path_the_reference_is_at_rest_in_every_time_law(arm, law):
    config = ja.SimConfig(horizon=2.5, path_duration=2.0, time_law=law)
    ref = ja.make_reference(arm, config)
    after = np.asarray(ref.time) >= 2.0
    assert after.sum() > 10
    np.testing.assert_array_equal(np.asarray(ref.qd)[after], 0.0)
    np.testing.assert_array_equal(np.asarray(ref.qdd)[after], 0.0)
    held = np.asarray(ref.q)[after]
    np.testing.assert_allclose(held, np.broadcast_to(held[-1], held.shape), atol=1e-12)
    assert np.abs(np.asarray(ref.qd)[~after]).max() > 0.1  # it moved before


def test_inverse_kinematics_reaches_the_path(arm):
    path = ja.paper_path()
    rotation = jnp.asarray(ja.PAPER_ORIENTATION)
    q = jnp.radians(jnp.asarray(ja.PAPER_INITIAL_GUESS_DEG))
    for sigma in np.linspace(0, float(path.length()), 12):
        result = ja.inverse_kinematics(
            arm, ja.pose_matrix(rotation, path.point(jnp.asarray(sigma))), q
        )
        assert float(result.residual) < 1e-10
        q = result.q


@pytest.mark.long
def test_batch_equals_single_runs(arm):
    config = ja.SimConfig(horizon=55.0, path_duration=1000.0)  # past the 50 s switch-on
    reference = ja.make_reference(arm, config)
    cases = [ja.paper_case(k) for k in (1, 3, 5)]  # law (13); no f_s; law (24), Ĝ ≠ G
    batch = ja.simulate_batch(arm, ja.stack(cases), reference, config).metrics
    for i, case in enumerate(cases):
        alone = ja.simulate_jit(arm, case, reference, config).metrics
        for field in ("e_x", "e_y", "e_z", "e_f", "peak_torque"):
            np.testing.assert_allclose(getattr(batch, field)[i], getattr(alone, field), rtol=1e-9)


@pytest.mark.long
def test_halving_the_step_barely_moves_e_t(arm):
    results = []
    for step in (0.01, 0.005):
        config = ja.SimConfig(horizon=60.0, step=step, path_duration=1000.0)  # switch-on at 50 s
        reference = ja.make_reference(arm, config)
        out = ja.simulate_jit(arm, ja.paper_case(4), reference, config)
        results.append(float(out.metrics.e_t))
    assert abs(results[1] - results[0]) < 0.02 * results[1]


def test_progress_reaches_the_callable_without_recompiling(arm):
    config = ja.SimConfig(horizon=10.0, path_duration=1000.0, record=False)
    reference = ja.make_reference(arm, config)
    cases = ja.stack([ja.paper_case(4), ja.paper_case(2)])
    first, second = [], []
    quiet = ja.simulate_batch(arm, cases, reference, config).metrics
    ja.simulate_batch(arm, cases, reference, config, progress=first.append)
    with CompileEvents() as events:
        loud = ja.simulate_batch(arm, cases, reference, config, progress=second.append).metrics
    assert events.compiled == []  # a new sink, no compile
    # 201 rows (records of 0.05 s) in 3 segments of 67: a report after each, the last at the horizon
    rows = config.num_records + 1
    assert -(-rows // ja.sim.PROGRESS_EVERY) == 3
    assert first == second == pytest.approx([67 * 0.05, 134 * 0.05, 10.0])
    # The segments run the single scan's arithmetic row by row: bit for bit under jaxarm's
    # options; XLA may fuse the two programs differently, and so round differently, under
    # the suite's flags (1.5e-14 after 10 s).
    tree_allclose(loud, quiet, rtol=1e-12, atol=1e-300)
    with pytest.raises(ValueError, match="progress must be callable"):
        ja.simulate_batch(arm, cases, reference, config, progress="bar")


def test_a_batch_with_progress_compiles_programs_the_persistent_cache_keeps(arm):
    """JAX neither writes nor reads a program with a host callback in its persistent
    cache: the segments' programs must have none (the traced channel's program has)."""
    from jaxarm.sim._batch import closed_loop_segment, closed_loop_start

    config = ja.SimConfig(horizon=10.0, path_duration=1000.0, record=False)
    reference = ja.make_reference(arm, config)
    cases = ja.stack([ja.paper_case(4), ja.paper_case(2)])
    fs0, carry = closed_loop_start(arm, cases, reference, config, False, None)
    lowered = [
        closed_loop_start.lower(arm, cases, reference, config, False, None),
        closed_loop_segment.lower(arm, cases, reference, config, False, None, fs0, carry, 0, 67),
    ]
    assert not [x for x in lowered if "callback" in x.as_text()]
    with ja.sim.progress_channel(lambda t: None) as channel:
        with_channel = jax.jit(ja.vmap_simulate(batch_arm=False), static_argnums=3)
        traced = with_channel.lower(arm, cases, reference, config, None, channel)
    assert "callback" in traced.as_text()


def test_unstack_inverts_stack_and_tuned_gains_reach_their_controller_only():
    cases = ja.paper_cases([1, 4], ja.TunedGains(4, {"k_r": 20.0}))
    assert float(cases[0].gains.k_r) == 0.0 and float(cases[1].gains.k_r) == 20.0
    for one, back in zip(cases, ja.unstack(ja.stack(cases)), strict=True):
        tree_allclose(back, one, rtol=0)


def test_a_reference_made_for_another_config_is_refused(arm):
    config = ja.SimConfig(horizon=0.5, record=False)
    cases = ja.stack([ja.paper_case(4)])
    bad = [
        (dict(step=0.005), "the reference has 201 samples, this SimConfig needs 101"),
        (dict(path_duration=None), "path_duration None (config: 1000)"),
        (dict(time_law="linear"), "time_law linear (config: quintic)"),
        (dict(record_interval=0.1), "record_interval 0.1 (config: 0.05)"),
    ]
    for settings, named in bad:
        reference = ja.make_reference(arm, dataclasses.replace(config, **settings))
        with pytest.raises(ValueError, match=re.escape(named)):
            ja.simulate_batch(arm, cases, reference, config)
        with pytest.raises(ValueError, match="made for another SimConfig|samples"):
            ja.simulate(arm, ja.paper_case(4), reference, config)


def test_a_progress_line_without_a_rate_yet_prints_no_nan():
    stream = io.StringIO()
    line = ja.sim.Progress(10.0, "cases", "s", stream)
    line.update(0.0)
    line.close()
    assert "nan" not in stream.getvalue() and "eta --" in stream.getvalue()
