"""The gains file `jaxarm tune` writes and `jaxarm sweep --gains` and `jaxarm reproduce
--gains` read: gains.json, {"controller": k, "tuned": [...], "gains": {name: value}} and, for
gains tuned on a vehicle, "station_gains": {kp, ki, kd, integral_limit}."""

from __future__ import annotations

import json

import numpy as np

from ..base._files import read_file
from ..control._cases import SAME_CONTROLLER, Gains, TunedGains, gains_for, paper_case
from ..control._station_keeping import PIDGains, make_pid_gains
from ..io._store import write_text
from ..variants._validate import controller, is_number
from ..variants._validate import number as number_
from ._station import VehicleGains, station_dict


def gains_dict(gains: Gains, names=None) -> dict:
    """Gain name -> value as plain lists and floats (for JSON)."""
    names = names or Gains._fields
    return {n: np.asarray(getattr(gains, n)).tolist() for n in names}


def save_gains(path: str, gains: Gains | VehicleGains, controller: int, names) -> str:
    """Writes gains.json atomically: {"controller": k, "tuned": [...], "gains": {name: value}}
    (and for a `VehicleGains`, "station_gains": {kp, ki, kd, integral_limit})."""
    if isinstance(gains, VehicleGains):
        record = dict(controller=controller, tuned=list(names), gains=gains_dict(gains.arm),
                      station_gains=station_dict(gains.station))  # fmt: skip
        return write_text(path, json.dumps(record, indent=2))
    record = dict(controller=controller, tuned=list(names), gains=gains_dict(gains))
    return write_text(path, json.dumps(record, indent=2))


def _station_gains(where: str, table) -> dict:
    """The station keeper's gains of a gains file, checked as `make_pid_gains` checks them."""
    fields = PIDGains._fields
    if not isinstance(table, dict) or set(table) != set(fields):
        raise ValueError(f"{where} must hold {', '.join(fields)}, got {table!r}")
    values = {}
    for name in fields:
        row = table[name]
        if not isinstance(row, list) or len(row) != 6 or not all(is_number(v) for v in row):
            raise ValueError(f"{where}.{name} must be a list of 6 numbers, got {row!r}")
        values[name] = tuple(float(v) for v in row)
    make_pid_gains(**values)  # the signs and the clamp
    return values


def load_gains(path: str) -> TunedGains:
    """gains.json written by `jaxarm tune`: the controller and its Table 2 gains, checked.

    Args:
        path: the file.

    Returns:
        `TunedGains`.

    Raises:
        ValueError: naming the file and what is wrong (missing, not JSON, no
            controller, a gain that is not a finite number or is out of its range).
    """
    data = read_file(path, "gains file (JSON)", json.load, errors=(json.JSONDecodeError,))
    if not isinstance(data, dict) or not isinstance(data.get("gains"), dict):
        raise ValueError(
            f'{path}: a gains file is {{"controller": k, "gains": {{name: value}}}} '
            f"(as `jaxarm tune` writes it), got {type(data).__name__}"
        )
    try:
        number = controller(f"{path}: controller", data.get("controller"))
        gains = {}
        for name, value in data["gains"].items():
            where = f"{path}: gains.{name}"
            if name == "force_gain":
                if not isinstance(value, list) or len(value) != 3:
                    raise ValueError(f"{where} must be a list of 3 numbers, got {value!r}")
                gains[name] = tuple(number_(f"{where}[{i}]", v) for i, v in enumerate(value))
            else:
                gains[name] = number_(where, value)
        station = None
        if "station_gains" in data:
            station = _station_gains(f"{path}: station_gains", data["station_gains"])
        tuned = TunedGains(number, gains, station)
        for case in SAME_CONTROLLER[number]:  # every case it reaches, checked as built
            paper_case(case, **gains_for(case, tuned))
    except ValueError as err:
        message = str(err)
        raise ValueError(message if message.startswith(path) else f"{path}: {message}") from None
    return tuned
