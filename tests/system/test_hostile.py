"""Hostile and huge input, signals, concurrent and deterministic outputs (issue #13).

Every defect the issue lists (and the fuzz harness found) is a case here: the input, the
exit code it must give now (1 or 2, never 3) and where its one-line message points. They
run in this process through the Typer app; only the signal, concurrency and
``PYTHONHASHSEED`` tests start interpreters.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import PAPER, ROOT
from conftest import OdincRunner as CliRunner

from odinc.report.atomic import STALE_TEMPORARY_S

runner = CliRunner()
HEAD = "odinc: 1\nname: m\nvehicle: odin\n"
EX1 = str(PAPER / "example1-surge.yaml")
LOCATED = re.compile(r"^[^\s:][^:\n]*(?::\d+:\d+)?: \S")


def _run(tmp_path, text: str | bytes, *args: str):
    path = tmp_path / "m.yaml"
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app,
                         [a.replace("MISSION", str(path)) for a in args])


def _one_located_line(r, code: int, pattern: str) -> None:
    assert r.exit_code == code, (r.exit_code, r.stdout, r.stderr)
    lines = r.stderr.splitlines()
    assert lines and all(LOCATED.match(line) for line in lines), r.stderr
    assert re.search(pattern, r.stderr), r.stderr
    assert "Traceback" not in r.stderr + r.stdout and "internal error" not in r.stderr


BULB = "bulb: full_scale\nstart: {position_m: [-6, 0, 1.5]}\n"
REFUSED = [  # (id, mission text, exit code, pattern of the message)
    ("ramps-count-toward-the-samples",
     HEAD + "discretise: {ramp_s: 60, sample_rate_hz: 1000, method: impulse}\nlegs:\n"
     + "  - {kind: hold, duration_s: 0.01}\n" * 1000,
     2, r"m.yaml:4:42: discretise.sample_rate_hz: 1000 Hz .* at least 60060 s of ramps"),
    ("bulb-sample-spacing-1e-300", HEAD + "bulb: {preset: pool_scale, sample_spacing_m: 1e-300}\n"
     "legs: [{kind: hold, duration_s: 2}]\n", 2, r"m.yaml:4:46: bulb.sample_spacing_m: .* >= 0.001"),
    ("bulb-radius-1e-300", HEAD + "bulb: {preset: pool_scale, radius_m: 1e-300}\n"
     "legs: [{kind: hold, duration_s: 2}]\n", 2, r"m.yaml:4:38: bulb.radius_m: .* >= 0.05"),
    ("side-transects-spacing-1e-9", HEAD + BULB + "legs: [{kind: side-transects, spacing_m: 1e-9}]\n",
     2, r"m.yaml:6:42: legs\[0\].spacing_m: 1e-09 is out of range: must be >= 0.001"),
    ("side-transects-spacing-1mm", HEAD + BULB + "legs: [{kind: side-transects, spacing_m: 0.001}]\n",
     2, r"m.yaml:6:7: legs: the expanded legs last at least 606689 s by legs\[0\].*\(one day\)"),
    ("1000-bulb-surveys", HEAD + BULB + "legs:\n" + "  - {kind: bulb-survey}\n" * 1000,
     2, (r"m.yaml:7:3: legs: the expanded legs last at least 80600.3 s by legs\[70\], 87187.4 s with "
         "the schedule's ramps")),
    ("failed-listed-twice", HEAD + "thrusters: {failed: [H1, H1]}\nlegs: [{kind: hold, duration_s: 2}]\n",
     2, r"m.yaml:4:26: thrusters.failed\[1\]: 'H1' is listed twice"),
    ("1e-400-is-not-0", HEAD + "legs: [{kind: hold, duration_s: 1e-400}]\n",
     2, r"m.yaml:4:33: legs\[0\].duration_s: 1e-400 is too small to be represented"),
    ("control-character", HEAD + "description: a\x07b\nlegs: [{kind: hold, duration_s: 2}]\n",
     2, r"/m.yaml:4:15: character '\\x07' \(U\+0007\) is not allowed"),
    ("control-character-after-multibyte", HEAD + 'description: "é\x1b"\nlegs: [{kind: hold, duration_s: 2}]\n',
     2, r"/m.yaml:4:16: character '\\x1b'"),
]


@pytest.mark.parametrize("case", REFUSED, ids=[c[0] for c in REFUSED])
def test_each_former_exit_3_is_refused_on_one_located_line(tmp_path, case):
    _, text, code, pattern = case
    r = _run(tmp_path, text, "check", "MISSION", "--method", "impulse")
    _one_located_line(r, code, pattern)
    assert len(r.stderr.splitlines()) == 1


def test_a_fifo_given_as_the_mission_is_refused_at_once(tmp_path):
    fifo = tmp_path / "m.yaml"
    os.mkfifo(fifo)
    r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app, ["check", str(fifo)])
    _one_located_line(r, 2, r"m.yaml: is not a regular file \(a FIFO")


def test_an_unwritable_coverage_plot_is_exit_2(tmp_path):
    """`plan --coverage-plot` into a path whose parent is a file: exit 2, the path named."""
    (tmp_path / "file").write_text("")
    r = _run(tmp_path, HEAD + "bulb: {preset: pool_scale, sample_spacing_m: 0.3}\n"
             "legs: [{kind: hold, duration_s: 2}]\n", "plan", "MISSION", "--method", "impulse",
             "--coverage-plot", str(tmp_path / "file" / "x.png"))
    _one_located_line(r, 2, r"file/x.png: --coverage-plot: cannot write the plot there: .*file is not a directory")
    r = _run(tmp_path, HEAD + "bulb: {preset: pool_scale, sample_spacing_m: 0.3}\n"
             "legs: [{kind: hold, duration_s: 2}]\n", "compile", "MISSION", "--method", "impulse",
             "-o", str(tmp_path / "out"), "--coverage-plot", str(tmp_path / "file" / "x.png"))
    _one_located_line(r, 2, r"file/x.png: --coverage-plot: cannot write the outputs there")
    assert not (tmp_path / "out").exists()


def test_one_monte_carlo_run_with_the_yaw_pd(tmp_path):
    """`--monte-carlo 1 --yaw-pd 20,20` raised TypeError (a (1,) reference where the
    one-run right-hand side wanted a float)."""
    r = _run(tmp_path, (PAPER / "example1-surge.yaml").read_text(), "simulate", "MISSION",
             "--monte-carlo", "1", "--seed", "1", "--yaw-pd", "20,20")
    assert r.exit_code == 0, r.stderr
    assert "95%" in r.stdout or "percentile" in r.stdout.lower() or "runs" in r.stdout


def test_a_monte_carlo_that_would_not_fit_is_refused_before_allocating(tmp_path):
    """`--monte-carlo 10000` on a one-hour leg raised MemoryError. The runs now fly in
    batches of CHUNK_RUNS (256), so memory is bounded by one batch: the estimate (800 bytes
    per run and sample) refuses, before anything is allocated, a mission whose one batch
    would not fit. Three hours at the comparison's 2 Hz are 21 611 samples (with the
    ramps): 256 × 21 611 × 800 B = 4.12 GiB > 2 GiB; 2 GiB / (21 611 × 800 B) = 124 runs."""
    text = HEAD + "discretise: {method: impulse}\nlegs: [{kind: translate, delta_m: [10, 0, 0], duration_s: 10800}]\n"
    r = _run(tmp_path, text, "simulate", "MISSION", "--monte-carlo", "10000", "--seed", "1")
    _one_located_line(r, 2, r"^odinc: --monte-carlo: a batch of 256 runs of 2\d{4} samples .* "
                      r"4\.1\d GiB, more than the 2 GiB allowed: use at most 12\d runs")


def test_the_yaw_pd_flies_through_the_vertical(tmp_path):
    """An 80° pitch `rotate` flown with the yaw PD: the vehicle pitches over the vertical
    and sits at a yaw error of π, where the loop chattered and the integration took 148 s
    before giving up. Now it is a normal flight (a few hundred evaluations)."""
    text = HEAD + "legs: [{kind: rotate, axis: pitch, angle_deg: 80, duration_s: 20}]\n"
    r = _run(tmp_path, text, "simulate", "MISSION", "--method", "impulse", "--yaw-pd", "20,20",
             "--format", "json")
    assert r.exit_code == 0, r.stderr
    evaluations = int(re.search(r'"rhs_evaluations": (\d+)', r.stdout).group(1))
    assert evaluations < 5000


def test_a_failed_compile_leaves_the_directory_as_it_was(tmp_path):
    """The issue's case: NAME.plan.json is a directory. Exit 2, no upload.csv or
    thrusters.csv appear, an older upload.csv keeps its bytes."""
    out = tmp_path / "A"
    (out / "example1-surge.plan.json").mkdir(parents=True)
    (out / "example1-surge.upload.csv").write_text("older\n")
    r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app,
                      ["compile", EX1, "-o", str(out), "--method", "impulse"])
    _one_located_line(r, 2, r"-o: is a directory, not a regular file")
    assert sorted(p.name for p in out.iterdir()) == ["example1-surge.plan.json", "example1-surge.upload.csv"]
    assert (out / "example1-surge.upload.csv").read_text() == "older\n"


@pytest.mark.parametrize("name", ["../evil", "a/b", "..", "/tmp/x", "a\\\\b"])
def test_a_name_cannot_write_outside_the_output_directory(tmp_path, name):
    out = tmp_path / "out" / "deeper"
    r = _run(tmp_path, f'odinc: 1\nname: "{name}"\nvehicle: odin\nlegs: [{{kind: hold, duration_s: 2}}]\n',
             "compile", "MISSION", "-o", str(out), "--method", "impulse")
    _one_located_line(r, 2, r"m.yaml:2:7: name: ")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["m.yaml"]


def test_an_output_symlink_is_replaced_and_stale_temporaries_go(tmp_path):
    """compile into a directory where NAME.upload.csv is a symlink to a file elsewhere and
    where a killed run left a temporary file ten minutes ago: the link becomes a regular
    file, the file it pointed to is unchanged, the stale temporary is gone."""
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "precious.csv"
    elsewhere.write_text("precious\n")
    (out / "example1-surge.upload.csv").symlink_to(elsewhere)
    gone = subprocess.Popen(["true"])
    gone.wait()  # a killed run's PID, no longer running
    stale = out / f".example1-surge.thrusters.csv.odinc-{gone.pid}-0123456789abcdef.tmp"
    stale.write_text("half of a killed run")
    users = out / ".thesis.20240101.tmp"  # a user's file of a similar look: never touched
    users.write_text("a user's file")
    old_s = time.time() - STALE_TEMPORARY_S - 300
    os.utime(stale, (old_s, old_s))
    os.utime(users, (old_s, old_s))
    r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app,
                      ["compile", EX1, "-o", str(out), "--method", "impulse"])
    assert r.exit_code == 0, r.stderr
    assert not (out / "example1-surge.upload.csv").is_symlink()
    assert (out / "example1-surge.upload.csv").read_text().startswith("t_s,X_n")
    assert elsewhere.read_text() == "precious\n" and not stale.exists()
    assert users.read_text() == "a user's file"


def test_an_output_directory_with_a_line_break_is_announced_on_one_line(tmp_path, monkeypatch):
    """``-o $'nl\\ndir'``: each "wrote" line, verify's status line and an option's error
    line were split in two by the name; the name's unprintable characters are escaped
    there (``errors.printable``), as in the lines that name a mission file."""
    from typer.testing import CliRunner as PlainRunner

    app = __import__("odinc.cli.app", fromlist=["app"]).app
    monkeypatch.chdir(tmp_path)
    r = PlainRunner().invoke(app, ["compile", EX1, "--method", "impulse", "-o", "nl\ndir"])
    assert r.exit_code == 0, r.output
    wrote = [line for line in r.stdout.splitlines() if line.startswith("  wrote ")]
    assert wrote and all(line.startswith("  wrote nl\\x0adir/") for line in wrote), r.stdout
    assert not any(line.startswith("dir/") for line in r.stdout.splitlines())
    r = PlainRunner().invoke(app, ["verify", "nl\ndir/example1-surge.manifest.json"])
    assert r.exit_code == 0 and r.stdout.startswith(
        "nl\\x0adir/example1-surge.manifest.json: ok: example1-surge\n"), r.stdout
    r = PlainRunner().invoke(app, ["simulate", EX1, "--plot", "nl\ndir/x.yaml"])
    assert r.exit_code == 2 and len(r.stderr.splitlines()) == 1, r.stderr


@pytest.mark.parametrize("out", ["LONG", "x/LONG/y"])
def test_an_output_directory_name_too_long_is_exit_2_and_leaves_nothing(tmp_path, monkeypatch,
                                                                         out):
    """``-o`` with a 300-character name was exit 4 ("the environment failed": the check for
    a file in the way of the directory raised on the name itself), and ``-o x/LONG/y`` left
    ``x`` behind. The name is the user's: exit 2 in one line, as ``--csv`` gives, and no
    directory is left."""
    monkeypatch.chdir(tmp_path)
    out = out.replace("LONG", "d" * 300)
    r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app,
                      ["compile", EX1, "--method", "impulse", "-o", out])
    assert r.exit_code == 2, (r.stdout, r.stderr)
    assert len(r.stderr.splitlines()) == 1 and r.stderr.rstrip().endswith(
        ": -o: cannot write the outputs there: File name too long"), r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("target", ["fifo", "dir", "/dev/null"])
@pytest.mark.parametrize("args", [
    ["simulate", EX1, "--csv", "link.csv"],
    ["simulate", EX1, "--plot", "link.png"],
    ["table", EX1, "--plot", "link.png"],
    ["compile", EX1, "--method", "impulse", "-o", "out"],
])
def test_an_output_link_to_what_is_not_a_regular_file_is_refused_not_replaced(
        tmp_path, monkeypatch, args, target):
    """An output path that is a symbolic link to a FIFO, a directory or a device was
    replaced by a file like any link: ``simulate --csv /dev/stdout`` (a link to
    /proc/self/fd/1, a pipe or a terminal), run as root, replaced the system's /dev/stdout.
    Now it is refused like its target (exit 2, one line), and the link stays."""
    monkeypatch.chdir(tmp_path)
    if target == "fifo":
        os.mkfifo("fifo")
    elif target == "dir":
        os.mkdir("dir")
    name = "out/example1-surge.upload.csv" if args[0] == "compile" else args[-1]
    os.makedirs(os.path.dirname(name) or ".", exist_ok=True)
    os.symlink(os.path.abspath(target), name)
    r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app, args)
    assert r.exit_code == 2, (r.stdout, r.stderr)
    assert len(r.stderr.splitlines()) == 1 and "is a symbolic link to a" in r.stderr, r.stderr
    assert "not to a regular file" in r.stderr
    assert os.path.islink(name) and os.readlink(name) == os.path.abspath(target)
    if args[0] == "compile":
        assert os.listdir("out") == ["example1-surge.upload.csv"]


@pytest.mark.parametrize("command", ["plan", "compile"])
def test_the_coverage_plot_cannot_replace_the_mission(tmp_path, monkeypatch, command):
    """``--coverage-plot`` naming the mission file itself (a mission may have any name,
    m.png too) replaced the mission with the PNG, where ``--plot`` and the outputs of ``-o``
    refuse that. Now it is refused before any work (exit 2), however spelled."""
    monkeypatch.chdir(tmp_path)
    original = (ROOT / "missions" / "bulb" / "strategy3-concatenated.yaml").read_bytes()
    (tmp_path / "m.png").write_bytes(original)
    extra = ["--method", "impulse", "-o", "out"] if command == "compile" else []
    for spelled in ("m.png", "./m.png", str(tmp_path / "m.png")):
        r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app,
                          [command, "m.png", *extra, "--coverage-plot", spelled])
        assert r.exit_code == 2, (r.stdout, r.stderr)
        assert r.stderr == f"odinc: --coverage-plot: {Path(spelled)} is the mission file; choose " \
            "another name\n", r.stderr
        assert (tmp_path / "m.png").read_bytes() == original
    assert sorted(os.listdir(tmp_path)) == ["m.png"]


_KILLED_WHILE_WRITING = textwrap.dedent("""
    import os, signal, sys, time
    import odinc.report.atomic as files
    real = files.write_atomically
    def killed(targets):
        def stream(fh):
            fh.write("t_s,partial\\n")
            os.kill(os.getpid(), signal.SIGTERM)  # as `timeout` sends it, mid-file
            time.sleep(30)
        path = next(p for p in targets if p.name.endswith("thrusters.csv"))
        real({**targets, path: stream})
    files.write_atomically = killed
    sys.argv = ["odinc", *sys.argv[1:]]
    from odinc.cli.app import main
    main()
""")


BULB = str(ROOT / "missions" / "bulb" / "strategy3-concatenated.yaml")


@pytest.mark.parametrize("args", [  # each a different check: options.png_path, plan's
    ["table", EX1, "--method", "impulse", "--plot", "loop.png"],  # same-file test, compile's
    ["plan", BULB, "--plot", "loop.png", "--coverage-plot", "other.png"],  # mission and
    ["compile", BULB, "--method", "impulse", "--coverage-plot", "loop.png", "-o", "out"],
    ["simulate", EX1, "--csv", "loop.png"],  # inside tests, simulate's outputs
])
def test_an_output_that_is_a_symlink_loop_is_replaced_not_a_crash(tmp_path, monkeypatch, args):
    """An output named by a symbolic link in a loop (``loop.png -> other.png -> loop.png``)
    was exit 3 in the checks that compare outputs with each other and with the mission
    (``Path.resolve`` raises RuntimeError on a loop before Python 3.13). Such a path is
    compared by its spelling (``atomic.resolved``), and the output replaces the link as
    it replaces any link (not followed)."""
    monkeypatch.chdir(tmp_path)
    os.symlink("other.png", "loop.png")
    os.symlink("loop.png", "other.png")
    r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app, args)
    assert r.exit_code == 0, (r.stdout, r.stderr)
    assert not os.path.islink("loop.png") and os.path.getsize("loop.png") > 0


@pytest.mark.parametrize("args, option", [
    (["compile", EX1, "-o", "dir"], "-o"),
    (["compile", EX1, "-o", "dir/sub"], "-o"),
    (["compile", BULB, "--method", "impulse", "--coverage-plot", "dir/x.png", "-o", "out"],
     "--coverage-plot"),
    (["simulate", EX1, "--plot", "dir/x.png"], "--plot"),
])
def test_an_output_directory_that_is_a_symlink_loop_is_exit_2_naming_it(tmp_path, monkeypatch,
                                                                         args, option):
    """A directory on the way to an output that is a symbolic link in a loop was exit 3
    (above), then "File exists" (what mkdir says of a link it cannot follow): now exit 2
    on one line naming the link. Nothing is written."""
    monkeypatch.chdir(tmp_path)
    os.symlink("dir2", "dir")
    os.symlink("dir", "dir2")
    r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app, args)
    assert r.exit_code == 2, (r.stdout, r.stderr)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and f": {option}: cannot write the outputs there: dir is a symbolic " \
        "link that leads nowhere (a loop or a missing target)" in lines[0], r.stderr
    assert sorted(os.listdir(tmp_path)) == ["dir", "dir2"]


def test_sigterm_while_writing_removes_the_temporaries_and_exits_143(tmp_path):
    """SIGTERM arrives while thrusters.csv is half written (the other files are complete
    temporaries by then): exit 128 + 15, one stderr line, nothing written: not even -o DIR,
    which the write had made."""
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-c", _KILLED_WHILE_WRITING, "compile", EX1, "-o", str(out),
                        "--method", "impulse"], capture_output=True, text=True, timeout=60, check=False,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 128 + signal.SIGTERM, r.stderr
    assert r.stderr == "odinc: terminated by SIGTERM\n"
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_concurrent_compiles_each_leave_a_complete_set_and_outputs_are_deterministic(tmp_path):
    """Two compiles of the same mission into one directory at once, each under its own
    PYTHONHASHSEED (shooting, the mission's method): both exit 0; the directory holds
    exactly the complete set, no temporary file, and every file is byte-identical to a
    third compile's, run in this process (its own hash seed) into another directory."""
    mission = tmp_path / "surge.yaml"
    mission.write_text((PAPER / "example1-surge.yaml").read_text().replace("method: impulse", "method: shooting"))
    shared, alone = tmp_path / "shared", tmp_path / "alone"
    procs = [subprocess.Popen([sys.executable, "-m", "odinc", "compile", str(mission), "-o", str(shared)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT), "PYTHONHASHSEED": seed})
             for seed in ("0", "4242")]
    r = runner.invoke(__import__("odinc.cli.app", fromlist=["app"]).app,
                      ["compile", str(mission), "-o", str(alone)])
    assert r.exit_code == 0, r.stderr
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    names = sorted(p.name for p in alone.iterdir())
    assert len(names) >= 3 and all(not n.startswith(".") for n in names)
    assert sorted(p.name for p in shared.iterdir()) == names
    for n in names:
        assert (shared / n).read_bytes() == (alone / n).read_bytes(), n
