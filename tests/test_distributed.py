"""Several processes, one sweep: two processes on this machine (jax.distributed over
localhost, gloo collectives, 2 fake CPU devices each) against one process.

The sweep is sweeps/smoke.toml with its link diameter pinned to a grid of 0.192 m (a plant
past RK4's stability at 0.01 s, whose runs are re-run at a quarter step) and 0.2 m, so the
layouts must agree on the confirmed runs too.

Each test starts real `jaxarm sweep` processes, which compile with the suite's XLA flags
(LLVM -O0, inherited from tests/conftest.py).
"""

import os
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

import jaxarm as ja

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMOKE = os.path.join(ROOT, "sweeps", "smoke.toml")
SIZE = ["--variants", "2", "--chunk", "4"]  # 8 runs in 2 chunks
PARAMETERS = ("variant", "controller", "diverged", *ja.sweep.load_sweep_config(SMOKE).params)
THIN = 'link_diameter = { dist = "grid", values = [0.192, 0.2] }'


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    """smoke.toml with the thin-link variant pinned (see the module docstring)."""
    text = open(SMOKE).read()
    line = next(x for x in text.splitlines() if x.startswith("link_diameter"))
    path = tmp_path_factory.mktemp("config") / "thin.toml"
    path.write_text(text.replace(line, THIN))
    return str(path)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def sweep(out, config, *extra, devices=2, process=None, port=None, count=2) -> subprocess.Popen:
    argv = [sys.executable, "-m", "jaxarm", "sweep", config, *SIZE, "--out", str(out), *extra]
    if process is not None:
        argv += ["--coordinator", f"localhost:{port}", "--num-processes", str(count),
                 "--process-id", str(process), "--coordinator-timeout", "60"]  # fmt: skip
    # the suite's flags (LLVM -O0: short runs), and the device count
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={devices}"
    env = dict(os.environ, XLA_FLAGS=flags)
    return subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)  # fmt: skip


def pair(out, config, *extra, seeds=("0", "0")):
    port = free_port()
    return [
        sweep(out, config, "--seed", seed, *extra, process=i, port=port)
        for i, seed in enumerate(seeds)
    ]


def finish(processes, timeout=600):
    outputs = [p.communicate(timeout=timeout)[0] for p in processes]
    return [p.returncode for p in processes], outputs


@pytest.fixture(scope="module")
def one_process(tmp_path_factory, config):
    out = tmp_path_factory.mktemp("one") / "sweep"
    codes, outputs = finish([sweep(out, config)])
    assert codes == [0], outputs[0]
    table = ja.io.read_variants_csv(str(out / "variants.csv"))
    assert sorted(set(np.asarray(table["link_diameter"]).tolist())) == [0.192, 0.2]
    return table


def assert_same_table(table, expected):
    assert list(table) == list(expected)
    for name in table:
        if name in PARAMETERS:
            np.testing.assert_array_equal(table[name], expected[name], err_msg=name)
        else:
            np.testing.assert_allclose(table[name], expected[name], rtol=1e-12, atol=0,
                                       err_msg=name)  # fmt: skip


@pytest.mark.long  # 80 s of the default run's 10-minute budget; the default tier keeps
# multi-process mode's interruption and resume (tests/test_interrupt.py), the refusal of a
# process that disagrees (below) and the sharded sweep in one process (tests/test_sweep.py)
def test_two_processes_equal_one_also_after_a_kill(tmp_path, one_process, config):
    # Both chunks come from pairs of processes: the first from a pair killed right after
    # writing it, the second from the pair restarted on the same folder, which must
    # compute only what is missing and end with the one-process table.
    out = tmp_path / "sweep"
    processes = pair(out, config)
    chunks = out / "chunks"
    deadline = time.monotonic() + 600
    while not (chunks.is_dir() and any(chunks.glob("runs-*.npz"))):  # not a .tmp- file
        assert time.monotonic() < deadline and all(p.poll() is None for p in processes)
        time.sleep(0.02)
    processes[1].kill()  # one process dies after the first chunk file; then the other
    processes[0].kill()
    for p in processes:
        p.communicate()
    files = sorted(chunks.glob("runs-*.npz"))
    for extra in files[1:]:  # in case the second chunk landed before the kill
        extra.unlink()
    (out / "variants.csv").unlink(missing_ok=True)
    codes, outputs = finish(pair(out, config))
    assert codes == [0, 0], outputs
    assert "4 runs computed" in outputs[0] and "4 read back" in outputs[0]
    assert_same_table(ja.io.read_variants_csv(str(out / "variants.csv")), one_process)


def test_a_process_with_another_seed_is_refused_by_both(tmp_path, config):
    codes, outputs = finish(pair(tmp_path / "sweep", config, seeds=("0", "1")))
    assert codes == [2, 2], outputs
    for text in outputs:
        # Gloo's C++ log shares the pipe and may split a line around ours, so search the
        # text, not its lines: the error is one write, hence contiguous.
        errors = re.findall(r"jaxarm sweep: error: (.*)", text)
        assert len(errors) == 1 and errors[0].startswith("process(es) [1] "), text
        assert "Traceback" not in text
    assert not (tmp_path / "sweep").exists()


@pytest.mark.long  # sharding over 8 devices in one process: tests/test_sweep.py, in-process
def test_eight_devices_equal_two(tmp_path, one_process, config):
    """The same sweep sharded over 8 fake devices in one process: the runs past RK4's
    stability at 0.01 s (the 0.192 m plant, case 1) were re-run at a quarter step and
    agree with the 2-device table as every other run does."""
    out = tmp_path / "sweep"
    codes, outputs = finish([sweep(out, config, devices=8)])
    assert codes == [0], outputs[0]
    table = ja.io.read_variants_csv(str(out / "variants.csv"))
    assert np.asarray(table["integration_limit"]).any()  # the confirmation ran
    assert_same_table(table, one_process)
