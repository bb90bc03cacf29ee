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
  unicode.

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
JUNK_BYTES = [b"\x00", b"\x07", b"\x1b[31m", b"\xff\xfe", b"\xc3\x28", b"\xed\xa0\x80", b"\x85",
              b"\xe2\x80\xa8", b"\t", b"\r", b"\x7f", b"\xef\xbb\xbf"]


# --- data-level mutations -------------------------------------------------------------------
def _paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path into ``data`` (dict keys, list indices), parents before children."""
    out = [prefix]
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, prefix + (i,))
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


def _mutate_data(data: Any, rnd: random.Random) -> Any:
    paths = _paths(data)
    path = rnd.choice(paths[1:] or paths)
    kind = rnd.randrange(6)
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
