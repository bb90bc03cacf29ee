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

from odinc import FORMAT_VERSION, __version__
from odinc.compiler.pipeline import CompiledMission
from odinc.report.files import FileContent, num, to_json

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
    """``content`` for :func:`odinc.report.files.write_atomically`, with ``digest`` taking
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
    """The vehicle, thrusters, start, bulb and camera and the discretisation that a mission
    resolved to (presets with overrides applied), in SI units: m, kg, N, s, rad.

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
                       "allocation": mission.thrusters.allocation, "units": []}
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
        "start": {"position_m": _vec(start.position_m),
                  "attitude_rad": [num(math.radians(a)) for a in start.attitude_deg]},
        "profile": mission.profile,
        "discretise": {"method": d.method, "ramp_s": num(d.ramp_s), "ramp_mode": d.ramp_mode,
                       "sample_rate_hz": num(d.sample_rate_hz),
                       "max_plateau_s": None if d.max_plateau_s is None else num(d.max_plateau_s),
                       "track_path": d.track_path,
                       "max_path_deviation_m": num(d.max_path_deviation_m)},
        "bulb": None,
        "camera": None,
    }
    if mission.bulb is not None:
        from odinc.compiler.survey_legs import survey_setup

        setup = survey_setup(mission)
        if setup is not None:
            b, cam = setup.bulb, setup.camera
            data["bulb"] = {"radius_m": num(b.radius_m), "length_m": num(b.length_m),
                            "nose_m": _vec(b.nose_m), "heading_rad": num(b.heading_rad),
                            "clearance_margin_m": num(setup.clearance_margin_m),
                            "min_depth_m": num(setup.min_depth_m),
                            "sample_spacing_m": num(setup.sample_spacing_m),
                            "vehicle_radius_m": num(setup.vehicle_radius_m)}
            data["camera"] = {"position_body_m": _vec(cam.position_body_m),
                              "direction_body": _vec(cam.direction_body),
                              "fov_rad": _vec(cam.fov_rad), "range_m": _vec(cam.range_m)}
    return data


def manifest_json(compiled: CompiledMission, name: str, mission_file: str, sha256: str,
                  outputs: dict[str, OutputDigest]) -> dict:
    """The manifest of one compiled mission: ``outputs`` maps each output's path relative to
    the manifest's directory to the digest of the exact bytes written there."""
    return {
        "manifest_version": MANIFEST_VERSION,
        "mission": name,
        "odinc_version": __version__,
        "format_version": FORMAT_VERSION,
        "mission_file": mission_file,
        "mission_sha256": sha256,
        "inputs": resolved_inputs(compiled),
        "outputs": {path: {"sha256": digest.sha256, "bytes": digest.bytes}
                    for path, digest in outputs.items()},
    }


def manifest_writer(compiled: CompiledMission, name: str, mission_file: str, sha256: str,
                    outputs: dict[str, OutputDigest]) -> Callable[[TextIO], None]:
    """The manifest as :func:`odinc.report.files.write_atomically` content, to be written
    after the outputs (``outputs``' digests are complete only once they are written)."""
    def write(fh: TextIO) -> None:
        fh.write(to_json(manifest_json(compiled, name, mission_file, sha256, outputs)))

    return write


def manifest_outputs(manifest) -> dict[str, str]:
    """``{relative path: sha256}`` of a manifest read from JSON; ValueError when it is not
    one odinc writes."""
    if not isinstance(manifest, dict) or manifest.get("manifest_version") != MANIFEST_VERSION:
        raise ValueError(f"not an odinc manifest (expected \"manifest_version\": {MANIFEST_VERSION})")
    outputs = manifest.get("outputs")
    if not isinstance(outputs, dict) or not outputs:
        raise ValueError("not an odinc manifest: no \"outputs\"")
    result = {}
    for path, entry in outputs.items():
        digest = entry.get("sha256") if isinstance(entry, dict) else None
        if not isinstance(digest, str) or len(digest) != 64:
            raise ValueError(f"outputs.{path}: expected {{\"sha256\": 64 hex digits}}")
        if path.startswith("/") or ".." in path.split("/"):
            raise ValueError(f"outputs.{path}: expected a path inside the manifest's directory")
        result[path] = digest
    return result
