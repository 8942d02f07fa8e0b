"""Worst cases by gradient: the search climbs a monotone parameter to its bound, its
gradient matches central differences (plant side included), it is at least as bad as
random search with the same compute on a box whose worst corner gradients can find, and
bad input is refused before anything compiles.

One search problem (1 s of the paper's scenario, case 4, starting on the path so that only
the disturbance moves the error) is compiled once and shared.
"""

import json
import tomllib

import numpy as np
import pytest
from helpers import FAST_COMPILE

import jaxarm as ja
from jaxarm.cli import main

# XLA -O0 without the fusion emitters: a third of the compile time, the same numbers to
# rounding (the central differences below decide at 1e-4)
FAST = FAST_COMPILE

CONFIG = """
[sweep]
name = "box"
controllers = [4]
variants = 2

[sim]
horizon = 1.0

[params]
onset = 0.2
initial_offset_x = 0.0095   # on the path at t = 0 (path point A minus the start)
initial_offset_z = 0.2931
torque_scale = { dist = "uniform", low = 0.5, high = 1.5 }
fluid_density = { dist = "normal", mean = 1025.9, std = 5.0, low = 1000.0, high = 1050.0 }
force_scale = { dist = "choice", values = [0.5, 1.0] }
"""


@pytest.fixture(scope="module")
def problem():
    config = ja.sweep.parse_sweep_config(tomllib.loads(CONFIG), "box.toml")
    return ja.worst_case.search_problem(config, 4, metric="max_error_after_onset", starts=2, seed=0,
                             compiler_options=FAST)  # fmt: skip


def test_the_box_holds_the_continuous_parameters(problem):
    assert problem.box.names == ("torque_scale", "fluid_density")
    np.testing.assert_array_equal(problem.box.low, [0.5, 1000.0])
    np.testing.assert_array_equal(problem.box.high, [1.5, 1050.0])
    raw = problem.box.raw(problem.drawn)
    np.testing.assert_allclose(np.asarray(problem.box.values(raw)), problem.drawn, rtol=1e-12)
    # The box's values are applied once, by the search: the starts' cases keep the base
    # torque (torque_scale multiplies it), while the choice outside the box is applied.
    cases = problem.args[0]
    base = ja.paper_case(4).disturbance
    for k in range(len(problem.drawn)):
        np.testing.assert_array_equal(np.asarray(cases.disturbance.torque)[k], base.torque)
    ratio = np.asarray(cases.disturbance.force_amplitude)[:, 0] / float(base.force_amplitude[0])
    assert set(ratio.tolist()) <= {0.5, 1.0}


def test_gradient_matches_central_differences_plant_side_included(problem):
    values = problem.drawn.copy()
    (_, base), grad = problem.gradient(values, *problem.args)
    grad = np.asarray(grad)
    assert np.all(np.abs(grad) > 0), grad  # both parameters move the metric
    for j, name in enumerate(problem.box.names):
        eps = 1e-5 * max(1.0, abs(values[0, j]))
        up, down = values.copy(), values.copy()
        up[:, j] += eps
        down[:, j] -= eps
        fd = (np.asarray(problem.smooth(up, *problem.args))
              - np.asarray(problem.smooth(down, *problem.args))) / (2 * eps)  # fmt: skip
        np.testing.assert_allclose(grad[:, j], fd, rtol=1e-4, err_msg=name)


def test_search_climbs_to_the_bound_and_beats_random_search(problem):
    # The error after the onset is the disturbance's alone: it grows with torque_scale.
    alone = ja.worst_case.worst_case_search(problem, iterations=8, learning_rate=1.5,
                                 free=("torque_scale",))  # fmt: skip
    np.testing.assert_array_equal(alone.values[:, 1], problem.drawn[:, 1])  # the rest stays
    assert np.all(alone.values[:, 0] > 1.45), alone.values  # 95 % of the way to 1.5
    assert np.all(np.diff(alone.history, axis=0) >= -1e-12)  # ascent, start by start
    both = ja.worst_case.worst_case_search(problem, iterations=6, learning_rate=1.0, seed=3)
    inside = (both.values >= problem.box.low) & (both.values <= problem.box.high)
    assert inside.all()
    assert len(both.random_printed) >= both.rollouts - len(problem.drawn)  # same compute
    assert np.max(both.printed) >= np.max(both.random_printed)
    assert np.all(np.isfinite(both.sensitivity)) and both.sensitivity[0] > 0


class _Stop(Exception):
    pass


def _stop_at(text):
    def log(line):
        if text in line:
            raise _Stop(line)

    return log


@pytest.fixture(scope="module")
def finished(problem):
    return ja.worst_case.worst_case_search(problem, iterations=2, learning_rate=1.0)


def test_an_interrupted_search_resumes_and_a_finished_one_is_read_back(problem, finished, tmp_path):
    path = str(tmp_path / "search.npz")
    run = lambda log, iterations=2: ja.worst_case.worst_case_search(
        problem, iterations=iterations, learning_rate=1.0, checkpoint=path, log=log
    )
    with pytest.raises(_Stop):  # killed in the ascent's second step
        run(_stop_at("iteration 2/2"))
    with pytest.raises(_Stop):  # and again in the random search
        run(_stop_at("random search"))
    with np.load(path) as f:
        kept = f["random_printed"]
    assert 0 < len(kept)
    resumed = run(None)
    # the ascent is the uninterrupted one, step for step
    np.testing.assert_array_equal(resumed.history, finished.history)
    np.testing.assert_array_equal(resumed.values, finished.values)
    np.testing.assert_array_equal(resumed.printed, finished.printed)
    # the random search kept what it had and went on over the same points
    np.testing.assert_array_equal(resumed.random_printed[: len(kept)], kept)
    assert len(resumed.random_printed) == len(resumed.random_values) >= resumed.rollouts - 2
    k = len(problem.drawn)
    np.testing.assert_array_equal(
        problem.printed_metric(resumed.random_values[-k:]), resumed.random_printed[-k:]
    )
    again = run(_stop_at(""))  # finished: read back, nothing run (any log line would raise)
    for field in ("history", "values", "printed", "random_printed", "sensitivity", "seconds"):
        np.testing.assert_array_equal(getattr(again, field), getattr(resumed, field))
    with pytest.raises(ValueError, match=r"holds another search \(differs in: iterations\)"):
        run(None, iterations=3)


def test_a_given_gradient_cost_makes_the_random_budget_reproducible(problem):
    """With the cost given, two searches from scratch spend the same random rollouts and
    find the same; measured (a search of one iteration times one gradient), it is above 1."""
    given = [ja.worst_case.worst_case_search(problem, iterations=1, learning_rate=1.0,
                                             gradient_cost=2.5) for _ in range(2)]  # fmt: skip
    k = len(problem.drawn)
    assert given[0].rollouts == k * 1 * 2.5 + k
    np.testing.assert_array_equal(given[0].random_printed, given[1].random_printed)
    measured = ja.worst_case.worst_case_search(problem, iterations=1, learning_rate=1.0)
    assert measured.gradient_cost > 1.0
    with pytest.raises(ValueError, match="gradient_cost must be a number >= 1"):
        ja.worst_case.worst_case_search(problem, iterations=1, gradient_cost=0.5)


def test_worst_traces_are_rerun_and_plotted(problem, finished, tmp_path):
    paths = ja.worst_case.plot_worst_traces(problem, finished, str(tmp_path))
    assert [p.rsplit("/", 1)[1] for p in paths] == [
        "case4_worst_errors.png", "case4_worst_torques.png"
    ]  # fmt: skip
    records = problem.records(np.stack([finished.values[0], problem.box.centre()]))
    tau = np.asarray(records.tau)
    assert tau.shape[0] == 2 and np.all(np.isfinite(tau))
    assert not np.allclose(tau[0], tau[1])  # the worst point is not the nominal one


def test_monte_carlo_ranking_and_agreement():
    rng = np.random.default_rng(0)
    values = rng.random((200, 3))
    values[:, 2] = 0.5  # held fixed
    metric = values[:, 0] ** 3 + 0.1 * rng.random(200)  # monotone in the first alone
    metric[::10] = np.inf  # diverged: left out
    box = ja.worst_case.Box(("a", "b", "c"), np.zeros(3), np.ones(3), np.zeros(3, bool))
    search = ja.worst_case.Search(4, box, np.zeros((2, 1)), values[:1], metric[:1], 1.0, 1.0,
                       values, metric, np.array([0.0, 2.0, 1.0]), 0.0, np.zeros(1, bool),
                       np.zeros(200, bool))  # fmt: skip
    rho = ja.worst_case.monte_carlo_correlation(search)
    assert rho[0] > 0.9 and abs(rho[1]) < 0.2 and rho[2] == 0.0
    sentence = ja.worst_case.agreement(search, top=1)
    assert "by gradient: b" in sentence and "by Monte Carlo: a" in sentence
    assert sentence.endswith("in both: none.")


def test_a_truncated_normal_spans_the_side_its_mass_is_on():
    """normal(20, 1) truncated below at 24: the interval starts at 24 and ends at the
    truncated distribution's upper 3-sigma quantile, not at mean + 3 std = 23 (an
    inverted box); without truncation it is mean ± 3 std."""
    text = EMPTY + 'k_r = { dist = "normal", mean = 20.0, std = 1.0, low = 24.0 }\n'
    text += 'initial_offset_z = { dist = "normal", mean = 0.0, std = 0.01 }\n'
    box = ja.worst_case.uncertainty_box(ja.sweep.parse_sweep_config(tomllib.loads(text)), 4)
    k = box.names.index("k_r")
    assert box.low[k] == 24.0 and 24.5 < box.high[k] < 26.0
    z = box.names.index("initial_offset_z")
    np.testing.assert_allclose([box.low[z], box.high[z]], [-0.03, 0.03], rtol=1e-9)


def test_spearman_ties_take_their_average_rank_and_a_constant_metric_ranks_nothing():
    box = ja.worst_case.Box(("a", "b"), np.zeros(2), np.ones(2), np.zeros(2, bool))

    def search(values, metric):
        n = len(metric)
        return ja.worst_case.Search(4, box, np.zeros((2, 1)), values[:1], metric[:1], 1.0,
                                    1.0, values, metric, np.zeros(2), 0.0, np.zeros(1, bool),
                                    np.zeros(n, bool))  # fmt: skip

    rng = np.random.default_rng(1)
    values = rng.random((34, 2))
    flat = search(values, np.full(34, 0.25))  # every metric equal: no ranking at all
    assert np.isnan(ja.worst_case.monte_carlo_correlation(flat)).all()
    assert "no Monte-Carlo ranking" in ja.worst_case.agreement(flat)
    # ties: a metric of two levels against the indicator of the upper one
    metric = (values[:, 0] > 0.5).astype(float)
    rho = ja.worst_case.monte_carlo_correlation(search(values, metric))
    step = np.where(values[:, 0] > 0.5, 1.0, 0.0)
    expected = np.corrcoef(np.argsort(np.argsort(values[:, 0])), step)[0, 1]  # ties averaged
    assert rho[0] == pytest.approx(expected, rel=1e-12)


EDGE = """
[sweep]
controllers = [4]
variants = 3

[sim]
horizon = 1.0

[params]
link_diameter = { dist = "uniform", low = 0.18, high = 0.2 }
k_r = { dist = "uniform", low = 20.0, high = 1.0e5 }
"""


def test_a_fixed_step_divergence_is_confirmed_at_a_quarter_step():
    """A 0.19 m plant diverges at 0.01 s and not at 0.0025 s: the integrator's, so it
    takes the quarter step's value and is flagged; K_r = 1e5 diverges at both: inf."""
    config = ja.sweep.parse_sweep_config(tomllib.loads(EDGE), "edge.toml")
    problem = ja.worst_case.search_problem(config, 4, metric="e_t", starts=3,
                                           compiler_options=FAST)  # fmt: skip
    names = problem.box.names
    values = np.array([[0.19, 30.0], [0.2, 30.0], [0.2, 1.0e5]])[
        :, [names.index(n) for n in ("link_diameter", "k_r")]
    ]
    metric, limited = problem.printed_check(values)
    assert limited.tolist() == [True, False, False]
    assert np.isfinite(metric[:2]).all() and np.isinf(metric[2])
    finer = config.sim.confirming()
    assert finer.step == config.sim.step / 4
    thin, nominal = ja.paper_arm(link_diameter=0.19), ja.paper_arm()
    alone = ja.simulate_batch(thin, ja.stack([ja.paper_case(4)]),
                              ja.make_reference(nominal, finer), finer,
                              model_arm=nominal).metrics  # fmt: skip
    assert metric[0] == pytest.approx(float(alone.e_t[0]), rel=1e-7)


EMPTY = "[sweep]\ncontrollers = [4]\nvariants = 2\n[params]\nonset = 0.2\n"


@pytest.mark.parametrize(
    ("text", "argv", "named"),
    [
        (CONFIG, ["--metric", "e_max"], "--metric must be one of"),
        (CONFIG, ["--starts", "0"], "--starts must be a positive integer"),
        (CONFIG, ["--iterations", "-1"], "--iterations must be a positive integer"),
        (EMPTY, [], "box of case 4 is empty"),
        (
            "[sweep]\ncontrollers = [4]\nvariants = 2\n[sim]\nhorizon = 1.0\n[params]\n"
            'onset = 5.0\ntorque_scale = { dist = "uniform", low = 0.5, high = 1.5 }\n',
            [],
            "max_error_after_onset is undefined where the disturbance switches on at or after",
        ),
        (
            EMPTY + 'link_diameter = { dist = "normal", mean = 0.2, std = 0.1 }\n',
            [],
            "params.link_diameter: the worst-case interval [0, 0.5]",
        ),
        (CONFIG, ["--cases", "3"], "--cases [3] not among the config's"),
    ],
)
def test_bad_input_is_one_line_before_compiling(tmp_path, capsys, text, argv, named):
    path = tmp_path / "box.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["worst-case", str(path), "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jaxarm worst-case: error:") and named in err[0]
    assert not out.exists()


def test_a_foreign_checkpoint_of_a_later_case_is_refused_before_the_first_runs(tmp_path, capsys):
    path = tmp_path / "box.toml"
    path.write_text(CONFIG.replace("controllers = [4]", "controllers = [2, 4]"))
    out = tmp_path / "out"
    out.mkdir()
    np.savez(out / "search_case4.npz", key=np.asarray("another search"))
    assert main(["worst-case", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "search_case4.npz holds another search" in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["search_case4.npz"]  # case 2 never ran
    # a checkpoint that records its settings: the refusal says which differ
    argv = ["worst-case", str(path), "--out", str(out), "--iterations", "3"]
    theirs = dict(iterations=3, learning_rate=0.3, seed=0, starts=4, metric="e_t")
    np.savez(out / "search_case4.npz", key=np.asarray("another search"),
             settings=np.asarray(json.dumps(theirs)))  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds another search (differs in: " in err[0], err
    named = err[0].split("differs in: ")[1].split(")")[0].split(", ")
    assert "metric" in named and "sim" in named and "iterations" not in named, named
