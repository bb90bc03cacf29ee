"""Bad input gets a clear error, exit code 2, no traceback, nothing written, nothing lost.

The developers' guide's rule, spec Section 6: every problem is one stderr line
``FILE:LINE:COL: FIELD.PATH: what is wrong, what is allowed``. Each case below is a mission
text with ``@@`` just before the offending value (or key); the test checks the field
path, that the line and column are those of the marker, and that the message says what
is allowed. Written as an attacker (object-constructing tags, alias bombs, recursion,
NUL bytes, path traversal in names, terminal escapes) and as a tired user (typos,
units, YAML 1.1 surprises, durations of zero, missing pieces).

Most cases run in-process (``parse_mission_text`` / ``load_mission`` and Typer's
``CliRunner``); six bad files also go through ``python -m odinc`` end to end, in two
processes started at once.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import OdincRunner as CliRunner
from conftest import unwrapped

from odinc.cli.app import app
from odinc.compiler.pipeline import compile_mission
from odinc.errors import MissionError, format_path
from odinc.mission.load import parse_mission_text

#: One stderr line of a located problem (spec Section 6).
LOCATED = re.compile(r"^[^:]+:\d+:\d+: (\S+: )?.+")
#: One stderr line of a problem without a position (missing file, directory, ...).
UNLOCATED = re.compile(r"^[^:]+: (\S+: )?.+")

HEAD = "odinc: 1\nname: probe\nvehicle: odin\n"
HOLD = "legs: [{kind: hold, duration_s: 1}]\n"
GOOD = HEAD + "legs:\n  - kind: translate\n    delta_m: [1, 0, 0]\n    duration_s: 10\n"


def _leg(body: str) -> str:
    """A mission with one leg written in flow style: ``_leg("kind: hold, duration_s: 1")``."""
    return HEAD + "legs:\n  - {" + body + "}\n"


def _unit(extra: str = "", curve: str = "{voltage_v: [-1, 1], thrust_n: [-1, 1]}") -> str:
    return ("thrusters:\n  units:\n    - {name: A, position_m: [0, 0, 0], direction: [1, 0, 0], "
            f"curve: {curve}{extra}}}\n")


def _marked(text: str) -> tuple[bytes, int, int]:
    """Remove the ``@@`` marker; return the bytes and the marker's 1-based line and column.
    ``<FF>`` after the marker stands for the byte 0xFF (not UTF-8)."""
    i = text.index("@@")
    before = text[:i]
    line = before.count("\n") + 1
    col = len(before) - (before.rfind("\n") + 1) + 1
    raw = text.replace("@@", "", 1).encode("utf-8").replace(b"<FF>", b"\xff")
    return raw, line, col


@dataclass(frozen=True)
class Bad:
    id: str
    text: str
    path: str  # as printed: legs[0].duration_s, (root)
    allowed: str  # regex the message must match: what is allowed (or the hint)

    def param(self):
        return pytest.param(self, id=self.id)


LAUGHS = "".join(
    f"{k}: &{k} [{', '.join([f'*{p}'] * 9 if p else ['x', '@@x'] + ['x'] * 7)}]\n"
    for p, k in zip(["", "a", "b", "c", "d", "e"], "abcdef")
) + "g: [" + ", ".join(["*f"] * 9) + "]\n"

DEEP = HEAD + "legs: " + "[" * 63 + "@@" + "[" * 37 + "1" + "]" * 100 + "\n"

PARSE_CASES = [
    # --- not YAML, or YAML that is not one plain mapping ----------------------------------
    Bad("malformed-flow", "odinc: 1\nlegs: [a, b\nvehicle@@: odin\n", "(root)", r"malformed YAML: .*expected ','"),
    Bad("unclosed-flow", "odinc: 1\nlegs: [a, b\n@@", "(root)", r"malformed YAML: .*expected ','"),
    Bad("stray-bracket", "odinc: 1\nlegs: [a, b]@@]\n", "(root)", r"malformed YAML"),
    Bad("colon-in-value", "odinc: 1\nname: x@@: y\n", "(root)", r"malformed YAML: .*mapping values are not allowed"),
    Bad("bad-indent", "odinc: 1\n  name@@: x\n", "(root)", r"malformed YAML: .*mapping values are not allowed"),
    Bad("list-then-mapping", "- a\n@@b: 1\n", "(root)", r"malformed YAML"),
    Bad("tab-indent", "odinc: 1\n@@\tlegs: []\n", "(root)", r"malformed YAML: .*(tab|'\\t')"),
    Bad("unclosed-quote", "odinc: 1\nname: 'probe\n@@", "(root)", r"malformed YAML: .*quoted"),
    Bad("empty-file", "@@", "(root)", r"empty: a mission is a mapping with 'odinc: 1'"),
    Bad("only-comments", "@@# a mission, some day\n", "(root)", r"empty: a mission is a mapping"),
    Bad("root-is-list", "@@- odinc: 1\n- legs: []\n", "(root)", r"a mission is a mapping .* not a list"),
    Bad("root-is-scalar", "@@odinc\n", "(root)", r"a mission is a mapping .* not the text 'odinc'"),
    Bad("two-documents", GOOD + "---\n@@odinc: 1\n", "(root)", r"holds 2 YAML documents; a mission is one"),
    Bad("nul-byte", "odinc: 1\nname: pro@@\x00be\n", "(root)", r"NUL bytes: a binary file, not a YAML"),
    Bad("not-utf8", "odinc: 1\ndescription: caf@@<FF>\n", "(root)", r"not UTF-8 text .* save it as UTF-8"),
    # --- tags that would construct objects, and other non-plain YAML ----------------------
    Bad("tag-os-system", HEAD.replace("name: probe", "name: @@!!python/object/apply:os.system ['touch x']")
        + HOLD, "name", r"'!!python/object/apply:os.system' is not allowed: only plain"),
    Bad("tag-os-system-root", "@@!!python/object/apply:os.system ['touch x']\n", "(root)",
        r"'!!python/object/apply:os.system' is not allowed"),
    Bad("tag-python-name", HEAD + "description: @@!!python/name:os.system ''\n" + HOLD, "description",
        r"is not allowed: only plain strings, numbers"),
    Bad("tag-python-module-map", HEAD + "start: @@!!python/object:os.PathLike {}\n" + HOLD, "start",
        r"is not allowed: only plain mappings, lists"),
    Bad("tag-set", HEAD + "description: @@!!set {a, b}\n" + HOLD, "description", r"'!!set' is not allowed"),
    Bad("tag-binary", HEAD + "description: @@!!binary aGVsbG8=\n" + HOLD, "description", r"'!!binary' is not allowed"),
    Bad("tag-custom", HEAD + "description: @@!local thing\n" + HOLD, "description",
        r"'!local' is not allowed: .*quote the value if it is text"),
    Bad("tag-int-hex", _leg("kind: hold, duration_s: @@!!int 0x1F"), "legs[0].duration_s",
        r"'0x1F' is not a valid '!!int' value: write a decimal integer"),
    Bad("billion-laughs", LAUGHS, "f[0][3][3][7][2][1]", r"expands to more than 100000 values"),
    Bad("recursive-alias-list", HEAD + "legs: &a [@@*a]\n", "legs[0]", r"recursive alias '\*a'"),
    Bad("recursive-alias-map", "odinc: 1\nvehicle: &v {preset: odin, extra: @@*v}\n" + HOLD,
        "vehicle.extra", r"recursive alias '\*v'"),
    Bad("undefined-alias", HEAD + "legs: @@*nope\n", "(root)", r"malformed YAML: .*undefined alias"),
    Bad("deep-nesting", DEEP, "legs" + "[0]" * 63, r"nesting deeper than 64 levels"),
    Bad("duplicate-key", GOOD + "@@name: again\n", "name", r"duplicate key 'name' \(first given at line 2\): give each key once"),
    Bad("merge-key", HEAD + "base: &b {kind: hold}\nlegs: [{@@<<: *b, duration_s: 1}]\n", "legs[0]",
        r"merge keys \('<<'\) are not supported; write the keys out"),
    Bad("int-key", GOOD + "@@1: one\n", "(root)", r"keys must be plain strings \(field names\), not a number"),
    Bad("null-key", GOOD + "@@~: nothing\n", "(root)", r"keys must be plain strings .*not null"),
    Bad("list-key", GOOD + "? @@[a, b]\n: 1\n", "(root)", r"keys must be plain strings .*not a list"),
    Bad("escape-in-key", GOOD + '@@"\\e[2Jx": 1\n', r"\x1b[2Jx", r"unknown key '\\x1b\[2Jx': allowed here: odinc, name"),
    # --- format version --------------------------------------------------------------------
    Bad("version-2", "odinc: @@2\nvehicle: odin\n" + HOLD, "odinc", r"'odinc: 1' is required \(got 2\)"),
    Bad("version-string", "odinc: @@'1'\nvehicle: odin\n" + HOLD, "odinc", r"'odinc: 1' is required \(got '1'\)"),
    Bad("version-float", "odinc: @@1.0\nvehicle: odin\n" + HOLD, "odinc", r"'odinc: 1' is required \(got 1.0\)"),
    Bad("version-bool", "odinc: @@true\nvehicle: odin\n" + HOLD, "odinc", r"'odinc: 1' is required \(got true\)"),
    Bad("version-missing", "@@vehicle: odin\n" + HOLD, "(root)", r"'odinc: 1' is required \(got missing\)"),
    # --- names: they name output files ------------------------------------------------------
    Bad("name-traversal", HEAD.replace("probe", "@@../../etc/x") + HOLD, "name", r"letters, digits, '.', '_', '-'"),
    Bad("name-absolute", HEAD.replace("probe", "@@/tmp/x") + HOLD, "name", r"letters, digits"),
    Bad("name-backslash", HEAD.replace("probe", "@@'..\\\\x'") + HOLD, "name", r"letters, digits"),
    Bad("name-hidden", HEAD.replace("probe", "@@.hidden") + HOLD, "name", r"letters, digits"),
    Bad("name-newline", HEAD.replace("probe", '@@"probe\\n"') + HOLD, "name", r"letters, digits"),
    Bad("name-space", HEAD.replace("probe", "@@my mission") + HOLD, "name", r"no spaces"),
    Bad("name-too-long", HEAD.replace("probe", "@@" + "n" * 65) + HOLD, "name", r"at most 64"),
    Bad("name-number", HEAD.replace("probe", "@@42") + HOLD, "name", r"must be a string, got 42"),
    # --- unknown keys, with "did you mean" ---------------------------------------------------
    Bad("unknown-top-key", GOOD + "@@discretize: {ramp_s: 1}\n", "discretize",
        r"unknown key 'discretize': did you mean 'discretise'\? allowed here: .*legs"),
    Bad("unknown-leg-key", HEAD + "legs:\n  - kind: hold\n    @@duraton_s: 1\n", "legs[0].duraton_s",
        r"did you mean 'duration_s'\? allowed here: name, kind, duration_s"),
    Bad("unknown-vehicle-key", "odinc: 1\nvehicle: {preset: odin, @@mass: 100}\n" + HOLD, "vehicle.mass",
        r"did you mean 'mass_kg'\?"),
    Bad("unknown-start-key", GOOD + "start: {@@postion_m: [0, 0, 1]}\n", "start.postion_m",
        r"did you mean 'position_m'\? allowed here: position_m, attitude_deg"),
    Bad("unknown-discretise-key", GOOD + "discretise: {@@ramp: 1}\n", "discretise.ramp", r"did you mean 'ramp_s'\?"),
    Bad("unknown-thrusters-key", GOOD + "thrusters: {preset: odin8, @@faild: [V2]}\n", "thrusters.faild",
        r"did you mean 'failed'\?"),
    Bad("unknown-unit-key", GOOD + _unit(", @@postion_m: [0, 0, 0]"), "thrusters.units[0].postion_m",
        r"did you mean 'position_m'\?"),
    Bad("yaml11-bool-key", GOOD + "@@yes: 1\n", "yes", r"unknown key 'yes': allowed here"),
    # --- unknown presets, kinds, profiles and other choices ----------------------------------
    Bad("unknown-vehicle-preset", "odinc: 1\nvehicle: @@odni\n" + HOLD, "vehicle",
        r"unknown vehicle preset 'odni': did you mean 'odin'\? known: odin"),
    Bad("unknown-vehicle-preset-key", "odinc: 1\nvehicle: {preset: @@Odin}\n" + HOLD, "vehicle.preset",
        r"did you mean 'odin'\? expected 'odin'"),
    Bad("unknown-thruster-preset", GOOD + "thrusters: @@odin9\n", "thrusters",
        r"unknown thrusters preset 'odin9': did you mean 'odin8'\? known: odin8"),
    Bad("unknown-kind", _leg("kind: @@translat, delta_m: [1, 0, 0], duration_s: 5"),
        "legs[0].kind", r"did you mean 'translate'\? allowed: translate, rotate, twist, hold, settle"),
    Bad("kind-missing", HEAD + "legs: [@@{duration_s: 1}]\n", "legs[0]", r"every leg needs 'kind', one of: translate"),
    Bad("kind-number", _leg("kind: @@3, duration_s: 1"), "legs[0].kind", r"unknown leg kind 3: allowed: translate"),
    Bad("leg-is-scalar", HEAD + "legs: [@@hold]\n", "legs[0]", r"a leg is a mapping with 'kind' \(one of: .*\), got 'hold'"),
    Bad("unknown-profile", GOOD + "profile: @@linear\n", "profile", r"expected 'cubic' or 'quintic'"),
    Bad("unknown-leg-profile", _leg("kind: rotate, axis: yaw, angle_deg: 9, duration_s: 5, profile: @@cubik"),
        "legs[0].profile", r"did you mean 'cubic'\? expected 'cubic' or 'quintic'"),
    Bad("unknown-ramp-mode", GOOD + "discretise: {ramp_mode: @@centered}\n", "discretise.ramp_mode",
        r"did you mean 'centred'\? expected 'insert' or 'centred'"),
    Bad("unknown-frame", _leg("kind: translate, delta_m: [1, 0, 0], frame: @@world, duration_s: 5"),
        "legs[0].frame", r"expected 'body' or 'earth'"),
    Bad("unknown-axis", _leg("kind: rotate, axis: @@yew, angle_deg: 9, duration_s: 5"), "legs[0].axis",
        r"did you mean 'yaw'\? allowed: roll, pitch, yaw or a non-zero body vector"),
    Bad("zero-axis", _leg("kind: rotate, axis: @@[0, 0, 0], angle_deg: 9, duration_s: 5"), "legs[0].axis",
        r"roll, pitch, yaw or a non-zero body vector"),
    # A huge axis was refused as "a non-zero body vector", which it is (found by an audit).
    Bad("huge-axis", _leg("kind: rotate, axis: @@[1.0e+300, 0, 0], angle_deg: 9, duration_s: 5"),
        "legs[0].axis", r"body vector \[ax, ay, az\] \(of length 1e-9 to 1e6: it is scaled to unit length\)"),
    Bad("unknown-allocation", GOOD + "thrusters: {allocation: @@pnv}\n", "thrusters.allocation",
        r"did you mean 'pinv'\? expected 'pinv' or 'bounded'"),
    Bad("restoring-off", GOOD + "restoring: @@off\n", "restoring", r"'off' is not allowed: expected 'compensate' or 'ignore'"),
    # --- numbers: finite, in a physical range, numbers at all ---------------------------------
    Bad("nan", _leg("kind: hold, duration_s: @@.nan"), "legs[0].duration_s", r"must be a finite number"),
    Bad("inf", _leg("kind: hold, duration_s: @@.inf"), "legs[0].duration_s", r"must be a finite number"),
    Bad("minus-inf-in-vector", _leg("kind: translate, delta_m: [1, @@-.inf, 0], duration_s: 5"),
        "legs[0].delta_m[1]", r"must be a finite number"),
    Bad("duration-1e300", _leg("kind: hold, duration_s: @@1e300"), "legs[0].duration_s", r"out of range: must be <= 86400"),
    Bad("duration-negative", _leg("kind: hold, duration_s: @@-1"), "legs[0].duration_s", r"must be >= 0.01"),
    Bad("duration-zero", _leg("kind: hold, duration_s: @@0"), "legs[0].duration_s", r"must be >= 0.01"),
    Bad("duration-1e-10", _leg("kind: hold, duration_s: @@1.0e-10"), "legs[0].duration_s", r"must be >= 0.01"),
    Bad("integer-400-digits", _leg("kind: hold, duration_s: @@" + "9" * 400), "legs[0].duration_s",
        r"integer of 400 digits is out of any physical range"),
    Bad("number-as-string", _leg("kind: hold, duration_s: @@'10'"), "legs[0].duration_s", r"must be a number, got '10'"),
    Bad("number-as-bool", _leg("kind: hold, duration_s: @@true"), "legs[0].duration_s", r"must be a number, got true"),
    Bad("number-as-list", _leg("kind: hold, duration_s: @@[10]"), "legs[0].duration_s", r"must be a number"),
    Bad("number-yaml11-hex", _leg("kind: hold, duration_s: @@0x10"), "legs[0].duration_s",
        r"must be a number, got '0x10' \(write numbers in decimal\)"),
    Bad("number-yaml11-sexagesimal", _leg("kind: hold, duration_s: @@1:30"), "legs[0].duration_s",
        r"must be a number, got '1:30' \(write numbers in decimal, not as sexagesimal"),
    Bad("number-yaml11-underscore", _leg("kind: hold, duration_s: @@1_000"), "legs[0].duration_s",
        r"without '_' separators"),
    Bad("start-pitch-95", GOOD + "start: {attitude_deg: [0, @@95, 0]}\n", "start.attitude_deg[1]", r"must be <= 89"),
    Bad("start-depth-20km", GOOD + "start: {position_m: [0, 0, @@20000]}\n", "start.position_m[2]", r"must be <= 11000"),
    Bad("mass-negative", "odinc: 1\nvehicle: {preset: odin, mass_kg: @@-5}\n" + HOLD, "vehicle.mass_kg", r"must be >= 0.1"),
    Bad("mass-1e-300", "odinc: 1\nvehicle: {preset: odin, mass_kg: @@1.0e-300}\n" + HOLD, "vehicle.mass_kg", r"must be >= 0.1"),
    Bad("mass-1e9", "odinc: 1\nvehicle: {preset: odin, mass_kg: @@1e9}\n" + HOLD, "vehicle.mass_kg", r"must be <= 100000"),
    Bad("inertia-zero", "odinc: 1\nvehicle: {preset: odin, inertia_kg_m2: [@@0, 5, 5]}\n" + HOLD,
        "vehicle.inertia_kg_m2[0]", r"must be >= 0.0001"),
    Bad("drag-negative", "odinc: 1\nvehicle: {preset: odin, drag: [231, 231, 231, 3, 3, @@-3]}\n" + HOLD,
        "vehicle.drag[5]", r"must be >= 0"),
    Bad("ramp-zero", GOOD + "discretise: {ramp_s: @@0}\n", "discretise.ramp_s", r"must be >= 0.01"),
    Bad("ramp-61", GOOD + "discretise: {ramp_s: @@61}\n", "discretise.ramp_s", r"must be <= 60"),
    Bad("sample-rate-1e9", GOOD + "discretise: {sample_rate_hz: @@1e9}\n", "discretise.sample_rate_hz", r"must be <= 1000"),
    # --- discretise.method and max_plateau_s (issue 9) ---------------------------------------
    Bad("method-typo", GOOD + "discretise: {method: @@shoting}\n", "discretise.method",
        r"did you mean 'shooting'\? expected 'impulse' or 'shooting'"),
    Bad("method-number", GOOD + "discretise: {method: @@1}\n", "discretise.method",
        r"expected 'impulse' or 'shooting'"),
    Bad("max-plateau-key-typo", GOOD + "discretise: {@@max_plateau: 3}\n", "discretise.max_plateau",
        r"did you mean 'max_plateau_s'\?"),
    Bad("max-plateau-zero", GOOD + "discretise: {max_plateau_s: @@0}\n", "discretise.max_plateau_s", r"must be >= 0.1"),
    Bad("max-plateau-negative", GOOD + "discretise: {max_plateau_s: @@-5}\n", "discretise.max_plateau_s", r"must be >= 0.1"),
    Bad("max-plateau-nan", GOOD + "discretise: {max_plateau_s: @@.nan}\n", "discretise.max_plateau_s", r"finite"),
    Bad("max-plateau-huge", GOOD + "discretise: {max_plateau_s: @@1e9}\n", "discretise.max_plateau_s", r"must be <= 86400"),
    Bad("max-plateau-text", GOOD + "discretise: {max_plateau_s: @@'5 s'}\n", "discretise.max_plateau_s", r"number"),
    Bad("track-path-text", GOOD + "discretise: {track_path: @@yes}\n", "discretise.track_path", r"must be true or false"),
    Bad("track-path-number", GOOD + "discretise: {track_path: @@1}\n", "discretise.track_path", r"must be true or false"),
    Bad("angle-1e6", _leg("kind: rotate, axis: yaw, angle_deg: @@1e6, duration_s: 5"), "legs[0].angle_deg", r"must be <= 3600"),
    Bad("distance-1e9", _leg("kind: translate, delta_m: [@@1e9, 0, 0], duration_s: 5"), "legs[0].delta_m[0]",
        r"must be <= 10000"),
    Bad("too-fast-translate", _leg("kind: translate, delta_m: @@[100, 0, 0], duration_s: 1"), "legs[0].delta_m",
        r"100 m/s on average; at most 10 m/s .* make duration_s at least 10 s"),
    Bad("too-fast-rotate", _leg("kind: rotate, axis: yaw, angle_deg: @@-720, duration_s: 1"), "legs[0].angle_deg",
        r"at most 360 deg/s .* at least 2 s"),
    Bad("too-fast-twist", _leg("kind: twist, angular_deg: @@[0, 0, 3600], duration_s: 2"), "legs[0].angular_deg",
        r"at most 360 deg/s"),
    Bad("mission-longer-than-a-day", HEAD + "legs: @@[{kind: hold, duration_s: 86400}, {kind: hold, duration_s: 1}]\n",
        "legs", r"86401 s in all; a mission may last at most 86400 s"),
    Bad("too-many-samples", HEAD + "discretise: {sample_rate_hz: @@1000}\nlegs: [{kind: hold, duration_s: 2000}]\n",
        "discretise.sample_rate_hz", r"over the mission's 2000 s and at least 1.8 s of ramps is 2001800 thruster samples; at most "
        r"1000000 are allowed: lower sample_rate_hz to at most 499.55 Hz"),
    # --- types and lengths -----------------------------------------------------------------------
    Bad("vector-2-items", _leg("kind: translate, delta_m: @@[1, 0], duration_s: 5"), "legs[0].delta_m",
        r"has 2 items; expected 3"),
    Bad("vector-4-items", _leg("kind: translate, delta_m: @@[1, 0, 0, 0], duration_s: 5"), "legs[0].delta_m",
        r"has 4 items; expected 3"),
    Bad("vector-scalar", _leg("kind: translate, delta_m: @@1, duration_s: 5"), "legs[0].delta_m", r"must be a list"),
    Bad("drag-5-items", "odinc: 1\nvehicle: {preset: odin, drag: @@[1, 2, 3, 4, 5]}\n" + HOLD, "vehicle.drag",
        r"has 5 items; expected 6"),
    Bad("legs-empty", HEAD + "legs: @@[]\n", "legs", r"has 0 items; expected at least 1"),
    Bad("legs-missing", "@@" + HEAD, "legs", r"required field is missing"),
    Bad("legs-mapping", HEAD + "legs: @@{kind: hold, duration_s: 1}\n", "legs", r"must be a list"),
    Bad("leg-field-missing", HEAD + "legs:\n  - @@kind: hold\n", "legs[0].duration_s", r"required field is missing"),
    Bad("vehicle-missing", "@@odinc: 1\n" + HOLD, "vehicle", r"required field is missing"),
    Bad("vehicle-null", "odinc: 1\nvehicle:@@\n" + HOLD, "vehicle", r"must be a mapping of keys, got null"),
    Bad("vehicle-list", "odinc: 1\nvehicle: @@[odin]\n" + HOLD, "vehicle", r"must be a mapping of keys"),
    Bad("vehicle-incomplete", "odinc: 1\nvehicle: @@{mass_kg: 100}\n" + HOLD, "vehicle",
        r"must give every field; missing: added_mass_kg, .* \(or start from a preset: preset: odin\)"),
    Bad("start-null", GOOD + "start: @@~\n", "start", r"must be a mapping of keys, got null"),
    Bad("description-number", GOOD + "description: @@5\n", "description", r"must be a string"),
    Bad("description-huge", GOOD + "description: @@" + "x" * 10_001 + "\n", "description", r"at most 10000 characters"),
    Bad("leg-name-long", _leg("kind: hold, duration_s: 1, name: @@" + "x" * 65), "legs[0].name", r"at most 64 characters"),
    # --- thrusters ----------------------------------------------------------------------------------
    Bad("failed-unknown", GOOD + "thrusters: {preset: odin8, failed: [@@V9]}\n", "thrusters.failed[0]",
        r"no thruster is named 'V9': known: H1, H2, H3, H4, V1, V2, V3, V4"),
    Bad("failed-typo", GOOD + "thrusters: {preset: odin8, failed: [V1, @@v2]}\n", "thrusters.failed[1]",
        r"did you mean 'V2'\?"),
    Bad("failed-not-in-units", GOOD.replace("legs:", "thrusters: {failed: [@@H1], units: [{name: A, position_m: "
        "[0, 0, 0], direction: [1, 0, 0], curve: {voltage_v: [-1, 1], thrust_n: [-1, 1]}}]}\nlegs:"),
        "thrusters.failed[0]", r"no thruster is named 'H1': known: A"),
    Bad("unit-failed-yes", GOOD + _unit(", failed: @@yes"), "thrusters.units[0].failed", r"must be true or false, got 'yes'"),
    Bad("unit-failed-1", GOOD + _unit(", failed: @@1"), "thrusters.units[0].failed", r"must be true or false, got 1"),
    Bad("units-empty", GOOD + "thrusters: {units: @@[]}\n", "thrusters.units", r"expected at least 1"),
    Bad("curve-decreasing", GOOD + _unit(curve="@@{voltage_v: [1, -1], thrust_n: [-1, 1]}"),
        "thrusters.units[0].curve", r"voltage_v must be strictly increasing"),
    Bad("curve-lengths", GOOD + _unit(curve="@@{voltage_v: [-1, 0, 1], thrust_n: [-1, 1]}"),
        "thrusters.units[0].curve", r"3 points but thrust_n has 2: give one thrust per voltage"),
    Bad("curve-never-zero", GOOD + _unit(curve="@@{voltage_v: [-1, 1], thrust_n: [1, 2]}"),
        "thrusters.units[0].curve", r"must include zero thrust"),
    Bad("direction-zero", GOOD + "thrusters:\n  units:\n    - {name: A, position_m: [0, 0, 0], direction: @@[0, 0, 0], "
        "curve: {voltage_v: [-1, 1], thrust_n: [-1, 1]}}\n", "thrusters.units[0].direction", r"non-zero vector"),
    # At the repeat (the second unit's name), not at the section (found by an audit).
    Bad("unit-names-repeated", GOOD + "thrusters:\n  units:\n" + "".join(
        "    - {name: " + mark + "A, position_m: [0, 0, 0], direction: [1, 0, 0], curve: "
        "{voltage_v: [-1, 1], thrust_n: [-1, 1]}}\n" for mark in ("", "@@")),
        "thrusters.units[1].name", r"thruster names must be unique; repeated: A"),
    # At the depth that puts the bulb's top out of the water, not at `preset:`.
    Bad("bulb-above-surface", GOOD + "bulb:\n  preset: pool_scale\n  nose_m: [-4, 0, @@0.2]\n",
        "bulb.nose_m[2]", r"the bulb's top would be 0.3 m above the free surface"),
    Bad("bulb-radius-above-surface", GOOD + "bulb:\n  preset: pool_scale\n  radius_m: @@3\n",
        "bulb.radius_m", r"must be under water"),
]


def _problems(raw: bytes):
    with pytest.raises(MissionError) as info:
        parse_mission_text(raw, "m.yaml", "m")
    return info.value.problems


def _check(case: Bad, problems) -> None:
    _, line, col = _marked(case.text)
    hits = [p for p in problems if format_path(p.path) == case.path]
    shown = "\n".join(str(p) for p in problems)
    assert len(hits) == 1, f"no single problem at {case.path}:\n{shown}"
    p = hits[0]
    assert (p.file, p.line, p.column) == ("m.yaml", line, col), shown
    assert re.search(case.allowed, p.message), shown
    for q in problems:
        assert LOCATED.match(str(q)) and "\n" not in str(q) and "\x1b" not in str(q), str(q)


@pytest.mark.parametrize("case", [c.param() for c in PARSE_CASES])
def test_bad_mission_text(case: Bad):
    """Each bad file: the field path, the line and column of the offending value, and a
    message that says what is allowed."""
    raw, _, _ = _marked(case.text)
    _check(case, _problems(raw))


def test_unknown_key_also_reports_the_field_it_was_meant_for():
    """``duraton_s``: the typo and the then-missing ``duration_s``, each in its place."""
    raw = (HEAD + "legs:\n  - kind: hold\n    duraton_s: 1\n").encode()
    lines = [str(p) for p in _problems(raw)]
    assert lines == [
        "m.yaml:5:5: legs[0].duration_s: required field is missing",
        ("m.yaml:6:5: legs[0].duraton_s: unknown key 'duraton_s': did you mean 'duration_s'? "
         "allowed here: name, kind, duration_s"),
    ]


# --- valid in isolation, invalid in sequence: found while planning, located in the file --------
PLAN_CASES = [
    Bad("settle-changes-yaw", _leg("kind: settle, attitude_deg: @@[0, -10, 30], duration_s: 2"),
        "legs[0].attitude_deg", r"yaw 30° differs from the current yaw 0°: a settle only changes roll and pitch"),
    Bad("settle-after-yaw-turn", HEAD + "legs:\n  - {kind: rotate, axis: yaw, angle_deg: 90, duration_s: 5}\n"
        "  - {kind: settle, attitude_deg: @@[0, -10, 0], duration_s: 2}\n", "legs[1].attitude_deg",
        r"yaw 0° differs from the current yaw 90°"),
    Bad("translate-zero", _leg("kind: translate, delta_m: @@[0, 0, 0], duration_s: 5"), "legs[0].delta_m",
        r"is zero \(shorter than 1e-09 m\): a translate must move; use a 'hold' leg"),
    # Found by the fuzz campaign: a delta of 5e-324 m (or 1e-200 m) has norm 0, its square
    # underflowing, and its direction divided by zero (RuntimeWarnings, NaN flows, exit 0).
    Bad("translate-subnormal", _leg("kind: translate, delta_m: @@[5.0e-324, 0, 0], duration_s: 5"),
        "legs[0].delta_m", r"is zero \(shorter than 1e-09 m\)"),
    Bad("translate-underflowing", _leg("kind: translate, delta_m: @@[1.0e-200, 0, 0], duration_s: 5"),
        "legs[0].delta_m", r"is zero \(shorter than 1e-09 m\)"),
    Bad("rotate-underflowing", _leg("kind: rotate, axis: yaw, angle_deg: @@1.0e-200, duration_s: 5"),
        "legs[0].angle_deg", r"is zero \(less than 1e-09 rad\): a rotate must turn"),
    Bad("translate-zero-in-sequence", _leg("kind: sequence, legs: [{kind: hold, duration_s: 1}, "
        "{kind: translate, delta_m: @@[0, 0, 0], duration_s: 5}]"), "legs[0].legs[1].delta_m", r"use a 'hold' leg"),
    Bad("rotate-zero", _leg("kind: rotate, axis: pitch, angle_deg: @@0, duration_s: 5"), "legs[0].angle_deg",
        r"a rotate must turn; use a 'hold' leg"),
    Bad("twist-zero", HEAD + "legs: [@@{kind: twist, duration_s: 5}]\n", "legs[0]",
        r"both zero \(below 1e-09 m and rad\): a twist must move; use a 'hold' leg"),
    Bad("settle-in-parallel", _leg("kind: parallel, legs: [{kind: translate, delta_m: [1, 0, 0], duration_s: 5}, "
        "@@{kind: settle, attitude_deg: [0, -10, 0], duration_s: 2}]"), "legs[0].legs[1]",
        r"cannot be a member of a 'parallel'.*put it before or after the parallel"),
    Bad("settle-in-sequence-in-parallel", _leg("kind: parallel, legs: [{kind: sequence, legs: [{kind: hold, "
        "duration_s: 1}, @@{kind: settle, attitude_deg: [0, -10, 0], duration_s: 2}]}]"), "legs[0].legs[0].legs[1]",
        r"cannot be a member of a 'parallel'"),
    Bad("centred-plateau-shorter-than-ramp", HEAD + "discretise: {ramp_mode: centred, ramp_s: 5}\nlegs:\n"
        "  - @@kind: translate\n    delta_m: [1, 0, 0]\n    duration_s: 10\n", "legs[0]",
        r"centred ramps need every plateau at least ramp_s = 5 s long.*use ramp_mode: insert, a shorter ramp_s"),
]


@pytest.mark.parametrize("case", [c.param() for c in PLAN_CASES])
def test_bad_plan(case: Bad):
    raw, _, _ = _marked(case.text)
    loaded = parse_mission_text(raw, "m.yaml", "m")
    with pytest.raises(MissionError) as info:
        compile_mission(loaded.mission)
    _check(case, info.value.located(loaded.source.locate).problems)


def test_the_current_yaw_a_settle_refusal_prints_can_be_copied_into_the_mission():
    """The refusal of a settle that changes the yaw prints the current yaw; a user who copies
    it into the settle must get a mission that plans (the check allows 1e-6°). A twist
    ends at a yaw that is no round number: printed to six significant digits (-117.603°),
    the copied value was 3e-4° off and refused again, naming "the current yaw -117.603°"
    once more."""
    twist = ("  - {kind: twist, linear_m: [1, 0, 0], angular_deg: [10, -20, 60], duration_s: 14}\n"
             "  - {kind: settle, attitude_deg: [0, 0, %s], duration_s: 8}\n")
    text = HEAD + "start: {attitude_deg: [5, -10, 170]}\nlegs:\n" + twist
    with pytest.raises(MissionError) as info:
        compile_mission(parse_mission_text((text % "0").encode(), "m.yaml", "m").mission)
    (problem,) = info.value.problems
    printed = re.search(r"the current yaw (\S+)°", str(problem)).group(1)
    assert printed != "-117.603"  # the twist's end yaw, to more digits than before
    compile_mission(parse_mission_text((text % printed).encode(), "m.yaml", "m").mission)


# --- the command line, in process ----------------------------------------------------------------------
runner = CliRunner()


def _invoke(args, cwd: Path):
    old = Path.cwd()
    os.chdir(cwd)
    try:
        result = runner.invoke(app, [str(a) for a in args])
    finally:
        os.chdir(old)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    return result


def _files(root: Path) -> set:
    return {p.relative_to(root).as_posix() for p in root.rglob("*")}


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_check_lists_every_bad_file_one_located_line_each(tmp_path):
    _write(tmp_path, "a.yaml", _leg("kind: hold, duration_s: -1"))
    _write(tmp_path, "b.yaml", "odinc: 1\nvehicle: odni\n" + HOLD)
    _write(tmp_path, "c.yaml", GOOD)
    result = _invoke(["check", "a.yaml", "b.yaml", "c.yaml"], tmp_path)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        "a.yaml:5:30: legs[0].duration_s: -1 is out of range: must be >= 0.01",
        ("b.yaml:2:10: vehicle: unknown vehicle preset 'odni': did you mean 'odin'? known: odin "
         "(or a mapping of fields)"),
    ]
    assert result.stdout.startswith("c.yaml: ok: probe")


def test_compile_writes_nothing_when_one_mission_is_bad(tmp_path):
    """Nothing written, nothing lost: earlier outputs in -o DIR are left as they were."""
    _write(tmp_path, "good.yaml", GOOD)
    _write(tmp_path, "bad.yaml", GOOD.replace("duration_s: 10", "duration_s: .nan"))
    out = tmp_path / "out"
    out.mkdir()
    (out / "probe.upload.csv").write_text("yesterday's upload\n")
    result = _invoke(["compile", "good.yaml", "bad.yaml", "-o", "out"], tmp_path)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == ["bad.yaml:7:17: legs[0].duration_s: must be a finite number, got nan"]
    assert _files(out) == {"probe.upload.csv"}
    assert (out / "probe.upload.csv").read_text() == "yesterday's upload\n"


def test_compile_refuses_two_missions_of_one_name(tmp_path):
    _write(tmp_path, "one.yaml", GOOD)
    _write(tmp_path, "two.yaml", GOOD.replace("[1, 0, 0]", "[2, 0, 0]"))
    result = _invoke(["compile", "one.yaml", "two.yaml", "-o", "out"], tmp_path)
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert [line.split(": ", 1)[0] for line in lines] == ["one.yaml:2:7", "two.yaml:2:7"]
    assert all(LOCATED.match(x) and "names more than one mission" in x for x in lines)
    assert not (tmp_path / "out").exists()


def test_compile_name_cannot_escape_the_output_dir(tmp_path):
    _write(tmp_path, "m.yaml", GOOD.replace("name: probe", "name: ../../escaped"))
    before = _files(tmp_path)
    result = _invoke(["compile", "m.yaml", "-o", "out/sub"], tmp_path)
    assert result.exit_code == 2
    assert result.stderr.startswith("m.yaml:2:7: name: '../../escaped' is not a valid name")
    assert _files(tmp_path) == before and not (tmp_path.parent / "escaped.upload.csv").exists()


def test_compile_plan_error_is_located(tmp_path):
    _write(tmp_path, "m.yaml", _leg("kind: settle, attitude_deg: [0, -10, 30], duration_s: 2"))
    result = _invoke(["compile", "m.yaml", "-o", "out"], tmp_path)
    assert result.exit_code == 2
    assert result.stderr.startswith("m.yaml:5:34: legs[0].attitude_deg: yaw 30° differs"), result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args, line",
    [
        (["compile", "m.yaml", "--format", "xml"], "odinc: --format: 'xml' is not one of text, json"),
        (["table", "m.yaml", "--format", "xml"], "odinc: --format: 'xml' is not one of text, csv, json"),
        (["plan", "m.yaml", "--format", "xml"], "odinc: --format: 'xml' is not one of text, json"),
        (["compile", "m.yaml", "--frobnicate"],
         "odinc: --frobnicate: no such option (did you mean --format?); see odinc compile --help"),
        (["simulate", "m.yaml", "--plott", "x.png"],
         "odinc: --plott: no such option (did you mean --plot or --plot-controls?); see odinc simulate --help"),
        (["compile", "m.yaml", "--method", "shoot"], "odinc: --method: 'shoot' is not one of impulse, shooting"),
        (["check", "m.yaml", "--method", "bogus"], "odinc: --method: 'bogus' is not one of impulse, shooting"),
        (["simulate", "m.yaml", "--method", "Impulse"],
         "odinc: --method: 'Impulse' is not one of impulse, shooting"),
        (["simulate", "m.yaml", "--control", "pcw"],
         "odinc: --control: 'pcw' is not one of continuous, pwc, thrusters"),
        (["simulate", "m.yaml", "--monte-carlo", "-1"],
         "odinc: --monte-carlo: expected a number of runs in [1, 1000000], got -1"),
        (["simulate", "m.yaml", "--monte-carlo", "many"], "odinc: --monte-carlo: expected a whole number, got 'many'"),
        (["simulate", "m.yaml", "--tolerance-m", "x"], "odinc: --tolerance-m: expected a number, got 'x'"),
        (["table", "m.yaml", "--method"], "odinc: --method: requires an argument"),
        (["table", "m.yaml", "other.yaml"], "odinc: other.yaml: unexpected extra argument; see odinc table --help"),
        (["compile"], "odinc: MISSION...: missing argument; see odinc compile --help"),
        (["simulate"], "odinc: MISSION: missing argument; see odinc simulate --help"),
        (["verify"], "odinc: MANIFEST: missing argument; see odinc verify --help"),
        (["launch", "m.yaml"], "odinc: launch: no such command (did you mean plan?); see odinc --help"),
        (["verifx", "m.yaml"], "odinc: verifx: no such command (did you mean verify?); see odinc --help"),
        (["--frobnicate"], "odinc: --frobnicate: no such option; see odinc --help"),
    ],
)
def test_bad_options_exit_2_in_one_line(tmp_path, args, line):
    """A bad option or argument: one line on stderr, ``odinc: --option: message``, exit 2,
    no Rich box, nothing written."""
    _write(tmp_path, "m.yaml", GOOD)
    result = _invoke(args, tmp_path)
    assert result.exit_code == 2
    assert result.stderr == line + "\n"
    assert result.stdout == ""
    assert _files(tmp_path) == {"m.yaml"}


@pytest.mark.parametrize("out", ["afile", "afile/sub"])
def test_compile_out_dir_that_is_a_file(tmp_path, out):
    _write(tmp_path, "m.yaml", GOOD)
    _write(tmp_path, "afile", "not a directory\n")
    result = _invoke(["compile", "m.yaml", "-o", out], tmp_path)
    assert result.exit_code == 2 and "internal error" not in result.stderr
    assert (tmp_path / "afile").read_text() == "not a directory\n"


def test_compile_never_overwrites_its_input(tmp_path):
    text = GOOD.replace("name: probe", "name: m")
    _write(tmp_path, "m.plan.json", text)
    result = _invoke(["compile", "m.plan.json", "-o", "."], tmp_path)
    assert (tmp_path / "m.plan.json").read_text() == text
    assert result.exit_code == 2


# --- end to end: python -m odinc (two processes, started at once) -----------------------------
E2E = {
    "check": (["check", "bad.yaml", "evil.yaml", "laughs.yaml", "nope.yaml"], {
        "bad.yaml": "odinc: 1\nlegs: [a, b\nvehicle: odin\n",
        "evil.yaml": "odinc: 1\nvehicle: odin\nlegs: !!python/object/apply:os.system ['touch PWNED']\n",
        "laughs.yaml": LAUGHS.replace("@@", ""),
    }),
    "compile": (["compile", "short.yaml", "escape.yaml", "-o", "out"], {
        "short.yaml": GOOD.replace("[1, 0, 0]", "[1, 0]"),
        "escape.yaml": GOOD.replace("probe", "../../x"),
    }),
}


@pytest.fixture(scope="module")
def e2e(tmp_path_factory):
    runs = {}
    for key, (args, files) in E2E.items():
        cwd = tmp_path_factory.mktemp(key)
        for name, text in files.items():
            (cwd / name).write_text(text)
        proc = subprocess.Popen([sys.executable, "-m", "odinc", *args], cwd=cwd, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        runs[key] = (cwd, set(files), proc)
    return {key: (cwd, files, *_finish(proc)) for key, (cwd, files, proc) in runs.items()}


def _finish(proc):
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, unwrapped(err)  # one logical line per message


def test_end_to_end_check(e2e):
    """Malformed YAML, an os.system tag (not run), an alias bomb and a missing file: one
    line each, exit 2, no traceback."""
    cwd, files, code, out, err = e2e["check"]
    assert code == 2 and out == ""
    assert "Traceback" not in err and "internal error" not in err
    lines = err.splitlines()
    assert [x.split(":", 1)[0] for x in lines] == ["bad.yaml", "evil.yaml", "laughs.yaml", "nope.yaml"]
    assert all(LOCATED.match(x) for x in lines[:3]), err
    assert lines[3] == "nope.yaml: no such file"
    assert _files(cwd) == files  # no PWNED


def test_end_to_end_compile(e2e):
    """A schema violation and a name that climbs out of -o DIR: exit 2, nothing written."""
    cwd, files, code, out, err = e2e["compile"]
    assert code == 2 and out == ""
    assert "Traceback" not in err and "internal error" not in err
    assert err.splitlines() == [
        "short.yaml:6:14: legs[0].delta_m: has 2 items; expected 3",
        ("escape.yaml:2:7: name: '../../x' is not a valid name: letters, digits, '.', '_', '-', "
         "starting with a letter or digit (at most 64, no spaces)"),
    ]
    assert _files(cwd) == files and not (cwd.parent / "x.upload.csv").exists()
