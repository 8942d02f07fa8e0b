"""notebooks/00_explore.ipynb: its slider callback redraws one compiled rollout.

The notebook's code cells run here in-process, in short mode, without ipywidgets
(the fallback path; tests/test_notebooks.py runs it in a kernel as it is), and the
test then calls the callback `redraw` as a slider would.
"""

import pathlib
import sys

import jax
import matplotlib
import numpy as np
import pytest

nbformat = pytest.importorskip("nbformat")
pytest.importorskip("IPython")

NOTEBOOK = pathlib.Path(__file__).parent.parent / "notebooks" / "00_explore.ipynb"
# Counted as compiles: a trace of a jitted function (any jit cache miss traces) and a
# backend compile (absent when the persistent compilation cache has the executable).
COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/backend_compile_duration",
)


@pytest.fixture(scope="module")
def notebook():
    """The namespace of the notebook's code cells, run top to bottom in short mode."""
    matplotlib.use("Agg")
    namespace = {"__name__": "explore_notebook"}
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JAXARM_SMOKE", "1")
        mp.setitem(sys.modules, "ipywidgets", None)  # `import ipywidgets` raises ImportError
        for cell in nbformat.read(NOTEBOOK, as_version=4).cells:
            if cell.cell_type == "code":
                exec(compile(cell.source, f"{NOTEBOOK.name}:{cell.id}", "exec"), namespace)
    yield namespace
    import matplotlib.pyplot as plt

    plt.close(namespace["fig"])


def ydata(line):
    return np.array(line.get_ydata(), float)


@pytest.fixture
def compiles():
    """Counts compile events while the test runs (the list of their names)."""
    seen = []

    def listener(event, duration, **kwargs):
        if event in COMPILE_EVENTS:
            seen.append(event)

    jax.monitoring.register_event_duration_secs_listener(listener)
    yield seen
    jax.monitoring.unregister_event_duration_listener(listener)


def test_runs_in_short_mode(notebook):
    assert notebook["SMOKE"] and notebook["HORIZON"] == 20.0
    assert notebook["widgets"] is None  # the fallback path ran, drawing with the defaults
    error = notebook["error_line"].get_ydata()
    assert len(error) == notebook["config"].num_records + 1 and np.all(np.isfinite(error))


def test_a_new_k_r_changes_the_error_and_torque_traces(notebook):
    redraw, fig = notebook["redraw"], notebook["fig"]
    baseline, error = notebook["baseline_line"], notebook["error_line"]
    torques = notebook["torque_lines"]
    assert len(torques) == 6
    assert {baseline, error, *torques} <= {line for ax in fig.axes for line in ax.get_lines()}
    assert redraw() is fig
    before = {line: ydata(line) for line in (baseline, error, *torques)}
    redraw(k_r=10.0)
    assert np.array_equal(ydata(baseline), before[baseline])  # Table 2's trace stays
    assert np.all(np.isfinite(ydata(error)))
    assert not np.allclose(ydata(error), before[error]), "the error trace did not change with K_r"
    for j, line in enumerate(torques):
        assert not np.allclose(ydata(line), before[line]), f"joint {j + 1}'s torque did not change"
    redraw()  # back to the defaults: the same traces again
    assert all(np.array_equal(ydata(line), data) for line, data in before.items())


def test_slider_changes_do_not_recompile(notebook, compiles):
    # The listener sees compiles: a new jitted function traces and compiles.
    jax.jit(lambda x: x * 3.0 + 1.0)(np.arange(3.0))
    assert compiles, "the compile listener saw nothing: are the event names right?"
    compiles.clear()
    rollout, redraw = notebook["rollout"], notebook["redraw"]
    cached = rollout._cache_size() if hasattr(rollout, "_cache_size") else None  # JAX's count
    assert cached in (1, None)
    redraw(k_r=12, c1=8.0, eta_w=15.0)  # an int, as a user may type it
    redraw(link_diameter=0.205, force_gain=2.0)
    redraw(disturbance=0.5, c2=5.0)
    assert compiles == [], f"slider changes compiled: {compiles}"
    if cached is not None:
        assert rollout._cache_size() == cached


def test_bad_values_are_refused(notebook):
    with pytest.raises(ValueError, match="unknown slider"):
        notebook["redraw"](kr=10.0)
    with pytest.raises(ValueError, match="c1 must be > 0"):
        notebook["redraw"](c1=0.0)
