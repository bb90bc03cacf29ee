"""Thrusters: the thrust control matrix, allocation, voltage curves and saturation.

ODIN has eight thrusters and six degrees of freedom, so the map from the thrust vector
ζ (one entry per thruster, N) to the body wrench σ = (X, Y, Z, K, M, N) is a linear
map σ = T ζ with a non-trivial null space (the paper, Section 3.1). The column of T for
a thruster at body position p (m) pushing along the unit direction d is (d, p × d)
(spec Section 3.2): the force it exerts and that force's moment about the CG.

Allocation is the inverse problem: given the wrenches of a schedule, find thrusts.
:func:`allocate_pinv` is the minimum-norm solution ζ = T⁺σ that ODIN computes on board;
:func:`allocate_bounded` is the least-squares solution that stays within every
thruster's thrust range. Thrusts become voltages through the inverse of each
thruster's piecewise-linear voltage → thrust curve (:class:`ThrusterCurve`); a thrust
outside its curve's range is *saturation* and is reported, never silently clipped
(spec Section 5).

Frames are those of :mod:`odinc.model.kinematics` (body x fore, y starboard, z down). Shapes:
component axis first, sample axis last: wrenches ``(6, K)``, thrusts and voltages
``(n, K)`` for n thrusters. Every function that takes a ``(6, K)`` wrench or an
``(n, K)`` thrust also accepts a single ``(6,)`` / ``(n,)`` one and returns the same.
Wrench norms and tolerances mix units: 1 N·m of moment weighs as 1 N of force.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from odinc._numeric import readonly

#: Names of the wrench components, in the order of σ (SNAME).
WRENCH_COMPONENTS = ("X", "Y", "Z", "K", "M", "N")

#: Density of sea water, kg/m³, for the actuator-disk energy proxy.
SEAWATER_DENSITY_KG_M3 = 1025.0

#: Propeller (actuator-disk) diameter, m. **Provisional**: ODIN's Tecnadyne thrusters'
#: propeller size is not given by the paper; 0.1 m is a placeholder of the right class.
PROVISIONAL_DISK_DIAMETER_M = 0.1

#: ODIN's mounts (spec Section 3.2): radius from the CG in the body x-y plane, m.
ODIN8_MOUNT_RADIUS_M = 0.40

# A unit wrench direction e_k counts as reachable when its distance from range(T) is
# below this (dimensionless: T's entries are O(1) N/N and O(0.1–1) N·m/N).
_RANGE_TOLERANCE = 1e-9

# A thrust that a solver leaves this far outside its range (N) is rounding, and clipped.
_CLIP_TOLERANCE_N = 1e-9


def _as_columns(a, rows: int, name: str) -> tuple[np.ndarray, bool]:
    """Return ``a`` as a float ``(rows, K)`` array and whether it was a single ``(rows,)``."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == rows:
        return arr[:, None], True
    if arr.ndim == 2 and arr.shape[0] == rows:
        return arr, False
    raise ValueError(f"{name}: expected shape ({rows},) or ({rows}, K), got {arr.shape}")


def _restore(a: np.ndarray, single: bool) -> np.ndarray:
    return a[:, 0] if single else a


# --------------------------------------------------------------------------------------
# The thruster model: a piecewise-linear voltage → thrust curve
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ThrusterCurve:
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
        was achievable is reported by :meth:`saturated`, and by :func:`saturation` for a
        whole schedule.

        Parameters
        ----------
        thrust_n : array_like, any shape
            N. NaN gives NaN.

        Returns
        -------
        ndarray, the shape of ``thrust_n``
            V.
        """
        f_in = np.asarray(thrust_n, dtype=float)
        v, t = self.voltage_v, self.thrust_n
        # Clipping keeps both searches below within [0, P − 1].
        f = np.clip(np.nan_to_num(f_in), t[0], t[-1])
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
        return np.where(np.isnan(f_in), np.nan, out)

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


def _factorise(matrix: np.ndarray):
    """SVD facts of a (6, m) matrix: pseudo-inverse (m, 6), rank, null basis (m, m−r),
    left-null basis (6, 6−r). The rank uses NumPy's ``matrix_rank`` threshold."""
    rows, m = matrix.shape
    if m == 0:
        return np.zeros((0, rows)), 0, np.zeros((0, 0)), np.eye(rows)
    u, s, vt = np.linalg.svd(matrix, full_matrices=True)
    threshold = s.max() * max(rows, m) * np.finfo(float).eps
    rank = int(np.sum(s > threshold))
    pinv = (vt[:rank].T / s[:rank]) @ u[:, :rank].T
    # Entries this small are the SVD's rounding noise on structural zeros (a vertical
    # thruster's share of a surge); zeroing them gives exactly 0 N instead of ±1e-33 N.
    pinv[np.abs(pinv) < 1e-13 * np.abs(pinv).max(initial=0.0)] = 0.0
    return pinv, rank, vt[rank:].T, u[:, rank:]


@dataclass(frozen=True, eq=False)
class ThrusterLayout:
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
    failed: np.ndarray | None = None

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
    # (cached_property stores in the instance dict, which a frozen dataclass still has).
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
        return _factorise(self.thrust_matrix[:, self.working])[1]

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
        basis[working] = _factorise(self.thrust_matrix[:, working])[2]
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
    return _factorise(layout.thrust_matrix[:, layout.working])[3]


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
# Allocation: wrench (6, K) → thrust (n, K)
# --------------------------------------------------------------------------------------


def allocate_pinv(layout: ThrusterLayout, wrench) -> np.ndarray:
    """Minimum-norm allocation ζ = T_w⁺ σ over the working thrusters (spec Section 5).

    T_w is T without the failed thrusters' columns; their thrusts are exactly 0. Where σ
    is in range(T_w) this is the exact solution of T ζ = σ of least ‖ζ‖ (ζ orthogonal to
    the null space), as ODIN computes on board; where it is not (a lost DOF), the
    least-squares one. Thrust ranges are ignored: see :func:`saturation`.

    Parameters
    ----------
    wrench : (6, K) or (6,)
        σ = (X, Y, Z, K, M, N), N and N·m.

    Returns
    -------
    (n, K) or (n,)
        Thrusts, N.
    """
    sigma, single = _as_columns(wrench, 6, "wrench")
    working = layout.working
    pinv = _factorise(layout.thrust_matrix[:, working])[0]
    thrust = np.zeros((layout.count, sigma.shape[1]))
    thrust[working] = pinv @ sigma + 0.0  # + 0.0 turns −0.0 into 0.0 for the CSV files
    return _restore(thrust, single)


def allocate_bounded(layout: ThrusterLayout, wrench) -> np.ndarray:
    """Least-squares allocation within every thruster's thrust range.

    For each wrench σ this returns the ζ of least ‖ζ‖ among the minimisers of
    ‖T ζ − σ‖ subject to ``thrust_min_n ≤ ζ ≤ thrust_max_n`` for the working thrusters
    and ζ = 0 for the failed ones (spec Section 5, ``allocation: bounded``). So:

    * where the pinv solution already lies within the ranges it is returned unchanged
      (bit for bit): it minimises the residual over all ζ and has the least norm;
    * where σ is achievable within the ranges, the result realises it exactly and is the
      least-norm such thrust vector;
    * otherwise the residual T ζ − σ is the smallest possible (1 N·m weighing as 1 N),
      and :func:`wrench_residual` tells how much of σ is missing.

    The result never leaves the ranges. Columns whose pinv solution leaves a range are
    solved one by one (a small constrained least-squares problem each, not
    vectorisable): a bounded-variable least-squares solve (``scipy.optimize.lsq_linear``,
    BVLS) gives a minimiser ζ* and so the achievable wrench T ζ*; the least-norm thrust
    vector with that wrench within the ranges is then a least-distance problem over the
    null space, solved by Lawson & Hanson's NNLS reduction (*Solving Least Squares
    Problems*, ch. 23). "Exactly" means to rounding: a solver's answer up to 1e-9 N
    outside a range is clipped back. In a nearly degenerate layout (singular values of T
    near 1e-10) NNLS can be less accurate than that; the thrusts then go from ζ* towards
    its answer only as far as the ranges allow: the same wrench, a norm between the two.

    Parameters
    ----------
    wrench : (6, K) or (6,)
        N and N·m.

    Returns
    -------
    (n, K) or (n,)
        Thrusts, N, each within its curve's range.

    Raises
    ------
    RuntimeError
        If BVLS or NNLS reports failure (it names the sample).
    """
    sigma, single = _as_columns(wrench, 6, "wrench")
    thrust = allocate_pinv(layout, sigma)
    low, high = layout.thrust_min_n[:, None], layout.thrust_max_n[:, None]
    outside = np.flatnonzero(np.any((thrust < low) | (thrust > high), axis=0))
    if outside.size:
        # A thruster whose range is the single point 0 N is as good as failed.
        active = layout.working & (layout.thrust_max_n > layout.thrust_min_n)
        matrix = layout.thrust_matrix[:, active]
        low_a, high_a = layout.thrust_min_n[active], layout.thrust_max_n[active]
        null = _factorise(matrix)[2]
        for k in outside:
            thrust[:, k] = 0.0
            if matrix.shape[1]:
                thrust[active, k] = _bounded_column(
                    matrix, null, low_a, high_a, sigma[:, k], int(k)
                )
    return _restore(thrust, single)


def _bounded_column(matrix, null, low, high, sigma, k) -> np.ndarray:
    """Least-norm minimiser of ‖A ζ − σ‖ over low ≤ ζ ≤ high, for one wrench (m,)."""
    from scipy.optimize import lsq_linear, nnls

    # BVLS stops after m iterations by default, too few for some active-set paths.
    result = lsq_linear(
        matrix, sigma, bounds=(low, high), method="bvls", tol=1e-12, max_iter=100 * len(low)
    )
    if result.status <= 0:
        raise RuntimeError(
            f"bounded allocation of sample {k}: BVLS did not converge "
            f"(status {result.status}: {result.message})"
        )
    best = np.clip(result.x, low, high)
    d = null.shape[1]
    if d == 0:
        return best + 0.0
    # All minimisers share the wrench A ζ* (the projection of σ onto the convex set of
    # achievable wrenches is unique): they are ζ_r + N w, with ζ_r = ζ* − N Nᵀζ* the
    # row-space part (computed without A⁺, which would amplify rounding by 1/s_min) and
    # ‖ζ‖² = ‖ζ_r‖² + ‖w‖². So minimise ‖w‖ subject to low ≤ ζ_r + N w ≤ high: a
    # least-distance problem G w ≥ h, reduced to NNLS (Lawson & Hanson, ch. 23).
    coords = null.T @ best
    row_part = best - null @ coords
    # w = Nᵀζ* is feasible up to rounding; the slack keeps it so.
    slack = 1e-12 * max(1.0, float(np.max(np.abs(np.concatenate([low, high])))))
    g = np.concatenate([-null, null])
    h = np.concatenate([row_part - high, low - row_part]) - slack
    e = np.vstack([g.T, h[None, :]])
    target = np.zeros(d + 1)
    target[d] = 1.0
    try:
        u, _ = nnls(e, target, maxiter=50 * e.shape[1])
    except RuntimeError as error:  # scipy raises when it runs out of iterations
        raise RuntimeError(
            f"bounded allocation of sample {k}: NNLS of the least-norm step failed: {error}"
        ) from error
    r = e @ u - target
    if abs(r[d]) < 1e-12:
        # NNLS finds the ranges infeasible around ζ*: rounding has emptied a feasible
        # set that is, to rounding, the single point ζ*.
        return best + 0.0
    # NNLS's least-norm point: within the ranges up to rounding (clip it; the wrench
    # moves by ‖A‖·1e-9 N at most), or, in a degenerate layout where NNLS is less
    # accurate than that, go from ζ* towards it along the null space (the wrench stays
    # A ζ*) as far as the ranges allow.
    step = null @ (-r[:d] / r[d] - coords)
    candidate = best + step
    if np.all(candidate >= low - _CLIP_TOLERANCE_N) and np.all(
        candidate <= high + _CLIP_TOLERANCE_N
    ):
        return np.clip(candidate, low, high) + 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(
            step > 0,
            (high + slack - best) / step,
            np.where(step < 0, (low - slack - best) / step, 1.0),
        )
    t = float(np.clip(np.min(room, initial=1.0), 0.0, 1.0))
    return np.clip(best + t * step, low, high) + 0.0


def allocate(layout: ThrusterLayout, wrench, method: str = "pinv") -> np.ndarray:
    """Allocate with the mission's method: ``"pinv"`` or ``"bounded"`` (spec 3.2).

    Parameters
    ----------
    wrench : (6, K) or (6,)
    method : {"pinv", "bounded"}

    Returns
    -------
    (n, K) or (n,)
        Thrusts, N.
    """
    if method == "pinv":
        return allocate_pinv(layout, wrench)
    if method == "bounded":
        return allocate_bounded(layout, wrench)
    raise ValueError(f"allocation method must be 'pinv' or 'bounded', got {method!r}")


def wrench_residual(layout: ThrusterLayout, thrust_n, wrench) -> np.ndarray:
    """T ζ − σ: what the thrusts produce minus what was asked, N and N·m.

    Failed thrusters contribute nothing whatever their entry in ``thrust_n``.

    Parameters
    ----------
    thrust_n : (n, K) or (n,)
    wrench : (6, K) or (6,)

    Returns
    -------
    (6, K) or (6,)
    """
    thrust, single = _as_columns(thrust_n, layout.count, "thrust_n")
    sigma, _ = _as_columns(wrench, 6, "wrench")
    produced = layout.thrust_matrix[:, layout.working] @ thrust[layout.working]
    return _restore(produced - sigma, single)


def unrealisable(layout: ThrusterLayout, wrench, tolerance_n: float = 1e-6) -> np.ndarray:
    """True for each wrench the working thrusters cannot produce at any thrust.

    A wrench is unrealisable when its component outside range(T_w) — the residual of the
    pinv allocation, equivalently its projection on :func:`unreachable_wrenches` —
    exceeds ``tolerance_n`` in some component. Thrust ranges are not considered here
    (that is saturation); the caller names the lost components with :func:`lost_dofs`.

    Parameters
    ----------
    wrench : (6, K) or (6,)
        N and N·m.
    tolerance_n : float
        Per component: N for X, Y, Z and N·m for K, M, N.

    Returns
    -------
    (K,) bool, or a bool for a single wrench
    """
    sigma, single = _as_columns(wrench, 6, "wrench")
    basis = unreachable_wrenches(layout)
    missing = basis @ (basis.T @ sigma)
    bad = np.any(np.abs(missing) > tolerance_n, axis=0)
    return bool(bad[0]) if single else bad


# --------------------------------------------------------------------------------------
# Voltages, saturation, margins
# --------------------------------------------------------------------------------------


def voltages(layout: ThrusterLayout, thrust_n) -> np.ndarray:
    """Voltage commands through each thruster's inverse curve (spec Section 5).

    See :meth:`ThrusterCurve.voltage_from_thrust`: the dead band maps to 0 V, a thrust
    beyond the range to the end voltage (report it with :func:`saturation`). A failed
    thruster's thrust is 0, which gives its idle voltage.

    Parameters
    ----------
    thrust_n : (n, K) or (n,)
        N.

    Returns
    -------
    (n, K) or (n,)
        V.
    """
    thrust, single = _as_columns(thrust_n, layout.count, "thrust_n")
    out = np.empty_like(thrust)
    # One vectorised call per distinct curve object (odin8 shares one among all eight).
    groups: dict[int, tuple[ThrusterCurve, list[int]]] = {}
    for i, curve in enumerate(layout.curves):
        groups.setdefault(id(curve), (curve, []))[1].append(i)
    for curve, rows in groups.values():
        out[rows] = curve.voltage_from_thrust(thrust[rows])
    return _restore(out, single)


@dataclass(frozen=True, eq=False)
class SaturationReport:
    """Every (thruster, sample) where a requested thrust is outside its curve's range.

    Entries are in chronological order (by sample, then thruster). All arrays have the
    same length E (0 when nothing saturates).

    Attributes
    ----------
    thruster_index : (E,) int
    thruster_name : tuple of str, length E
    sample_index : (E,) int
        Column of the thrust array (the caller maps it to a time).
    thrust_n : (E,)
        Requested thrust, N.
    thrust_min_n, thrust_max_n : (E,)
        The range the thruster's curve can produce, N.
    """

    thruster_index: np.ndarray
    thruster_name: tuple[str, ...]
    sample_index: np.ndarray
    thrust_n: np.ndarray
    thrust_min_n: np.ndarray
    thrust_max_n: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "thruster_index", readonly(self.thruster_index, dtype=int))
        object.__setattr__(self, "sample_index", readonly(self.sample_index, dtype=int))
        for name in ("thrust_n", "thrust_min_n", "thrust_max_n"):
            object.__setattr__(self, name, readonly(getattr(self, name)))
        object.__setattr__(self, "thruster_name", tuple(self.thruster_name))
        size = len(self.thruster_name)
        for name in ("thruster_index", "sample_index", "thrust_n", "thrust_min_n", "thrust_max_n"):
            if getattr(self, name).shape != (size,):
                raise ValueError(
                    f"saturation report: {name} must have shape ({size},), "
                    f"got {getattr(self, name).shape}"
                )

    def __len__(self) -> int:
        return len(self.thruster_name)


def saturation(layout: ThrusterLayout, thrust_n) -> SaturationReport:
    """List every thrust outside its curve's range (spec Section 5).

    Failed thrusters are checked too: an allocation never gives them thrust, so an entry
    for one means the thrusts did not come from this layout's allocation.

    Parameters
    ----------
    thrust_n : (n, K) or (n,)
        N; a single ``(n,)`` vector is sample 0.

    Returns
    -------
    SaturationReport
    """
    thrust, _ = _as_columns(thrust_n, layout.count, "thrust_n")
    low, high = layout.thrust_min_n, layout.thrust_max_n
    mask = (thrust < low[:, None]) | (thrust > high[:, None])
    sample, index = np.nonzero(mask.T)  # transposed: chronological order
    return SaturationReport(
        thruster_index=index,
        thruster_name=tuple(layout.names[i] for i in index),
        sample_index=sample,
        thrust_n=thrust[index, sample],
        thrust_min_n=low[index],
        thrust_max_n=high[index],
    )


@dataclass(frozen=True, eq=False)
class ThrusterUsage:
    """How hard each thruster works over a schedule, and its voltage headroom.

    Attributes
    ----------
    names : tuple of str, length n
    peak_thrust_n : (n,)
        max over samples of |ζ_i|, N (requested, so it may exceed the range).
    peak_voltage_v : (n,)
        The commanded voltage farthest from the idle voltage v0 = V(0 N), signed, V.
    margin_v : (n,)
        Distance of the commanded voltages from the nearer end of the curve's voltage
        range, V: min(voltage_max_v − max_k V_ik, min_k V_ik − voltage_min_v) over the
        branches the curve has (a branch exists when its end voltage differs from v0).
        0 where a thruster was driven to a limit (saturated or exactly at it).
    margin_fraction : (n,)
        The same per branch as a fraction of that branch's range, (voltage_max_v −
        max_k V_ik)/(voltage_max_v − v0) and (min_k V_ik − voltage_min_v)/(v0 −
        voltage_min_v), the smaller of the two: 1 for an idle thruster, 0 at a limit.
    """

    names: tuple[str, ...]
    peak_thrust_n: np.ndarray
    peak_voltage_v: np.ndarray
    margin_v: np.ndarray
    margin_fraction: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(self.names))
        for name in ("peak_thrust_n", "peak_voltage_v", "margin_v", "margin_fraction"):
            arr = readonly(getattr(self, name))
            if arr.shape != (len(self.names),):
                raise ValueError(
                    f"thruster usage: {name} must have shape ({len(self.names)},), got {arr.shape}"
                )
            object.__setattr__(self, name, arr)


def thruster_usage(layout: ThrusterLayout, thrust_n) -> ThrusterUsage:
    """Peak thrust, peak voltage and voltage margin of every thruster over the samples.

    Parameters
    ----------
    thrust_n : (n, K) or (n,)
        N, K ≥ 1.

    Returns
    -------
    ThrusterUsage
    """
    thrust, _ = _as_columns(thrust_n, layout.count, "thrust_n")
    if thrust.shape[1] == 0:
        raise ValueError("thruster usage: needs at least one sample, got K = 0")
    volt = voltages(layout, thrust)
    n = layout.count
    peak_v = np.empty(n)
    margin_v = np.empty(n)
    fraction = np.empty(n)
    for i, curve in enumerate(layout.curves):
        idle = float(curve.voltage_from_thrust(0.0))
        offset = volt[i] - idle
        peak_v[i] = volt[i, int(np.argmax(np.abs(offset)))]
        margins, fractions = [], []
        if curve.voltage_max_v > idle:
            top = max(float(np.max(volt[i])), idle)
            margins.append(curve.voltage_max_v - top)
            fractions.append((curve.voltage_max_v - top) / (curve.voltage_max_v - idle))
        if curve.voltage_min_v < idle:
            bottom = min(float(np.min(volt[i])), idle)
            margins.append(bottom - curve.voltage_min_v)
            fractions.append((bottom - curve.voltage_min_v) / (idle - curve.voltage_min_v))
        margin_v[i] = min(margins) if margins else 0.0
        fraction[i] = min(fractions) if fractions else 0.0
    return ThrusterUsage(
        names=layout.names,
        peak_thrust_n=np.max(np.abs(thrust), axis=1),
        peak_voltage_v=peak_v,
        margin_v=margin_v,
        margin_fraction=fraction,
    )


# --------------------------------------------------------------------------------------
# Energy proxy
# --------------------------------------------------------------------------------------


def actuator_disk_power_w(
    thrust_n,
    disk_diameter_m: float = PROVISIONAL_DISK_DIAMETER_M,
    water_density_kg_m3: float = SEAWATER_DENSITY_KG_M3,
) -> np.ndarray:
    """Ideal actuator-disk power of each thrust: P = |ζ|^{3/2} / √(2 ρ A), W.

    Momentum theory of an ideal propeller at zero advance speed (bollard pull): a disk
    of area A = π D²/4 producing thrust ζ in water of density ρ accelerates it to the
    far-wake speed √(2|ζ|/(ρA)) and needs the induced power |ζ|^{3/2}/√(2ρA). It is a
    lower bound on the shaft power (no blade, swirl or motor losses; the vehicle's own
    speed ignored), same for forward and reverse thrust. The paper models no electrical
    energy, so this is a proxy for comparing schedules, not a battery prediction.

    Parameters
    ----------
    thrust_n : array_like, any shape
        N.
    disk_diameter_m : float
        Propeller diameter D, m. Default :data:`PROVISIONAL_DISK_DIAMETER_M` (0.1 m,
        provisional).
    water_density_kg_m3 : float
        ρ, default 1025 kg/m³ (sea water).

    Returns
    -------
    ndarray, the shape of ``thrust_n``
        W.
    """
    if not disk_diameter_m > 0.0:
        raise ValueError(f"disk_diameter_m must be > 0 m, got {disk_diameter_m}")
    if not water_density_kg_m3 > 0.0:
        raise ValueError(f"water_density_kg_m3 must be > 0 kg/m³, got {water_density_kg_m3}")
    area_m2 = np.pi * disk_diameter_m**2 / 4.0
    return np.abs(np.asarray(thrust_n, dtype=float)) ** 1.5 / np.sqrt(
        2.0 * water_density_kg_m3 * area_m2
    )


def actuator_disk_energy_j(
    t_s,
    thrust_n,
    disk_diameter_m: float = PROVISIONAL_DISK_DIAMETER_M,
    water_density_kg_m3: float = SEAWATER_DENSITY_KG_M3,
) -> np.ndarray:
    """Energy proxy per thruster: E_i = ∫ |ζ_i(t)|^{3/2} / √(2 ρ A) dt, J.

    The integrand is :func:`actuator_disk_power_w` (ideal actuator-disk power at zero
    advance speed, A = π D²/4); the integral is the trapezoid rule over the given
    samples, E_i = Σ_k (t_{k+1} − t_k) (P_ik + P_i,k+1)/2. Since P is not linear in t
    between samples of a linearly interpolated thrust, the estimate is only as good as
    the sampling (exact for piecewise-constant thrust sampled at both ends of every
    plateau).

    Parameters
    ----------
    t_s : (K,)
        Sample times, s, non-decreasing (a repeated time is a zero-length interval).
    thrust_n : (n, K)
        N.
    disk_diameter_m, water_density_kg_m3 : float
        See :func:`actuator_disk_power_w`; the default diameter is provisional.

    Returns
    -------
    (n,)
        J.
    """
    t = np.asarray(t_s, dtype=float)
    thrust = np.asarray(thrust_n, dtype=float)
    if t.ndim != 1 or thrust.ndim != 2 or thrust.shape[1] != t.shape[0]:
        raise ValueError(
            f"energy: expected t_s (K,) and thrust_n (n, K), got {t.shape} and {thrust.shape}"
        )
    if not np.all(np.isfinite(t)):
        raise ValueError("energy: t_s must be finite")
    dt = np.diff(t)
    if np.any(dt < 0.0):
        i = int(np.argmax(dt < 0.0))
        raise ValueError(
            f"energy: t_s must be non-decreasing, but t_s[{i}] = {t[i]} s is followed by "
            f"t_s[{i + 1}] = {t[i + 1]} s"
        )
    power = actuator_disk_power_w(thrust, disk_diameter_m, water_density_kg_m3)
    return np.sum(0.5 * (power[:, 1:] + power[:, :-1]) * dt, axis=1)
