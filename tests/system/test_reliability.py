"""Issue #25: what an independent attack found, one regression case each.

Every case asserts the exit code, the one located line (``FILE:LINE:COL: ...`` or
``FILE: ...``), that nothing was written, that no user file was touched, and its time and
memory bound. The cheap ones run in this process through the Typer app; those that need a
real process (a resource limit, a signal, a closed pipe, a concurrent writer) run
``python -m odinc`` under ``resource.setrlimit`` (CPU seconds and address space) in a
subprocess (the slowest of them beside the other tests:
``@pytest.mark.beside``, tests/conftest.py). Device nodes need root (``os.mknod``); those
cases skip, saying so, otherwise.
docs/reliability.md lists which promise each case tests.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import PAPER, ROOT, unwrapped
from typer.testing import CliRunner

from odinc.cli.app import app

runner = CliRunner()
EX1 = PAPER / "example1-surge.yaml"
FULL = ROOT / "missions" / "bulb" / "full-survey.yaml"
FRONT_ARC = ROOT / "missions" / "bulb" / "strategy1-front-arc.yaml"
LOCATED = re.compile(r"^[^\s:][^:\n]*(?::\d+:\d+)?: \S")
HEAD = "odinc: 1\nname: m\nvehicle: odin\n"
ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="device nodes (os.mknod) need root")

#: Bounds of the subprocess cases: CPU seconds (the whole interpreter, start-up included)
#: and address space. Hang and runaway guards with a margin for a loaded machine, not
#: performance figures (benchmarks/bench_refusal.py measures those).
CPU_S = 20
ADDRESS_SPACE_B = 1 << 30


def _invoke(*args) -> object:
    return runner.invoke(app, [str(a) for a in args])


def _one_located_line(r, code: int, pattern: str) -> None:
    """Exit ``code``, exactly one stderr line (a long one continued on indented lines, as
    odinc fits them to 100 columns), located, matching ``pattern``, no traceback."""
    stderr = unwrapped(r.stderr)
    assert r.exit_code == code, (r.exit_code, r.stdout[-2000:], stderr[-2000:])
    lines = stderr.splitlines()
    assert len(lines) == 1 and LOCATED.match(lines[0]), stderr
    assert re.search(pattern, stderr), stderr
    assert "Traceback" not in stderr + r.stdout and "internal error" not in stderr


def _limits(cpu_s: int = CPU_S, address_space_b: int = ADDRESS_SPACE_B):
    def apply() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_CPU, (cpu_s, cpu_s))
        resource.setrlimit(resource.RLIMIT_AS, (address_space_b, address_space_b))

    return apply


class Ran:
    """A finished subprocess: exit code, stdout, stderr, wall time and its peak memory."""

    def __init__(self, code: int, stdout: str, stderr: str, wall_s: float, peak_mb: float):
        self.exit_code, self.stdout, self.stderr = code, stdout, stderr
        self.wall_s, self.peak_mb = wall_s, peak_mb


#: Python run at the end of every subprocess: its own peak memory (KiB) into the
#: file named by ODINC_TEST_RUSAGE. VmHWM of /proc/self/status belongs to the address space
#: the exec made. ru_maxrss does not: Linux carries the forking process's peak over the exec, so
#: in a full suite every child "peaked" at pytest's 340 MB.
_REPORT_PEAK = textwrap.dedent("""
    import atexit, os, resource
    def _peak():
        try:
            with open('/proc/self/status') as status:
                kb = next(int(line.split()[1]) for line in status if line.startswith('VmHWM:'))
        except (OSError, StopIteration):
            kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        with open(os.environ['ODINC_TEST_RUSAGE'], 'w') as fh:
            fh.write(str(kb))
    atexit.register(_peak)
""")


def _odinc(*args, cpu_s: int = CPU_S, address_space_b: int = ADDRESS_SPACE_B, stdout=None,
           preamble: str = "") -> Ran:
    """``odinc ARGS`` in a new interpreter under the resource limits (``preamble``: Python
    run first, to inject a delay); its peak memory as the process itself measured it."""
    import tempfile

    with tempfile.NamedTemporaryFile("r", suffix=".rusage") as peak_file:
        code = (_REPORT_PEAK + preamble + "\nimport sys\nsys.argv = ['odinc'] + "
                + repr([str(a) for a in args]) + "\nfrom odinc.cli.app import main\nmain()\n")
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", code], stdout=stdout or subprocess.PIPE,
                              stderr=subprocess.PIPE, preexec_fn=_limits(cpu_s, address_space_b),
                              env={**os.environ, "ODINC_TEST_RUSAGE": peak_file.name},
                              timeout=10 * cpu_s, check=False)
        wall = time.perf_counter() - start
        text = Path(peak_file.name).read_text()
    peak = int(text) / 1024 if text else float("nan")
    return Ran(proc.returncode, (proc.stdout or b"").decode(), proc.stderr.decode(), wall, peak)


def _tree(directory: Path) -> dict[str, tuple[int, bytes | None]]:
    """Every entry of ``directory``: name -> (file type, bytes of a regular file)."""
    out = {}
    for p in sorted(directory.iterdir()):
        mode = os.lstat(p).st_mode
        out[p.name] = (stat.S_IFMT(mode), p.read_bytes() if stat.S_ISREG(mode) else None)
    return out


def _special(path: Path, kind: str) -> None:
    if kind == "fifo":
        os.mkfifo(path)
    else:  # the null device's numbers, as the issue's `mknod node.png c 1 3`
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))


def _whole_set(out: Path, name: str) -> dict[str, str]:
    """The outputs of NAME's manifest with their digests; asserts that each file in the
    directory has the digest the manifest lists (a mixed or partial set fails here)."""
    manifest = json.loads((out / f"{name}.manifest.json").read_text())
    for rel, entry in manifest["outputs"].items():
        assert hashlib.sha256((out / rel).read_bytes()).hexdigest() == entry["sha256"], rel
    return {rel: entry["sha256"] for rel, entry in manifest["outputs"].items()}


# --- 1. never replace what is not a regular file ---------------------------------------------
KINDS = ["fifo", pytest.param("device", marks=ROOT_ONLY)]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("command", [
    ["table", EX1, "--plot", "OUT.png"],
    ["plan", FRONT_ARC, "--method", "impulse", "--coverage-plot", "OUT.png"],
    ["compile", FRONT_ARC, "--method", "impulse", "-o", "DIR", "--coverage-plot", "OUT.png"],
    ["plan", EX1, "--plot", "OUT.png"],
    ["simulate", EX1, "--csv", "OUT.png"],
    ["simulate", EX1, "--plot", "OUT.png"],
], ids=["table-plot", "plan-coverage-plot", "compile-coverage-plot", "plan-plot", "simulate-csv",
        "simulate-plot"])
def test_an_output_that_is_a_fifo_or_a_device_is_refused_and_left_alone(tmp_path, kind, command):
    """The issue's `mknod node.png c 1 3; odinc table ... --plot node.png` (exit 0, the node
    became a PNG; as root `--coverage-plot /dev/full` replaced the system's /dev/full): now
    exit 2 at once, one line naming it, the node still a node, nothing else written."""
    node = tmp_path / "OUT.png"
    _special(node, kind)
    before = _tree(tmp_path)
    start = time.perf_counter()
    r = _invoke(*[str(node) if a == "OUT.png" else tmp_path / "dir" if a == "DIR" else a for a in command])
    elapsed = time.perf_counter() - start
    what = "a FIFO" if kind == "fifo" else "a character device"
    _one_located_line(r, 2, rf"OUT.png.*is {what}, not a regular file")
    assert _tree(tmp_path) == before
    assert elapsed < 10.0  # refused before the work (a hang guard; the refusal is immediate)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("ext", ["upload.csv", "thrusters.csv", "plan.json", "manifest.json"])
def test_an_output_set_member_that_is_not_a_regular_file_stops_the_whole_set(tmp_path, kind, ext):
    out = tmp_path / "out"
    out.mkdir()
    _special(out / f"example1-surge.{ext}", kind)
    (out / "example1-surge.upload.csv").exists() or (out / "example1-surge.upload.csv").write_text("old\n")
    before = _tree(out)
    r = _invoke("compile", EX1, "-o", out, "--method", "impulse")
    _one_located_line(r, 2, rf"example1-surge.{ext}: -o: is a (FIFO|character device), not a regular file")
    assert _tree(out) == before


@ROOT_ONLY
def test_an_output_that_is_a_device_is_refused_before_the_compile(tmp_path):
    """Found by the 10 000-mutant campaign: a device node at one output's name was refused
    only when the set was written, after 36 s of compiling a mutant. Now it is refused right
    after the mission is read: the full survey (several seconds of CPU to compile) under a
    3 s CPU limit, exit 2, one line, the node untouched."""
    out = tmp_path / "out"
    out.mkdir()
    _special(out / "full-survey.plan.json", "device")
    before = _tree(out)
    r = _odinc("compile", ROOT / "missions" / "bulb" / "full-survey.yaml", "-o", out, cpu_s=3)
    _one_located_line(r, 2, r"full-survey.plan.json: -o: is a character device, not a regular file")
    assert _tree(out) == before


def test_a_socket_and_a_directory_are_refused_too(tmp_path):
    import socket

    sock_path = tmp_path / "s.png"
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(sock_path))
        r = _invoke("table", EX1, "--plot", sock_path)
        _one_located_line(r, 2, r"s.png is a socket, not a regular file")
    (tmp_path / "d.png").mkdir()
    r = _invoke("table", EX1, "--plot", tmp_path / "d.png")
    _one_located_line(r, 2, r"d.png is a directory, not a regular file")


@pytest.mark.parametrize("command", [["plan", FRONT_ARC], ["compile", FRONT_ARC, "-o", "DIR"]])
def test_the_coverage_plot_must_end_in_png(tmp_path, command):
    r = _invoke(*[tmp_path / "out" if a == "DIR" else a for a in command],
                "--method", "impulse", "--coverage-plot", tmp_path / "coverage.jpg")
    _one_located_line(r, 2, r"^odinc: --coverage-plot: expected a file name ending in .png")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_stale_cleanup_removes_only_odincs_marked_files_of_dead_processes(tmp_path):
    """Any `.X.<8 characters>.tmp` older than 5 minutes in -o DIR was removed, e.g. a user's
    `.thesis.20240101.tmp`. Now only `.NAME.odinc-PID-TOKEN.tmp` whose PID no longer runs."""
    out = tmp_path / "out"
    out.mkdir()
    gone = subprocess.Popen(["true"])
    gone.wait()
    old_s = time.time() - 3600
    users = [".thesis.20240101.tmp", ".example1-surge.plan.json.abcd1234.tmp", "notes.tmp",
             f".x.odinc-{os.getpid()}-0123456789abcdef.tmp"]  # a live process's
    for name in users:
        (out / name).write_text("mine\n")
        os.utime(out / name, (old_s, old_s))
    stale = out / f".example1-surge.upload.csv.odinc-{gone.pid}-0123456789abcdef.tmp"
    stale.write_text("a killed run's\n")
    os.utime(stale, (old_s, old_s))
    r = _invoke("compile", EX1, "-o", out, "--method", "impulse")
    assert r.exit_code == 0, r.stderr
    assert not stale.exists()
    assert all((out / name).read_text() == "mine\n" for name in users)


# --- 2. all or nothing under concurrency and signals -----------------------------------------
#: Python run before odinc in the subprocess: every os.replace (the renames into place)
#: waits DELAY_S first, so a second writer or a signal lands between two renames.
SLOW_RENAMES = textwrap.dedent("""
    import os, time
    _replace = os.replace
    def _slow(src, dst, **kw):
        if '.odinc-' in str(src):
            open(os.environ['ODINC_TEST_READY'], 'a').close()
            time.sleep(float(os.environ['ODINC_TEST_DELAY_S']))
        return _replace(src, dst, **kw)
    os.replace = _slow
""")


def _variant(tmp_path: Path, duration_s: float) -> Path:
    """example1-surge with another duration: the same name, other bytes in every output."""
    path = tmp_path / f"v{duration_s:g}" / "example1-surge.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(EX1.read_text().replace("duration_s: 30", f"duration_s: {duration_s:g}"))
    return path


def _spawn(tmp_path, mission: Path, out: Path, delay_s: float, tag: str) -> tuple[subprocess.Popen, Path]:
    ready = tmp_path / f"ready-{tag}"
    env = {**os.environ, "ODINC_TEST_DELAY_S": str(delay_s), "ODINC_TEST_READY": str(ready)}
    code = (SLOW_RENAMES + "\nimport sys\nsys.argv = ['odinc', 'compile', " + repr(str(mission))
            + ", '-o', " + repr(str(out)) + ", '--method', 'impulse']\nfrom odinc.cli.app import main\nmain()\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env, preexec_fn=_limits())  # noqa: PLW1509
    return proc, ready


def _wait_for(path: Path, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "the writer never reached its renames"
        time.sleep(0.01)


def _two_compiles(directory: Path):
    """The subprocesses of the test below (beside the other tests): A's renames slowed, B
    started while A holds the lock. Their exit codes and stderr, the directory and B's file."""
    out = directory / "out"
    a, b = _variant(directory, 30), _variant(directory, 40)
    slow, ready = _spawn(directory, a, out, 0.5, "a")
    _wait_for(ready, slow)  # A holds the lock, between its renames
    fast, _ = _spawn(directory, b, out, 0.0, "b")
    ran = []
    for proc in (slow, fast):
        _, err = proc.communicate(timeout=120)
        ran.append((proc.returncode, err.decode()))
    return out, b, ran


@pytest.mark.beside(job=_two_compiles)  # two subprocesses, mostly asleep: beside the tests
def test_two_compiles_into_one_directory_leave_one_whole_set(beside, tmp_path):
    """The issue's strace case: one process's renames slowed (1.5 s each), a second compile
    of the same name into the same -o DIR meanwhile: they left a mixed set and `verify`
    failed. Now the second waits for the first's lock, then writes its own whole set."""
    out, b, ran = beside
    for code, err in ran:
        assert code == 0, err
    digests = _whole_set(out, "example1-surge")
    expected = _invoke("compile", b, "-o", tmp_path / "b-alone", "--method", "impulse")
    assert expected.exit_code == 0, expected.stderr
    # B wrote last (it waited for A): the directory holds B's set, byte for byte.
    assert digests == _whole_set(tmp_path / "b-alone", "example1-surge")
    assert not [p for p in out.iterdir() if ".odinc-" in p.name]


def _sigterm_at(after_renames: int):
    """The subprocesses of a case of the test below: the old set compiled, then a compile of
    a new one whose renames are slowed, SIGTERM after ``after_renames`` of them. The
    directory, the old set's digests, the exit code and stderr of the one signalled."""
    def job(directory: Path):
        out = directory / "out"
        old = subprocess.run([sys.executable, "-m", "odinc", "compile", str(_variant(directory, 30)),
                              "-o", str(out), "--method", "impulse"], capture_output=True,
                             timeout=120, check=False)
        assert old.returncode == 0, old.stderr.decode()
        old_set = _whole_set(out, "example1-surge")
        proc, ready = _spawn(directory, _variant(directory, 40), out, 0.3, "n")
        _wait_for(ready, proc)
        time.sleep(0.3 * after_renames + 0.1)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        return out, old_set, proc.returncode, err.decode()

    return job


@pytest.mark.parametrize("after_renames", [
    pytest.param(k, marks=pytest.mark.beside(job=_sigterm_at(k))) for k in range(4)])
def test_sigterm_at_any_rename_leaves_the_old_set_or_the_new_one(beside, after_renames):
    """SIGTERM between two renames left the new thrusters.csv beside the old upload.csv.
    Now the renames run with SIGTERM held back: whenever it comes, the directory holds the
    old set or the new one, whole, and no temporary file. (The subprocesses, mostly asleep,
    run beside the other tests.)"""
    out, old_set, code, err = beside
    assert code in (0, 128 + signal.SIGTERM), err
    now = _whole_set(out, "example1-surge")
    assert now in (old_set, _whole_set(out, "example1-surge"))
    assert now != old_set or code == 128 + signal.SIGTERM
    assert not [p for p in out.iterdir() if ".odinc-" in p.name]


def test_sigterm_while_the_files_are_written_leaves_the_old_set(tmp_path):
    out = tmp_path / "out"
    assert _invoke("compile", EX1, "-o", out, "--method", "impulse").exit_code == 0
    before = _tree(out)
    code = textwrap.dedent("""
        import os, signal
        import odinc.report.atomic as files
        _write = files._write_one
        def _killed(fd, content):
            _write(fd, content)
            os.kill(os.getpid(), signal.SIGTERM)  # after the first temporary file
        files._write_one = _killed
    """)
    r = _odinc("compile", _variant(tmp_path, 40), "-o", out, "--method", "impulse", preamble=code)
    assert r.exit_code == 128 + signal.SIGTERM, r.stderr
    assert r.stderr.strip() == "odinc: terminated by SIGTERM"
    assert _tree(out) == before


# --- 3. the environment's failures: exit 4 ------------------------------------------------------
def test_stdout_on_a_full_device_is_exit_4_naming_stdout():
    """`check ... > /dev/full` was exit 3, "internal error"."""
    with open("/dev/full", "w") as full:
        r = _odinc("check", EX1, stdout=full)
    assert r.exit_code == 4, r.stderr
    assert r.stderr.splitlines() == [
        "odinc: the environment failed: cannot write stdout: No space left on device"]


def test_a_broken_pipe_on_stdout_ends_quietly_with_exit_0(tmp_path):
    """`table ... | head -c1` was exit 1 ("cannot be flown"). The reader left: odinc ends
    with no message and exit 0 (docs/reliability.md says why 0)."""
    code = ("import sys\nsys.argv = ['odinc', 'table', " + repr(str(FULL)) + ", '--method', 'impulse']\n"
            "from odinc.cli.app import main\nmain()\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, preexec_fn=_limits())  # noqa: PLW1509
    assert proc.stdout is not None and proc.stdout.read(1)
    proc.stdout.close()
    err = proc.stderr.read() if proc.stderr else b""
    proc.wait(timeout=120)
    assert proc.returncode == 0 and err == b"", err.decode()


#: A 3 m surge in 3 s: ODIN's thrusters saturate (exit 1 with --method impulse).
SATURATING = ("odinc: 1\nvehicle: odin\nstart: {position_m: [0, 0, 2]}\n"
              "legs:\n  - {kind: translate, delta_m: [3, 0, 0], duration_s: 3}\n")


def _with_a_reader_gone(stream: str, *args, cwd: Path) -> int:
    """The exit status of ``odinc ARGS`` whose ``stream`` ("stdout" or "stderr") is a pipe
    that nobody reads any more (its reading end closed before the start: the first write
    finds it broken, as after `| head -1` or `2>&1 | true`); the other stream discarded."""
    read, write = os.pipe()
    os.close(read)
    try:
        streams = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, stream: write}
        code = ("import sys\nsys.argv = ['odinc'] + " + repr([str(a) for a in args])
                + "\nfrom odinc.cli.app import main\nmain()\n")
        return subprocess.run([sys.executable, "-c", code], cwd=cwd, stdin=subprocess.DEVNULL,
                              timeout=120, check=False, **streams).returncode
    finally:
        os.close(write)


@pytest.mark.parametrize("unbuffered", [False, True])
def test_stderr_on_a_full_device_is_exit_4(tmp_path, unbuffered):
    """`odinc table nope.yaml 2>/dev/full` ended with 120 (the error line left in stderr's
    buffer failed again at the interpreter's exit); with PYTHONUNBUFFERED the replaced
    stderr once swallowed the failure (exit 2). The environment failed: exit 4."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    code = "import sys\nsys.argv = ['odinc', 'table', 'nope.yaml']\nfrom odinc.cli.app import main\nmain()\n"
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=full, env=env, timeout=60,
                              check=False)
    assert proc.returncode == 4


def test_a_reader_that_left_never_changes_the_exit_code(tmp_path):
    """A broken pipe on stderr or stdout was caught as stdout's and ended with exit 0: a
    refused compile whose errors went to a closed pipe (`2>&1 | true`) read as a success,
    with nothing written; an invalid mission's check likewise; and `check ... | head -1`
    lost the verdict of the missions after the first line. The command now goes on without
    the stream and exits as it would have (docs/reliability.md)."""
    (tmp_path / "sat.yaml").write_text(SATURATING)
    (tmp_path / "bad.yaml").write_text("odinc: 1\nvehicle: odin\nlegs: []\n")
    assert _with_a_reader_gone("stderr", "compile", "sat.yaml", "--method", "impulse", "-o",
                               "out", cwd=tmp_path) == 1
    assert not (tmp_path / "out").exists()
    assert _with_a_reader_gone("stderr", "check", "bad.yaml", cwd=tmp_path) == 2
    assert _with_a_reader_gone("stdout", "check", "sat.yaml", EX1, "--method", "impulse",
                               cwd=tmp_path) == 1
    assert _with_a_reader_gone("stdout", "check", EX1, "bad.yaml", cwd=tmp_path) == 2
    assert _with_a_reader_gone("stdout", "check", EX1, cwd=tmp_path) == 0


@pytest.mark.parametrize("limit_mb", [100, 150, 170, 200])
def test_an_address_space_limit_is_exit_4_never_interrupted_nor_3(tmp_path, limit_mb):
    """`ulimit -v 200000`: exit 3 MemoryError "please report it"; `ulimit -v 150000`: exit
    130 "interrupted" (numpy's import tripped the SIGINT handler); lower, OpenBLAS ended
    the process itself with exit 1. Now each limit compiles or fails with exit 4, one line."""
    r = _odinc("compile", PAPER / "strategy2-top-survey.yaml", "-o", tmp_path / "out",
               address_space_b=limit_mb << 20)
    assert r.exit_code in (0, 4), (r.exit_code, r.stderr)
    assert "interrupted" not in r.stderr and "internal error" not in r.stderr
    if r.exit_code == 4:
        assert len(r.stderr.splitlines()) == 1 and r.stderr.startswith("odinc: the environment failed: ")
        assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_out_of_memory_while_compiling_is_exit_4(monkeypatch, tmp_path):
    from odinc.compiler import pipeline

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(pipeline, "discretise", exhausted)
    r = _invoke("compile", EX1, "-o", tmp_path / "out")
    _one_located_line(r, 4, r"^odinc: the environment failed: out of memory")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("errno_name, text", [("ENOSPC", "No space left on device"),
                                              ("EROFS", "Read-only file system"),
                                              ("EACCES", "Permission denied")])
def test_a_full_or_read_only_target_is_exit_4_naming_the_file(monkeypatch, tmp_path, errno_name, text):
    """A disk that fills while the outputs are written, a read-only file system, a
    directory the user may not write (root writes any, so the errors are injected where
    the temporary files are created): exit 4, one line naming the file, nothing left."""
    import errno

    from odinc.report import atomic as files

    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    before = _tree(out)
    real_create, calls = files._create, []

    def failing(target):
        calls.append(target)
        if len(calls) == 2:  # the second output: the first is written already
            code = getattr(errno, errno_name)
            raise OSError(code, os.strerror(code), str(target))
        return real_create(target)

    monkeypatch.setattr(files, "_create", failing)
    r = _invoke("compile", EX1, "-o", out, "--method", "impulse")
    _one_located_line(r, 4, rf"example1-surge.thrusters.csv: the environment failed: cannot write it: {text}")
    assert _tree(out) == before


# --- 4. physical floors: subnormals are exit 2, located -----------------------------------------
FLOORS = [  # (id, mission text, the number below the floor, what the message allows)
    ("spacing-5e-324", "legs: [{kind: side-transects, spacing_m: 5e-324}]", r"spacing_m: 5e-324 .* >= 0.001"),
    ("spacing-1e-307", "legs: [{kind: side-transects, spacing_m: 1e-307}]", r"spacing_m: 1e-307 .* >= 0.001"),
    ("survey-spacing", "legs: [{kind: bulb-survey, spacing_m: 5e-324}]", r"spacing_m: .* >= 0.001"),
    ("turn-rate", "legs: [{kind: bulb-survey, turn_rate_deg_s: 5e-324}]", r"turn_rate_deg_s: .* >= 0.1"),
    ("speed", "legs: [{kind: bulb-survey, speed_m_s: 1e-307}]", r"speed_m_s: .* >= 0.001"),
    ("turn-s", "legs: [{kind: bulb-survey, turn_s: 5e-324}]", r"turn_s: .* >= 0.01"),
    ("fov", "camera: {fov_deg: [5e-324, 40]}\nlegs: [{kind: hold, duration_s: 2}]", r"fov_deg\[0\]: .* >= 1.0"),
    ("range", "camera: {range_m: [0, 5e-324]}\nlegs: [{kind: hold, duration_s: 2}]", r"range_m\[1\]: .* >= 0.001"),
    ("ramp-1e-15", "discretise: {ramp_s: 1e-15}\nlegs: [{kind: hold, duration_s: 2}]", r"ramp_s: 1e-15 .* >= 0.01"),
    ("ramp-1e-300", "discretise: {ramp_s: 1e-300}\nlegs: [{kind: hold, duration_s: 2}]", r"ramp_s: .* >= 0.01"),
    ("rate", "discretise: {sample_rate_hz: 5e-324}\nlegs: [{kind: hold, duration_s: 2}]", r"sample_rate_hz: .* >= 0.1"),
    ("plateau", "discretise: {max_plateau_s: 1e-16}\nlegs: [{kind: hold, duration_s: 2}]", r"max_plateau_s: .* >= 0.1"),
]


@pytest.mark.parametrize("case", FLOORS, ids=[c[0] for c in FLOORS])
def test_numbers_below_their_physical_floor_are_exit_2_located(tmp_path, case):
    """Subnormal spacings gave OverflowError or "int too large", a 5e-324 turn rate
    ZeroDivisionError, a 5e-324 FOV ValueError, a 1e-15 ramp "knot times must increase
    strictly": each now exit 2 at its value, saying the floor."""
    _, body, pattern = case
    text = HEAD + "bulb: full_scale\nstart: {position_m: [-6, 0, 1.5]}\n" + body + "\n"
    number = re.search(r"\d(?:\.\d+)?e-\d+", body).group(0)
    at = text.index(number)
    line, col = text.count("\n", 0, at) + 1, at - text.rfind("\n", 0, at)
    path = tmp_path / "m.yaml"
    path.write_text(text)
    for command in ("check", "compile"):
        r = _invoke(command, path, "-o", tmp_path / "out") if command == "compile" else _invoke(command, path)
        _one_located_line(r, 2, rf"m.yaml:{line}:{col}: .*{pattern}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.yaml"]


def test_a_weight_below_its_floor_is_exit_2_located(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("odinc: 1\nname: m\nvehicle: {preset: odin, weight_n: 5e-324}\n"
                    "legs: [{kind: hold, duration_s: 2}]\n")
    _one_located_line(_invoke("check", path), 2, r"m.yaml:3:35: vehicle.weight_n: 5e-324 .* >= 0.01")


def test_a_stiff_yaw_pd_is_refused_at_the_ceiling_the_inertia_allows(tmp_path):
    """`--yaw-pd 0,100000` (inside the accepted range) gave OverflowError and two numpy
    RuntimeWarnings; `100000,100000` at 89° pitch ran 51 s. The ceiling from ODIN's yaw
    inertia and the integrator's stable step (odinc.integrate.controls.yaw_pd_gain_ceilings):
    k_d 337.5, k_p 19 911."""
    path = tmp_path / "m.yaml"
    path.write_text(EX1.read_text().replace("attitude_deg: [0, 0, 0]", "attitude_deg: [0, -30, 0]"))
    for gains, pattern in (("0,100000", r"kd 100000 is over 337.5 N m s/rad"),
                           ("100000,10", r"kp 100000 is over 1.991e\+04 N m/rad")):
        r = _invoke("simulate", path, "--yaw-pd", gains, "--yaw-offset-deg", "20")
        refusal = unwrapped(r.stderr).splitlines()  # one line: no deprecation notice before it
        assert r.exit_code == 2 and len(refusal) == 1, r.stderr
        assert re.fullmatch(rf"odinc: --yaw-pd: {pattern}, the ceiling for a yaw inertia of "
                            r"5.72 kg m2", refusal[0]), r.stderr
        assert len(refusal[0]) <= 100 and "Traceback" not in r.stderr
    r = _invoke("simulate", path, "--yaw-pd", "19000,300", "--yaw-offset-deg", "20", "--format", "json")
    # At the ceiling: no warning and no overflow, only the option's deprecation notice.
    assert r.exit_code == 0 and unwrapped(r.stderr).startswith("odinc: --yaw-pd is deprecated"), r.stderr
    assert len(unwrapped(r.stderr).splitlines()) == 1, r.stderr


def test_the_yaw_pd_near_vertical_pitch_costs_a_few_times_the_open_loop(tmp_path):
    """At 89° pitch a 20-run Monte Carlo with `--yaw-pd 10,5` took 12-15 s of CPU against
    1.7 s without (issue #25). The evaluations of the dynamics (the cost, whatever the
    machine's load): with the smooth fades at most 8 times the open loop's, was 24 times."""
    path = tmp_path / "m.yaml"
    path.write_text((PAPER / "strategy2-top-survey.yaml").read_text().replace(
        "attitude_deg: [0, -20, 0]", "attitude_deg: [0, 89, 0]"))

    def evaluations(*pd: str) -> int:
        r = _invoke("simulate", path, "--monte-carlo", "20", "--seed", "1", "--format", "json", *pd)
        assert r.exit_code == 0, r.stderr
        return json.loads(r.stdout)["monte_carlo"]["integrator"]["rhs_evaluations"]

    assert evaluations("--yaw-pd", "10,5") < 8 * evaluations()


# --- 5. costs bounded before work ---------------------------------------------------------------
def test_a_12_hour_hold_is_refused_for_shooting_at_once_and_a_1_hour_one_is_not(tmp_path):
    """A 12 h hold with the default shooting fit ran at 4.1 GB after 110 s. Now refused
    before any flight of the fit, one located line, within a second or two of CPU (the
    subprocess's limits: 20 s of CPU, 1 GiB): a leg fitted by shooting lasts at most
    MAX_FIT_LEG_S (4 h; odinc.compiler.shooting.cost). A 1 h hold is within the bound
    (tests/system/test_shooting_cost.py compiles one within its time and memory)."""
    from odinc.compiler.shooting.cost import MAX_FIT_LEG_S

    path = tmp_path / "m.yaml"
    path.write_text(HEAD + "legs:\n  - {kind: hold, duration_s: 43200}\n"
                    "  - {kind: translate, delta_m: [1, 0, 0], duration_s: 10}\n")
    r = _odinc("compile", path, "-o", tmp_path / "out")
    assert r.exit_code == 2, r.stderr
    lines = unwrapped(r.stderr).splitlines()
    assert len(lines) == 1 and LOCATED.match(lines[0]), r.stderr
    assert re.fullmatch(r".*m.yaml:\d+:\d+: discretise.method: shooting: .*hold \(legs\[0\]\) "
                        r"lasts 43200 s; .*", lines[0]), r.stderr
    assert not (tmp_path / "out").exists()
    assert r.peak_mb < 200
    assert 3600.0 < MAX_FIT_LEG_S < 43200.0


def test_a_parallel_of_thousands_of_sequential_members_is_refused_before_sampling(tmp_path):
    """Found by the 10 000-mutant campaign (an alias repeated 2000 times in the sequence of
    Strategy One's parallel): every flow's time law is evaluated at every sample of its leg,
    so 2001 flows over 62 000 samples went to 24 GB and the OOM killer. The summing is now
    sliced (memory bounded) and a plan over MAX_FLOW_SAMPLES flow samples is refused after
    planning, located at the leg, before anything is sampled."""
    from odinc.compiler.pipeline import MAX_FLOW_SAMPLES

    members = "".join("      - *out\n      - *back\n" for _ in range(1000))
    path = tmp_path / "m.yaml"
    path.write_text(HEAD + "legs:\n  - kind: parallel\n    legs:\n"
                    "    - {kind: translate, delta_m: [0, 0, 2.5], duration_s: 6.2}\n"
                    "    - kind: sequence\n      legs:\n"
                    "      - &out {kind: translate, delta_m: [-0.5, 0, 0], duration_s: 3.1}\n"
                    "      - &back {kind: translate, delta_m: [0.5, 0, 0], duration_s: 3.1}\n"
                    + members)
    r = _odinc("compile", path, "-o", tmp_path / "out")
    _one_located_line(r, 2, r"m.yaml:5:5: legs\[0\]: .*2003 flows .* at most 10 million")
    assert not (tmp_path / "out").exists()
    assert r.peak_mb < 300
    assert 2003 * 6206 * 10 > MAX_FLOW_SAMPLES


def _check_5000_invalid_survey_legs(directory: Path) -> tuple[Ran, Path]:
    legs = "".join("  - {kind: side-transects, spacing_m: -1}\n" for _ in range(5000))
    path = directory / "m.yaml"
    path.write_text(HEAD + "bulb: full_scale\nstart: {position_m: [-6, 0, 1.5]}\nlegs:\n" + legs)
    return _odinc("check", path), path


@pytest.mark.beside(job=_check_5000_invalid_survey_legs)  # under 1 s of CPU, beside the tests
def test_5000_invalid_survey_legs_are_refused_in_at_most_50_lines(beside):
    """5.5 s and 15 000 stderr lines. Now at most 50 lines on the terminal: the first
    problems (49 of them where each fits on a line; 24 where a long path continues each on a
    second) and one '... and N more'."""
    r, path = beside
    assert r.exit_code == 2 and len(r.stderr.splitlines()) <= 50, r.stderr[-3000:]
    lines = unwrapped(r.stderr).splitlines()  # the messages (a long path continues them)
    assert all(LOCATED.match(line) for line in lines)
    assert lines[0].startswith(f"{path}:7:39: legs[0].spacing_m: -1 is out of range")
    shown = len(lines) - 1
    assert shown >= 24  # each message on at most two lines
    assert lines[-1] == f"odinc: ... and {5000 - shown} more lines not shown (fix the ones above first)"
    assert r.peak_mb < 300


def _saturating_tiny_legs(directory: Path, count: int) -> Path:
    legs = "".join("  - {kind: translate, delta_m: [0.05, 0, 0], duration_s: 0.01}\n"
                   for _ in range(count))
    path = directory / "m.yaml"
    path.write_text(HEAD + "discretise: {method: impulse, sample_rate_hz: 100}\nlegs:\n" + legs)
    return path


def _check_1500_saturating_tiny_legs(directory: Path) -> Ran:
    return _odinc("check", _saturating_tiny_legs(directory, 1500), cpu_s=60)


@pytest.mark.beside(job=_check_1500_saturating_tiny_legs)  # 2 s of CPU: beside the other tests
def test_1500_saturating_tiny_legs_are_reported_in_at_most_50_bounded_lines(beside):
    """The same `check` of 5000 such legs printed 40 001 stderr lines, one of them naming
    all 5000 legs (1500 here). Its memory is linear in the saturated
    entries (about 150 bytes each at the peak: 5000 legs, 3.66 million entries, measured
    629 and 647 MB; 1500 legs 235 MB): bounded by the sample limit, not constant."""
    r = beside
    lines = r.stderr.splitlines()
    assert r.exit_code == 1 and 1 < len(lines) <= 50, r.stderr[-3000:]
    assert all(LOCATED.match(line) and len(line) < 400
               for line in unwrapped(r.stderr).splitlines()), r.stderr[-3000:]
    assert "1497 more legs" in unwrapped(r.stderr)
    assert r.peak_mb < 400


def _compile_200_saturating_tiny_legs(directory: Path) -> tuple[Ran, Path]:
    out = directory / "out"
    return _odinc("compile", _saturating_tiny_legs(directory, 200), "-o", out,
                  "--allow-saturation", cpu_s=120), out


@pytest.mark.beside(job=_compile_200_saturating_tiny_legs)  # 4 s of CPU: beside the other tests
def test_saturating_tiny_legs_with_allow_saturation_compile_in_bounded_memory(beside):
    """5000 saturating legs of 0.01 s at 100 Hz with --allow-saturation passed 3.3 GB; 500
    took 1.07 GB (plan.json's saturation list, one dict per thruster and sample: about 2.9 KB
    a saturated entry, so some 430 MB for the 146 756 of 200 legs). The rows are streamed
    now: 200 legs under 250 MB of peak (measured 104 MB; 500 legs 158 MB)."""
    r, out = beside
    assert r.exit_code == 0, r.stderr
    assert r.peak_mb < 250, r.peak_mb
    plan = json.loads((out / "m.plan.json").read_text())
    assert len(plan["saturation"]) == 146_756
    _whole_set(out, "m")


# --- 6. line numbers as editors show them --------------------------------------------------------
@pytest.mark.parametrize("char", ["\u2028", "\u2029", "\u0085"])
@pytest.mark.parametrize("quoted", [True, False])
def test_yaml_11_line_breaks_are_not_line_breaks(tmp_path, char, quoted):
    """U+2028 and U+0085 inside a description were counted as line breaks (YAML 1.1): the
    reported line was past the one an editor shows. YAML 1.2 breaks only on CR and LF; the
    character stays in the description."""
    text = f"a{char}b{char}c"
    path = tmp_path / "m.yaml"
    path.write_text(HEAD + f"description: {json.dumps(text) if quoted else text}\n"
                    "legs: [{kind: hold, duration_s: -1}]\n", encoding="utf-8")
    r = _invoke("check", path)
    _one_located_line(r, 2, r"m.yaml:5:33: legs\[0\].duration_s: -1 is out of range")
    path.write_text(path.read_text(encoding="utf-8").replace("-1}", "2}"), encoding="utf-8")
    from odinc.mission.load import load_mission

    assert load_mission(path).mission.description == text


def _children(pid: int) -> list[int]:
    """The child processes of ``pid`` (Linux's /proc), [] where that cannot be read."""
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux's /proc")
def test_ctrl_c_twice_with_workers_ends_the_command_and_its_workers(tmp_path):
    """A terminal's Ctrl-C goes to the whole foreground process group, workers included.
    Twice, 0.05 s apart, during a Monte Carlo on two workers: 3 times in 4 the command's
    process was still waiting for its workers 14 s later, for ever (and a fit's worker could
    print its KeyboardInterrupt's traceback; found by an attack), or the second Ctrl-C
    killed it by SIGINT after "interrupted". The workers ignore SIGINT, the command ends
    them, and a second Ctrl-C does not cut that short: exit 130, no traceback, no worker
    left (fails without the fix 2 runs in 3: the hang is a race)."""
    proc = subprocess.Popen([sys.executable, "-m", "odinc", "simulate",
                             str(PAPER / "strategy3-concatenated.yaml"), "--monte-carlo", "20000",
                             "--workers", "2"], cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while len(_children(proc.pid)) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        workers = _children(proc.pid)
        assert len(workers) >= 2, "the workers did not start"
        time.sleep(0.5)  # the workers are in their chunks
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130 and "Traceback" not in err, err
    time.sleep(0.2)
    assert not [p for p in workers if Path(f"/proc/{p}").exists()
                and "zombie" not in Path(f"/proc/{p}/status").read_text()]
