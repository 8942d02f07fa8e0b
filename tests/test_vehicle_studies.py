"""The studies on the arm's vehicle: a `[vehicle]` config swept from the command line is
each variant run alone on a vehicle built by hand (the parameters reach the hull, the
thrusters and the water); bad vehicles are refused in one line with exit 2 before anything
compiles or any folder is made; a worst-case search climbs the vehicle's box (long tier).
"""

import os

import jax
import numpy as np
import pytest

import jaxarm as ja
import jaxarm.vehicle as jv
from jaxarm.cli import main

# 0.3 s of case 4 on the work-class vehicle, two variants: one with thruster 5 failed, one
# healthy (a grid), each with its own added mass, centre of buoyancy and current.
VEHICLE_SWEEP = """
[sweep]
name = "on-vehicle"
controllers = [4]
variants = 2
chunk = 2
plots = false

[sim]
horizon = 0.3
step = 0.005

[vehicle]
hull = "work-class"

[params]
vehicle_added_mass = { dist = "uniform", low = 0.7, high = 1.3 }
vehicle_buoyancy_offset_z = { dist = "uniform", low = -0.05, high = 0.05 }
thruster5_efficiency = { dist = "grid", values = [0.0, 1.0] }
current_speed = { dist = "uniform", low = 0.2, high = 0.5 }
"""


@pytest.fixture(scope="module")
def vehicle_sweep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("vehicle")
    config = folder / "on-vehicle.toml"
    config.write_text(VEHICLE_SWEEP)
    code = main(["sweep", str(config), "--out", str(folder / "out"), "--seed", "3"])
    return code, folder / "out"


def _by_hand(row, arm, reference):
    """The variant's plant, vehicle and gains built from the library's pieces directly (the
    trim at the path's first sample, where the arm starts)."""
    vehicle = jv.make_vehicle(
        jv.heavy_vehicle_for_paper_arm(), thrusters=jv.heavy_vehicle_thrusters()
    )
    vehicle = ja.sim.trimmed_vehicle(arm, vehicle, reference.q[0])
    gains = ja.sim.station_gains_for(arm, vehicle)  # designed for the nominal vehicle
    hull = vehicle.hull
    moved = hull.center_of_buoyancy + np.array([0.0, 0.0, row["vehicle_buoyancy_offset_z"]])
    hull = hull._replace(added_mass=hull.added_mass * row["vehicle_added_mass"],
                         center_of_buoyancy=moved)  # fmt: skip
    efficiency = np.ones(8)
    efficiency[4] = row["thruster5_efficiency"]
    thrusters = vehicle.thrusters._replace(efficiency=efficiency)
    plant = arm.replace(current_speed=row["current_speed"], current_heading=0.0)
    return plant, vehicle._replace(hull=hull, thrusters=thrusters), gains


def test_a_vehicle_sweep_is_each_variant_alone_on_a_vehicle_built_by_hand(vehicle_sweep):
    code, out = vehicle_sweep
    assert code == 0
    table = ja.io.read_variants_csv(str(out / "variants.csv"))
    assert table["thruster5_efficiency"].tolist() == [0.0, 1.0]
    assert not table["diverged"].any() and not table["integration_limit"].any()
    assert "rides on the work-class vehicle" in (out / "summary.md").read_text()
    config = ja.variants.load_sweep_config(str(out.parent / "on-vehicle.toml"))
    arm = ja.paper_arm()
    reference = ja.make_reference(arm, config.sim)
    rows = [{k: v[i] for k, v in table.items()} for i in range(2)]
    built = [_by_hand(row, arm, reference) for row in rows]
    plants, vehicles, _ = (
        jax.tree.map(lambda *xs: np.stack(xs), *part) for part in zip(*built, strict=True)
    )
    gains = built[0][2]  # designed for the nominal vehicle: the same for both
    cases = ja.stack([ja.paper_case(4)] * 2)
    # the sweep's own compiled program (the chunk runner: vmap(simulate_uvms) on the
    # devices), run on these inputs instead of the sweep's
    chunk = ja.sweep.prepare_chunk(ja.variants.make_variants(config, seed=3), [0, 1], reference,
                                   size=2)  # fmt: skip
    still = arm.replace(current_speed=0.0, current_heading=0.0)  # the model's: still water
    mine = (plants, cases, reference, vehicles, gains, still)
    placed = jax.tree.map(lambda x, like: jax.device_put(x, like.sharding), mine, chunk.args)
    alone = jax.device_get(chunk.fn(*placed))
    columns = ja.METRIC_COLUMNS + ja.sim.VEHICLE_COLUMNS
    for column, field, _ in columns:
        np.testing.assert_allclose(table[column], np.asarray(getattr(alone, field)), rtol=1e-9,
                                   atol=1e-12, err_msg=column)  # fmt: skip
    # the failed thruster shows: the vehicle's thrusts differ, so do its offsets
    assert table["vehicle_offset_max"][0] != table["vehicle_offset_max"][1]


BAD_VEHICLES = [
    ('[vehicle]\nhull_overrides = { mass = -10.0 }', "Hull.mass must be positive"),
    ('[vehicle]\nhull_overrides = { added_mass = [1, 1, 1, 1, 1, -5] }',
     "not symmetric positive semi-definite"),
    ("[vehicle]\nthrusters = { direction = [[1, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0], "
     "[1, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0]] }", "cannot produce force along y"),
    ('[vehicle]\nhull = "submarine"', "vehicle.hull must be one of work-class, bluerov2-heavy"),
    ('[vehicle]\narm_model = "fixed"', "vehicle.arm_model must be one of fixed-base"),
    ('[vehicle]\n[sim]\nintegrator = "bosh3"', "a [vehicle] study runs RK4 at a fixed step"),
    ("[params]\nvehicle_damping = 1.2", "params.vehicle_damping varies the arm's vehicle"),
    ("[vehicle]\n[params]\nthruster9_efficiency = 0.5", "unknown parameter"),
    ("[vehicle]\n[params]\nthruster2_efficiency = 1.5", "params.thruster2_efficiency"),
]  # fmt: skip


@pytest.mark.parametrize("text, named", BAD_VEHICLES)
def test_a_bad_vehicle_is_refused_in_one_line_before_anything_compiles(text, named, tmp_path,
                                                                       capsys):  # fmt: skip
    config = tmp_path / "bad.toml"
    config.write_text(f"[sweep]\ncontrollers = [4]\nvariants = 2\n{text}\n")
    out = tmp_path / "out"
    code = main(["sweep", str(config), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and named in err, err
    # one line: the command line reports every program it compiles or loads on stderr
    assert len(err.strip().splitlines()) == 1, err
    assert not os.path.exists(out)


def test_the_shipped_vehicle_config_loads_and_draws():
    config = ja.variants.load_sweep_config(os.path.join(os.path.dirname(__file__), "..",
                                                        "sweeps", "vehicle.toml"))  # fmt: skip
    assert config.scene.vehicle is not None and config.vehicle_varies
    samples = ja.variants.sample_variants(config, 0)
    assert set(samples["thruster5_efficiency"]) <= {0.0, 1.0}


def test_a_floating_base_needs_a_vehicle_and_gives_it_its_body(tmp_path, capsys):
    """`[arm] floating_base = true` without `[vehicle]` (a floating base under the fixed-base
    loop and controller) is refused in one line, exit 2, nothing compiled; with one, the
    URDF's root link is the vehicle's dry body."""
    from test_urdf_arms import PANDA, robot_file
    from test_your_arm import sweep_text

    arm = ja.load_urdf(robot_file(PANDA[0]), tip=PANDA[1])
    text = sweep_text(arm).replace(
        'tip = "panda_link8"', 'tip = "panda_link8"\nfloating_base = true'
    )
    config = tmp_path / "floating.toml"
    config.write_text(text)
    code = main(["sweep", str(config), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "arm.floating_base = true" in err and "no [vehicle]" in err, err
    assert len(err.strip().splitlines()) == 1 and not os.path.exists(tmp_path / "out")
    config.write_text(text + '\n[vehicle]\nhull = "bluerov2-heavy"\ntrim = false\n')
    loaded = ja.variants.load_sweep_config(str(config))
    _, body = ja.load_urdf(robot_file(PANDA[0]), tip=PANDA[1], floating_base=True)
    vehicle = loaded.scene.vehicle_for(loaded.scene.arm())
    np.testing.assert_array_equal(vehicle.hull.mass, body.mass)
    np.testing.assert_array_equal(vehicle.hull.inertia, body.inertia)
    np.testing.assert_array_equal(vehicle.hull.center_of_gravity, body.com)
    np.testing.assert_array_equal(vehicle.hull.added_mass, jv.bluerov2_heavy().added_mass)


# 0.3 s of case 4 on the work-class vehicle, for the worst case and the tuning (long tier:
# each compiles the whole loop's gradient, about two minutes here)
VEHICLE_BOX = (
    VEHICLE_SWEEP.replace('name = "on-vehicle"', 'name = "vehicle-box"')
    .replace("chunk = 2\nplots = false\n", "")
    .split("vehicle_buoyancy_offset_z")[0]
    + 'current_speed = { dist = "uniform", low = 0.2, high = 0.5 }\n'
)  # the sweep's settings, two continuous parameters


@pytest.mark.long
def test_a_worst_case_search_climbs_the_vehicles_box_from_the_command_line(tmp_path, capsys):
    config = tmp_path / "vehicle-box.toml"
    config.write_text(VEHICLE_BOX)
    out = tmp_path / "worst"
    code = main(["worst-case", str(config), "--cases", "4", "--metric", "e_t", "--starts", "2",
                 "--iterations", "2", "--out", str(out), "--no-traces"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    rows = ja.io.read_variants_csv(str(out / "worst_cases.csv"))
    worst = int(np.argmax(rows["metric_printed"]))
    point = {name: float(rows[name][worst]) for name in ("vehicle_added_mass", "current_speed")}
    assert 0.7 <= point["vehicle_added_mass"] <= 1.3 and 0.2 <= point["current_speed"] <= 0.5
    # the worst point, swept alone (the sweep's chunk runner, not the search's programs),
    # gives the metric the search reports
    fixed = (
        VEHICLE_BOX.split("[params]")[0]
        + "[params]\n"
        + "".join(f"{name} = {value!r}\n" for name, value in point.items())
    )
    config.write_text(fixed.replace("variants = 2", "variants = 1\nchunk = 1\nplots = false"))
    assert main(["sweep", str(config), "--out", str(tmp_path / "alone")]) == 0
    alone = ja.io.read_variants_csv(str(tmp_path / "alone" / "variants.csv"))
    np.testing.assert_allclose(alone["E_t"][0], rows["metric_printed"][worst], rtol=1e-9)


@pytest.mark.long
def test_tuning_both_controllers_on_the_vehicle_from_the_command_line(tmp_path, capsys):
    (tmp_path / "variants.toml").write_text(VEHICLE_BOX)
    tune = tmp_path / "tune.toml"
    tune.write_text(
        '[tune]\ncontroller = 4\ngains = ["c1", "k_r", "station_kp", "station_kd"]\n'
        "iterations = 2\nlearning_rate = 0.05\ntrain_variants = 2\nheldout_variants = 2\n"
        'horizon = 0.3\nheldout_horizon = 0.3\nvariants = "variants.toml"\n'
    )
    out = tmp_path / "tuned"
    assert main(["tune", str(tune), "--out", str(out)]) == 0, capsys.readouterr().err
    tuned = ja.tuning.load_gains(str(out / "gains.json"))
    assert tuned.station is not None and set(tuned.station) == {"kp", "ki", "kd", "integral_limit"}
    config = ja.variants.load_sweep_config(str(tmp_path / "variants.toml"))
    designed = ja.variants.make_variants(config).station_gains
    assert not np.allclose(tuned.station["kp"], designed.kp)  # tuned: moved
    np.testing.assert_array_equal(tuned.station["ki"], designed.ki)  # not tuned: kept
    # a sweep with those gains runs the tuned station keeper
    with_gains = ja.variants.make_variants(config, gains=tuned)
    np.testing.assert_array_equal(with_gains.station_gains.kp, tuned.station["kp"])


def test_tuned_station_gains_decide_a_vehicle_sweep_and_its_identity(tmp_path):
    """A gains file's station gains run the vehicle's station keeper and enter the sweep's
    manifest: a folder swept with other station gains is another sweep, not resumed."""
    from jaxarm.control import TunedGains
    from jaxarm.io._store import sweep_id
    from jaxarm.sweep._sweep import _manifest

    config = tmp_path / "on-vehicle.toml"
    config.write_text(VEHICLE_SWEEP)
    sweep = ja.variants.load_sweep_config(str(config))
    designed = ja.variants.make_variants(sweep).station_gains
    ids = set()
    for factor in (1.0, 1.5):
        station = {k: (np.asarray(v) * factor).tolist() for k, v in designed._asdict().items()}
        variants = ja.variants.make_variants(sweep, gains=TunedGains(4, {"c1": 9.0}, station))
        np.testing.assert_array_equal(variants.station_gains.kp, designed.kp * factor)
        ids.add(sweep_id(_manifest(variants)))
    assert len(ids) == 2
