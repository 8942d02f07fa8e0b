"""Monte-Carlo sweeps: per-variant equality, sharding, resume, divergence, seeds, bad configs.

The runs are 1 s of the paper's scenario (path over 1000 s) with the disturbances
switched on at about 0.5 s. To keep the file short the chunks compile with XLA
optimisation level 0 and without the fusion emitters (same results to rounding,
a third of the compile time), the plant-side parameters are checked on the
batch without a run (they double the compiled program), and the 8-device run
starts in a subprocess first, so that it compiles while this process does.
"""

import dataclasses
import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FAST_COMPILE

import jaxarm as ja

FAST = FAST_COMPILE
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CONFIG = """
[sweep]
name = "test"
controllers = [1, 2, 3, 4]
variants = 2
chunk = 4

[sim]
horizon = 1.0
path_duration = 1000.0

[params]
nominal_mass = { dist = "uniform", low = 0.8, high = 1.0 }
nominal_coriolis = { dist = "uniform", low = 0.8, high = 1.0 }
nominal_gravity = { dist = "normal", mean = 1.0, std = 0.01, low = 0.97, high = 1.03 }
nominal_hydro = { dist = "choice", values = [0.9, 1.0, 1.1] }
torque_scale = { dist = "uniform", low = 0.5, high = 1.5 }
onset = { dist = "uniform", low = 0.4, high = 0.6 }
force_scale = { dist = "loguniform", low = 0.5, high = 2.0 }
force_frequency = { dist = "uniform", low = 0.05, high = 0.5 }
force_phase = { dist = "uniform", low = -3.0, high = 3.0 }
initial_offset_x = { dist = "uniform", low = -0.02, high = 0.02 }
initial_offset_z = { dist = "normal", mean = 0.0, std = 0.01 }
force_gain_scale = { dist = "uniform", low = 0.5, high = 2.0 }
KR
"""
PLANT = """
fluid_density = { dist = "normal", mean = 1025.9, std = 5.0, low = 1000.0, high = 1050.0 }
drag_coefficient = { dist = "uniform", low = 0.8, high = 1.3 }
added_mass_coefficient = { dist = "uniform", low = 0.6, high = 1.0 }
link_diameter = { dist = "uniform", low = 0.19, high = 0.21 }
link_density = { dist = "uniform", low = 2600.0, high = 2800.0 }
"""
KR_RANDOM = 'k_r = { dist = "uniform", low = 20.0, high = 35.0, controllers = [2, 3, 4] }'
KR_DIVERGING = 'k_r = { dist = "grid", values = [30.0, 1.0e5], controllers = [2, 3, 4] }'


def parse(text: str) -> ja.sweep.SweepConfig:
    import tomllib

    return ja.sweep.parse_sweep_config(tomllib.loads(text), "test.toml")


def config_text(kr: str = KR_RANDOM) -> str:
    return CONFIG.replace("KR", kr)


SHARDED = """
import json
import sys
import jax
jax.config.update("jax_enable_x64", True)
import tomllib
import jaxarm as ja
assert len(jax.devices()) == 8, jax.devices()
config = ja.sweep.parse_sweep_config(tomllib.loads(open(sys.argv[1]).read()), "test.toml")
result = ja.sweep.run_sweep(config, sys.argv[2], seed=1, plots=False, progress=False,
                      compiler_options=json.loads(sys.argv[3]))
assert result.complete
"""


@pytest.fixture(scope="module")
def sharded(tmp_path_factory):
    """The 8-device run, started in a subprocess (XLA_FLAGS must precede importing jax)."""
    folder = tmp_path_factory.mktemp("sharded")
    (folder / "config.toml").write_text(config_text())
    (folder / "run.py").write_text(SHARDED)
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=8"
    env = dict(os.environ, XLA_FLAGS=flags)
    process = subprocess.Popen(
        [
            sys.executable,
            str(folder / "run.py"),
            str(folder / "config.toml"),
            str(folder / "out"),
            json.dumps(FAST),
        ],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    yield process, folder / "out"
    if process.poll() is None:
        process.kill()
        process.wait()


@pytest.fixture(scope="module")
def baseline(sharded, tmp_path_factory):
    """One uninterrupted sweep, seed 1: 2 variants x 4 controllers, chunks of 4."""
    out = tmp_path_factory.mktemp("baseline")
    config = parse(config_text())
    result = ja.sweep.run_sweep(
        config, str(out), seed=1, plots=False, progress=False, compiler_options=FAST
    )
    return config, result, out


def csv_text(folder) -> str:
    return (folder / "variants.csv").read_text()


def test_sweep_equals_each_variant_alone(baseline):
    config, result, out = baseline
    assert result.complete and result.computed == 8
    table = ja.io.read_variants_csv(str(out / "variants.csv"))
    assert len(table["variant"]) == 8 and not table["diverged"].any()
    nominal = ja.paper_arm()
    # case 1 chatters at 0.01 s: flagged, and its figures are those of a quarter step
    np.testing.assert_array_equal(table["integration_limit"], table["controller"] == 1)
    sims = {False: config.sim, True: config.sim.confirming()}
    references = {k: ja.make_reference(nominal, sim) for k, sim in sims.items()}
    alone = jax.jit(ja.simulate, static_argnums=3, compiler_options=FAST)
    for i in range(8):
        row = {k: v[i] for k, v in table.items()}
        flagged = bool(row["integration_limit"])
        sim, reference = sims[flagged], references[flagged]
        case = ja.paper_case(int(row["controller"]), k_r=row["k_r"])
        d, n, g = case.disturbance, case.nominal, case.gains
        case = case._replace(
            nominal=n._replace(
                mass=jnp.asarray(row["nominal_mass"]),
                coriolis=jnp.asarray(row["nominal_coriolis"]),
                gravity=jnp.asarray(row["nominal_gravity"]),
                hydro=jnp.asarray(row["nominal_hydro"]),
            ),
            disturbance=d._replace(
                torque=d.torque * row["torque_scale"],
                onset=jnp.asarray(row["onset"]),
                force=d.force * row["force_scale"],
                force_amplitude=d.force_amplitude * row["force_scale"],
                frequency=jnp.asarray(row["force_frequency"]),
                phase=d.phase + row["force_phase"],
            ),
            gains=g._replace(force_gain=g.force_gain * row["force_gain_scale"]),
            initial_offset=jnp.asarray([row["initial_offset_x"], 0.0, row["initial_offset_z"]]),
        )
        metrics = alone(nominal, case, reference, sim).metrics
        if flagged:  # its evaluations: the first run's (4 a step) and the quarter step's
            first = 4 * round(config.sim.horizon / config.sim.step)
            metrics = metrics._replace(evaluations=metrics.evaluations + first)
        for column, field, _ in ja.METRIC_COLUMNS:
            np.testing.assert_allclose(
                row[column], float(getattr(metrics, field)), rtol=1e-9, atol=1e-12, err_msg=column
            )
    # the drawn values reach the runs: the rows differ where the draws differ
    assert len(np.unique(table["E_t"])) == 8


def test_plant_parameters_reach_the_plant_not_the_model():
    config = parse(config_text() + PLANT)
    assert config.plant_varies and not parse(config_text()).plant_varies
    variants = ja.variants.make_variants(config, seed=5)
    batch = ja.variants.variant_batch(variants, np.arange(config.runs))
    nominal = ja.paper_arm()
    for leaf, ref in zip(jax.tree.leaves(batch.model_arm), jax.tree.leaves(nominal), strict=True):
        np.testing.assert_array_equal(leaf, ref)  # the controller keeps the nominal arm
    for i in range(config.runs):
        plant = ja.paper_arm(
            link_diameter=batch.values["link_diameter"][i],
            fluid_density=batch.values["fluid_density"][i],
            drag_coefficient=batch.values["drag_coefficient"][i],
            added_mass_coefficient=batch.values["added_mass_coefficient"][i],
            link_density=batch.values["link_density"][i],
        )
        mine = jax.tree.map(lambda x, i=i: x[i], batch.arm)
        for leaf, ref in zip(jax.tree.leaves(mine), jax.tree.leaves(plant), strict=True):
            np.testing.assert_array_equal(leaf, ref)
    assert len(np.unique(batch.arm.fluid_density)) == config.variants


def test_interrupted_sweep_resumes_to_the_same_rows(baseline, tmp_path, monkeypatch):
    config, _, out = baseline
    calls = []
    real = ja.sweep.run_chunk

    def interrupt_second(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # as if killed while the second chunk ran
        return real(*args, **kwargs)

    # fault injection: the runner's own reference to the chunk function
    monkeypatch.setattr("jaxarm.sweep._sweep.run_chunk", interrupt_second)
    with pytest.raises(KeyboardInterrupt):
        ja.sweep.run_sweep(config, str(tmp_path), seed=1, plots=False, progress=False,
                     compiler_options=FAST)  # fmt: skip
    monkeypatch.setattr("jaxarm.sweep._sweep.run_chunk", real)
    chunks = sorted(os.listdir(tmp_path / "chunks"))
    assert chunks == ["runs-00000000-00000003.npz"]  # the first chunk, nothing half-written
    assert not (tmp_path / "variants.csv").exists()
    (tmp_path / "chunks" / ".tmp-1-runs-00000004-00000007.npz").write_bytes(b"half")
    (tmp_path / "chunks" / "runs-00000004-00000007.npz").write_bytes(b"not a zip")

    partial = ja.sweep.run_sweep(config, str(tmp_path), seed=1, plots=False, progress=False,
                           compiler_options=FAST, max_chunks=0)  # fmt: skip
    assert not partial.complete and partial.computed == 0
    resumed = ja.sweep.run_sweep(config, str(tmp_path), seed=1, plots=False, progress=False,
                           compiler_options=FAST)  # fmt: skip
    assert resumed.complete and resumed.computed == 4  # only the missing chunk
    assert sorted(os.listdir(tmp_path / "chunks")) == [
        "runs-00000000-00000003.npz",
        "runs-00000004-00000007.npz",
        "runs-00000004-00000007.npz.rejected",  # the unreadable one, set aside
    ]
    assert csv_text(tmp_path) == csv_text(out)  # row for row, digit for digit
    again = ja.sweep.run_sweep(config, str(tmp_path), seed=1, plots=False, progress=False)
    assert again.computed == 0 and csv_text(tmp_path) == csv_text(out)

    with pytest.raises(ValueError, match="different config or seed.*seed"):
        ja.sweep.run_sweep(config, str(tmp_path), seed=2, plots=False, progress=False)
    other = parse(config_text().replace("low = 0.8, high = 1.0 }", "low = 0.7, high = 1.0 }"))
    with pytest.raises(ValueError, match="different config or seed.*nominal_mass"):
        ja.sweep.run_sweep(other, str(tmp_path), seed=1, plots=False, progress=False)


def test_same_seed_same_numbers_other_seed_other_numbers(baseline, tmp_path):
    config, _, out = baseline
    same = ja.sweep.run_sweep(config, str(tmp_path / "same"), seed=1, plots=False, progress=False,
                        compiler_options=FAST)  # fmt: skip
    assert same.computed == 8 and csv_text(tmp_path / "same") == csv_text(out)
    ja.sweep.run_sweep(config, str(tmp_path / "other"), seed=2, plots=False, progress=False,
                 compiler_options=FAST)  # fmt: skip
    a = ja.io.read_variants_csv(str(out / "variants.csv"))
    b = ja.io.read_variants_csv(str(tmp_path / "other" / "variants.csv"))
    for name, dist in config.params.items():
        applies = np.isin(a["controller"], dist.controllers or config.controllers)
        if dist.dist != "choice":
            assert np.all(a[name][applies] != b[name][applies]), name
    assert np.all(a["E_t"] != b["E_t"])


def test_diverged_variants_are_counted_not_averaged(baseline, tmp_path):
    config = parse(config_text(KR_DIVERGING))  # variant 1 of cases 2-4: K_r = 1e5, unstable
    result = ja.sweep.run_sweep(config, str(tmp_path), seed=1, plots=False, progress=False,
                          compiler_options=FAST)  # fmt: skip
    table = result.table
    expected = (table["variant"] == 1) & (table["controller"] != 1)
    np.testing.assert_array_equal(table["diverged"], expected)
    by = {(r["controller"], r["metric"]): r for r in result.summary}
    for c in (2, 3, 4):
        row = by[(c, "E_t")]
        assert row["diverged"] == 1 and row["variants"] == 2
        stable = table["E_t"][(table["controller"] == c) & (table["variant"] == 0)][0]
        assert row["median"] == row["worst"] == pytest.approx(stable)  # only the stable run
    assert by[(1, "E_t")]["diverged"] == 0
    text = (tmp_path / "summary.md").read_text()
    limit = "0 at the integration limit"
    assert f"case 4: proposed AWNN-NTSMC (2 variants, 1 diverged, {limit})" in text
    # case 1 chatters at 0.01 s: both runs at the integration limit, neither diverged
    case1 = "case 1: NTSMC (13), exact model (2 variants, 0 diverged, 2 at the integration limit)"
    assert case1 in text
    summary_csv = (tmp_path / "summary.csv").read_text().splitlines()
    assert summary_csv[0].startswith(
        "controller,name,metric,unit,variants,diverged,integration_limit,median"
    )


CONFIRMING = """
[sweep]
name = "confirm"
controllers = [1, 4]
chunk = 4

[sim]
horizon = 1.0
path_duration = 1000.0

[params]
link_diameter = { dist = "grid", values = [0.19, 0.2] }
k_r = { dist = "grid", values = [30.0, 1.0e5], controllers = [4] }
"""


def test_a_fixed_step_divergence_is_confirmed_at_a_quarter_step(tmp_path):
    """Case 4: the 0.19 m plant diverges at 0.01 s, not at 0.0025 s: it is counted at
    the integration limit, with the quarter step's metrics; K_r = 1e5 diverges at both
    and stays diverged; the rest are not re-run. Case 1 chatters at 0.01 s (its sat
    layer on the light wrist is past RK4's stability): never diverged, every run is
    re-run and counted at the integration limit, with the quarter step's metrics."""
    result = ja.sweep.run_sweep(parse(CONFIRMING), str(tmp_path), plots=False,
                                progress=False, compiler_options=FAST)  # fmt: skip
    everything = result.table
    case1 = everything["controller"] == 1
    chattering = {name: column[case1] for name, column in everything.items()}
    assert not chattering["diverged"].any() and chattering["integration_limit"].all()
    np.testing.assert_array_equal(chattering["evaluations"], 400 + 1600)
    nominal = int(np.flatnonzero(chattering["link_diameter"] > 0.195)[0])
    sim = ja.SimConfig(horizon=1.0, step=0.0025, record=False)
    quarter = ja.simulate_batch(ja.paper_arm(), ja.stack([ja.paper_case(1)]),
                                ja.make_reference(ja.paper_arm(), sim), sim).metrics  # fmt: skip
    assert float(chattering["E_t"][nominal]) == pytest.approx(float(quarter.e_t[0]), rel=1e-9)
    summary = (tmp_path / "summary.md").read_text()
    assert "(4 variants, 0 diverged, 4 at the integration limit)" in summary
    t = {name: column[~case1] for name, column in everything.items()}
    thin, stiff = t["link_diameter"] < 0.195, t["k_r"] > 1e3
    np.testing.assert_array_equal(t["diverged"], stiff)
    np.testing.assert_array_equal(t["integration_limit"], thin & ~stiff)
    cleared = thin & ~stiff
    assert np.isfinite(t["E_t"][cleared]).all()
    # re-runs cost four times the steps on top of the first run's
    np.testing.assert_array_equal(t["evaluations"][~thin & ~stiff], 400)
    np.testing.assert_array_equal(t["evaluations"][cleared], 400 + 1600)
    assert "(4 variants, 2 diverged, 1 at the integration limit)" in summary
    # the cleared run's metrics are those of a quarter step run on its own
    row = int(np.flatnonzero(cleared)[0])
    sim = ja.SimConfig(horizon=1.0, step=0.0025, record=False)
    plant = ja.paper_arm(link_diameter=0.19)
    alone = ja.simulate_batch(plant, ja.stack([ja.paper_case(4)]),
                              ja.make_reference(ja.paper_arm(), sim), sim,
                              model_arm=ja.paper_arm()).metrics  # fmt: skip
    assert float(t["E_t"][row]) == pytest.approx(float(alone.e_t[0]), rel=1e-9)
    # worst_errors.png re-runs it at the step its figures came from: at the sweep's own
    # step its trajectory is the integrator's blow-up
    from jaxarm.sweep._sweep import _worst_records

    variants = ja.variants.make_variants(parse(CONFIRMING), seed=0)
    run = int(np.flatnonzero(~case1)[row])
    records = _worst_records(variants, everything, {4: run})[run]
    batch = ja.variants.variant_batch(variants, np.asarray([run]))  # the same run, by hand
    for step, plotted in ((0.0025, True), (0.01, False)):
        sim = dataclasses.replace(variants.config.sim, step=step, record=True)
        reference = variants.config.scene.reference(variants.arm, sim)
        again = ja.simulate_batch(batch.arm, batch.cases, reference, sim, batch.model_arm)
        same = np.array_equal(records.position, np.asarray(again.records.position[0]))
        assert same == plotted, step


def test_sharded_over_8_devices_equals_one_device(baseline, sharded):
    process, out = sharded
    output, _ = process.communicate(timeout=600)
    assert process.returncode == 0, output
    one = ja.io.read_variants_csv(str(baseline[2] / "variants.csv"))
    eight = ja.io.read_variants_csv(str(out / "variants.csv"))
    assert list(one) == list(eight)
    for name in one:
        np.testing.assert_allclose(eight[name], one[name], rtol=1e-10, atol=1e-14, err_msg=name)


BAD = [
    ("[sweep]\ncontrollers = [1]\nvariants = 2\n[simulation]\n", "simulation"),
    ("[sweep]\ncontrollers = [1]\nvariants = 2\nchunks = 3\n", "chunks"),
    ("[sweep]\ncontrollers = [1, 7]\nvariants = 2\n", "controller 7"),
    ("[sweep]\nvariants = 2\n", "sweep.controllers"),
    ("[sweep]\ncontrollers = [1]\n", "sweep.variants"),
    ("[sweep]\ncontrollers = [1]\nvariants = -3\n", "sweep.variants"),
    ("[sweep]\ncontrollers = [1]\nvariants = 2\n[sim]\nhorizn = 1.0\n", "horizn"),
    ("[sweep]\ncontrollers = [1]\nvariants = 2\n[sim]\nhorizon = 1.003\n", "horizon"),
    ("[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\nk_rr = 3.0\n", "params.k_rr"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\nk_r = { dist = "gauss" }\n', "k_r.dist"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\nk_r = { dist = "uniform", low = 1.0 }\n',
     "params.k_r: dist 'uniform' needs key 'high'"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\n'
     'onset = { dist = "uniform", low = 5.0, high = 1.0 }\n', "params.onset: low = 5"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\n'
     'onset = { dist = "uniform", low = 0.0, high = 1.0, mean = 0.5 }\n', "params.onset.'mean'"),
    ("[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\nfluid_density = -1000.0\n",
     "params.fluid_density.value = -1000 is impossible"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\n'
     'link_diameter = { dist = "choice", values = [0.2, 0.0] }\n', r"link_diameter.values\[1\]"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\n'
     'alpha1 = { dist = "uniform", low = 0.5, high = 1.5 }\n', "params.alpha1.high"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\n'
     'drag_coefficient = { dist = "normal", mean = 1.0, std = 0.0 }\n', "drag_coefficient.std"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\n'
     'k_r = { dist = "fixed", value = 3.0, controllers = [4] }\n', "params.k_r.controllers"),
    ('[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\n'
     'force_scale = { dist = "choice", values = [] }\n', "force_scale.values"),
    ("[sweep]\ncontrollers = [1]\nvariants = 2\n[params]\nonset = true\n", "params.onset"),
    # a parameter may not change a gain that defines a case (the runs keep its label)
    ('[sweep]\ncontrollers = [1, 2, 4]\nvariants = 2\n[params]\n'
     'k_r = { dist = "uniform", low = 20.0, high = 35.0 }\n',
     r"params.k_r would change k_r of case 1 .* defined by k_r = 0; .*controllers = \[2, 4\]"),
    ('[sweep]\ncontrollers = [2, 4]\nvariants = 2\n[params]\n'
     'c3 = { dist = "uniform", low = 1.0, high = 3.0 }\n', "c3 of case 2 .* defined by c3 = 0"),
    ("[sweep]\ncontrollers = [3]\nvariants = 2\n[params]\nc3 = 1.0\n", "c3 of case 3"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "named"), BAD)
def test_bad_configs_are_refused_naming_the_key(text, named):
    with pytest.raises(ValueError, match=named):
        parse(text)


def test_impossible_draws_and_bad_gains_are_refused_before_compiling(tmp_path):
    text = ('[sweep]\ncontrollers = [1, 4]\nvariants = 400\n[params]\n'
            'fluid_density = { dist = "normal", mean = 10.0, std = 5.0 }\n')  # fmt: skip
    with pytest.raises(ValueError, match="params.fluid_density: variant .* drew -"):
        ja.sweep.run_sweep(parse(text), str(tmp_path / "a"), progress=False)
    ok = parse("[sweep]\ncontrollers = [1, 4]\nvariants = 2\n")
    with pytest.raises(ValueError, match="unknown gain"):
        ja.sweep.run_sweep(
            ok, str(tmp_path / "b"), gains=ja.TunedGains(4, {"kr": 3.0}), progress=False
        )
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not empty"):
        ja.sweep.run_sweep(ok, str(tmp_path / "c"), progress=False)
    assert not os.path.exists(tmp_path / "a" / "manifest.json")


def test_cli_refuses_a_bad_config(tmp_path, capsys):
    from jaxarm.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep]\ncontrollers = [1]\nvariants = 2\nspeed = 3\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "out")]) == 2
    assert "unknown key sweep.'speed'" in capsys.readouterr().err
    good = tmp_path / "good.toml"
    good.write_text("[sweep]\ncontrollers = [1]\nvariants = 2\n")
    assert main(["sweep", str(good), "--variants", "0", "--out", str(tmp_path / "o")]) == 2
    assert "--variants must be a positive integer" in capsys.readouterr().err


def test_draws_depend_on_seed_name_and_index_only():
    base = "[sweep]\ncontrollers = [1, 4]\nvariants = {n}\n[params]\n"
    params = ('onset = { dist = "uniform", low = 1.0, high = 2.0 }\n'
              'k_r = { dist = "normal", mean = 30.0, std = 3.0, low = 25.0, controllers = [4] }\n'
              'c1 = { dist = "grid", values = [8.0, 9.0] }\n'
              'c2 = { dist = "grid", values = [5.0, 6.0, 7.0] }\n')  # fmt: skip
    short = ja.variants.sample_variants(parse(base.format(n=5) + params), 3)
    long = ja.variants.sample_variants(parse(base.format(n=12) + params), 3)
    for name in short:
        np.testing.assert_array_equal(short[name], long[name][:5])
    assert long["k_r"].min() >= 25.0
    np.testing.assert_array_equal(long["c1"][:6], [8, 8, 8, 9, 9, 9])  # first grid slowest
    np.testing.assert_array_equal(long["c2"][:6], [5, 6, 7, 5, 6, 7])
    np.testing.assert_array_equal(long["c1"][6:], long["c1"][:6])
    fewer = ja.variants.sample_variants(parse(base.format(n=5) + params.splitlines()[0]), 3)
    np.testing.assert_array_equal(fewer["onset"], short["onset"])  # other draws do not matter
    other = ja.variants.sample_variants(parse(base.format(n=5) + params), 4)
    assert not np.array_equal(other["onset"], short["onset"])
    grid_only = parse("[sweep]\ncontrollers = [2]\n[params]\n" + params.split("\n", 2)[2])
    assert grid_only.variants == 6  # a grid alone sets the number of variants


@pytest.mark.parametrize("name", ["smoke", "robustness", "gains"])
def test_shipped_configs_load_and_draw(name):
    config = ja.sweep.load_sweep_config(os.path.join(ROOT, "sweeps", f"{name}.toml"))
    assert {1, 2, 3, 4} <= set(config.controllers) or name == "gains"
    variants = ja.variants.make_variants(config, seed=0)
    batch = ja.variants.variant_batch(variants, np.arange(min(config.runs, 16)))
    for key, values in batch.values.items():
        assert ja.variants.PARAMS[key].domain.contains(values).all(), key
    ja.make_gains(**{k: v[0] for k, v in zip(ja.Gains._fields, batch.cases.gains, strict=True)})


def test_plots_from_a_table(tmp_path):
    rng = np.random.default_rng(0)
    n = 12
    table = dict(
        variant=np.arange(n) // 2,
        controller=np.tile([2, 4], n // 2),
        onset=rng.uniform(40, 60, n),
        k_r=np.full(n, 30.0),
        E_t=rng.uniform(0.001, 0.01, n),
        E_f=rng.uniform(1, 10, n),
        diverged=np.arange(n) == 3,
    )
    paths = ja.io.plot_cdfs(table, (2, 4), str(tmp_path))
    paths += ja.io.plot_sensitivity(table, ["onset", "k_r"], (2, 4), str(tmp_path))
    assert [os.path.basename(p) for p in paths] == ["cdf_E_t.png", "cdf_E_f.png",
                                                    "sensitivity.png"]  # fmt: skip
    assert all(os.path.getsize(p) > 1000 for p in paths)
    assert ja.io.worst_runs(table, (2, 4)) == {
        c: int(np.flatnonzero((table["controller"] == c) & ~table["diverged"])[
            np.argmax(table["E_t"][(table["controller"] == c) & ~table["diverged"]])])
        for c in (2, 4)
    }  # fmt: skip


def _read(root, path):
    """The leaf at a parameter path such as "initial_offset[2]" (the test's own reader)."""
    field, _, index = path.partition("[")
    node = root
    for part in field.split("."):
        node = getattr(node, part)
    node = np.asarray(node)
    return node[..., int(index[:-1])] if index else node


@pytest.mark.parametrize("name", list(ja.variants.PARAMS))
def test_every_parameter_reaches_its_target_and_nothing_else(name):
    param = ja.variants.PARAMS[name]
    value = 0.5 if param.domain.high == 1.0 else 0.37  # inside every domain, unlike any default
    on_vehicle = param.side == "vehicle"  # a vehicle's parameter needs a [vehicle]
    table = "[vehicle]\n" if on_vehicle else ""
    config = parse(f"[sweep]\ncontrollers = [4]\nvariants = 1\n{table}[params]\n{name} = {value}\n")
    variants = ja.variants.make_variants(config)
    batch = ja.variants.variant_batch(variants, [0])
    plain = ja.variants.variant_batch(
        ja.variants.make_variants(parse(f"[sweep]\ncontrollers = [4]\nvariants = 1\n{table}")), [0]
    )
    assert config.plant_varies == (param.side == "plant")
    assert config.vehicle_varies == on_vehicle
    # a current's parameters need a current to set: the nominal arm has one of speed zero
    nominal = ja.variants._params.in_a_current(ja.paper_arm(), [name])
    base_arm = jax.tree.map(lambda x: np.asarray(x)[None], nominal)
    before = dict(case=plain.cases, arm=base_arm)
    after = dict(case=batch.cases, arm=batch.arm if config.plant_varies else base_arm)
    if on_vehicle:
        before["vehicle"] = jax.tree.map(lambda x: np.asarray(x)[None], variants.vehicle)
        after["vehicle"] = batch.vehicle
    touched = set()
    for target in param.targets:
        side, _, path = target.partition(".") if target.split(".")[0] in ("arm", "vehicle") else (
            "case", ".", target
        )  # fmt: skip
        if side not in after:
            continue  # a vehicle's target of a plant parameter, in a study without one
        new, old = _read(after[side], path), _read(before[side], path)
        expected = {"set": np.full_like(old, value), "scale": old * value, "add": old + value}
        np.testing.assert_array_equal(new, expected[param.mode], err_msg=target)
        touched.add((side, path.split("[")[0]))
    # every other leaf is the paper's (and the nominal vehicle's)
    for side in after:
        flat_new = jax.tree_util.tree_flatten_with_path(after[side])[0]
        flat_old = jax.tree_util.tree_leaves(before[side])
        for (key, new), old in zip(flat_new, flat_old, strict=True):
            path = jax.tree_util.keystr(key, simple=True, separator=".")
            if (side, path) not in touched:
                if path == "initial_offset" and name.startswith("initial_offset_"):
                    continue  # the other two components are checked by their own rows
                if path == "current_draws":  # a varying current: the variant's own realization
                    draws = ja.variants._distributions.current_realizations(0, 1, new.shape[-1])
                    np.testing.assert_array_equal(new, draws)
                    continue
                np.testing.assert_array_equal(new, old, err_msg=f"{name} moved {side}.{path}")
    assert batch.values[name].tolist() == [value]


def test_confirmation_keeps_the_system_divergences_and_the_finer_figures():
    """The one rule sweeps and worst-case searches share (`confirmed`): of the flagged
    runs, those that diverge again stay diverged, the others move to the integration
    limit; every figure is the re-run's and the evaluations add up; unflagged runs are
    untouched."""
    from jaxarm.sim._metrics import confirmed, needs_confirmation

    fields = {f: np.arange(4.0) + 10 for f in ja.Metrics._fields}
    fields["diverged"] = np.array([True, False, True, False])
    fields["integration_limit"] = np.array([False, True, False, False])
    metrics = ja.Metrics(**fields)
    flagged = np.flatnonzero(needs_confirmation(metrics))
    assert flagged.tolist() == [0, 1, 2]
    again = {f: np.array([1.0, 2.0, 3.0]) for f in ja.Metrics._fields}
    again["diverged"] = np.array([True, False, False])
    again["integration_limit"] = np.array([False, False, False])
    out = confirmed(metrics, flagged, ja.Metrics(**again))
    assert out.diverged.tolist() == [True, False, False, False]
    assert out.integration_limit.tolist() == [False, True, True, False]
    assert out.e_t.tolist() == [1.0, 2.0, 3.0, 13.0]
    assert out.evaluations.tolist() == [11.0, 13.0, 15.0, 13.0]
    assert metrics.e_t.tolist() == [10.0, 11.0, 12.0, 13.0]  # the input is not changed
