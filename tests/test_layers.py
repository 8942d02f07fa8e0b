"""The package's layers (pyproject.toml's import-linter contracts) hold, and they catch
an import that points up a layer or into the oracle."""

import os
import shutil
import subprocess
import sys

import pytest

import jaxarm

PACKAGE = os.path.dirname(jaxarm.__file__)
ROOT = os.path.dirname(PACKAGE)
LINT = shutil.which("lint-imports") or os.path.join(os.path.dirname(sys.executable), "lint-imports")


def lint(package_parent: str) -> subprocess.CompletedProcess:
    """Runs import-linter with the project's contracts on the jaxarm found in `package_parent`."""
    env = {**os.environ, "PYTHONPATH": package_parent}
    return subprocess.run(
        [LINT, "--config", os.path.join(ROOT, "pyproject.toml"), "--no-cache"],
        cwd=package_parent, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def planted(tmp_path, module: str, line: str) -> str:
    """A copy of the package with `line` added at the end of `module` (a path inside it)."""
    copy = tmp_path / "jaxarm"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    with open(copy / module, "a") as f:
        f.write(f"\n{line}\n")
    return str(tmp_path)


def test_the_layers_hold():
    result = lint(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 kept, 0 broken" in result.stdout


@pytest.mark.parametrize(
    ("module", "line", "broken"),
    [
        ("physics/_arm.py", "from ..sim import _config  # noqa", "layers"),
        ("control/_laws.py", "from ..variants import _params  # noqa", "layers"),
        ("sweep/_sweep.py", "from ..tuning import _tune  # noqa", "layers"),  # siblings
        ("sim/_closed_loop.py", "from ..oracle import _plant  # noqa", "the oracle"),
    ],
)
def test_a_planted_import_breaks_a_contract(tmp_path, module, line, broken):
    result = lint(planted(tmp_path, module, line))
    assert result.returncode != 0, result.stdout
    assert "1 kept, 1 broken" in result.stdout, result.stdout
    broken_section = result.stdout.split("Broken contracts", 1)[1]
    assert broken in broken_section, result.stdout


def test_import_jaxarm_imports_no_jax_until_used_and_the_oracle_on_demand():
    """`import jaxarm` loads names on first use (the CLI installs its signal handlers in
    the 0.1 s before JAX imports), and the autodiff plant is found by name in a process that
    never touched `jaxarm.oracle` (it registers itself there when imported)."""
    code = (
        "import sys; import jaxarm, jaxarm.cli; assert 'jax' not in sys.modules\n"
        "import jaxarm as ja; from jaxarm.sim._closed_loop import plant_model\n"
        "assert 'jaxarm.oracle' not in sys.modules\n"
        "plant_model(ja.paper_arm(), ja.SimConfig(dynamics='autodiff'))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
