"""Ctrl-C and SIGTERM stop a command at any moment with 130 and 143, in one line, and the
folder resumes: while JAX imports, mid-compile, twice in a row, and in multi-process mode
(where JAX's preemption notifier took SIGTERM over). The children start with SIGINT at its
default: a child of a process that ignores it would ignore it too."""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest
from helpers import TINY_SWEEP

STARTED = "sweep tiny: 1 runs"  # the config is checked: the programs compile next


# Resets SIGINT to its default, then becomes the command (exec keeps the default): a child
# would inherit an ignored SIGINT, and a preexec_fn would fork this multithreaded process.
TRAMPOLINE = "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); " \
             "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])"  # fmt: skip


def start(config, out, *extra):
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["JAXARM_COMPILE_CACHE"] = "off"  # every run compiles: the stop lands mid-compile
    argv = [sys.executable, "-c", TRAMPOLINE, "-m", "jaxarm", "sweep", str(config),
            "--out", str(out), *extra]  # fmt: skip
    return subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip


def wait_for(proc, text: str, timeout: float = 120.0) -> str:
    """stderr up to the line holding `text` (the child still running)."""
    seen = ""
    deadline = time.monotonic() + timeout
    while text not in seen:
        line = proc.stderr.readline()
        assert line and time.monotonic() < deadline, f"no {text!r} in:\n{seen}"
        seen += line
    return seen


def stopped(proc, *signals, pause: float = 0.0):
    for signum in signals:
        time.sleep(pause)
        proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    lines = [x for x in err.replace("\r", "\n").splitlines() if x.strip()]
    return proc.returncode, lines


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_SWEEP)
    return path


def assert_clean_stop(code, lines, expected, words):
    assert code == expected, lines
    # said by the command, or (past the grace period, inside a compile) by the signal thread
    assert lines and lines[-1] in (f"jaxarm sweep: {words}", f"jaxarm: {words}"), lines
    assert not [x for x in lines if "Traceback" in x or "Fatal" in x or "Exception" in x], lines


def test_ctrl_c_while_jax_imports_and_mid_compile_means_130(config, tmp_path):
    proc = start(config, tmp_path / "a")
    assert_clean_stop(*stopped(proc, signal.SIGINT, pause=0.5), 130, "interrupted")
    assert not (tmp_path / "a").exists()  # nothing checked yet, nothing made
    for pause in (1.0, 3.0):  # importing, checking the config or compiling, as it happens
        proc = start(config, tmp_path / f"at-{pause}")
        assert_clean_stop(*stopped(proc, signal.SIGINT, pause=pause), 130, "interrupted")
    proc = start(config, tmp_path / "b")
    wait_for(proc, STARTED)
    assert_clean_stop(*stopped(proc, signal.SIGINT, pause=0.5), 130, "interrupted")
    proc = start(config, tmp_path / "c")
    wait_for(proc, STARTED)
    assert_clean_stop(*stopped(proc, signal.SIGINT, signal.SIGINT, pause=0.2), 130,
                      "interrupted")  # fmt: skip


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sigterm_means_143_in_multi_process_mode_and_the_folder_resumes(config, tmp_path):
    out = tmp_path / "out"
    flags = ("--coordinator", f"127.0.0.1:{free_port()}", "--num-processes", "1",
             "--process-id", "0")  # fmt: skip
    proc = start(config, out, *flags)
    wait_for(proc, STARTED)
    assert_clean_stop(*stopped(proc, signal.SIGTERM, pause=0.5), 143, "terminated")
    again = start(config, out)  # the same sweep, one process: the folder is taken up again
    _, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert (out / "variants.csv").exists()
