"""The closed loop on an arm that is not the paper's: the Franka Panda (7 joints) from
example-robot-data's URDF, in water, on a path of its own."""

import pathlib
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_urdf_arms import PANDA, robot_file

import jaxarm as ja
from jaxarm.variants._config import config_record

pytest.importorskip("pinocchio")  # example-robot-data comes with the same test extra

# A ready pose (elbow bent, tool down) and a path from it: 10 cm straight, then a
# tangent quarter circle of 5 cm radius, in 3 s.
READY = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
HORIZON = 3.0
# K_r scaled to the arm: the paper's 30 N m s/rad acts on a smallest inertia of about
# 0.13 kg m^2; the Panda's is 0.005, so K_r ≈ 30 × 0.005 / 0.13 ≈ 1 keeps K_r h / λ_min
# where it is on the paper's arm.
K_R = 1.0


@pytest.fixture(scope="module")
def panda_loop():
    bodies = {
        f"panda_link{i}": [ja.Cylinder((0, 0, -0.05), (0, 0, 0.05), 0.1)] for i in range(1, 8)
    }
    arm = ja.load_urdf(robot_file(PANDA[0]), tip=PANDA[1], cylinders=bodies, dtype=jnp.float64)
    pose = np.asarray(ja.forward_kinematics(arm, jnp.asarray(READY)))
    start, rotation = pose[:3, 3], pose[:3, :3]
    corner = start + [0.1, 0.0, 0.0]
    path = ja.make_path(
        [("line", start, corner), ("arc", corner + [0, 0.05, 0], corner, (0, 0, 1), np.pi / 2)],
        dtype=jnp.float64,
    )
    config = ja.SimConfig(horizon=HORIZON, path_duration=HORIZON, step=0.0025)
    reference = ja.make_reference(
        arm, config, path, rotation=rotation, initial_position=start,
        initial_guess_deg=np.degrees(READY),
    )  # fmt: skip
    case = ja.paper_case(4, num_joints=7, dtype=jnp.float64, k_r=K_R)
    # The paper's F_ext of 30-50 N is for its 10 m arm; this one meets only the water.
    disturbance = case.disturbance._replace(force_amplitude=jnp.zeros(3))
    # Ŵ(0) = 0.2 gives the paper's network a start-up torque of about 1 N m a joint, a
    # small push on its arm and a large one on this: start it silent and let it adapt.
    case = case._replace(disturbance=disturbance, weight0=jnp.asarray(0.0))

    def run(k_r, current_speed):
        """The plant in a current along x; the controller's model in still water."""
        tuned = case._replace(gains=case.gains._replace(k_r=k_r))
        plant = arm.replace(current_speed=current_speed, current_heading=0.0)
        return ja.simulate(plant, tuned, reference, config)

    return arm, run


def test_a_seven_joint_arm_tracks_its_own_path_in_currents(panda_loop):
    arm, run = panda_loop
    speeds = jnp.asarray([0.0, 0.25, 0.5])  # m/s
    out = jax.jit(jax.vmap(run, in_axes=(None, 0)))(jnp.asarray(K_R), speeds)
    error = np.linalg.norm(np.asarray(out.records.position - out.records.desired), axis=-1)
    assert not np.any(out.metrics.diverged) and not np.any(out.metrics.integration_limit)
    # The tool starts on the path, so what is left is tracking. In still water: 0.25 mm,
    # 0.25 % of the path's 10 cm line (the paper's E_t on its 22 m path is 7 mm, 0.03 %);
    # measured 0.09 mm.
    assert error[0].max() < 2.5e-4, error.max(axis=1)
    # In a current its model does not know, the controller meets a drag of about 1 N m a
    # joint with K_r = 1: it is rejected as the network adapts, within 1 cm at 0.5 m/s
    # (measured 4 mm), and more current is more error.
    assert error.max() < 1e-2, error.max(axis=1)
    e_t = np.asarray(out.metrics.e_t)
    assert e_t[0] < e_t[1] < e_t[2], e_t


@pytest.mark.long  # the paper's arm's gradients are checked in the default suite
def test_the_loss_gradient_on_a_seven_joint_arm_matches_central_differences(panda_loop):
    _, run = panda_loop
    base = jnp.asarray([K_R, 0.5])  # a controller gain and the plant's current, m/s
    loss = lambda p: run(p[0], p[1]).metrics.e_t
    gradient = np.asarray(jax.jit(jax.grad(loss))(base))
    # Steps of 1e-5 (relative): a larger one (1e-4) meets the loop's non-smooth corners
    # (the sig(x)^α terms near 0) and errs by 1 %; rounding stays below 1e-7 here.
    step = 1e-5 * np.abs(np.asarray(base))
    probes = jnp.asarray(np.concatenate([base + np.diag(step), base - np.diag(step)]))
    losses = np.asarray(jax.jit(jax.vmap(loss))(probes))
    central = (losses[:2] - losses[2:]) / (2 * step)
    assert np.all(np.abs(gradient) > 0), gradient
    np.testing.assert_allclose(gradient, central, rtol=1e-4)


SWEEP = """
[sweep]
controllers = [4]
variants = 3
chunk = 4

[sim]
horizon = 1.0
path_duration = 3.0
step = 0.0025
divergence_bound = 0.05

[arm]
urdf = "{urdf}"
tip = "panda_link8"
cylinders = {{ {bodies} }}

[path]
segments = [
  {{ line = {{ start = {start}, end = {corner} }} }},
  {arc},
]
rotation = {rotation}
initial_guess_deg = {guess}

[params]
current_speed = {{ dist = "uniform", low = 0.0, high = 1.5 }}
k_r = {K_R}
network_weight0 = 0.0
force_scale = 0.0
"""


def sweep_text(arm) -> str:
    pose = np.asarray(ja.forward_kinematics(arm, jnp.asarray(READY)))
    start = pose[:3, 3]
    corner, centre = start + [0.1, 0, 0], start + [0.1, 0.05, 0]
    body = "[{ start = [0, 0, -0.05], end = [0, 0, 0.05], diameter = 0.1 }]"
    vector = lambda v: "[" + ", ".join(f"{float(x):.17g}" for x in v) + "]"
    return SWEEP.format(
        urdf=robot_file(PANDA[0]), bodies=", ".join(f"panda_link{i} = {body}" for i in range(1, 8)),
        start=vector(start), corner=vector(corner),
        arc=f"{{ arc = {{ centre = {vector(centre)}, start = {vector(corner)}, "
        "normal = [0, 0, 1], sweep = 1.5707963267948966 } }",
        rotation="[" + ", ".join(vector(row) for row in pose[:3, :3]) + "]",
        guess=vector(np.degrees(READY)), K_R=K_R,
    )  # fmt: skip


def test_a_sweep_config_names_an_arm_and_a_path_of_its_own(panda_loop, tmp_path):
    """The sweep of a 7-joint arm in a drawn current, each run equal to the same run alone."""
    arm, _ = panda_loop
    text = sweep_text(arm)
    config = ja.sweep.parse_sweep_config(tomllib.loads(text), str(tmp_path / "panda.toml"))
    assert config.scene.arm().num_joints == 7
    result = ja.sweep.run_sweep(config, str(tmp_path / "out"), seed=3, plots=False,
                                progress=False)  # fmt: skip
    assert result.complete and not np.any(result.table["diverged"])
    speeds = np.asarray(result.table["current_speed"])
    assert len(set(speeds.tolist())) == 3
    # One of them alone: the plant in its current, the controller's model in still water.
    sim = config.sim
    reference = config.scene.reference(config.scene.arm(), sim)
    case = ja.paper_case(4, num_joints=7, k_r=K_R)
    case = case._replace(
        weight0=jnp.asarray(0.0),
        disturbance=case.disturbance._replace(force=jnp.zeros(3), force_amplitude=jnp.zeros(3)),
    )
    nominal = config.scene.arm().replace(current_speed=0.0, current_heading=0.0)
    plant = nominal.replace(current_speed=float(speeds[1]))
    alone = ja.simulate_jit(plant, case, reference, sim, nominal)
    np.testing.assert_allclose(result.table["E_t"][1], alone.metrics.e_t, rtol=1e-9)
    # The record names the arm file by content: another URDF is another sweep.
    record = config_record(config)["scene"]
    assert record["urdf_sha256"] == config.scene.urdf_sha256 and len(record["segments"]) == 2


BAD_TABLES = [
    ('tip = "panda_link8"', 'tip = "panda_finger"', "arm.urdf: URDF has no link 'panda_finger'"),
    ("[path]", "[nopath]", "unknown key 'nopath'"),
    ("sweep = 1.5707963267948966", "sweep = 0", "path.segments: path segment 1 has zero length"),
    ("diameter = 0.1", "diameter = -0.1", r"panda_link1\[0\].diameter must be positive"),
    ("rotation = [", "rotation = [[1, 0, 0], ", "path.rotation must be 3 rows"),
    ("initial_guess_deg", "initial_guess", "unknown key path.'initial_guess'"),
]


@pytest.mark.parametrize("old, new, message", BAD_TABLES)
def test_a_bad_arm_or_path_table_is_refused_naming_the_key(panda_loop, tmp_path, old, new, message):
    text = sweep_text(panda_loop[0])
    assert old in text
    with pytest.raises(ValueError, match=message):
        ja.sweep.parse_sweep_config(tomllib.loads(text.replace(old, new, 1)), "p.toml")


def test_an_arm_without_a_path_is_refused(panda_loop):
    text = sweep_text(panda_loop[0])
    text = text[: text.index("[path]")] + text[text.index("[params]") :]
    with pytest.raises(ValueError, match=r"needs a \[path\]"):
        ja.sweep.parse_sweep_config(tomllib.loads(text), "p.toml")


def test_the_guides_sweep_config_reads_and_reaches_its_path(tmp_path):
    """docs/your-arm.md's TOML, with the URDF where example-robot-data has it."""
    guide = (pathlib.Path(__file__).parent.parent / "docs" / "your-arm.md").read_text()
    text = guide.split("```toml\n")[1].split("```")[0]
    text = text.replace('urdf = "panda.urdf"', f'urdf = "{robot_file(PANDA[0])}"')
    text = (
        "[sweep]\ncontrollers = [4]\nvariants = 2\n[sim]\nhorizon = 0.5\npath_duration = 3.0\n"
        + text
    )
    config = ja.sweep.parse_sweep_config(tomllib.loads(text), str(tmp_path / "guide.toml"))
    arm = config.scene.arm(jnp.float64)
    reference = config.scene.reference(arm, config.sim)  # raises if the path is out of reach
    np.testing.assert_allclose(reference.position[0], [0.35, 0.0, 0.55], atol=1e-12)
    assert arm.cylinder_link == (3,)  # panda_link4 is the arm's fourth link


@pytest.mark.parametrize("command", ["sweep", "worst-case"])
def test_the_cli_refuses_a_bad_arm_table_in_one_line(panda_loop, tmp_path, capsys, command):
    from jaxarm.cli import main

    text = sweep_text(panda_loop[0]).replace('tip = "panda_link8"', 'tip = "panda_leftfinger"')
    config = tmp_path / "bad.toml"
    config.write_text(text)
    code = main([command, str(config), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"jaxarm {command}: error: "), err
    assert "joint 'panda_finger_joint1' on the chain is prismatic" in err
    assert not (tmp_path / "out").exists()


TUNE = """
[tune]
variants = "panda.toml"
controller = 4
gains = ["k_r", "c1"]
iterations = 1
train_variants = 2
heldout_variants = 2
horizon = 0.5
heldout_horizon = 1.0
"""


def tune_files(arm, folder):
    (folder / "panda.toml").write_text(sweep_text(arm))
    (folder / "tune.toml").write_text(TUNE)
    return str(folder / "tune.toml")


def test_tuning_draws_its_variants_on_the_configs_arm_and_path(panda_loop, tmp_path):
    """The tuning loss rolls out the variants config's arm along its path: the same
    reference as a sweep of it, the same plants, each run what it gives alone."""
    tc = ja.tuning.load_tune_config(tune_files(panda_loop[0], tmp_path))
    scene = tc.sweep.scene
    assert not scene.is_paper and tc.sweep.sim.path_duration == 3.0
    config = ja.tuning.tuning_config(tc.horizon, tc.sweep.sim.path_duration)
    problem = ja.tuning.tuning_problem(tc, 2, 0, config)
    nominal = scene.arm(jnp.float64).replace(current_speed=0.0, current_heading=0.0)
    jax.tree.map(np.testing.assert_array_equal, problem.reference,
                 scene.reference(nominal, config))  # fmt: skip
    assert problem.cases.dilation0.shape[-2] == 7 and problem.arm.batch_shape == (2,)
    raw = ja.tuning.gains_to_raw(jax.tree.map(lambda x: x[0], problem.cases.gains), tc.gains)
    metrics = jax.jit(ja.tuning.batch_metrics, static_argnums=2)(raw, problem, config)
    one = lambda tree: jax.tree.map(lambda x: x[1], tree)
    alone = ja.simulate_jit(one(problem.arm), one(problem.cases), problem.reference, config,
                            problem.model_arm)  # fmt: skip
    np.testing.assert_allclose(metrics.e_t[1], alone.metrics.e_t, rtol=1e-9)


def test_a_tune_config_whose_variants_have_a_bad_arm_is_refused_when_read(panda_loop, tmp_path):
    config = tune_files(panda_loop[0], tmp_path)
    variants = tmp_path / "panda.toml"
    variants.write_text(variants.read_text().replace('"panda_link8"', '"panda_finger"'))
    message = r"tune\.variants: .*panda\.toml: arm\.urdf: URDF has no link"
    with pytest.raises(ValueError, match=message) as err:
        ja.tuning.load_tune_config(config)
    assert "\n" not in str(err.value)


@pytest.mark.long
def test_jaxarm_tune_runs_on_an_arm_and_path_of_its_own(panda_loop, tmp_path, capsys):
    from jaxarm.cli import main

    config = tune_files(panda_loop[0], tmp_path)
    code = main(["tune", config, "--out", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().err
    gains = ja.tuning.load_gains(str(tmp_path / "out" / "gains.json"))
    tuned = gains.gains  # every gain of the case; the two tuned ones moved from their start
    assert gains.controller == 4 and tuned["k_r"] != K_R and tuned["c1"] != 9.0
    assert np.isfinite(tuned["k_r"]) and np.isfinite(tuned["c1"]) and tuned["k_r"] > 0
    assert (tmp_path / "out" / "report.md").is_file()
