"""The public API: what `jaxarm` and its namespaces export, and that importing it
changes nothing global."""

import importlib
import subprocess
import sys

import pytest

import jaxarm as ja

NAMESPACES = (
    "base", "physics", "oracle", "control", "sim", "variants", "io", "sweep", "tuning",
    "worst_case", "paper",
)  # fmt: skip


@pytest.mark.parametrize("namespace", (None, *NAMESPACES))
def test_every_exported_name_resolves_and_none_is_private(namespace):
    module = ja if namespace is None else importlib.import_module(f"jaxarm.{namespace}")
    names = module.__all__
    assert len(names) == len(set(names)), "a name is listed twice"
    assert names == sorted(names) or namespace is None
    for name in names:
        assert not name.startswith("_") or name == "__version__", name
        assert hasattr(module, name), f"{module.__name__}.{name} is listed but missing"
    public = {n for n in vars(module) if not n.startswith("_")}
    submodules = {n for n in public if type(getattr(module, n)) is type(ja)}
    unlisted = public - set(names) - submodules - {"annotations"}
    assert not unlisted, f"{module.__name__} has public names outside __all__: {unlisted}"


def test_the_core_is_at_the_top_and_the_studies_in_namespaces():
    for name in ("paper_arm", "SimConfig", "make_reference", "paper_case", "simulate_batch"):
        assert name in ja.__all__
    for name in ("run_sweep", "tune", "worst_case_search", "reproduce", "read_variants_csv"):
        assert name not in ja.__all__
    assert ja.sweep.run_sweep and ja.tuning.tune and ja.worst_case.worst_case_search
    assert ja.paper.reproduce and ja.io.read_variants_csv


def test_the_flat_names_of_0_1_are_gone():
    # removed in 0.4.0 (CHANGELOG.md): each lives in its namespace only
    for name in ("run_sweep", "tune", "make_variants", "TIME_LAWS", "with_overrides",
                 "christoffel_product", "acceleration", "ik_tolerance"):  # fmt: skip
        with pytest.raises(AttributeError, match=f"no attribute '{name}'"):
            getattr(ja, name)
        assert name not in dir(ja)
    assert ja.sweep.run_sweep and ja.physics.acceleration and ja.sim.ik_tolerance
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        ja.not_a_name  # noqa: B018


def test_importing_jaxarm_changes_nothing_global():
    # In a fresh interpreter: no matplotlib loaded (so no backend chosen), x64 off.
    code = (
        "import sys, jax, jaxarm\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported'\n"
        "assert not jax.config.jax_enable_x64, 'x64 switched on'\n"
        "import matplotlib\n"
        "before = matplotlib.rcParams._get_backend_or_none()\n"
        "import matplotlib.pyplot as plt\n"
        "arm = jaxarm.paper_arm()\n"
        "assert matplotlib.rcParams._get_backend_or_none() in (before, plt.get_backend())\n"
        "print('ok')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr


def test_a_figure_leaves_the_users_backend_alone(tmp_path):
    code = (
        "import matplotlib\n"
        "matplotlib.use('svg')\n"
        "import numpy as np, jaxarm\n"
        "table = {'controller': np.array([4, 4]), 'E_t': np.array([1.0, 2.0]),"
        " 'E_f': np.array([1.0, 2.0]), 'diverged': np.array([False, False])}\n"
        f"jaxarm.io.plot_cdfs(table, (4,), {str(tmp_path)!r})\n"
        "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend()\n"
        "print('ok')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr
    assert list(tmp_path.iterdir())
