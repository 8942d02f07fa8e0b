"""The CLI's persistent compile cache: on by default in the user's cache folder, one folder
per version, a second process loads what the first compiled, and off when asked."""

import os
import re
import subprocess
import sys

import jax
import jaxlib
import pytest
from helpers import TINY_SWEEP

import jaxarm as ja
from jaxarm.base._compile import ENV, cache_setting, default_cache_dir
from jaxarm.cli import build_parser

# A sweep reports progress between chunks, from the host, so its chunk program has no host
# callback and JAX can cache it (so do reproduce's segments, tests/test_closed_loop.py).


def cli(config, out, env):
    argv = [sys.executable, "-m", "jaxarm", "sweep", str(config), "--out", str(out)]
    return subprocess.run(argv, env=env, capture_output=True, text=True, timeout=600)


def test_a_second_process_loads_what_the_first_compiled(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_COMPILATION_CACHE_DIR", ENV)}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    config = tmp_path / "tiny.toml"
    config.write_text(TINY_SWEEP)
    first = cli(config, tmp_path / "first", env)
    assert first.returncode == 0, first.stderr
    compiled = re.findall(r"^(\w+): compiled in ([\d.]+) s$", first.stderr, re.M)
    assert compiled and not re.search(r"^\w+: loaded", first.stderr, re.M), first.stderr
    slow = {name for name, seconds in compiled if float(seconds) >= 1.2}  # cached for sure
    assert slow, first.stderr
    # the default folder, named by the versions, under $XDG_CACHE_HOME/jaxarm
    (folder,) = (tmp_path / "xdg" / "jaxarm").iterdir()
    assert (
        folder.name == f"jaxarm-{ja.__version__}-jax-{jax.__version__}-jaxlib-{jaxlib.__version__}"
    )
    assert any(folder.iterdir())
    second = cli(config, tmp_path / "second", env)
    assert second.returncode == 0, second.stderr
    loaded = re.findall(r"^(\w+): loaded from the compile cache in [\d.]+ s$", second.stderr, re.M)
    assert slow <= set(loaded), second.stderr
    # every program is cached, the small ones too: the second run compiles none
    summary = re.findall(
        r"^programs: (\d+) compiled in [\d.]+ s, (\d+) loaded", second.stderr, re.M
    )
    assert summary and summary[-1][0] == "0" and int(summary[-1][1]) > len(slow), second.stderr
    table = lambda run: (tmp_path / run / "variants.csv").read_text()
    assert table("first") == table("second")


@pytest.mark.parametrize("value", ["off", "OFF", "0", "false", "no"])
def test_the_environment_turns_it_off(monkeypatch, value):
    monkeypatch.setenv(ENV, value)
    assert cache_setting() is None


def test_the_environment_moves_it_and_the_flag_turns_it_off(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV, str(tmp_path))
    assert cache_setting() == str(tmp_path)
    monkeypatch.delenv(ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_setting() == default_cache_dir()
    assert default_cache_dir().startswith(os.path.join(str(tmp_path), "jaxarm", "jaxarm-"))
    for command in (["reproduce"], ["sweep", "x.toml"], ["tune", "x.toml"],
                    ["worst-case", "x.toml"], ["export-urdf", "x.urdf"]):  # fmt: skip
        assert build_parser().parse_args([*command, "--no-compile-cache"]).no_compile_cache
        assert not build_parser().parse_args(command).no_compile_cache


def test_a_folder_jax_already_uses_is_kept():
    # the suite runs with JAX_COMPILATION_CACHE_DIR set (tests/conftest.py): JAX reads the
    # setting once per process, so enable_compile_cache keeps it rather than pretend
    current = jax.config.jax_compilation_cache_dir
    assert current and ja.enable_compile_cache("/nonexistent/elsewhere") == current


def test_a_jaxarm_program_composes_inside_the_callers_jit_and_grad(arm):
    # jaxarm compiles its own top-level programs with its XLA options; JAX takes options on
    # the outermost jit only, so inside the caller's jit the caller's program decides
    config = ja.SimConfig(horizon=0.05, record=False)
    reference = ja.make_reference(arm, config)
    e_t = lambda k_r: ja.simulate_jit(arm, ja.paper_case(4, k_r=k_r), reference, config).metrics.e_t
    assert float(jax.jit(e_t)(30.0)) == pytest.approx(float(e_t(30.0)), rel=1e-12)
    assert bool(jax.numpy.isfinite(jax.grad(e_t)(30.0)))
