"""``NAME.manifest.json`` (spec 6.1): what made a compile's outputs and the SHA-256 of each,
so that an upload file can be tied to its mission and checked before a dive
(``odinc verify``). The same resolved inputs go into plan.json (``"inputs"``).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from typing import TextIO, cast

import numpy as np

from odinc.compiler.pipeline import CompiledMission
from odinc.report.atomic import FileContent
from odinc.report.json_output import to_json
from odinc.report.numtext import num
from odinc.report.plan_views import written_by

#: The manifest's own format (its keys), independent of odinc's version.
MANIFEST_VERSION = 1


def _vec(a) -> list[float]:
    return [num(x) for x in np.asarray(a, dtype=float).ravel()]


class OutputDigest:
    """The SHA-256 and size of an output, taken from the bytes as they are written."""

    def __init__(self) -> None:
        self._sha = hashlib.sha256()
        self.bytes = 0

    def update(self, data: bytes) -> None:
        self._sha.update(data)
        self.bytes += len(data)

    @property
    def sha256(self) -> str:
        return self._sha.hexdigest()


class _DigestingText:
    """A text file that hashes what it writes (UTF-8, as the outputs are written: ``\n``
    line ends, no translation) before passing it on."""

    def __init__(self, fh: TextIO, digest: OutputDigest) -> None:
        self._fh, self._digest = fh, digest

    def write(self, text: str) -> int:
        self._digest.update(text.encode("utf-8"))
        return self._fh.write(text)

    def writelines(self, lines) -> None:
        for text in lines:
            self.write(text)


def digesting(content: FileContent, digest: OutputDigest) -> FileContent:
    """``content`` for :func:`odinc.report.atomic.write_atomically`, with ``digest`` taking
    the bytes written: at once for text and bytes, as it streams for a writer."""
    if isinstance(content, bytes):
        digest.update(content)
        return content
    if isinstance(content, str):
        digest.update(content.encode("utf-8"))
        return content
    writer = content
    return lambda fh: writer(cast(TextIO, _DigestingText(fh, digest)))


def resolved_inputs(compiled: CompiledMission) -> dict:
    """The vehicle, thrusters (with ``margin``), start, profile, ``lost_dof``, bulb and camera
    and the discretisation (every key of ``discretise:``) that a mission resolved to
    (presets with overrides applied), in SI units: m, kg, N, s, rad; the start's attitude
    and ``max_attitude_deviation_deg`` in degrees under the mission's keys.

    ``bulb`` and ``camera`` are None without a ``bulb:`` section.
    """
    mission, model = compiled.mission, compiled.model
    vehicle = {
        "mass_kg": num(float(model.mass_kg)),
        "added_mass_kg": _vec(model.added_mass_kg),
        "inertia_kg_m2": _vec(model.inertia_kg_m2),
        "added_inertia_kg_m2": _vec(model.added_inertia_kg_m2),
        "drag": _vec(model.drag),
        "weight_n": num(float(model.weight_n)),
        "buoyancy_n": num(float(model.buoyancy_n)),
        "cg_m": _vec(model.cg_m),
        "cb_m": _vec(model.cb_m),
        "restoring": mission.restoring,
    }
    thrusters: dict = {"preset": mission.thrusters.preset if mission.thrusters.units is None else None,
                       "allocation": mission.thrusters.allocation,
                       "margin": num(mission.thrusters.margin), "units": []}
    layout = compiled.layout
    if layout is not None:
        thrusters["units"] = [
            {"name": name, "position_m": _vec(layout.position_m[:, i]),
             "direction": _vec(layout.direction[:, i]), "failed": bool(layout.failed[i]),
             "curve": {"voltage_v": _vec(curve.voltage_v), "thrust_n": _vec(curve.thrust_n)}}
            for i, (name, curve) in enumerate(zip(layout.names, layout.curves))
        ]
    start = mission.start
    d = mission.discretise
    data = {
        "vehicle": vehicle,
        "thrusters": thrusters,
        # The mission's own key and unit (degrees), as the mission file says it.
        "start": {"position_m": _vec(start.position_m),
                  "attitude_deg": _vec(start.attitude_deg)},
        "profile": mission.profile,
        "lost_dof": mission.lost_dof,
        "discretise": {"method": d.method, "ramp_s": num(d.ramp_s), "ramp_mode": d.ramp_mode,
                       "sample_rate_hz": num(d.sample_rate_hz),
                       "max_plateau_s": None if d.max_plateau_s is None else num(d.max_plateau_s),
                       "track_path": d.track_path,
                       "max_path_deviation_m": num(d.max_path_deviation_m),
                       "max_attitude_deviation_deg": num(d.max_attitude_deviation_deg)},
        "bulb": None,
        "camera": None,
    }
    if mission.bulb is not None:
        from odinc.compiler.build import survey_setup

        setup = survey_setup(mission)
        if setup is not None:
            b, cam = setup.bulb, setup.camera
            data["bulb"] = {"radius_m": num(b.radius_m), "length_m": num(b.length_m),
                            "nose_m": _vec(b.nose_m), "heading_rad": num(b.heading_rad),
                            "clearance_margin_m": num(setup.clearance_margin_m),
                            "hull_standoff_m": num(setup.clearance_margin_m
                                                   + setup.hull_allowance_m),
                            "min_depth_m": num(setup.min_depth_m),
                            "sample_spacing_m": num(setup.sample_spacing_m),
                            "vehicle_radius_m": num(setup.vehicle_radius_m)}
            data["camera"] = {"position_body_m": _vec(cam.position_body_m),
                              "direction_body": _vec(cam.direction_body),
                              "fov_rad": _vec(cam.fov_rad), "range_m": _vec(cam.range_m)}
    return data


def manifest_json(compiled: CompiledMission, name: str, mission_file: str, sha256: str,
                  outputs: dict[str, OutputDigest], mission_bytes: int | None = None,
                  mission_from_manifest: str | None = None) -> dict:
    """The manifest of one compiled mission: ``outputs`` maps each output's name (a file in
    the manifest's directory) to the digest of the exact bytes written there.
    ``mission_file`` is the mission's path as the command was given it (relative to the
    directory it ran in); ``mission_from_manifest`` the same file's path relative to the
    manifest's directory (:func:`mission_from_directory`), which ``odinc verify`` looks at
    first, wherever it runs.

    The last key, ``manifest_sha256``, is the SHA-256 of the manifest's own canonical
    content (:func:`canonical_sha256`): an edit by hand is found by ``odinc verify``.
    """
    sched = compiled.schedule
    data = {
        "manifest_version": MANIFEST_VERSION,
        **written_by(name),
        "mission_file": mission_file,
        **({} if mission_from_manifest is None else {"mission_file_from_manifest": mission_from_manifest}),
        "mission_sha256": sha256,
        **({} if mission_bytes is None else {"mission_bytes": mission_bytes}),
        "duration_s": num(float(sched.duration_s)),
        "knots": int(sched.t_s.size),
        "inputs": resolved_inputs(compiled),
        "outputs": {path: {"sha256": digest.sha256, "bytes": digest.bytes}
                    for path, digest in outputs.items()},
    }
    import json

    # Hashed as verify will read it: the JSON text parsed back (numbers as written).
    data["manifest_sha256"] = canonical_sha256(json.loads(to_json(data)))
    return data


def mission_from_directory(mission_file: str, directory: str) -> str | None:
    """The path of ``mission_file`` relative to ``directory``, with ``/`` between its
    parts; None when there is none (another drive). Both are made absolute as written,
    links kept (resolved, the path would name the clone's place on this machine wherever a
    link such as ``missions -> /somewhere/missions`` leads, and the manifest's bytes would
    depend on it); ``odinc verify`` checks the SHA-256 of whatever file it finds there.

    >>> mission_from_directory("/a/missions/m.yaml", "/a/build")
    '../missions/m.yaml'
    """
    import os

    try:
        rel = os.path.relpath(os.path.abspath(mission_file), os.path.abspath(directory))
    except ValueError:  # Windows: another drive
        return None
    return rel.replace(os.sep, "/")


def manifest_writer(compiled: CompiledMission, name: str, mission_file: str, sha256: str,
                    outputs: dict[str, OutputDigest], mission_bytes: int | None = None,
                    mission_from_manifest: str | None = None) -> Callable[[TextIO], None]:
    """The manifest as :func:`odinc.report.atomic.write_atomically` content, to be written
    after the outputs (``outputs``' digests are complete only once they are written)."""
    def write(fh: TextIO) -> None:
        fh.write(to_json(manifest_json(compiled, name, mission_file, sha256, outputs,
                                       mission_bytes, mission_from_manifest)))

    return write


# --- reading a manifest back (odinc verify) ----------------------------------------------------

#: The largest manifest ``odinc verify`` reads: the full survey's is about 10 kB.
MANIFEST_MAX_BYTES = 4 << 20

#: JSON nesting deeper than this is not a manifest odinc writes (it nests four levels).
MANIFEST_MAX_DEPTH = 16


class ManifestError(ValueError):
    """A manifest that is not one odinc writes: malformed JSON, a wrong type, a name that
    is not a file of the manifest's directory. ``str()`` is one line, the field path first."""


class Manifest:
    """A manifest read back and checked, field by field, by :func:`read_manifest`.

    Attributes: ``data`` (the parsed JSON), ``name``, ``mission_file``,
    ``mission_file_from_manifest`` (None in a manifest of odinc before 0.2), ``mission_sha256``,
    ``mission_bytes`` (None in a manifest of odinc before 0.2), ``outputs``
    (``{file name: (sha256, bytes)}``), ``self_sha256`` (None when the manifest has none).
    """

    def __init__(self, data: dict, outputs: dict[str, tuple[str, int]]) -> None:
        self.data = data
        self.name: str = data["mission"]
        self.mission_file: str = data["mission_file"]
        self.mission_file_from_manifest: str | None = data.get("mission_file_from_manifest")
        self.mission_sha256: str = data["mission_sha256"]
        self.mission_bytes: int | None = data.get("mission_bytes")
        self.outputs = outputs
        self.self_sha256: str | None = data.get("manifest_sha256")

    def content_matches(self) -> bool:
        """Whether ``manifest_sha256`` is the SHA-256 of the rest (False without one)."""
        rest = {k: v for k, v in self.data.items() if k != "manifest_sha256"}
        return self.self_sha256 is not None and canonical_sha256(rest) == self.self_sha256


def canonical_sha256(data: dict) -> str:
    """SHA-256 (hex) of a manifest's canonical content: the JSON of ``data`` without the key
    ``manifest_sha256``, keys sorted, no spaces, ASCII (``\\uXXXX`` escapes), UTF-8.

    >>> canonical_sha256({"b": 1, "a": [2.5, "é"]}) == canonical_sha256({"a": [2.5, "é"], "b": 1})
    True
    """
    import json

    body = {k: v for k, v in data.items() if k != "manifest_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def shown(text: str) -> str:
    """A name from a file, safe on one line of a message: as is when printable, else as a
    JSON string (a NUL, a line break, an escape sequence made visible)."""
    import json

    return text if text.isprintable() else json.dumps(text)


def _is_hex64(value) -> bool:
    return (isinstance(value, str) and len(value) == 64
            and all(c in "0123456789abcdef" for c in value))


def _is_count(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _depth_ok(raw: bytes, limit: int) -> bool:
    """Whether the brackets of JSON text ``raw`` nest at most ``limit`` deep, counted
    outside strings: checked before parsing, so that 100 000 nested arrays cost a scan,
    not a RecursionError."""
    depth, in_string, escaped = 0, False, False
    for byte in raw:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):
            depth += 1
            if depth > limit:
                return False
        elif byte in (0x5D, 0x7D):
            depth -= 1
    return True


#: Digits of an integer in a manifest at most (its counts and byte sizes have under 20).
MANIFEST_MAX_DIGITS = 100


def parse_manifest(raw: bytes) -> Manifest:
    """The manifest in the bytes ``raw``, checked; :class:`ManifestError` (one line, the
    field path first) when it is not one odinc writes.

    Refused: text that is not UTF-8 JSON, nesting deeper than :data:`MANIFEST_MAX_DEPTH`,
    a key given twice, NaN or Infinity, a number beyond a float's range (``1e999``) or an
    integer of more than :data:`MANIFEST_MAX_DIGITS` digits, a wrong ``manifest_version``, a field of the wrong
    type, a SHA-256 that is not 64 lower-case hex digits, and an output name that is not a
    plain file name of the manifest's directory (``/``, ``..``, NUL, a control character).
    """
    import json

    if not _depth_ok(raw, MANIFEST_MAX_DEPTH):
        raise ManifestError(f"nested deeper than {MANIFEST_MAX_DEPTH} levels: not an odinc manifest")

    def pairs(items):
        keys = [k for k, _ in items]
        for k in keys:
            if keys.count(k) > 1:
                raise ManifestError(f"{shown(k)}: given twice")
        return dict(items)

    def constant(name):
        raise ManifestError(f"{name}: not a number JSON allows")

    def number(text):  # 1e999 is valid JSON, and inf as a float: refused as NaN is
        value = float(text)
        if not math.isfinite(value):
            head = text if len(text) <= 24 else text[:24] + "..."
            raise ManifestError(f"{head}: beyond the range of a float")
        return value

    def integer(text):  # Python refuses over 4300 digits with a ValueError of its own
        digits = len(text.lstrip("-"))
        if digits > MANIFEST_MAX_DIGITS:
            raise ManifestError(f"an integer of {digits} digits (at most {MANIFEST_MAX_DIGITS})")
        return int(text)

    try:
        text = raw.decode("utf-8")
        data = json.loads(text, object_pairs_hook=pairs, parse_constant=constant,
                          parse_float=number, parse_int=integer)
    except UnicodeDecodeError as exc:
        raise ManifestError(f"not UTF-8 text (byte {exc.start})") from None
    except RecursionError:  # not reached after _depth_ok; kept for safety of the parser
        raise ManifestError("nested too deeply: not an odinc manifest") from None
    except json.JSONDecodeError as exc:
        raise ManifestError(f"line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    if not isinstance(data, dict) or data.get("manifest_version") != MANIFEST_VERSION \
            or isinstance(data.get("manifest_version"), bool):
        raise ManifestError(f"not an odinc manifest (expected \"manifest_version\": {MANIFEST_VERSION})")
    for key in ("mission", "mission_file", "mission_file_from_manifest"):
        if key == "mission_file_from_manifest" and key not in data:
            continue
        if not isinstance(data.get(key), str) or not data[key] or "\0" in data[key]:
            raise ManifestError(f"{key}: expected a non-empty string without NUL")
    if not _is_hex64(data.get("mission_sha256")):
        raise ManifestError("mission_sha256: expected 64 lower-case hex digits")
    if "mission_bytes" in data and not _is_count(data["mission_bytes"]):
        raise ManifestError("mission_bytes: expected a whole number of bytes")
    if "manifest_sha256" in data and not _is_hex64(data["manifest_sha256"]):
        raise ManifestError("manifest_sha256: expected 64 lower-case hex digits")
    raw_outputs = data.get("outputs")
    if not isinstance(raw_outputs, dict) or not raw_outputs:
        raise ManifestError("not an odinc manifest: no \"outputs\"")
    outputs: dict[str, tuple[str, int]] = {}
    for path, entry in raw_outputs.items():
        where = f"outputs.{shown(path)}"
        if (not path or path in (".", "..") or "/" in path or "\\" in path
                or not path.isprintable()):
            raise ManifestError(f"{where}: expected a path inside the manifest's directory "
                                "(a file name: no '/', '..', NUL or control character)")
        if not isinstance(entry, dict):
            raise ManifestError(f"{where}: expected {{\"sha256\": 64 hex digits, \"bytes\": N}}")
        if not _is_hex64(entry.get("sha256")):
            raise ManifestError(f"{where}.sha256: expected 64 lower-case hex digits")
        if not _is_count(entry.get("bytes")):
            raise ManifestError(f"{where}.bytes: expected a whole number of bytes")
        outputs[path] = (entry["sha256"], entry["bytes"])
    return Manifest(data, outputs)


class Refused(OSError):
    """A path ``odinc verify`` will not read: not a regular file, a symbolic link, larger
    than its cap. ``str()`` says what it is."""


def _kind(mode: int) -> str:
    import stat

    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory")):
        if test(mode):
            return name
    return "not a regular file"


def read_regular(name: str, *, dir_fd: int | None = None, max_bytes: int,
                 follow_symlinks: bool = False) -> bytes:
    """The bytes of the regular file ``name`` (relative to ``dir_fd`` when given), at most
    ``max_bytes`` of them; :class:`Refused` for anything else, never read, never waited on.

    The file is looked at with ``lstat`` before it is opened, so that a FIFO or a device is
    not even opened (opening a tape rewinds it); then opened with ``O_NOFOLLOW`` (unless
    ``follow_symlinks``) and ``O_NONBLOCK``, and its ``fstat`` must be the same regular file:
    one swapped in between is refused too. A file larger than ``max_bytes`` is refused
    before reading. FileNotFoundError and other OSErrors pass through.
    """
    import os
    import stat

    st = os.stat(name, dir_fd=dir_fd, follow_symlinks=follow_symlinks)
    if not stat.S_ISREG(st.st_mode):
        raise Refused(f"is {_kind(st.st_mode)}: refused, not read")
    if st.st_size > max_bytes:
        raise Refused(f"is {st.st_size} bytes, more than the {max_bytes} expected: refused, not read")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    if not follow_symlinks:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(name, flags, dir_fd=dir_fd)
    except OSError as exc:
        import errno

        if exc.errno == errno.ELOOP:  # swapped for a symbolic link since the stat
            raise Refused("is a symbolic link: refused, not followed") from None
        raise
    with open(fd, "rb") as fh:
        now = os.fstat(fd)
        if not stat.S_ISREG(now.st_mode) or (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
            raise Refused("changed while it was opened: refused, not read")
        # In pieces: read(max_bytes + 1) allocates that much at once, and max_bytes is a
        # manifest's recorded size, which an edited manifest can make a petabyte.
        pieces, size = [], 0
        while size <= max_bytes:
            piece = fh.read(min(max_bytes + 1 - size, 1 << 20))
            if not piece:
                break
            pieces.append(piece)
            size += len(piece)
        data = b"".join(pieces)
    if len(data) > max_bytes:
        raise Refused(f"grew past the {max_bytes} bytes expected while it was read: refused")
    return data
