"""Trustworthy runs: bad input refused up front in one line, outputs checked before the run,
gains files scoped to their controller, sweep folders that cannot be corrupted.

Almost nothing here compiles: every refusal must come before the simulation.
"""

import json
import math
import os
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarm as ja
from jaxarm.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMOKE = os.path.join(ROOT, "sweeps", "smoke.toml")
SHIPPED_GAINS = os.path.join(ROOT, "docs", "tune", "gains.json")


def run_cli(argv, capsys) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


def assert_one_line_error(code, err, command):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"jaxarm {command}: error: "), err
    assert "Traceback" not in err


# -- 1. a gains file changes its own controller, and nothing that defines another ----------


def test_shipped_gains_reach_cases_4_and_5_only():
    tuned = ja.tuning.load_gains(SHIPPED_GAINS)
    assert tuned.controller == 4
    with_file = ja.paper_cases([1, 2, 3, 4, 5], tuned)
    for number, case in zip((1, 2, 3), with_file, strict=False):
        for a, b in zip(case.gains, ja.paper_case(number).gains, strict=True):
            np.testing.assert_array_equal(a, b)  # bit-identical to Table 2
    for case in with_file[3:]:
        assert float(case.gains.c1) == pytest.approx(tuned.gains["c1"])
        assert float(case.gains.c1) != float(ja.paper_case(4).gains.c1)


def test_gains_files_cannot_redefine_a_comparison_controller(tmp_path):
    path = tmp_path / "gains.json"
    path.write_text(json.dumps({"controller": 2, "gains": {"alpha1": 0.93, "c1": 10.0}}))
    with pytest.raises(ValueError, match="alpha1 = 1 defines case 2"):
        ja.tuning.load_gains(str(path))
    path.write_text(json.dumps({"controller": 1, "gains": {"eps_r": 8.0, "k_r": 0.0}}))
    law13 = ja.tuning.load_gains(str(path))
    cases = ja.paper_cases([1, 4], law13)
    assert float(cases[0].gains.eps_r) == 8.0  # its own controller
    np.testing.assert_array_equal(cases[1].gains.eps_r, ja.paper_case(4).gains.eps_r)
    np.testing.assert_array_equal(cases[1].gains.k_r, ja.paper_case(4).gains.k_r)


# -- 2, 6, 8. refused in one line, before anything runs or is written -----------------------


@pytest.mark.parametrize(
    ("gains", "named"),
    [
        (None, "no gains file (JSON)"),
        ([1, 2], "got list"),
        ({"controller": 4, "gains": {"k_r": [30, 31]}}, "gains.k_r must be a finite number"),
        ({"controller": 4, "gains": {"c1": "9"}}, "gains.c1 must be a finite number"),
        ({"gains": {"c1": 9.0}}, "controller"),
        ({"controller": 4, "gains": {"force_gain": [0.1, 0.2]}}, "force_gain must be a list of 3"),
        ("{not json", "not a readable gains file (JSON)"),
    ],
)
def test_bad_gains_files_are_one_line_errors(tmp_path, capsys, gains, named):
    path = tmp_path / "gains.json"
    if gains is not None:
        path.write_text(gains if isinstance(gains, str) else json.dumps(gains))
    out = tmp_path / "out"
    code, err = run_cli(["reproduce", "--gains", str(path), "--out", str(out)], capsys)
    assert_one_line_error(code, err, "reproduce")
    assert named in err and str(path) in err
    assert not out.exists()  # the refused run created nothing


def test_gains_for_a_controller_not_run_are_refused(tmp_path, capsys):
    path = tmp_path / "gains.json"
    ja.tuning.save_gains(str(path), ja.paper_case(4).gains, 4, ("c1",))
    out = tmp_path / "out"
    for argv in (["reproduce", "--cases", "1,2"], ["sweep", SMOKE, "--variants", "1"]):
        if argv[0] == "sweep":
            text = open(SMOKE).read().replace("controllers = [1, 2, 3, 4]", "controllers = [1, 2]")
            text = text.replace("controllers = [2, 3, 4] }", "controllers = [2] }")
            (tmp_path / "s.toml").write_text(text)
            argv = ["sweep", str(tmp_path / "s.toml")]
        code, err = run_cli([*argv, "--gains", str(path), "--out", str(out)], capsys)
        assert_one_line_error(code, err, argv[0])
        assert "tuned for case 4" in err and "none of the cases run (1, 2)" in err, err
        assert not out.exists()


def test_bad_paths_and_sizes_are_one_line_errors(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    cases = [
        (["reproduce", "--out", str(a_file)], "reproduce", "is a file"),
        (["sweep", SMOKE, "--out", str(a_file / "below")], "sweep", "cannot write"),
        (["sweep", str(tmp_path), "--out", str(tmp_path / "o")], "sweep", "is a folder"),
        (["export-urdf", str(tmp_path / "no" / "a.urdf")], "export-urdf", "No such file"),
        (["export-urdf", str(tmp_path / "a.urdf"), "--link-diameter", "1e100"], "export-urdf",
         "masses or inertias are not finite and positive"),
        (["export-urdf", str(tmp_path / "a.urdf"), "--link-diameter", "1e-300"], "export-urdf",
         "masses or inertias are not finite and positive"),
        (["reproduce", "--path-duration", "inf", "--out", str(tmp_path / "o")], "reproduce",
         "path_duration must be a positive number"),
        (["sweep", SMOKE, "--variants", "1000000000", "--out", str(tmp_path / "o")], "sweep",
         "--variants is too large"),
        (["reproduce", "--horizon", "1e9", "--out", str(tmp_path / "o")], "reproduce",
         "lower the horizon"),
        (["reproduce", "--step", "1e-7", "--out", str(tmp_path / "o")], "reproduce",
         "raise the step"),
        (["reproduce", "--seeds", "0", "--out", str(tmp_path / "o")], "reproduce", "--seeds"),
        (["reproduce", "--integrator", "euler", "--out", str(tmp_path / "o")], "reproduce",
         "--integrator must be one of"),
    ]  # fmt: skip
    for argv, command, named in cases:
        code, err = run_cli(argv, capsys)
        assert_one_line_error(code, err, command)
        assert named in err, err
    assert not (tmp_path / "o").exists() and not (tmp_path / "a.urdf").exists()


def test_tune_checks_its_output_and_config_before_training(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    tune_toml = os.path.join(ROOT, "sweeps", "tune.toml")
    code, err = run_cli(["tune", tune_toml, "--out", str(a_file)], capsys)
    assert_one_line_error(code, err, "tune")
    out = tmp_path / "not yet"  # a bad seed is refused before the folder or its lock exists
    code, err = run_cli(["tune", tune_toml, "--seed", "-1", "--out", str(out)], capsys)
    assert_one_line_error(code, err, "tune")
    assert "--seed" in err and not out.exists()
    base = {"variants": "tune_variants.toml"}
    bad = [
        ({"learning_rate": math.inf}, "tune.learning_rate"),
        ({"gains": []}, "tune.gains"),
        ({"gains": ["c1", "c1"]}, "repeats"),
        ({"controller": 2, "gains": ["alpha1"]}, "define case 2"),
        ({"controller": 4, "gains": ["c1", "eps_r"]}, "tune.gains: eps_r starts at 0 in case 4"),
        ({"heldout_horizon": 1000.03}, "tune.heldout_horizon"),
        ({"heldout_seed_offset": -1}, "heldout_seed_offset"),
        ({"heldout_seed_offset": 0}, "heldout_seed_offset"),  # held out = trained on
        ({"speed": 3}, "tune.'speed'"),
    ]
    for table, named in bad:
        with pytest.raises(ValueError, match=named):
            ja.tuning.parse_tune_config({"tune": {**base, **table}}, tune_toml)
    with pytest.raises(ValueError, match="loss.peak_torque"):
        ja.tuning.parse_tune_config({"tune": base, "loss": {"peak_torque": math.nan}}, tune_toml)


# -- 4, 5. a sweep folder holds one sweep's chunks, written by one process -----------------


def test_foreign_bad_and_overlapping_chunks_are_set_aside_or_refused(tmp_path, caplog):
    folder = str(tmp_path / "sweep")
    manifest = {"config": {"variants": 2}, "seed": 0}
    identity = ja.io.sweep_id(manifest)
    chunks, _ = ja.io.open_folder(folder, manifest, runs=8)
    zeros = ja.Metrics(*(np.zeros(4) for _ in ja.Metrics._fields))
    ja.io.write_chunk(chunks, np.arange(4), zeros, identity)  # ours
    ja.io.write_chunk(chunks, np.arange(4, 8), zeros, "0123456789abcdef")  # another sweep's
    np.savez(os.path.join(chunks, "runs-00000009-00000010.npz"), rows=np.array([9, 10]),
             sweep_id=identity, **{f: np.zeros(2) for f in ja.Metrics._fields})  # fmt: skip
    _, done = ja.io.open_folder(folder, manifest, runs=8)
    err = caplog.text
    assert "belongs to sweep 0123456789abcdef" in err and "out of range" in err
    assert [os.path.basename(p) for p in ja.io.chunk_files(chunks)] == [
        "runs-00000000-00000003.npz"
    ]
    assert done.tolist() == [True] * 4 + [False] * 4
    # the same runs in two files: an error naming both, before any run
    ja.io.write_chunk(chunks, np.arange(2, 6), zeros, identity)
    with pytest.raises(ValueError, match="hold the same runs"):
        ja.io.open_folder(folder, manifest, runs=8)
    os.remove(os.path.join(chunks, "runs-00000002-00000005.npz"))
    # a lost manifest: the chunks of this very sweep are adopted, a foreign one is not
    os.remove(os.path.join(folder, "manifest.json"))
    ja.io.open_folder(folder, manifest, runs=8)
    assert "adopting its 1 chunk file" in caplog.text
    os.remove(os.path.join(folder, "manifest.json"))
    with pytest.raises(ValueError, match="no manifest.json, nor any chunk of this sweep"):
        ja.io.open_folder(folder, {**manifest, "seed": 1}, runs=8)


def test_a_second_writer_and_another_chunk_size_are_refused(tmp_path):
    config = ja.sweep.load_sweep_config(SMOKE)
    folder = tmp_path / "sweep"
    folder.mkdir()
    with ja.io.folder_lock(str(folder)):
        with pytest.raises(ValueError, match="is in use by jaxarm pid"):
            ja.sweep.run_sweep(config, str(folder), progress=False)
    # after the first writer is gone the folder opens again; a resumed sweep with another
    # chunk size would differ from an uninterrupted one, so it is refused
    ja.sweep.run_sweep(config, str(folder), progress=False, max_chunks=0)
    with pytest.raises(ValueError, match="differs in: chunk"):
        ja.sweep.run_sweep(config._replace(chunk=4), str(folder), progress=False, max_chunks=0)


def test_every_command_that_writes_a_folder_locks_it(tmp_path, capsys):
    """reproduce, tune and worst-case refuse a folder another writer holds, as sweep does,
    in one line and before anything runs."""
    folder = tmp_path / "held"
    folder.mkdir()
    tune_toml = os.path.join(ROOT, "sweeps", "tune.toml")
    commands = [
        (["reproduce", "--horizon", "1", "--no-figures"], "reproduce"),
        (["tune", tune_toml, "--iterations", "1"], "tune"),
        (["worst-case", SMOKE, "--iterations", "1"], "worst-case"),
    ]
    with ja.io.folder_lock(str(folder)):
        for argv, command in commands:
            code, err = run_cli([*argv, "--out", str(folder)], capsys)
            assert_one_line_error(code, err, command)
            assert "is in use by jaxarm pid" in err, err
    assert sorted(p.name for p in folder.iterdir()) == [".lock"]  # nothing written


# -- 9. the Python API names what is wrong --------------------------------------------------


def test_the_python_api_refuses_mixed_dtypes_and_malformed_fields(arm):
    config = ja.SimConfig(horizon=1.0)
    reference = ja.make_reference(arm, config)
    with pytest.raises(ValueError, match="arm: float64, case: float32"):
        ja.simulate(arm, ja.paper_case(4, dtype=jnp.float32), reference, config)
    with pytest.raises(ValueError, match="mixed float dtypes"):
        ja.simulate_batch(arm, ja.stack([ja.paper_case(4, dtype=jnp.float32)]), reference, config)
    with pytest.raises(ValueError, match="path: float32"):
        ja.make_reference(arm, config, ja.paper_path(jnp.float32))
    links = np.asarray(arm.cylinder_link)
    bad = [
        (lambda: arm.replace(cylinder_link=links + 0.7), "cylinder_link"),
        (lambda: arm.replace(quadrature_points=2.7), "quadrature_points"),
        (
            lambda: arm.replace(joint_offset=np.asarray(arm.joint_offset) + 0j),
            "Arm.joint_offset must be real",
        ),
        (
            lambda: arm.replace(joint_offset=np.asarray(arm.joint_offset).astype(str)),
            "Arm.joint_offset must be real",
        ),
        (lambda: ja.paper_arm(dtype=jnp.float16), "float32 or float64"),
        (lambda: ja.paper_arm(dtype=jnp.int32), "float32 or float64"),
        (lambda: ja.paper_case(True), "unknown case"),
        (lambda: ja.paper_case(4, k_r=[30.0, 31.0]), "k_r must be a scalar"),
        (
            lambda: ja.variants.make_variants(ja.sweep.load_sweep_config(SMOKE), gains={"c1": 9.0}),
            "TunedGains",
        ),
    ]
    for make, named in bad:
        with pytest.raises(ValueError, match=named):
            make()


@pytest.mark.parametrize("name", ["smooth", "record", "differentiable"])
@pytest.mark.parametrize("value", ["no", "False", 0, 1, None, 1.0])
def test_a_switch_takes_true_or_false_only(name, value):
    # "no" is truthy: read as a bool it switched the smoothed laws (or the records) on
    with pytest.raises(ValueError, match=f"SimConfig.{name} must be True or False, got"):
        ja.SimConfig(**{name: value})
    assert getattr(ja.SimConfig(**{name: np.bool_(True)}), name) is True


@pytest.mark.parametrize("name, value", [
    ("horizon", np.float32(2.0)), ("step", np.float64(0.01)), ("record_interval", np.float64(0.05)),
    ("path_duration", np.float32(500.0)), ("control_period", np.float64(0.01)),
    ("rtol", np.float64(1e-5)),
])  # fmt: skip
def test_a_number_is_no_bool_and_a_numpy_scalar_is_a_number(name, value):
    with pytest.raises(ValueError, match=f"SimConfig.{name} must be"):
        ja.SimConfig(**{name: True})  # True == 1: it ran a 1 s horizon
    kept = ja.SimConfig(**{"horizon": 2.0, name: value})
    assert type(getattr(kept, name)) is float and getattr(kept, name) == float(value)


def test_a_flooded_flag_that_is_no_bool_is_refused_in_load_urdf(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(ja.to_urdf(ja.paper_arm()))
    body = ja.Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 0.1), 0.1, flooded="no")  # "no" is truthy
    with pytest.raises(ValueError, match=r"\['link3'\]\[0\].flooded must be True or False"):
        ja.load_urdf(str(path), cylinders={"link3": [body]})


def test_a_reference_for_another_record_interval_is_refused_by_the_jitted_run(arm):
    # 1 s at 0.01 s: 201 samples whether the records come every 0.05 s or every 0.1 s
    made = ja.SimConfig(horizon=1.0, record_interval=0.05)
    other = ja.SimConfig(horizon=1.0, record_interval=0.1)
    reference = ja.make_reference(arm, made)
    with pytest.raises(ValueError, match="record_interval"):
        ja.simulate_jit(arm, ja.paper_case(4), reference, other)


# -- an arm's bodies: every joint moves some inertia, every inertia is a body's --------------


def _three_links(mass, inertia, **changes):
    """A hand-built three-joint arm with given inertials (and no bodies in the water)."""
    offset, rotation = ja.dh_placements([(0.0, 0.0, 0.3), (np.pi / 2, 0.0, 0.0), (0.0, 0.5, 0.0)])
    return ja.make_arm(
        joint_offset=offset, joint_rotation=rotation, cylinder_start=np.zeros((0, 3)),
        cylinder_end=np.zeros((0, 3)), cylinder_diameter=np.zeros(0), cylinder_link=[],
        link_mass=np.asarray(mass, float), link_com=np.tile([0.2, 0.0, 0.0], (3, 1)),
        link_inertia=np.asarray(inertia, float), **changes,
    )  # fmt: skip


_SOUND = np.tile(np.diag([0.01, 0.02, 0.025]), (3, 1, 1))


def test_an_arm_whose_last_link_has_no_body_is_refused():
    """Its mass matrix is singular: simulate ran into NaN and reported a divergence."""
    inertia = _SOUND.copy()
    inertia[2] = 0.0
    with pytest.raises(ValueError, match="joint 'joint3' moves no inertia at q = 0"):
        _three_links([1.0, 1.0, 0.0], inertia)
    # A point mass on the last joint's axis is no better: it has no inertia about it.
    on_axis = np.tile([0.0, 0.0, 0.1], (3, 1))
    with pytest.raises(ValueError, match="joint 'joint3' moves no inertia"):
        _three_links([1.0, 1.0, 1.0], inertia).replace(link_com=on_axis)
    # A massless link inside the chain is fine: the links beyond give its joint inertia.
    inertia = _SOUND.copy()
    inertia[1] = 0.0
    _three_links([1.0, 0.0, 1.0], inertia)
    # Under vmap nothing is concrete: the check is left to the concrete arm.
    arm = _three_links([1.0, 1.0, 1.0], _SOUND)
    masses = jax.vmap(lambda m: arm.replace(link_mass=m).link_mass)(jnp.ones((2, 3)))
    assert masses.shape == (2, 3)


def test_an_inertia_no_body_has_is_refused_naming_its_link():
    bad = _SOUND.copy()
    bad[1] = np.diag([0.1, 0.1, 0.3])  # 0.3 > 0.1 + 0.1
    with pytest.raises(ValueError, match=r"links \[2\]: the principal moments break the triangle"):
        _three_links(np.ones(3), bad)
    c, s = np.cos(0.3), np.sin(0.3)
    rotated = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    bad[1] = rotated @ np.diag([0.1, 0.1, 0.2 + 1e-9]) @ rotated.T  # rounding: let through
    _three_links(np.ones(3), bad)
    bad[1] = -np.eye(3)
    with pytest.raises(ValueError, match=r"links \[2\] is not symmetric positive semi-definite"):
        _three_links(np.ones(3), bad)  # named it [np.int64(2)]


# -- a [path] the arm cannot follow is refused as its config is read ----------------------

SWEEP_ON_A_PATH = """[sweep]
controllers = [4]
variants = 1
chunk = 1
[sim]
horizon = 0.1
path_duration = 1000.0
[params]
torque_scale = { dist = "uniform", low = 0.5, high = 1.5 }
[path]
"""
LINE = "segments = [{ line = { start = [10.72, 0.0, 1.0], end = [10.72, -4.0, 1.0] } }]\n"
BAD_PATHS = [
    # the paper's arm reaches to about 12.4 m: the line leaves it 1.68 m along
    ("segments = [{ line = { start = [10.72, 0.0, 1.0], end = [30.0, 0.0, 1.0] } }]\n",
     "path.segments leaves the arm's reach: IK residual"),
    (LINE + "initial_position = [50.0, 0.0, 1.0]\n",
     "path.initial_position [50.  0.  1.] m is out of the arm's reach"),
    (LINE + "initial_guess_deg = [0, 1, 2]\n",
     "path.initial_guess_deg must be 6 angles, one per joint of the arm, got [0, 1, 2]"),
    ("segments = [{ arc = { centre = [9.72, 0.0, 1.0], start = [10.72, 0.0, 1.0], "
     "normal = [0, 0, 0], sweep = 1.0 } }]\n",
     "path.segments: path segment 0: arc normal must not be zero"),
]  # fmt: skip


def error_lines(err: str) -> str:
    """stderr less the compile reports (the reach check's IK program may be reported)."""
    return "\n".join(
        line for line in err.splitlines()
        if ": compiled in " not in line and ": loaded from the compile cache in " not in line
    )  # fmt: skip


def test_a_path_the_arm_cannot_follow_is_refused_before_the_output_folder(tmp_path, capsys):
    """Each of these ran, claimed --out (manifest.json, .lock, chunks/) and only then
    failed; fixed, the config was refused there as another sweep's. Now sweep, worst-case
    and tune refuse it as they read it, naming the key, and --out is never made."""
    out = tmp_path / "out"
    for i, (path, named) in enumerate(BAD_PATHS):
        (tmp_path / f"path{i}.toml").write_text(SWEEP_ON_A_PATH + path)
        (tmp_path / f"tune{i}.toml").write_text(
            f'[tune]\nvariants = "path{i}.toml"\ncontroller = 4\ngains = ["c1"]\n'
        )
        for command, config in [("sweep", "path"), ("worst-case", "path"), ("tune", "tune")]:
            code, err = run_cli([command, str(tmp_path / f"{config}{i}.toml"), "--out",
                                 str(out)], capsys)  # fmt: skip
            assert_one_line_error(code, error_lines(err), command)
            assert named in err, err
            assert not out.exists()


def test_make_path_refuses_what_is_no_path_in_one_line():
    z = (0.0, 0.0, 1.0)
    bad = [
        ([], "make_path needs at least one segment"),
        ([("line", (0, 0), (1, 0))], r"path segment 0: line start must be 3 finite numbers"),
        ([("line", (0, 0, math.nan), (1, 0, 0))], "line start must be 3 finite numbers"),
        ([("line", (0, 0, 0), (1, 0, 0)), ("line", (1, 0, 0), (1, np.inf, 0))],
         "path segment 1: line end must be 3 finite numbers"),
        ([("arc", (0, 0, 0), (1, 0, 0), (0, 0, 0), 1.0)], "arc normal must not be zero"),
        ([("arc", (0, 0, 0), (1, 0, 0), z, math.nan)], "arc sweep must be a finite number"),
        ([("line", (0, 0, 0))], "a line has 2 values after its kind, got 1"),
        ([("circle", 1.0)], "unknown kind 'circle'"),
        ("line", "make_path takes a list of segments"),
    ]  # fmt: skip
    for segments, named in bad:
        with pytest.raises(ValueError, match=named) as err:
            ja.make_path(segments)
        assert "\n" not in str(err.value)


def test_check_reach_and_make_reference_refuse_an_initial_position_out_of_reach(arm):
    far = ja.make_path([("line", (10.72, 0, 1), (30.0, 0, 1))])
    with pytest.raises(ValueError, match=r"path leaves the arm's reach.* 1.677 m along it"):
        ja.sim.check_reach(arm, far)
    with pytest.raises(ValueError, match=r"initial_position \[50.  0.  1.\] m is out of"):
        ja.sim.check_reach(arm, initial_position=(50.0, 0.0, 1.0))
    ja.sim.check_reach(arm)  # the paper's path and start
    with pytest.raises(ValueError, match="initial_position .* is out of the arm's reach"):
        ja.make_reference(arm, ja.SimConfig(horizon=0.1), initial_position=(50.0, 0.0, 1.0))


# -- a refused sweep folder is left as it was ----------------------------------------------


def test_a_sweep_refused_for_its_folder_leaves_no_lock_in_it(tmp_path):
    config = ja.sweep.load_sweep_config(SMOKE)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="is not empty and holds no manifest.json"):
        ja.sweep.run_sweep(config, str(mine), progress=False)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]  # no .lock
    other = tmp_path / "other"
    other.mkdir()
    (other / "manifest.json").write_text(json.dumps({"config": {"variants": 99}}))
    with pytest.raises(ValueError, match="holds a sweep made with a different config"):
        ja.sweep.run_sweep(config, str(other), progress=False)
    assert sorted(p.name for p in other.iterdir()) == ["manifest.json"]


# -- library calls with the wrong shapes ---------------------------------------------------


def test_cylinders_of_the_wrong_shape_or_not_in_a_list_are_named():
    from jaxarm.physics._bodies import check_cylinders

    body = ja.Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 0.1), 0.1)
    check_cylinders({"link3": [body], "link4": (body, body), "link5": []})
    check_cylinders(None)
    bad = [
        ({"link3": [ja.Cylinder((0.0, 0.0), (0.0, 0.0, 0.1), 0.1)]},
         r"cylinders\['link3'\]\[0\].start must be 3 finite numbers, got \(0.0, 0.0\)"),
        ({"link3": body}, r"cylinders\['link3'\] must be a list of Cylinder, got one Cylinder"),
        ({"link3": [(0, 0, 0)]}, r"cylinders\['link3'\]\[0\] must be a Cylinder"),
        ({"link3": [body._replace(end=(0, math.nan, 0))]}, r"\.end must be 3 finite numbers"),
        ({"link3": [body._replace(diameter=-0.1)]}, r"\.diameter must be positive"),
        ({"link3": [body._replace(drag_coefficient=-1.0)]}, "drag_coefficient must be non-neg"),
        ({"link3": [body._replace(flooded="no")]}, r"\.flooded must be True or False"),
        ([body], "cylinders must map URDF link names to lists of Cylinder"),
    ]  # fmt: skip
    for cylinders, named in bad:
        with pytest.raises(ValueError, match=named):
            check_cylinders(cylinders)


def test_stack_of_nothing_and_a_case_of_the_wrong_shape_are_named():
    with pytest.raises(ValueError, match="stack needs at least one pytree"):
        ja.stack([])
    case = ja.paper_case(4)
    ja.control.check_case(case)
    ja.control.check_case(ja.stack([case, case]))  # batch axes first
    bad = [
        (case._replace(initial_offset=jnp.zeros(2)), r"Case.initial_offset must end in shape"
         r" \(3,\) \(after any batch axes\), got \(2,\)"),
        (case._replace(disturbance=case.disturbance._replace(phase=jnp.zeros((3, 2)))),
         r"Case.disturbance.phase must end in shape \(3,\)"),
        (case._replace(gains=case.gains._replace(force_gain=jnp.zeros(2))),
         r"Case.gains.force_gain must end in shape \(3,\)"),
        (case._replace(dilation0=jnp.zeros((6, 5, 1))), r"Case.dilation0 must end in shape"),
    ]  # fmt: skip
    for bad_case, named in bad:
        with pytest.raises(ValueError, match=named):
            ja.control.check_case(bad_case)


def test_the_entry_points_check_their_cases_cylinders_and_currents(arm, tmp_path):
    """The checks above, where users meet them: before anything is traced."""
    config = ja.SimConfig(horizon=0.1)
    reference = ja.make_reference(arm, config)
    offset = ja.paper_case(4)._replace(initial_offset=jnp.zeros(2))
    with pytest.raises(ValueError, match=r"Case.initial_offset must end in shape \(3,\)"):
        ja.simulate(arm, offset, reference, config)
    with pytest.raises(ValueError, match="takes a batch of cases"):
        ja.simulate_batch(arm, ja.paper_case(4), reference, config)  # IndexError before
    path = tmp_path / "arm.urdf"
    path.write_text(ja.to_urdf(arm))
    body = ja.Cylinder((0.0, 0.0), (0.0, 0.0, 0.1), 0.1)
    with pytest.raises(ValueError, match=r"cylinders\['link3'\]\[0\].start must be 3"):
        ja.load_urdf(str(path), cylinders={"link3": [body]})
    with pytest.raises(ValueError, match="must be a list of Cylinder, got one Cylinder"):
        ja.load_urdf(str(path), cylinders={"link3": body._replace(start=(0.0, 0.0, 0.0))})
    with pytest.raises(ValueError, match="current_profile given without current_speed"):
        arm.replace(current_profile=((0.0, 1.0), (-10.0, 0.5)))


# -- the command line and its outputs ------------------------------------------------------


def test_argparse_errors_are_one_line_naming_the_command(capsys):
    cases = [
        (["sweep", SMOKE, "--bogus"], "jaxarm sweep: error: unrecognized arguments: --bogus"),
        (["sweep", SMOKE, "--variants", "x"], "jaxarm sweep: error: argument --variants: "),
        (["worst-case"], "jaxarm worst-case: error: the following arguments are required"),
        (["no-such-command"], "jaxarm: error: argument command: invalid choice"),
    ]
    for argv, said in cases:
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        err = capsys.readouterr().err
        assert exit_.value.code == 2
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(said), err
        assert lines[0].endswith("--help)") and "usage:" not in err


def test_a_coordinator_timeout_below_one_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    for value in ("-5", "0"):
        code, err = run_cli(["sweep", SMOKE, "--coordinator-timeout", value, "--out", str(out)],
                            capsys)  # fmt: skip
        assert_one_line_error(code, err, "sweep")
        assert f"--coordinator-timeout must be a positive integer, got {value}" in err
    assert not out.exists()
    from jaxarm.sweep._distributed import initialize

    with pytest.raises(ValueError, match="timeout must be a positive integer"):
        initialize(timeout=-5)  # before JAX's runtime is touched


def test_export_urdf_writes_whole_or_not_at_all(tmp_path, capsys, monkeypatch):
    target = tmp_path / "arm.urdf"
    target.write_text("the old file")
    real_replace = os.replace
    calls = []

    def replace(src, dst):  # the text goes to a temporary file in the folder, then is renamed
        calls.append((os.path.dirname(src), os.path.basename(src), dst))
        assert target.read_text() == "the old file"
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    assert main(["export-urdf", str(target)]) == 0
    assert calls == [(str(tmp_path), f".tmp-{os.getpid()}-arm.urdf", str(target))]
    assert "<robot" in target.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.urdf"]


def test_summary_md_names_the_fixed_parameters_apart_from_the_varied(tmp_path):
    drawn = 'k_r = { dist = "uniform", low = 20.0, high = 35.0, controllers = [2, 3, 4] }'
    fixed = 'k_r = { dist = "fixed", value = 25.0, controllers = [2, 3, 4] }\nnetwork_weight0 = 0.0'
    text = open(SMOKE).read().replace(drawn, fixed)
    config = ja.sweep.parse_sweep_config(tomllib.loads(text), "smoke.toml")
    variants = ja.variants.make_variants(config, 0)
    metrics = {f: np.zeros(config.runs, bool if f in ja.sim._metrics.FLAGS else float)
               for f in ja.Metrics._fields}  # fmt: skip
    table = ja.io.results_table(variants, metrics)
    summary = ja.io.summarize(table, config.controllers)
    path = ja.io._report.write_summary_md(str(tmp_path / "summary.md"), summary, variants)
    line = next(x for x in open(path).read().splitlines() if "Varied:" in x)
    varied = line.split("Varied: ")[1]
    assert varied.startswith("nominal_mass, nominal_gravity, torque_scale, onset, ")
    assert "; fixed: k_r = 25 (case(s) 2, 3, 4), network_weight0 = 0." in varied
    assert "k_r" not in varied.split("; fixed:")[0]
