"""The mission's ``feedback:`` section (spec 6.3): ODIN's on-board loops, their gains and
sensors (odinc.integrate.feedback flies them; docs/uncertainty.md explains the design).

```yaml
feedback:
  loops: [depth, roll, pitch, yaw]     # on by default for simulate; --feedback overrides
  depth: {kp_n_per_m: 160, kd_n_s_per_m: 280, rate_hz: 2, noise_m: 0.01, rate_noise_m_s: 0.01}
  yaw: {kp_n_m_per_rad: 6.3, kd_n_m_s_per_rad: 9.6, noise_deg: 0.1, rate_noise_deg_s: 0.05}
  position: {rate_hz: 1, noise_m: 0.1}   # a USBL/DVL fix: ODIN has none; rate_hz required
```

Gains left out are the provisional design (:func:`odinc.integrate.feedback.design_gains`). Every
number is bounded; gains whose sampled loop could be unstable for the vehicle (its rigid
mass or inertia, without the added mass the Monte Carlo may draw down) are refused with
the limit (:func:`stability_problem`).
"""

# No ``from __future__ import annotations`` (see odinc.mission.fields).
import math
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator
from pydantic_core import PydanticCustomError

from odinc.mission.fields import StrictFloat, StrictModel

LOOP_NAMES = ("depth", "roll", "pitch", "yaw", "position")
LoopName = Literal["depth", "roll", "pitch", "yaw", "position"]
#: Largest measurement rate, Hz: every measurement restarts the integration (a step at
#: least), so 20 Hz on a one-hour survey is 72 000 steps a run; ODIN's loops need far less
#: (their bandwidth is about 1 rad/s).
MAX_RATE_HZ = 20.0
#: Smallest: one measurement a minute is no loop for ODIN's seconds-long motions.
MIN_RATE_HZ = 1.0 / 60.0
#: Default measurement rates, Hz: ODIN's controller refresh rate is not published; 2 Hz is
#: twelve times the loops' design bandwidth of about 1 rad/s (docs/uncertainty.md). The
#: position fix has none: ODIN has no fix.
DEFAULT_RATE_HZ = {"depth": 2.0, "roll": 2.0, "pitch": 2.0, "yaw": 2.0}
#: Default sensor noise (sd), SI: pressure sensor 1 cm and 1 cm/s; IMU 0.1° and gyro
#: 0.05°/s; a harbour USBL fix 0.10 m with a DVL's 0.01 m/s. Provisional.
DEFAULT_NOISE = {"depth": (0.01, 0.01), "roll": (math.radians(0.1), math.radians(0.05)),
                 "pitch": (math.radians(0.1), math.radians(0.05)),
                 "yaw": (math.radians(0.1), math.radians(0.05)), "position": (0.10, 0.01)}
# Ceilings: ten times ODIN's thrust capacity per metre or radian of error is absurd long
# before it is unstable; the stability check below is the real limit.
_GainLinear = Annotated[float, StrictFloat(0.0, 1e5)]
_GainAngular = Annotated[float, StrictFloat(0.0, 1e4)]
_Rate = Annotated[float, StrictFloat(le=MAX_RATE_HZ, ge=MIN_RATE_HZ)]
_NoiseM = Annotated[float, StrictFloat(0.0, 10.0)]
_NoiseMS = Annotated[float, StrictFloat(0.0, 10.0)]
_NoiseDeg = Annotated[float, StrictFloat(0.0, 90.0)]
_NoiseDegS = Annotated[float, StrictFloat(0.0, 360.0)]


class LinearLoopSpec(StrictModel):
    """A depth or position loop: force = −kp e − kd ė in the earth frame."""

    kp_n_per_m: _GainLinear | None = None
    kd_n_s_per_m: _GainLinear | None = None
    rate_hz: _Rate | None = None
    noise_m: _NoiseM | None = None
    rate_noise_m_s: _NoiseMS | None = None


class AngularLoopSpec(StrictModel):
    """A roll, pitch or yaw loop: moment = −kp e − kd (ω − ω_ref) about the body axis."""

    kp_n_m_per_rad: _GainAngular | None = None
    kd_n_m_s_per_rad: _GainAngular | None = None
    rate_hz: _Rate | None = None
    noise_deg: _NoiseDeg | None = None
    rate_noise_deg_s: _NoiseDegS | None = None


class FeedbackSpec(StrictModel):
    """ODIN's on-board PD loops (the paper, Sec. 4.2): which are on, and each one's gains,
    measurement rate and sensor noise."""

    #: The loops on in ``simulate``: none unless the mission (or ``--feedback``) turns them
    #: on (the designed controls fly open loop).
    loops: list[LoopName] = Field(default_factory=lambda: [], max_length=5,  # noqa: PIE807
                                  json_schema_extra={"uniqueItems": True})
    depth: LinearLoopSpec | None = None
    roll: AngularLoopSpec | None = None
    pitch: AngularLoopSpec | None = None
    yaw: AngularLoopSpec | None = None
    position: LinearLoopSpec | None = None

    @model_validator(mode="after")
    def _position_needs_a_rate(self) -> "FeedbackSpec":
        if "position" in self.loops and (self.position is None or self.position.rate_hz is None):
            raise PydanticCustomError(
                "position_fix_rate",
                "the position loop needs its fix's rate: give feedback.position.rate_hz (Hz; "
                "ODIN has no horizontal fix, so there is no default)", {"at": ("loops",)})
        if len(set(self.loops)) != len(self.loops):
            raise PydanticCustomError("repeated_loop", "a loop is listed twice: {loops}",
                                      {"loops": ", ".join(self.loops), "at": ("loops",)})
        return self


def stability_problem(kp: float, kd: float, rate_hz: float, rigid: float) -> str | None:
    """Why a sampled PD loop may be unstable, or None.

    A loop on an axis of mass m (no drag: the worst case), measured every T = 1/rate and
    held: x⁺ = x + T v + T²u/2m, v⁺ = v + T u/m, u = −k_p x − k_d v. With a = k_p T²/m and
    b = k_d T/m the characteristic polynomial is λ² − (2 − a/2 − b) λ + (1 − b + a/2), and
    Jury's conditions give stability iff a/2 < b < 2 (for a > 0), i.e. k_p T/2 < k_d < 2m/T.
    m is the rigid mass or inertia alone (the Monte Carlo may draw the added mass down to
    nothing), so the added mass is the margin. (Both gains 0 is stable: it holds nothing;
    :func:`idle_loop_problem` refuses it for a loop that is on.)"""
    t = 1.0 / rate_hz
    if kd * t >= 2.0 * rigid:
        return (f"kd = {kd:g} with a measurement every {t:g} s makes the sampled loop unstable: "
                f"kd must stay below 2 m / T = {2.0 * rigid / t:g} (m = {rigid:g}, the axis's "
                "rigid mass or inertia)")
    if kp > 0.0 and kp * t / 2.0 >= kd:
        return (f"kp = {kp:g} needs kd above kp T / 2 = {kp * t / 2.0:g} (T = {t:g} s) for the "
                "sampled loop to be stable")
    return None


def idle_loop_problem(kp: float, kd: float) -> str | None:
    """Why a loop that is on does nothing (both gains 0: it was reported on and added
    nothing; found by an attack), or None. A loop that is off may say so: it is not flown."""
    if kp == 0.0 and kd == 0.0:
        return ("kp = kd = 0: the loop is listed on and would add nothing; give its gains "
                "(or neither, for the provisional design), or leave it out of the loops")
    return None


def rigid_inertia(vehicle: dict[str, Any], name: str) -> float:
    """The rigid mass (depth, position) or inertia (roll, pitch, yaw) of a loop's axis for a
    resolved vehicle (:meth:`odinc.mission.schema.VehicleSpec.resolved`)."""
    if name in ("depth", "position"):
        return float(vehicle["mass_kg"])
    return float(vehicle["inertia_kg_m2"][("roll", "pitch", "yaw").index(name)])


def gains_of(spec: "LinearLoopSpec | AngularLoopSpec") -> tuple[float | None, float | None]:
    """(kp, kd) as given (SI, per radian for the attitude loops)."""
    if isinstance(spec, LinearLoopSpec):
        return spec.kp_n_per_m, spec.kd_n_s_per_m
    return spec.kp_n_m_per_rad, spec.kd_n_m_s_per_rad


def noise_of(spec: "LinearLoopSpec | AngularLoopSpec | None", name: str):
    """(noise, rate noise) as given, SI (radians for the attitude loops), None left out."""
    if spec is None:
        return None, None
    if isinstance(spec, LinearLoopSpec):
        return spec.noise_m, spec.rate_noise_m_s
    return (None if spec.noise_deg is None else math.radians(spec.noise_deg),
            None if spec.rate_noise_deg_s is None else math.radians(spec.rate_noise_deg_s))


def loop_rate_hz(spec: "FeedbackSpec | None", name: str) -> float | None:
    """A loop's measurement rate: as given, else the default (None for position)."""
    given = None if spec is None else getattr(spec, name)
    if given is not None and given.rate_hz is not None:
        return float(given.rate_hz)
    return DEFAULT_RATE_HZ.get(name)


def feedback_problem(spec: "FeedbackSpec", vehicle: dict[str, Any]):
    """(field path, message) of the first given gains whose sampled loop may be unstable
    (:func:`stability_problem`), else None."""
    for name in LOOP_NAMES:
        loop = getattr(spec, name)
        if loop is None:
            continue
        kp, kd = gains_of(loop)
        rate = loop_rate_hz(spec, name)
        if rate is None or (kp is None and kd is None):
            continue
        if kp is None or kd is None:
            given = "kp" if kd is None else "kd"
            return (name,), (f"give both gains or neither (only {given} is given; neither: the "
                             "provisional design)")
        problem = stability_problem(kp, kd, rate, rigid_inertia(vehicle, name))
        if problem is None and name in spec.loops:
            problem = idle_loop_problem(kp, kd)
        if problem is not None:
            return (name,), problem
    return None
