"""Sweeps across processes with JAX's own runtime (`jax.distributed`, gloo CPU collectives):
two processes on the loopback address give one process's rows, and a failure in one of
them stops both, each with one line, within bounded timeouts."""

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import numpy as np
import pytest

from binscal_jax import io, units
from binscal_jax.cli import main as cli
from binscal_jax.sim import simulate
from binscal_jax.tuning import sweep, tune

ROOT = Path(__file__).resolve().parents[1]
D = units.DEG_PER_H
GRID = ["--k1", "0.2:1.0:16", "--k2", "0.003:0.05:16", "--k3", "1"]  # 256 gain sets
WINDOWS = ["--align-s", "30", "--control-s", "30", "--settle-s", "10"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), XDG_CACHE_HOME=str(tmp_path / "cache"))
    for k in [k for k in env if k.startswith(("JAX_", "SLURM_", "OMPI_"))]:
        del env[k]  # no cluster for JAX to detect: the flags say it all
    return env


def _start(cmds, env):
    return [
        subprocess.Popen(c, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for c in cmds
    ]


def _wait(procs, timeout_s=150.0):
    """(returncode, stdout, stderr) of each process. Every process is killed at `timeout_s`
    and the test fails: none may hang."""
    deadline = time.monotonic() + timeout_s
    out = []
    try:
        for p in procs:
            o, e = p.communicate(timeout=max(1.0, deadline - time.monotonic()))
            out.append((p.returncode, o.decode(), e.decode()))
    except subprocess.TimeoutExpired:
        pytest.fail(f"a process still ran after {timeout_s:g} s")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return out


def _run_together(cmds, env, timeout_s=150.0):
    """Start every command at once and wait for all (`_wait`)."""
    return _wait(_start(cmds, env), timeout_s)


@pytest.fixture(scope="module")
def bench_log(tmp_path_factory):
    """A 70 s quiet bench at 100 Hz (BINS-TEK-class errors, ~10 deg/h biases)."""
    path = tmp_path_factory.mktemp("log") / "bench.csv"
    b = simulate.bench(55.75, 37.62, 150.0, heading_deg=20.0)
    errs = simulate.bins_tek_errors(jax.random.key(7))
    t, th, dv = simulate.bench_record(b, 70.0, 100.0, errs, jax.random.key(8))
    meta = dict(latitude_deg=55.75, longitude_deg=37.62, altitude_m=150.0, heading_deg=20.0)
    io.write_imu_log(path, t, th, dv, {**meta, "sample_rate_hz": 100.0})
    return path


def _sweep_cmd(log, out, port, i, n=2, timeout_s=60):
    cmd = [sys.executable, "-m", "binscal_jax.cli", "sweep", str(log), *WINDOWS, *GRID]
    cmd += ["--out", str(out), "--coordinator", f"127.0.0.1:{port}"]
    return cmd + ["--num-processes", str(n), "--process-id", str(i), "--timeout-s", str(timeout_s)]


def test_two_processes_on_loopback_write_the_one_process_csv(tmp_path, bench_log):
    # The same command in two processes: each sweeps half the grid (128 gain sets) with the
    # one-process program, process 0 writes every row. The rows must be one process's: the
    # gain columns exactly, the biases to 1e-9 deg/h (the same arithmetic on the same
    # inputs; the CSV keeps 10 digits, so only a last-digit rounding could differ).
    one = tmp_path / "one.csv"
    assert cli.main(["sweep", str(bench_log), *WINDOWS, *GRID, "--out", str(one)]) == 0
    two = tmp_path / "out" / "two.csv"
    two.parent.mkdir()
    port = _free_port()
    res = _run_together([_sweep_cmd(bench_log, two, port, i) for i in (0, 1)], _env(tmp_path))
    for rc, out, err in res:
        assert rc == 0 and out == "" and err == "", (rc, out, err)
    a = np.genfromtxt(one, delimiter=",", names=True)
    b = np.genfromtxt(two, delimiter=",", names=True)
    assert a.shape == b.shape == (256,) and a.dtype.names == b.dtype.names
    for c in ("k1", "k2", "k3", "settle_s"):
        np.testing.assert_array_equal(b[c], a[c])
    for c in a.dtype.names[4:]:
        np.testing.assert_allclose(b[c], a[c], rtol=0, atol=1e-9, err_msg=c)
    assert len(np.unique(a["bias_x_deg_h"])) > 200  # rows that a mix-up of slices would show
    assert sorted(p.name for p in two.parent.iterdir()) == ["two.csv"]  # no temporary left


def test_a_process_that_fails_stops_every_process_with_one_line(tmp_path, bench_log):
    # Process 1 asks for a control window longer than the log: it fails on its input,
    # process 0 learns it at its first `sweep.agree` instead of waiting in the gather.
    out = tmp_path / "s.csv"
    port = _free_port()
    cmds = [_sweep_cmd(bench_log, out, port, i) for i in (0, 1)]
    cmds[1] += ["--control-s", "600"]
    (rc0, o0, e0), (rc1, o1, e1) = _run_together(cmds, _env(tmp_path))
    assert rc1 == 2 and len(e1.strip().splitlines()) == 1 and "--control-s 600" in e1, e1
    assert rc0 != 0 and len(e0.strip().splitlines()) == 1, e0
    assert "process 1 of 2 failed" in e0 and "--control-s 600" in e0, e0
    assert o0 == o1 == ""
    assert not out.exists()


def test_a_process_that_dies_stops_the_others_with_one_line_within_the_timeout(tmp_path, bench_log):
    # Process 1 joins, then dies without a word (as if killed): the runtime's heartbeats
    # find it within --timeout-s and end process 0, whose fatal report becomes one line.
    out = tmp_path / "s.csv"
    port = _free_port()
    die = textwrap.dedent(
        f"""
        import os
        from binscal_jax.tuning import sweep
        sweep.join("127.0.0.1:{port}", 2, 1, timeout_s=10)
        os._exit(9)
        """
    )
    t = time.monotonic()
    # 10 s: both must join within it (two interpreters starting at once on a loaded machine),
    # and the heartbeats find the dead one within it
    cmds = [_sweep_cmd(bench_log, out, port, 0, timeout_s=10), [sys.executable, "-c", die]]
    (rc0, o0, e0), (rc1, _, _) = _run_together(cmds, _env(tmp_path), timeout_s=120)
    assert rc1 == 9
    assert rc0 in (-signal.SIGABRT, 1, 2), rc0  # the runtime aborts it
    assert len(e0.strip().splitlines()) == 1, e0
    assert "another process died" in e0 and "stopped sending heartbeats" in e0, e0
    assert o0 == ""
    assert not out.exists()
    assert time.monotonic() - t < 100


def test_a_process_whose_peers_never_join_gives_up_with_one_line(tmp_path, bench_log):
    out = tmp_path / "s.csv"
    cmd = _sweep_cmd(bench_log, out, _free_port(), 0, timeout_s=3)
    ((rc, o, e),) = _run_together([cmd], _env(tmp_path), timeout_s=90)
    assert rc != 0 and len(e.strip().splitlines()) == 1 and "--timeout-s 3" in e, e
    assert not out.exists()


def test_distributed_without_a_cluster_is_one_clear_line(tmp_path, bench_log):
    # no SLURM / Open MPI variables (`_env` drops them): nothing for JAX to detect
    out = tmp_path / "s.csv"
    cmd = [sys.executable, "-m", "binscal_jax.cli", "sweep", str(bench_log), *WINDOWS]
    cmd += ["--out", str(out), "--distributed"]
    ((rc, o, e),) = _run_together([cmd], _env(tmp_path), timeout_s=90)
    assert rc == 2 and len(e.strip().splitlines()) == 1 and "no cluster to join" in e, e
    assert o == "" and not out.exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--coordinator", "127.0.0.1:1234"], "go together"),
        (["--coordinator", "localhost", "--num-processes", "2", "--process-id", "0"], "HOST:PORT"),
        (["--coordinator", "h:1", "--num-processes", "2", "--process-id", "2"], "--process-id"),
        (["--coordinator", "h:1", "--num-processes", "0", "--process-id", "0"], "--num-processes"),
    ],
)
def test_bad_cluster_flags_are_one_clear_line(tmp_path, capsys, bench_log, flags, message):
    out = tmp_path / "s.csv"
    assert cli.main(["sweep", str(bench_log), *WINDOWS, "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_sweep_seeds_across_two_processes_equals_one_process(tmp_path):
    # The Python API: three gain sets over two processes (two rows and one, the short slice
    # padded in the gather), common random numbers: each row is the one-process Monte Carlo
    # of its gain set. The same vmapped program on the same seeds, one gain set a batch:
    # equal to the last bit. 20 Hz: the loops (time constants of seconds) are the same, and
    # a shorter scan is a shorter test.
    setup = tune.Setup(control_s=10.0, align_s=10.0, dt=0.05)
    g = np.array([[0.5, 0.0127, 1.0], [0.4, 0.02, 2.0], [0.6, 0.03, 1.5]])
    port = _free_port()
    code = textwrap.dedent(
        f"""
        import sys, jax, numpy as np
        from binscal_jax.tuning import sweep, tune
        i = int(sys.argv[1])
        assert sweep.join("127.0.0.1:{port}", 2, i, timeout_s=60) == (i, 2)
        g = np.array({g.tolist()!r})
        e = sweep.sweep_seeds(g, 4.0, tune.Setup(control_s=10.0, align_s=10.0, dt=0.05), 3,
                              jax.random.key(0), chunk=1)
        np.save({str(tmp_path)!r} + f"/e{{i}}.npy", e)
        sweep.leave()
        """
    )
    procs = _start([[sys.executable, "-c", code, str(i)] for i in (0, 1)], _env(tmp_path))
    ref = sweep.sweep_seeds(g, 4.0, setup, 3, jax.random.key(0), chunk=1)  # meanwhile
    for rc, out, err in _wait(procs):
        assert rc == 0, (rc, out, err)
    for i in (0, 1):  # every process has every row
        np.testing.assert_array_equal(np.load(tmp_path / f"e{i}.npy"), ref)


def test_process_rows_split_the_grid_in_order():
    # one process: every row; the split itself is checked by the two-process runs above
    assert sweep.process_rows(7) == slice(0, 7)
    assert sweep.across_processes(lambda r: (np.arange(7)[r],), 7)[0].tolist() == list(range(7))
