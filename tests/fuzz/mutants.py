"""Mutants of the shipped missions, and the contract every one of them must keep (issue #13).

One engine for the test (``tests/fuzz/test_fuzz.py``, driven by hypothesis through
``st.randoms()``) and the campaign (``benchmarks/fuzz_campaign.py``, a seeded
``random.Random``): :func:`mutate` takes a mission's text and a random source and returns
the bytes of a mutant. The kinds are those an attacker or a tired user produces:

* data: a key deleted, a value's type changed, NaN, inf, 1e308, -0, huge integers, strings
  for numbers, empty lists, deep nesting, leg lists duplicated;
* YAML: duplicate keys, aliases and anchors, tags, flow and block style, the file truncated
  at a line;
* bytes: binary junk, a BOM, CRLF, tabs, control characters, invalid UTF-8, long strings,
  unicode;
* issue #25's: subnormal and absurdly small numbers in every kind of field (existing ones
  and optional keys added: spacings, turn rates, ramps, fields of view), long holds (1 h to
  a day), many tiny legs (up to 5000 legs of 0.01 s, saturating ones among them), and
  (:func:`run_mutant_with_hazards`) outputs that are FIFOs, devices, a user's files and
  temporary-looking names in ``-o DIR``.

:func:`contract_violations` says what a run of ``odinc`` on a mutant broke: the exit code
is 0, 1 or 2 (never 3), no traceback, every stderr line located (``FILE:LINE:COL: ...``
or ``FILE: ...``), no ``np.float64(...)`` in a message, and on failure nothing written.
"""

from __future__ import annotations

import random
import re
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when built: the engine's cost
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
#: Every shipped mission, the seeds of the mutants.
MISSIONS = sorted((ROOT / "missions").glob("*/*.yaml"))

HOSTILE_NUMBERS: list[Any] = [
    float("nan"), float("inf"), -float("inf"), 1e308, -1e308, -0.0, 0.0, 10**40, -(10**40),
    2**63, 1e-300, 5e-324, -1, 0, 1, 1000, 1e6, 1e9, 0.001, 1e-9, True, None,
]
HOSTILE_TEXT = [
    "", " ", "5", "1e3", "0x10", "yes", "off", "~", "null", "auto", "keep", "1:30", "010",
    "a" * 5000, "é" * 300, "\u202e\u0301x", "🚢" * 50, "../../etc/passwd", "a/b", "..", "NUL\\0",
]
#: Raw text to splice in: number spellings YAML 1.1 and 1.2 disagree on, tags, aliases.
RAW_VALUES = [
    "1e-400", "1e400", "-1e-400", ".nan", ".inf", "-.inf", "0o17", "0x1F", "1_000", "+.5", "-0",
    "99999999999999999999999999999999999999", "!!python/object/apply:os.system ['true']",
    "!!binary aGVsbG8=", "!foo 1", "!!str 5", "!!float 5", "!!int 5.5", "*nowhere", "&a 1",
    "{a: 1, a: 2}", "[1, [2, [3]]]", '"\\x07"', "'\t'", "|\n  text", ">-\n  folded", "[", "{",
    "- -", "? complex\n: key", "<<: {x: 1}", "2001-12-14", "~",
]
#: Subnormal and absurdly small numbers (issue #25: 5e-324 spacings overflowed a count).
TINY_NUMBERS: list[Any] = [5e-324, -5e-324, 1e-323, 2.2250738585072014e-308, 1e-307, 1e-300,
                           1e-200, 1e-16, 1e-15, 1e-12, 1e-9, -1e-15]
#: Optional numeric keys to add, by the section they belong to: a subnormal in a key the
#: seed never sets is where issue #25's crashes hid.
OPTIONAL_KEYS: dict[str, list[str]] = {
    "leg": ["spacing_m", "standoff_m", "speed_m_s", "turn_s", "turn_rate_deg_s", "duration_s",
            "ahead_m", "surge_m", "tilt_deg", "pitch_deg", "azimuth_deg", "from_m", "to_m"],
    "discretise": ["ramp_s", "sample_rate_hz", "max_plateau_s", "max_path_deviation_m"],
    "bulb": ["sample_spacing_m", "radius_m", "length_m", "clearance_margin_m", "min_depth_m",
             "hull_standoff_m",
             "heading_deg"],
    "camera": ["fov_deg", "range_m"],
    "vehicle": ["mass_kg", "weight_n", "buoyancy_n", "inertia_kg_m2", "drag"],
}
#: Long holds (issue #25: a 1 h hold took 4.3 GB under shooting; a 12 h one never ended).
LONG_HOLDS_S = [600.0, 3600.0, 14_400.0, 14_401.0, 43_200.0, 86_000.0, 86_400.0]
#: Tiny legs repeated (issue #25: 5000 legs of 0.01 s; saturating ones at 100 Hz).
TINY_LEGS: list[dict[str, Any]] = [
    {"kind": "hold", "duration_s": 0.01},
    {"kind": "translate", "delta_m": [0.05, 0, 0], "duration_s": 0.01},
    {"kind": "rotate", "axis": "yaw", "angle_deg": 3, "duration_s": 0.01},
]
JUNK_BYTES = [b"\x00", b"\x07", b"\x1b[31m", b"\xff\xfe", b"\xc3\x28", b"\xed\xa0\x80", b"\x85",
              b"\xe2\x80\xa8", b"\t", b"\r", b"\x7f", b"\xef\xbb\xbf"]


# --- data-level mutations -------------------------------------------------------------------
#: At most this many paths are listed: a mutant of nested aliases (a "billion laughs") is a
#: small graph whose tree of paths is exponential (walking one of 9 levels of 10 took 20 GB).
MAX_PATHS = 100_000


def _paths(data: Any, prefix: tuple = (), limit: int = MAX_PATHS) -> list[tuple]:
    """Every path into ``data`` (dict keys, list indices), parents before children; the
    first ``limit`` of them in that order when there are more."""
    out: list[tuple] = []
    stack: list[tuple[tuple, Any]] = [(prefix, data)]
    while stack and len(out) < limit:
        path, node = stack.pop()
        out.append(path)
        if isinstance(node, dict):
            stack += [(path + (k,), v) for k, v in reversed(list(node.items()))]
        elif isinstance(node, list):
            stack += [(path + (i,), v) for i, v in reversed(list(enumerate(node)))]
    return out


def _get(data: Any, path: tuple) -> Any:
    for p in path:
        data = data[p]
    return data


def _set(data: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    _get(data, path[:-1])[path[-1]] = value
    return data


def _hostile_value(rnd: random.Random, old: Any) -> Any:
    choice = rnd.randrange(9)
    if choice < 3:
        return rnd.choice(HOSTILE_NUMBERS)
    if choice < 5:
        return rnd.choice(HOSTILE_TEXT)
    if choice == 5:
        return [] if rnd.random() < 0.5 else {}
    if choice == 6 and isinstance(old, (int, float)) and not isinstance(old, bool):
        return str(old)  # a string for a number
    if choice == 7:
        value: Any = rnd.choice(HOSTILE_NUMBERS)
        for _ in range(rnd.choice([2, 10, 70])):  # deep nesting
            value = [value] if rnd.random() < 0.5 else {"legs": value}
        return value
    if isinstance(old, (int, float)) and not isinstance(old, bool):
        return old * rnd.choice([-1, 10, 1e3, 1e-3, 1e6])  # a plausible typo
    return [old, old] if rnd.random() < 0.5 else {"value": old}


def _tiny_number(data: Any, rnd: random.Random, paths: list[tuple]) -> Any:
    """A subnormal or tiny number in an existing numeric field, or in an optional key added
    to a leg or a section."""
    value = rnd.choice(TINY_NUMBERS)
    numbers = [p for p in paths if isinstance(_get(data, p), (int, float)) and not isinstance(_get(data, p), bool)]
    if numbers and rnd.random() < 0.5:
        return _set(data, rnd.choice(numbers), value)
    if not isinstance(data, dict):
        return data
    section = rnd.choice(list(OPTIONAL_KEYS))
    key = rnd.choice(OPTIONAL_KEYS[section])
    pair = key in ("fov_deg", "range_m")
    triple = key in ("inertia_kg_m2",)
    item: Any = [value, value] if pair else [value] * 3 if triple else [value] * 6 if key == "drag" else value
    if section == "leg":
        legs = data.get("legs")
        if isinstance(legs, list) and legs and isinstance(legs[0], dict):
            rnd.choice([leg for leg in legs if isinstance(leg, dict)] or [legs[0]])[key] = item
        return data
    target = data.get(section)
    if isinstance(target, str):  # a preset name: the section with it and the key
        data[section] = {"preset": target, key: item}
    elif isinstance(target, dict):
        target[key] = item
    else:
        data[section] = {key: item} if section != "bulb" else {"preset": "pool_scale", key: item}
    return data


def _long_hold(data: Any, rnd: random.Random) -> Any:
    legs = data.get("legs") if isinstance(data, dict) else None
    if isinstance(legs, list):
        legs.insert(rnd.randrange(len(legs) + 1), {"kind": "hold", "duration_s": rnd.choice(LONG_HOLDS_S)})
    return data


def _many_tiny_legs(data: Any, rnd: random.Random) -> Any:
    legs = data.get("legs") if isinstance(data, dict) else None
    if isinstance(legs, list):
        leg = rnd.choice(TINY_LEGS)
        legs.extend(dict(leg) for _ in range(rnd.choice([100, 100, 1000, 1000, 5000])))
        if rnd.random() < 0.5:
            discretise = data.get("discretise")
            data["discretise"] = {**(discretise if isinstance(discretise, dict) else {}),
                                  "sample_rate_hz": rnd.choice([100, 1000])}
    return data


def _mutate_data(data: Any, rnd: random.Random) -> Any:
    paths = _paths(data)
    path = rnd.choice(paths[1:] or paths)
    kind = rnd.randrange(9)
    if kind == 6:
        return _tiny_number(data, rnd, paths)
    if kind == 7:
        return _long_hold(data, rnd)
    if kind == 8:
        return _many_tiny_legs(data, rnd)
    if kind == 0 and path:  # delete a key or an item
        parent = _get(data, path[:-1])
        del parent[path[-1]]
        return data
    if kind == 1:  # duplicate a list (legs, above all)
        lists = [p for p in paths if isinstance(_get(data, p), list) and _get(data, p)]
        if lists:
            target = rnd.choice([p for p in lists if p[-1:] == ("legs",)] or lists)
            items = _get(data, target)
            return _set(data, target, items * rnd.choice([2, 3, 40, 1000]))
    if kind == 2 and isinstance(_get(data, path), dict):  # a key added, misspelt or unknown
        _get(data, path)[rnd.choice(["duration", "Duration_s", "kind", "legs", "odinc", "x" * 300])] = (
            rnd.choice(HOSTILE_NUMBERS))
        return data
    return _set(data, path, _hostile_value(rnd, _get(data, path)))


def _dump(data: Any, rnd: random.Random) -> str:
    """YAML text of ``data`` in block or flow style (or a mix)."""
    style = rnd.choice([False, True, None])
    return yaml.dump(data, Dumper=_DUMPER, default_flow_style=style, allow_unicode=rnd.random() < 0.5,
                          sort_keys=rnd.random() < 0.3, width=rnd.choice([80, 10_000]))


# --- text-level mutations -------------------------------------------------------------------
_SCALAR_LINE = re.compile(r"^(\s*(?:- )?[A-Za-z_]+:\s*)(\S.*)$")


def _mutate_text(text: str, rnd: random.Random) -> bytes:
    lines = text.splitlines(keepends=True)
    kind = rnd.randrange(11)
    i = rnd.randrange(len(lines)) if lines else 0
    if kind == 0:  # truncated at a line (or inside one)
        cut = "".join(lines[:i])
        if rnd.random() < 0.5 and i < len(lines):
            cut += lines[i][: rnd.randrange(len(lines[i]) + 1)]
        return cut.encode()
    if kind == 1:  # a line given twice: duplicate keys
        lines.insert(i, lines[i] if lines else "")
        return "".join(lines).encode()
    if kind == 2:  # a value replaced by a raw YAML spelling (tags, aliases, 1e-400, ...)
        hits = [k for k, line in enumerate(lines) if _SCALAR_LINE.match(line)]
        if hits:
            k = rnd.choice(hits)
            m = _SCALAR_LINE.match(lines[k])
            assert m is not None
            lines[k] = m.group(1) + rnd.choice(RAW_VALUES) + "\n"
        return "".join(lines).encode()
    if kind == 3:  # bytes spliced in
        raw = text.encode()
        at = rnd.randrange(len(raw) + 1)
        return raw[:at] + rnd.choice(JUNK_BYTES) * rnd.choice([1, 1, 3]) + raw[at:]
    if kind == 4:
        return b"\xef\xbb\xbf" + text.encode()  # a BOM
    if kind == 5:
        return text.replace("\n", "\r\n").encode()  # CRLF
    if kind == 6:  # tabs for indentation
        return re.sub(r"(?m)^( +)", lambda m: "\t" * max(1, len(m.group(1)) // 2), text).encode()
    if kind == 7:  # binary junk
        return bytes(rnd.randrange(256) for _ in range(rnd.choice([1, 64, 4096])))
    if kind == 8:  # an anchor on a mapping and aliases to it (small, or billion-laughs style)
        return (text + "extra: &x [1, 2]\n" + "".join(
            f"e{k}: &x{k} [*x{'' if k == 0 else k - 1}, *x{'' if k == 0 else k - 1}]\n"
            for k in range(rnd.choice([1, 5, 30])))).encode()
    if kind == 9:  # a long or unicode line
        return (text + rnd.choice(["description: ", "name: ", "# "]) +
                rnd.choice(["x" * 20_000, "ünïcødé ✓", "\u2028", "a\u0000b"]) + "\n").encode("utf-8", "replace")
    return (text * rnd.choice([2, 3])).encode()  # several documents run together or repeated keys


def mutate(text: str, rnd: random.Random) -> bytes:
    """A mutant of the mission ``text``: one to three mutations, data-level (on the parsed
    mission, dumped again in a random style) or text-level (on the text or its bytes)."""
    out = text
    for _ in range(rnd.choice([1, 1, 1, 2, 3])):
        if len(out) > 2_000_000:  # past odinc's file limit already: one more mutation is moot
            break
        # Data-level only on text without aliases: loading a billion laughs would be our bomb.
        if rnd.random() < 0.5 and "*" not in out:
            try:
                data = yaml.load(out, Loader=_LOADER)
            except Exception:  # noqa: BLE001 -- PyYAML raises ValueError too ('!!int 5.5')
                data = None
            if isinstance(data, (dict, list)):
                out = _dump(_mutate_data(data, rnd), rnd)
                continue
        raw = _mutate_text(out, rnd)
        try:
            out = raw.decode("utf-8")
        except UnicodeDecodeError:
            return raw
    return out.encode("utf-8", "surrogatepass")


# --- the contract ---------------------------------------------------------------------------
#: A located stderr line: ``FILE:LINE:COL: ...`` or ``FILE: ...`` (FILE has no spaces or
#: colons; "odinc" for an option).
LOCATED = re.compile(r"^[^\s:][^:\n]*(?::\d+:\d+)?: \S")


def contract_violations(code: int | None, stdout: str, stderr: str, failed_outputs: list[str]) -> list[str]:
    """What a run broke (empty when none): ``code`` its exit code (None: it did not end in
    time), ``failed_outputs`` the files left in -o DIR when it failed."""
    out = []
    if code is None:
        out.append("did not finish within the bound")
    elif code not in (0, 1, 2):
        out.append(f"exit {code}")
    for text in (stdout, stderr):
        if "Traceback" in text:
            out.append("a traceback")
        if "np.float64" in text or "np.int64" in text:
            out.append("a numpy repr in a message")
    for line in stderr.splitlines():
        if line.startswith("    "):
            continue  # a continuation of the message above it (odinc fits lines to 100 columns)
        if not LOCATED.match(line):
            out.append(f"unlocated stderr line: {line[:120]!r}")
    if code not in (0, None) and failed_outputs:
        out.append(f"exit {code} left outputs: {failed_outputs}")
    return out


# --- running a mutant -----------------------------------------------------------------------
class Overtime(BaseException):
    """A mutant's run passed its bound (raised by the timer, caught by :func:`run_mutant`)."""


def _overtime(signum: int, frame: object) -> None:
    raise Overtime


def run_mutant(raw: bytes, workdir: Path, *, command: str = "compile", method: str = "impulse",
               bound_s: float = 60.0) -> tuple[int | None, str, str, list[str]]:
    """``odinc compile MUTANT -o OUT --method METHOD`` (or ``check``) in this process,
    through the Typer app: (exit code or None past ``bound_s``, stdout, stderr, files left
    in OUT). An exception escaping the app's error boundary is reported as exit 3 with its
    traceback."""
    import signal
    import traceback

    from typer.testing import CliRunner

    from odinc.cli.app import app

    workdir.mkdir(parents=True, exist_ok=True)
    mission = workdir / "m.yaml"
    mission.write_bytes(raw)
    out = workdir / "out"
    previous = signal.signal(signal.SIGALRM, _overtime)
    signal.setitimer(signal.ITIMER_REAL, bound_s)
    try:
        args = [command, str(mission), "--method", method] + (["-o", str(out)] if command == "compile" else [])
        result = CliRunner().invoke(app, args)
        code: int | None = result.exit_code
        stdout, stderr = result.stdout, result.stderr
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            code = 3
            stderr += "".join(traceback.format_exception(result.exception))
    except Overtime:
        code, stdout, stderr = None, "", ""
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    left = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    return code, stdout, stderr, left


# --- outputs that must never be replaced (issue #25) ----------------------------------------
def _plant_hazards(out: Path, name: str, rnd: random.Random) -> dict[str, tuple[int, bytes | None]]:
    """Put into ``out`` what odinc must never replace or remove: a FIFO or a device node (as
    root; ``c 1 3``, the null device's numbers) at one of the mission's output names, a
    user's ``.thesis.20240101.tmp`` and ``notes.txt`` (old), and a symlink's target. Returns
    name → (file type, bytes or None) as planted, for :func:`_hazards_touched`."""
    import os
    import stat
    import time

    out.mkdir(parents=True, exist_ok=True)
    planted: dict[str, tuple[int, bytes | None]] = {}
    ext = rnd.choice(["upload.csv", "thrusters.csv", "plan.json", "manifest.json"])
    # At one of the outputs' names half the time (the compile must be refused), else beside
    # them (the compile goes on and must leave the node alone).
    special = out / (f"{name}.{ext}" if rnd.random() < 0.5 else f"unrelated.{ext}")
    if rnd.random() < 0.5 and os.geteuid() == 0:
        os.mknod(special, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    else:
        os.mkfifo(special)
    planted[special.name] = (stat.S_IFMT(os.lstat(special).st_mode), None)
    old_s = time.time() - 3600
    for user in (".thesis.20240101.tmp", "notes.txt", f".{name}.plan.json.ab12cd34.tmp"):
        (out / user).write_bytes(b"a user's file\n")
        os.utime(out / user, (old_s, old_s))
        planted[user] = (stat.S_IFREG, b"a user's file\n")
    return planted


def _hazards_touched(out: Path, planted: dict[str, tuple[int, bytes | None]]) -> list[str]:
    import os
    import stat

    touched = []
    for name, (kind, data) in planted.items():
        try:
            mode = os.lstat(out / name).st_mode
        except OSError:
            touched.append(f"user file touched: {name} removed")
            continue
        if stat.S_IFMT(mode) != kind:
            touched.append(f"user file touched: {name} replaced")
        elif data is not None and (out / name).read_bytes() != data:
            touched.append(f"user file touched: {name} rewritten")
    return touched


def set_violations(out: Path, code: int | None, planted: dict) -> list[str]:
    """A run that exited 0 left whole sets: every manifest's outputs are there with the
    digests it lists (a mixed or partial set fails here)."""
    import hashlib
    import json

    broken = []
    if code != 0 or not out.is_dir():
        return broken
    for manifest in out.glob("*.manifest.json"):
        if manifest.name in planted:
            continue
        try:
            listed = json.loads(manifest.read_text(encoding="utf-8"))["outputs"]
        except (OSError, ValueError, KeyError) as exc:
            broken.append(f"partial set: {manifest.name} unreadable ({exc})")
            continue
        for rel, entry in listed.items():
            path = out / rel
            if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != entry["sha256"]:
                broken.append(f"partial set: {rel} is not what {manifest.name} lists")
    return broken


def mission_name(raw: bytes, default: str = "m") -> str:
    """The name a mutant's outputs get (its ``name:``, else the file's stem ``m``), when it
    loads; ``default`` when it does not (then nothing is written)."""
    from odinc.errors import MissionError
    from odinc.mission.load import parse_mission_text

    try:
        return parse_mission_text(raw, "m.yaml", "m").name
    except (MissionError, RecursionError):
        return default


def run_mutant_with_hazards(raw: bytes, workdir: Path, rnd: random.Random, *, method: str = "impulse",
                            bound_s: float = 60.0) -> tuple[int | None, str, str, list[str], list[str]]:
    """:func:`run_mutant` (compile) into an ``-o DIR`` holding a FIFO or a device at one of
    the outputs' names and a user's files (:func:`_plant_hazards`): (exit code, stdout,
    stderr, files left that odinc wrote, broken promises: a planted file touched, a set
    partial). A device or FIFO where an output goes must be refused, exit 2."""
    out = workdir / "out"
    name = mission_name(raw)
    planted = _plant_hazards(out, name, rnd)
    code, stdout, stderr, left = run_mutant(raw, workdir, method=method, bound_s=bound_s)
    import stat

    broken = _hazards_touched(out, planted) + set_violations(out, code, planted)
    special = [n for n, (kind, _) in planted.items() if kind != stat.S_IFREG]
    if code == 0 and any(n.startswith(name + ".") for n in special):
        broken.append("exit 0 with a FIFO or device at an output's name (it must be refused)")
    return code, stdout, stderr, [n for n in left if n not in planted], broken
