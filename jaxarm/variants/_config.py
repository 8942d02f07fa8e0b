"""Sweep definitions: the TOML schema and its checks (the draws: `jaxarm._draws`).

A sweep is a TOML file with three tables (and optionally `[arm]` and `[path]`, see
`jaxarm.variants._scene`)::

    [sweep]                      # what to run
    controllers = [1, 2, 3, 4]   # paper cases (1 to 5)
    variants = 128               # uncertainty draws; each runs under every controller
    chunk = 64                   # runs per compiled batch (memory is bounded by it)

    [sim]                        # `SimConfig` keys; default horizon 100 s of the
    horizon = 100.0              # paper's 1000 s scenario (path_duration = 1000)

    [params]                     # one distribution per uncertain quantity
    fluid_density = { dist = "normal", mean = 1025.9, std = 5.0, low = 1000.0, high = 1050.0 }
    k_r = { dist = "uniform", low = 20.0, high = 40.0, controllers = [2, 3, 4] }

Everything is checked here, before anything compiles; every error names the key.
"""

from __future__ import annotations

import os
from typing import Any, NamedTuple

from ..base._budget import check_reference, check_sweep
from ..base._files import read_toml
from ..control._cases import CASE_NAMES, DEFINING_GAINS, paper_case
from ..sim._closed_loop import SimConfig
from ..sim._config import PAPER_DURATION
from ..sim._metrics import METRIC_COLUMNS, Metrics
from ..sim._uvms_metrics import VEHICLE_COLUMNS, UvmsMetrics
from ._distributions import KINDS, Distribution, grid_size
from ._params import PARAMS, _steps
from ._scene import Scene, parse_scene
from ._validate import controllers as _controllers
from ._validate import is_number as _is_number
from ._validate import number as _number
from ._validate import positive_int as _positive_int
from ._validate import unknown as _unknown
from ._vehicle_scene import parse_vehicle

SWEEP_KEYS = ("name", "controllers", "variants", "chunk", "plots")
SIM_KEYS = (
    "horizon",
    "step",
    "record_interval",
    "time_law",
    "path_duration",
    "divergence_bound",
    "speed_bound",
    "settle_tolerance",
    "integrator",
    "rtol",
    "atol",
    "max_evaluations",
    "control_period",
    "stability_streak",
)
SIM_TEXT_KEYS = ("time_law", "integrator")
SIM_DEFAULTS = dict(
    horizon=100.0, path_duration=PAPER_DURATION
)  # the first 100 s of the paper's run
DEFAULT_CHUNK = 64


class SweepConfig(NamedTuple):
    """A checked sweep definition.

    Attributes:
        name: label for outputs.
        controllers: paper cases to run, each under every variant.
        variants: uncertainty draws (rows = variants x controllers).
        chunk: runs per compiled batch.
        plots: write the PNG plots.
        sim: the `SimConfig` of every run (record=False).
        params: parameter name -> `Distribution`, in file order.
        scene: the arm and path (`[arm]`, `[path]`; default the paper's).
    """

    name: str
    controllers: tuple[int, ...]
    variants: int
    chunk: int
    plots: bool
    sim: SimConfig
    params: dict[str, Distribution]
    scene: Scene = Scene()

    @property
    def runs(self) -> int:
        return self.variants * len(self.controllers)

    @property
    def plant_varies(self) -> bool:
        """Whether any plant-side parameter is given (then plant and model arms differ)."""
        return any(PARAMS[name].side == "plant" for name in self.params)

    @property
    def metrics_type(self) -> type:
        """What each run reports: `Metrics`, or `UvmsMetrics` on a vehicle."""
        return Metrics if self.scene.vehicle is None else UvmsMetrics

    @property
    def metric_columns(self) -> tuple:
        """The (column, field, unit) of the tables: `METRIC_COLUMNS`, and on a vehicle its
        `VEHICLE_COLUMNS` too."""
        return METRIC_COLUMNS + (() if self.scene.vehicle is None else VEHICLE_COLUMNS)

    @property
    def vehicle_varies(self) -> bool:
        """Whether the study has a vehicle and a parameter sets any of its fields (then
        every run has a vehicle of its own)."""
        return self.scene.vehicle is not None and any(
            target.startswith("vehicle.") for name in self.params for target in PARAMS[name].targets
        )


def parse_distribution(
    name: str, spec: Any, controllers: tuple[int, ...] = tuple(CASE_NAMES)
) -> Distribution:
    """Checks one `[params]` entry (a number means fixed) against its parameter's domain.

    Args:
        name: parameter name (a key of `PARAMS`).
        spec: the TOML value: a number, or a table with `dist` and its keys.
        controllers: the sweep's controllers (a `controllers` key must be a subset).

    Returns:
        The `Distribution`.

    Raises:
        ValueError: naming `params.<name>` and what is wrong.
    """
    where = f"params.{name}"
    if name not in PARAMS:
        raise ValueError(f"unknown parameter {where!r} (known: {', '.join(PARAMS)})")
    domain = PARAMS[name].domain
    if _is_number(spec):
        spec = dict(dist="fixed", value=spec)
    if not isinstance(spec, dict):
        raise ValueError(f"{where} must be a number or a table with 'dist', got {spec!r}")
    dist = spec.get("dist")
    if dist not in KINDS:
        raise ValueError(f"{where}.dist must be one of {', '.join(KINDS)}, got {dist!r}")
    required, optional = KINDS[dist].required, KINDS[dist].optional
    _unknown(f"{where}.", spec, ("dist", *required, *optional, "controllers"))
    for key in required:
        if key not in spec:
            raise ValueError(f"{where}: dist {dist!r} needs key {key!r}")
    fields: dict[str, Any] = dict(dist=dist)
    for key in ("value", "low", "high", "mean", "std"):
        if key in spec:
            fields[key] = _number(f"{where}.{key}", spec[key])
    for key in ("values", "weights"):
        if key in spec:
            seq = spec[key]
            if not isinstance(seq, list) or not seq:
                raise ValueError(f"{where}.{key} must be a non-empty list of numbers, got {seq!r}")
            fields[key] = tuple(_number(f"{where}.{key}[{i}]", v) for i, v in enumerate(seq))
    if "controllers" in spec:
        fields["controllers"] = _controllers(f"{where}.controllers", spec["controllers"])
        extra = sorted(set(fields["controllers"]) - set(controllers))
        if extra:
            raise ValueError(f"{where}.controllers: {extra} not among sweep.controllers")
    d = Distribution(**fields)
    d.check(where, name, domain)
    check_no_redefinition(where, name, d.controllers or controllers)
    return d


def check_no_redefinition(where: str, name: str, controllers) -> None:
    """Refuses a parameter that would change a gain that defines one of `controllers`
    (K_r = η_δ = 0 make law (13) of case 1; α₁ = 1, c₃ = 0 case 2's surface; c₃ = 0 case
    3's): the runs would carry the case's label and be another controller. Sweeps, tuning
    variants and worst-case boxes all come through here.

    Raises:
        ValueError: naming the parameter, the case and the defining value.
    """
    for c in controllers:
        for gain in DEFINING_GAINS.get(c, ()):
            if f"gains.{gain}" in PARAMS[name].targets:
                value = float(getattr(paper_case(c).gains, gain))
                others = [k for k in controllers if gain not in DEFINING_GAINS.get(k, ())]
                raise ValueError(
                    f"{where} would change {gain} of case {c} ({CASE_NAMES[c]}), which is "
                    f"defined by {gain} = {value:g}; restrict it to the cases it does not "
                    f"define, e.g. controllers = {others}"
                )


def check_vehicle_params(params: dict[str, Distribution], vehicle) -> None:
    """Refuses a vehicle parameter in a study without a `[vehicle]`, and a thruster's
    parameter beyond the vehicle's thrusters, naming the parameter."""
    for name in params:
        if PARAMS[name].side != "vehicle":
            continue
        if vehicle is None:
            raise ValueError(
                f"params.{name} varies the arm's vehicle, but the config has no [vehicle] "
                "table (the arm is on a fixed base)"
            )
        count = vehicle.thruster_count
        index = thruster_index(name)
        if index is not None and index >= count:
            raise ValueError(f"params.{name}: the vehicle has {count} thrusters")


def thruster_index(name: str) -> int | None:
    """thruster3_efficiency -> 2; None for any other parameter."""
    target = PARAMS[name].targets[0]
    if not target.startswith("vehicle.thrusters."):
        return None
    return _steps(target)[-1][1]  # the path's last index, or None for every thruster


def parse_sweep_config(data: dict, source: str = "<config>") -> SweepConfig:
    """Checks a sweep definition given as a dict (the parsed TOML).

    Args:
        data: with tables `sweep` (required), `sim` and `params`.
        source: name for the default `name` and messages.

    Returns:
        The `SweepConfig`.

    Raises:
        ValueError: naming the first unknown key, bad distribution or impossible value.
    """
    _unknown("", data, ("sweep", "sim", "params", "arm", "path", "vehicle"))
    for table in data:
        if not isinstance(data[table], dict):
            raise ValueError(f"{table!r} must be a table, got {data[table]!r}")
    sweep = data.get("sweep")
    if sweep is None:
        raise ValueError("missing table [sweep] (with at least 'controllers')")
    _unknown("sweep.", sweep, SWEEP_KEYS)
    if "controllers" not in sweep:
        raise ValueError("sweep.controllers is missing: the paper cases to run, e.g. [1, 2, 4]")
    controllers = _controllers("sweep.controllers", sweep["controllers"])
    name = sweep.get("name", os.path.splitext(os.path.basename(source))[0])
    if not isinstance(name, str) or not name:
        raise ValueError(f"sweep.name must be a non-empty string, got {name!r}")
    plots = sweep.get("plots", True)
    if not isinstance(plots, bool):
        raise ValueError(f"sweep.plots must be true or false, got {plots!r}")
    chunk = _positive_int("sweep.chunk", sweep.get("chunk", DEFAULT_CHUNK))

    sim = data.get("sim", {})
    _unknown("sim.", sim, SIM_KEYS)
    for key, value in sim.items():
        if key not in SIM_TEXT_KEYS and not _is_number(value):
            raise ValueError(f"sim.{key} must be a number, got {value!r}")
    sim_config = SimConfig(**{**SIM_DEFAULTS, **sim, "record": False})
    check_reference(sim_config)

    params = {
        name_: parse_distribution(name_, spec, controllers)
        for name_, spec in data.get("params", {}).items()
    }
    grid = grid_size(params)
    if "variants" in sweep:
        variants = _positive_int("sweep.variants", sweep["variants"])
    elif grid > 1:
        variants = grid
    else:
        raise ValueError("sweep.variants is missing (it may be left out only for a grid)")
    check_sweep(variants, variants * len(controllers), len(params))
    scene = parse_scene(data, source)
    if scene.floating_base and "vehicle" not in data:
        raise ValueError(
            "arm.floating_base = true puts the arm on a free-floating body, and the config "
            "has no [vehicle]: the fixed-base loop and its controller need a fixed base; give "
            "a [vehicle] table (its water, thrusters and station keeping)"
        )
    if "vehicle" in data:
        vehicle = parse_vehicle(data["vehicle"], scene.arm(), sim_config, scene.floating_body())
        scene = scene._replace(vehicle=vehicle)
    check_vehicle_params(params, scene.vehicle)
    return SweepConfig(name, controllers, variants, chunk, plots, sim_config, params, scene)


def load_sweep_config(path: str) -> SweepConfig:
    """Reads and checks a sweep TOML file (see the module docstring for the schema).

    Args:
        path: the TOML file.

    Returns:
        The `SweepConfig`.

    Raises:
        ValueError: for a TOML syntax error or any bad key or value, naming it.
    """
    return read_toml(path, "sweep config", parse_sweep_config)


def with_overrides(
    config: SweepConfig, *, variants: int | None = None, chunk: int | None = None
) -> SweepConfig:
    """The config with another variant count or chunk size, each checked."""
    if variants is not None:
        config = config._replace(variants=_positive_int("variants", variants))
        check_sweep(config.variants, config.runs, len(config.params))
    if chunk is not None:
        config = config._replace(chunk=_positive_int("chunk", chunk))
    return config


def config_record(config: SweepConfig) -> dict:
    """What decides the results (not name, chunk or plots), as plain JSON data."""
    scene = config.scene.record()
    return dict(
        **({} if scene is None else dict(scene=scene)),  # the paper's: as it always was
        controllers=list(config.controllers),
        variants=config.variants,
        sim={k: getattr(config.sim, k) for k in SIM_KEYS},
        params={
            name: {
                k: (list(v) if isinstance(v, tuple) else v)
                for k, v in d._asdict().items()
                if v is not None
            }
            for name, d in config.params.items()
        },  # fmt: skip
    )
