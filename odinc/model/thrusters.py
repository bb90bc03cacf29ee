"""Thrusters: the hardware. Voltage → thrust curves, the layout and its thrust control
matrix T (σ = T ζ, the paper's Section 3.1; column (d, p × d), spec Section 3.2), T's rank
and null space, the lost degrees of freedom, and the curves' inverse (voltages).

The solvers that turn wrenches into thrusts are in :mod:`odinc.compiler.thrusts.allocation`.
Frames are those of :mod:`odinc.model.kinematics`; wrenches ``(6, K)``, thrusts and
voltages ``(n, K)``, a single ``(6,)`` / ``(n,)`` accepted and returned alike.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cached_property

import numpy as np

from odinc._numeric import readonly
from odinc._record import Record, record

#: Names of the wrench components, in the order of σ (SNAME).
WRENCH_COMPONENTS = ("X", "Y", "Z", "K", "M", "N")

#: ODIN's mounts (spec Section 3.2): radius from the CG in the body x-y plane, m.
ODIN8_MOUNT_RADIUS_M = 0.40

# A unit wrench direction e_k counts as reachable when its distance from range(T) is
# below this (dimensionless: T's entries are O(1) N/N and O(0.1–1) N·m/N).
_RANGE_TOLERANCE = 1e-9


def as_columns(a, rows: int, name: str) -> tuple[np.ndarray, bool]:
    """Return ``a`` as a float ``(rows, K)`` array and whether it was a single ``(rows,)``."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == rows:
        return arr[:, None], True
    if arr.ndim == 2 and arr.shape[0] == rows:
        return arr, False
    raise ValueError(f"{name}: expected shape ({rows},) or ({rows}, K), got {arr.shape}")


def restore_columns(a: np.ndarray, single: bool) -> np.ndarray:
    """Undo :func:`as_columns`: the single column of ``a`` when the input was one."""
    return a[:, 0] if single else a


# --------------------------------------------------------------------------------------
# The thruster model: a piecewise-linear voltage → thrust curve
# --------------------------------------------------------------------------------------


#: Thrusts this small (N) are zero thrust for the voltage they command
#: (:meth:`ThrusterCurve.voltage_from_thrust`): rounding, a millionth of a micronewton.
ZERO_THRUST_N = 1e-9


@record
class ThrusterCurve(Record):
    """A thruster's steady-state thrust as a piecewise-linear function of its voltage.

    The paper calls this relation, measured per thruster, the *thruster model*
    (Section 3.1). The forward (positive-voltage) and reverse branches are independent,
    so asymmetric curves (a weaker reverse) are represented as they are.

    Attributes
    ----------
    voltage_v : (P,)
        Breakpoint voltages, V, strictly increasing, P ≥ 2.
    thrust_n : (P,)
        Thrust at each breakpoint, N, non-decreasing; a flat part is a dead band. The
        range must contain zero thrust: ``thrust_n[0] ≤ 0 ≤ thrust_n[-1]``.

    Notes
    -----
    Outside ``[voltage_min_v, voltage_max_v]`` the curve holds its end values (the
    thruster is at its limit). The inverse, :meth:`voltage_from_thrust`, chooses the
    smallest-magnitude voltage wherever a thrust is produced by a whole interval of
    voltages (a dead band, or any flat part of the curve).
    """

    voltage_v: np.ndarray
    thrust_n: np.ndarray

    def __post_init__(self) -> None:
        v = readonly(self.voltage_v)
        f = readonly(self.thrust_n)
        if v.ndim != 1 or f.ndim != 1 or v.shape != f.shape:
            raise ValueError(
                "thruster curve: voltage_v and thrust_n must be 1-D of equal length, "
                f"got shapes {v.shape} and {f.shape}"
            )
        if v.shape[0] < 2:
            raise ValueError(f"thruster curve: needs at least 2 points, got {v.shape[0]}")
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(f))):
            raise ValueError(
                f"thruster curve: values must be finite, got voltage_v={v.tolist()}, "
                f"thrust_n={f.tolist()}"
            )
        dv = np.diff(v)
        if np.any(dv <= 0.0):
            i = int(np.argmax(dv <= 0.0))
            raise ValueError(
                "thruster curve: voltage_v must be strictly increasing, but "
                f"voltage_v[{i}] = {v[i]} V ≥ voltage_v[{i + 1}] = {v[i + 1]} V"
            )
        df = np.diff(f)
        if np.any(df < 0.0):
            i = int(np.argmax(df < 0.0))
            raise ValueError(
                "thruster curve: thrust_n must be non-decreasing, but "
                f"thrust_n[{i}] = {f[i]} N > thrust_n[{i + 1}] = {f[i + 1]} N"
            )
        if not (f[0] <= 0.0 <= f[-1]):
            raise ValueError(
                f"thruster curve: the thrust range must contain 0 N, got [{f[0]}, {f[-1]}] N"
            )
        object.__setattr__(self, "voltage_v", v)
        object.__setattr__(self, "thrust_n", f)

    @property
    def thrust_min_n(self) -> float:
        """Most negative thrust the thruster produces, N (≤ 0)."""
        return float(self.thrust_n[0])

    @property
    def thrust_max_n(self) -> float:
        """Largest positive thrust the thruster produces, N (≥ 0)."""
        return float(self.thrust_n[-1])

    @property
    def voltage_min_v(self) -> float:
        """Lowest voltage of the curve, V."""
        return float(self.voltage_v[0])

    @cached_property
    def idle_voltage_v(self) -> float:
        """The voltage commanded for zero thrust, ``voltage_from_thrust(0.0)``, V (worked
        out once per curve: the usage figures of every thruster need it)."""
        return float(self.voltage_from_thrust(0.0))

    @property
    def voltage_max_v(self) -> float:
        """Highest voltage of the curve, V."""
        return float(self.voltage_v[-1])

    def thrust_from_voltage(self, voltage_v) -> np.ndarray:
        """Thrust produced at a voltage: piecewise-linear interpolation of the curve.

        Parameters
        ----------
        voltage_v : array_like, any shape
            V. Outside the curve's voltage range the end thrust is held.

        Returns
        -------
        ndarray, the shape of ``voltage_v``
            N.
    
    Examples
    --------
    >>> curve = ThrusterCurve(np.array([-5.0, -0.4, 0.4, 5.0]), np.array([-40.0, 0.0, 0.0, 55.0]))
    >>> print(curve.thrust_from_voltage([-5.0, 0.0, 2.7, 6.0]))
    [-40.    0.   27.5  55. ]
    """
        return np.interp(np.asarray(voltage_v, dtype=float), self.voltage_v, self.thrust_n)

    def voltage_from_thrust(self, thrust_n) -> np.ndarray:
        """The voltage to command for a thrust: the exact inverse of the curve.

        The curve is continuous and non-decreasing, so the voltages producing a thrust
        f form a closed interval [v_lo(f), v_hi(f)] — one point on a rising segment, a
        whole segment on a flat part. The voltage returned is the point of that interval
        nearest 0 V (the smallest magnitude): 0 V for zero thrust when 0 V lies in the
        dead band, otherwise the edge of the zero-thrust band nearer 0 V; the start of a
        flat nonzero segment on the side of 0 V.

        A thrust outside ``[thrust_min_n, thrust_max_n]`` is clipped to that range first
        (so the end voltage is commanded: ``voltage_max_v``/``voltage_min_v`` unless the
        curve is flat at its end, in which case the smallest-magnitude voltage giving the
        end thrust). Clipping here is only the voltage to command: whether the thrust
        was achievable is reported by :meth:`saturated`, and by
        :func:`odinc.compiler.thrusts.allocation.saturation` for a whole schedule.

        Parameters
        ----------
        thrust_n : array_like, any shape
            N. NaN gives NaN.

        Returns
        -------
        ndarray, the shape of ``thrust_n``
            V.
    
    Examples
    --------
    Zero thrust is 0 V in the dead band, and thrust → voltage → thrust is a round trip
    within the range:

    >>> curve = odin8_layout().curves[0]
    >>> volts = curve.voltage_from_thrust([-40.0, 0.0, 27.5, 80.0])
    >>> print(volts, curve.thrust_from_voltage(volts))
    [-5.   0.   2.7  5. ] [-40.    0.   27.5  55. ]
    """
        f_in = np.asarray(thrust_n, dtype=float)
        v, t = self.voltage_v, self.thrust_n
        finite = bool(np.isfinite(f_in).all())  # the usual case: nothing to replace
        # Clipping keeps both searches below within [0, P − 1]. A thrust within
        # ZERO_THRUST_N of zero is rounding (a fitted schedule's 1e-21 N of sway) and is
        # zero thrust: it commanded the dead band's edge, ±0.4 V, its sign flipping from
        # sample to sample (found by attacks).
        f = np.clip(f_in if finite else np.nan_to_num(f_in), t[0], t[-1])
        f = np.where(np.abs(f) <= ZERO_THRUST_N, 0.0, f)
        # v_lo: the first breakpoint with t ≥ f, or interpolation on the rising segment
        # just before it.
        i = np.searchsorted(t, f, side="left")
        i_prev = np.maximum(i - 1, 0)
        rise_lo = t[i] - t[i_prev]
        on_lo = t[i] == f
        slope_lo = np.where(on_lo, 0.0, (v[i] - v[i_prev]) / np.where(on_lo, 1.0, rise_lo))
        v_lo = np.where(on_lo, v[i], v[i_prev] + (f - t[i_prev]) * slope_lo)
        # v_hi: the last breakpoint with t ≤ f; strictly inside a rising segment the
        # preimage is a single point, v_lo.
        j = np.searchsorted(t, f, side="right") - 1
        v_hi = np.where(t[j] == f, v[j], v_lo)
        out = np.clip(0.0, v_lo, v_hi) + 0.0  # no −0.0
        return np.asarray(out) if finite else np.where(np.isnan(f_in), np.nan, out)

    def saturated(self, thrust_n) -> np.ndarray:
        """True where a thrust lies outside ``[thrust_min_n, thrust_max_n]``.

        Parameters
        ----------
        thrust_n : array_like, any shape
            N. NaN counts as not saturated.

        Returns
        -------
        ndarray of bool, the shape of ``thrust_n``
        """
        f = np.asarray(thrust_n, dtype=float)
        return (f < self.thrust_n[0]) | (f > self.thrust_n[-1])


# --------------------------------------------------------------------------------------
# The layout and its thrust control matrix
# --------------------------------------------------------------------------------------



@record
class Factorisation(Record):
    """SVD facts of a (6, m) matrix (:func:`factorise`).

    Attributes
    ----------
    pinv : (m, 6)
        The pseudo-inverse.
    rank : int
        NumPy's ``matrix_rank`` threshold.
    null_basis : (m, m − rank)
        Orthonormal basis of the null space.
    left_null_basis : (6, 6 − rank)
        Orthonormal basis of the wrenches orthogonal to the range.
    """

    pinv: np.ndarray
    rank: int
    null_basis: np.ndarray
    left_null_basis: np.ndarray


def factorise(matrix: np.ndarray) -> Factorisation:
    """The :class:`Factorisation` of a (6, m) matrix."""
    rows, m = matrix.shape
    if m == 0:
        return Factorisation(np.zeros((0, rows)), 0, np.zeros((0, 0)), np.eye(rows))
    u, s, vt = np.linalg.svd(matrix, full_matrices=True)
    threshold = s.max() * max(rows, m) * np.finfo(float).eps
    rank = int(np.sum(s > threshold))
    pinv = (vt[:rank].T / s[:rank]) @ u[:, :rank].T
    # Entries this small are the SVD's rounding noise on structural zeros (a vertical
    # thruster's share of a surge); zeroing them gives exactly 0 N instead of ±1e-33 N. The
    # scale is 1 / s_max, the size of the best-conditioned direction's entries: it was the
    # largest entry, which a nearly singular layout makes 1 / s_min (a 5e-14 m moment arm:
    # 2.8e13), and every other entry was zeroed with it, so a heave got no thrust at all
    # (found by hypothesis beside an attack).
    pinv[np.abs(pinv) < 1e-13 / s.max(initial=1.0)] = 0.0
    return Factorisation(pinv, rank, vt[rank:].T, u[:, rank:])


@record
class ThrusterLayout(Record):
    """Where the thrusters are, where they push, how hard, and which have failed.

    Attributes
    ----------
    names : tuple of str, length n
        Unique thruster names (``H1`` … ``V4`` for ODIN).
    position_m : (3, n)
        Thruster positions in the body frame, relative to the CG, m.
    direction : (3, n)
        Direction of positive thrust in the body frame; normalised here (a zero vector
        is an error).
    curves : tuple of ThrusterCurve, length n
        Each thruster's voltage → thrust curve.
    failed : (n,) bool, optional
        True for a failed thruster: it produces nothing. Default: none failed.
    """

    names: tuple[str, ...]
    position_m: np.ndarray
    direction: np.ndarray
    curves: tuple[ThrusterCurve, ...]
    # None means none failed; __post_init__ always stores the (n,) bool array.
    failed: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        names = tuple(self.names)
        n = len(names)
        if n == 0:
            raise ValueError("thruster layout: needs at least one thruster")
        for name in names:
            if not isinstance(name, str) or not name:
                raise ValueError(f"thruster layout: names must be non-empty strings, got {name!r}")
        duplicates = sorted({x for x in names if names.count(x) > 1})
        if duplicates:
            raise ValueError(f"thruster layout: duplicate thruster names {duplicates}")
        position = np.array(self.position_m, dtype=float)
        direction = np.array(self.direction, dtype=float)
        for label, arr in (("position_m", position), ("direction", direction)):
            if arr.shape != (3, n):
                raise ValueError(
                    f"thruster layout: {label} must have shape (3, {n}) for {n} thrusters, "
                    f"got {arr.shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"thruster layout: {label} must be finite")
        length = np.linalg.norm(direction, axis=0)
        if np.any(length < 1e-9):
            bad = [names[i] for i in np.flatnonzero(length < 1e-9)]
            raise ValueError(f"thruster layout: direction of {bad} is a zero vector")
        curves = tuple(self.curves)
        if len(curves) != n or not all(isinstance(c, ThrusterCurve) for c in curves):
            raise ValueError(
                f"thruster layout: curves must be {n} ThrusterCurve objects, got {len(curves)}"
            )
        failed = np.zeros(n, dtype=bool) if self.failed is None else np.array(self.failed)
        if failed.shape != (n,) or failed.dtype != bool:
            raise ValueError(
                f"thruster layout: failed must be a ({n},) bool array, got "
                f"shape {failed.shape} dtype {failed.dtype}"
            )
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "position_m", readonly(position))
        object.__setattr__(self, "direction", readonly(direction / length))
        object.__setattr__(self, "curves", curves)
        object.__setattr__(self, "failed", readonly(failed, dtype=bool))

    @property
    def count(self) -> int:
        """Number of thrusters n, failed ones included."""
        return len(self.names)

    @property
    def working(self) -> np.ndarray:
        """(n,) bool: True for the thrusters that have not failed."""
        return ~self.failed

    # The layout is immutable, so T and its factorisation are computed once per layout
    # (cached_property stores in the instance dict, which a Record still has).
    @cached_property
    def thrust_matrix(self) -> np.ndarray:
        """The thrust control matrix T, (6, n), read-only: column i is (d_i, p_i × d_i).

        σ = T ζ maps thrusts (N) to the body wrench (N, N·m). Failed thrusters' columns
        are included (it is the geometry); allocation uses only the working ones.
        """
        moment = np.cross(self.position_m, self.direction, axis=0)
        return readonly(np.concatenate([self.direction, moment]))

    @property
    def thrust_min_n(self) -> np.ndarray:
        """(n,) each curve's most negative thrust, N."""
        return np.array([c.thrust_min_n for c in self.curves])

    @property
    def thrust_max_n(self) -> np.ndarray:
        """(n,) each curve's largest thrust, N."""
        return np.array([c.thrust_max_n for c in self.curves])

    @cached_property
    def rank(self) -> int:
        """Rank of the working thrusters' columns of T: how many independent wrench
        directions they produce (6 means fully actuated)."""
        return factorise(self.thrust_matrix[:, self.working]).rank

    @property
    def null_space_dim(self) -> int:
        """Dimension of the working columns' null space: working thrusters − rank."""
        return int(np.sum(self.working)) - self.rank

    @cached_property
    def null_space(self) -> np.ndarray:
        """(n, null_space_dim) read-only orthonormal basis of the thrust changes of the
        working thrusters that change no wrench; rows of failed thrusters are zero."""
        working = self.working
        basis = np.zeros((self.count, self.null_space_dim))
        basis[working] = factorise(self.thrust_matrix[:, working]).null_basis
        return readonly(basis)

    def with_failed(self, names) -> ThrusterLayout:
        """A copy of this layout with the named thrusters (also) failed.

        Parameters
        ----------
        names : str or iterable of str

        Raises
        ------
        ValueError
            For a name that is not a thruster of the layout.
        """
        names = (names,) if isinstance(names, str) else tuple(names)
        unknown = [x for x in names if x not in self.names]
        if unknown:
            raise ValueError(f"failed thrusters {unknown} are not in the layout {list(self.names)}")
        failed = np.array(self.failed) | np.isin(np.array(self.names), names)
        return replace(self, failed=failed)


def lost_dofs(layout: ThrusterLayout) -> tuple[str, ...]:
    """The wrench components the working thrusters cannot produce on their own.

    Component k (one of X, Y, Z, K, M, N) is lost when its unit wrench e_k is not in
    range(T_w), the span of the working thrusters' columns: that component cannot be
    commanded alone, without the others (e.g. with H1 and H3 of ``odin8`` failed, H2 and
    H4 both push along ±(1, 1, 0)/√2, so X and Y are lost although X = Y and N remain).
    The test is exact up to rounding: distance of e_k from range(T_w) > 1e-9.

    Returns
    -------
    tuple of str
        In the order of σ; empty when the working thrusters have full rank 6.

    Examples
    --------
    >>> lost_dofs(odin8_layout()), lost_dofs(odin8_layout().with_failed(["V1", "V2", "V3", "V4"]))
    ((), ('Z', 'K', 'M'))
    """
    basis = unreachable_wrenches(layout)
    distance = np.linalg.norm(basis, axis=1)  # ‖projection of e_k onto range(T_w)^⊥‖
    return tuple(name for name, d in zip(WRENCH_COMPONENTS, distance) if d > _RANGE_TOLERANCE)


def unreachable_wrenches(layout: ThrusterLayout) -> np.ndarray:
    """Orthonormal basis B of the wrenches orthogonal to everything the thrusters make.

    Every wrench the working thrusters produce satisfies Bᵀσ = 0: each column b of B is
    a linear constraint b·σ = 0 (X − Y = 0 for ``odin8`` with H1 and H3 failed), which is
    what an error message about a lost degree of freedom should say.

    Returns
    -------
    (6, 6 − rank)
        Columns orthonormal in (N, N·m) coordinates; ``(6, 0)`` at full rank.
    """
    return factorise(layout.thrust_matrix[:, layout.working]).left_null_basis


def odin8_layout() -> ThrusterLayout:
    """ODIN's eight thrusters (spec Section 3.2), with a **provisional** voltage curve.

    Geometry: four mounts at azimuths a = 45°, 135°, 225°, 315° from body x towards body
    y, radius 0.40 m, z = 0, i.e. p = 0.40 (cos a, sin a, 0) m. ``H1``–``H4`` (one per
    mount, in that order) push along the tangent d = (−sin a, cos a, 0); ``V1``–``V4`` on
    the same mounts push along d = (0, 0, 1) (down). Their columns of T are therefore

    * horizontal: (−sin a, cos a, 0, 0, 0, 0.40): p × d = 0.40 (cos²a + sin²a) e_z, so
      every horizontal thruster gives +0.40 N·m of yaw moment per N;
    * vertical: (0, 0, 1, 0.40 sin a, −0.40 cos a, 0): p × e_z = 0.40 (sin a, −cos a, 0),
      so pushing down on the starboard side rolls starboard down (+K) and pushing down
      at the bow pitches it down (−M).

    T has rank 6 and a two-dimensional null space spanned by (1, −1, 1, −1) on the
    horizontals and on the verticals (thrusts that cancel in pairs).

    The geometry is the spec's idealisation; the paper publishes neither it nor the
    curve. The voltage curve is **provisional** (Tecnadyne class, the reverse weaker than
    the forward): voltage_v = (−5.0, −0.4, 0.4, 5.0) V, thrust_n = (−40.0, 0.0, 0.0,
    55.0) N, the same for all eight, with a ±0.4 V dead band.

    Returns
    -------
    ThrusterLayout
        Eight thrusters, none failed.

    Examples
    --------
    >>> layout = odin8_layout()
    >>> layout.thrust_matrix.shape, layout.rank, layout.null_space_dim
    ((6, 8), 6, 2)
    >>> print(layout.thrust_matrix[:, 0].round(4) + 0.0)  # H1 at azimuth 45°
    [-0.7071  0.7071  0.      0.      0.      0.4   ]
    """
    azimuth_rad = np.pi / 4.0 * np.array([1.0, 3.0, 5.0, 7.0])
    c, s = np.cos(azimuth_rad), np.sin(azimuth_rad)
    mount = ODIN8_MOUNT_RADIUS_M * np.array([c, s, np.zeros(4)])
    horizontal = np.array([-s, c, np.zeros(4)])
    vertical = np.array([np.zeros(4), np.zeros(4), np.ones(4)])
    curve = ThrusterCurve(
        voltage_v=np.array([-5.0, -0.4, 0.4, 5.0]),
        thrust_n=np.array([-40.0, 0.0, 0.0, 55.0]),
    )
    return ThrusterLayout(
        names=("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4"),
        position_m=np.concatenate([mount, mount], axis=1),
        direction=np.concatenate([horizontal, vertical], axis=1),
        curves=(curve,) * 8,
    )



# --------------------------------------------------------------------------------------
# Voltages: the curves' inverse
# --------------------------------------------------------------------------------------


def voltages(layout: ThrusterLayout, thrust_n) -> np.ndarray:
    """Voltage commands through each thruster's inverse curve (spec Section 5).

    See :meth:`ThrusterCurve.voltage_from_thrust`: the dead band maps to 0 V, a thrust
    beyond the range to the end voltage (report it with
    :func:`odinc.compiler.thrusts.allocation.saturation`). A failed thruster's thrust is 0, which
    gives its idle voltage.

    Parameters
    ----------
    thrust_n : (n, K) or (n,)
        N.

    Returns
    -------
    (n, K) or (n,)
        V.

    Examples
    --------
    >>> print(voltages(odin8_layout(), np.array([0.0, 27.5, -20.0, 0.0, 55.0, 0.0, 0.0, 0.0])))
    [ 0.   2.7 -2.7  0.   5.   0.   0.   0. ]
    """
    thrust, single = as_columns(thrust_n, layout.count, "thrust_n")
    out = np.empty_like(thrust)
    # One vectorised call per distinct curve object (odin8 shares one among all eight).
    groups: dict[int, tuple[ThrusterCurve, list[int]]] = {}
    for i, curve in enumerate(layout.curves):
        groups.setdefault(id(curve), (curve, []))[1].append(i)
    # In blocks of columns: the inverse makes a dozen temporaries of its input's size, so a
    # one-day leg's 864 000 samples would otherwise need ~0.7 GB (the result is elementwise,
    # so it is the same).
    step = max(1, _VOLTAGE_BLOCK_VALUES // max(1, thrust.shape[0]))
    for curve, rows in groups.values():
        for start in range(0, thrust.shape[1], step):
            cols = slice(start, start + step)
            out[rows, cols] = curve.voltage_from_thrust(thrust[rows, cols])
    return restore_columns(out, single)


#: Thrusts converted per block by :func:`voltages` (bounds its temporaries).
_VOLTAGE_BLOCK_VALUES = 1 << 18
