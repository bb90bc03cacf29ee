"""The DOP853 integrator: the explicit Runge–Kutta pair of Dormand and Prince of order 8
(embedded 5th/3rd order error estimates, 7th order dense output; Hairer, Nørsett & Wanner,
*Solving Ordinary Differential Equations I*, Sec. II.4–II.6), with adaptive step-size control
and restarts at given times. Generic: the state's arithmetic is a :class:`Stepper`'s.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable
from itertools import pairwise
from typing import Any, Protocol

import numpy as np

from odinc._numeric import SAME_INSTANT_S, sorted_unique
from odinc._record import Record, record

# ---------------------------------------------------------------------------------------
# The tableau. Coefficients of Hairer's dop853.f (the same double values as
# scipy.integrate's dop853_coefficients); stages 13–15 serve only the dense output.
# ---------------------------------------------------------------------------------------

N_STAGES = 12
C = np.array([
    0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726,
    0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6,
    0.8571428571428571, 1.0, 1.0, 0.1, 0.2, 0.7777777777777778,
])  # fmt: skip
_A_ROWS = (
    (0.05260015195876773,),
    (0.0197250569845379, 0.0591751709536137),
    (0.02958758547680685, 0.0, 0.08876275643042054),
    (0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792),
    (0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242),
    (0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125),
    (0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328,
     -0.015319437748624402, 0.008273789163814023),
    (0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726,
     27.59209969944671, 20.154067550477894, -43.48988418106996),
    (0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843,
     21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627),
    (-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295,
     -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523,
     -3.0467644718982196),
    (2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625,
     -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063,
     12.360567175794303, 0.6433927460157636),
    # Row 12 is the 8th-order solution B.
    (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
     -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034,
     0.04471061572777259),
    (0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483,
     -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469,
     0.007567897660545699, -0.008298),
    (0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566,
     -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584,
     -0.00034046500868740456, 0.1413124436746325),
    (-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599,
     4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145,
     2.9475147891527724, -9.15095847217987),
)  # fmt: skip
A = tuple(np.array((0.0,) if i == 0 else _A_ROWS[i - 1]) for i in range(16))
B = A[N_STAGES]
A_MATRIX = np.zeros((16, 16))  # the same rows, as one lower-triangular matrix
for _s, _row in enumerate(A):
    A_MATRIX[_s, : _row.size] = _row
A_MATRIX.setflags(write=False)
E3 = np.array([
    -0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
    -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034,
    0.02265179219836082, 0.0,
])  # fmt: skip
E5 = np.array([
    0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502,
    1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571,
    -0.022355307863886294, 0.0,
])  # fmt: skip
D = np.array([
    [-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917,
     2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883,
     0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356,
     -4.436036387594894],
    [10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028,
     -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398,
     -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448,
     35.81684148639408],
    [19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758,
     527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838,
     0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716,
     11.99229113618279],
    [-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455,
     357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623,
     29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544,
     -149.72683625798564],
])  # fmt: skip

# Step-size controller (Hairer's): safety factor, growth limits, exponent −1/(q+1) for
# the 7th-order error estimate.
_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0
_ERROR_EXPONENT = -1.0 / 8.0

SegmentFunction = Callable[[np.ndarray], np.ndarray]
"""The forcing on one integration segment: times (n,) → values (m, n), one-sided at the ends."""


@record
class IntegrationStats(Record):
    """Work done by one integration (shared by all runs of a batch).

    Attributes
    ----------
    steps : int
        Accepted steps.
    rejected_steps : int
        Steps rejected by the error control or redone to end on a kink of the solution.
    rhs_evaluations : int
        Calls of the right-hand side.
    """

    steps: int
    rejected_steps: int
    rhs_evaluations: int


@record
class Integration(Record):
    """What :func:`integrate` returns.

    Attributes
    ----------
    states : (n, S, K)
        The state at each sample time.
    final : (n, K)
        The state at the end.
    stats : IntegrationStats
    """

    states: np.ndarray
    final: np.ndarray
    stats: IntegrationStats


class Stepper(Protocol):
    """The arithmetic of the steps on one state type, which :func:`integrate` drives.

    A state is whatever ``state`` makes of an (n, K) array (K runs integrated with one
    step size) and ``column`` turns back into one. ``attempt`` tries a step and returns
    the new state, the error norm (maximum over the runs) and the run where it is
    reached; ``kink`` gives the fraction of an attempted step at which the solution of
    run ``run`` has a kink that matters (or None), ``predicted_crossing`` the time after
    an accepted step at which to end the next one on such a kink (or None); ``dense``
    evaluates the last attempted step's interpolant at fractions x, (n, m, K); ``accept``
    returns the accepted state and its derivative.
    """

    evaluations: int

    def __call__(self, y: np.ndarray, sigma: np.ndarray, out: np.ndarray) -> np.ndarray: ...

    def state(self, y0: np.ndarray) -> Any: ...

    def column(self, y: Any) -> np.ndarray: ...

    def derivative(self, y: Any, sigma: np.ndarray) -> Any: ...

    def initial_step(self, y: Any, f: Any, sigma: np.ndarray, t_span: float, rtol: float,
                     atol: float) -> float: ...

    def attempt(self, y: Any, f: Any, t: float, h: float, segment: SegmentFunction,
                rtol: float, atol: float) -> tuple[Any, float, int]: ...

    def kink(self, y: Any, y_new: Any, f: Any, h: float, run: int,
             atol: float) -> float | None: ...

    def dense(self, y: Any, y_new: Any, h: float, x: np.ndarray) -> np.ndarray: ...

    def predicted_crossing(self, y: Any, h: float, horizon: float,
                           atol: float) -> float | None: ...

    def accept(self, y_new: Any) -> tuple[Any, Any]: ...


def combine(coeffs: np.ndarray, rows: np.ndarray, out: np.ndarray | None = None):
    """Σ_j c_j rows_j: (m,) · (m, n) → (n,).

    Large products go through einsum rather than BLAS: OpenBLAS runs a matrix-vector
    product of 9216 elements or more on several threads, which is slower than one thread
    for these sizes and stalls badly when the cores are busy.
    """
    if rows.size < 9216:
        return np.dot(coeffs, rows, out=out)
    return np.einsum("s,sn->n", coeffs, rows, out=out)


def error_norm(k: np.ndarray, h: float, y: np.ndarray, y_new: np.ndarray, rtol, atol):
    """DOP853's blended 5th/3rd order error norm: the maximum over the runs, and the run
    where it is reached. A run whose estimate is not finite (a NaN included) has an
    infinite norm, which rejects the step."""
    scale = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
    flat = k.reshape(k.shape[0], -1)
    err5 = combine(E5, flat).reshape(scale.shape) / scale
    err3 = combine(E3, flat).reshape(scale.shape) / scale
    e5 = np.sum(err5 * err5, axis=0)
    e3 = np.sum(err3 * err3, axis=0)
    denom = e5 + 0.01 * e3
    with np.errstate(invalid="ignore", divide="ignore"):
        # Zero only for a zero error. A NaN (a stage that overflowed, times a zero weight
        # or minus another infinity) is no estimate: it must not pass for a zero error.
        per_run = np.where(denom == 0.0, 0.0, abs(h) * e5 / np.sqrt(denom * scale.shape[0]))
    per_run = np.where(np.isfinite(per_run), per_run, np.inf)
    j = int(np.argmax(per_run))
    return float(per_run[j]), j


def dense_coefficients(k: np.ndarray, h: float, y_old, y_new) -> np.ndarray:
    """The coefficients c₁ … c₇ (7, 13·K) of DOP853's 7th-order interpolant of a step,
    y(x) = y_old + x(c₁ + (1−x)(c₂ + x(c₃ + (1−x)(c₄ + x(c₅ + (1−x)(c₆ + x c₇)))))) at
    the fraction x of the step. ``k`` holds all 16 stages (the three extra ones already
    evaluated)."""
    flat = k.reshape(16, -1)
    delta = (y_new - y_old).reshape(-1)
    f_old, f_new = flat[0], flat[N_STAGES]
    c = np.empty((7, flat.shape[1]))
    c[0] = delta
    c[1] = h * f_old - delta
    c[2] = 2.0 * delta - h * (f_new + f_old)
    np.dot(D, flat, out=c[3:])
    c[3:] *= h
    return c


def dense(c: np.ndarray, y_old, x: np.ndarray) -> np.ndarray:
    """The interpolant of coefficients ``c`` (:func:`dense_coefficients`) at fractions
    x (m,) of the step → (13, m, K), as Σ_i w_i(x) c_i with the weights
    w = cumprod(x, 1−x, x, 1−x, …): one matrix product for all samples."""
    weights = np.cumprod(np.where(_DENSE_X_FACTOR[:, None], x, 1.0 - x), axis=0)  # (7, m)
    values = (weights.T @ c).reshape(x.size, *y_old.shape)  # (m, 13, K)
    return values.transpose(1, 0, 2) + y_old[:, None, :]


#: Which factor of the weights' running product is x (True) or 1 − x (False).
_DENSE_X_FACTOR = np.array([True, False, True, False, True, False, True])


def segment_bounds(restart_times_s: np.ndarray, t_end_s: float) -> np.ndarray:
    """Integration segment boundaries: 0, every restart time inside (0, t_end), t_end;
    restart times closer than :data:`~odinc._numeric.SAME_INSTANT_S` are one restart (the
    integrator would otherwise take a step of rounding-error length between them)."""
    r = np.asarray(restart_times_s, dtype=float)
    r = r[(r > SAME_INSTANT_S) & (r < t_end_s - SAME_INSTANT_S)]
    b = sorted_unique(np.concatenate([[0.0], r, [t_end_s]]))
    keep = np.concatenate([[True], np.diff(b) > SAME_INSTANT_S])
    b = b[keep]
    b[-1] = t_end_s
    return b


def initial_step(rhs, y0, f0, sigma0, t_span, rtol, atol) -> float:
    """Hairer's starting-step heuristic (Solving ODEs I, Sec. II.4), batch-wide, on
    (13, K) arrays."""
    scale = atol + rtol * np.abs(y0)
    d0 = float(np.sqrt(np.max(np.mean((y0 / scale) ** 2, axis=0))))
    d1 = float(np.sqrt(np.max(np.mean((f0 / scale) ** 2, axis=0))))
    if not (d0 < math.inf and d1 < math.inf):  # NaN too: no step size follows from them
        raise RuntimeError("simulate: the state or its rate of change is not finite where "
                           "the integration starts; the dynamics are not finite there")
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, t_span)
    f1 = rhs(y0 + h0 * f0, sigma0, np.empty_like(y0))
    d2 = float(np.sqrt(np.max(np.mean(((f1 - f0) / scale) ** 2, axis=0)))) / h0
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, t_span)



def stage(k2: np.ndarray, s: int, h: float, y: np.ndarray, buffer: np.ndarray) -> np.ndarray:
    """The state of stage s, y + h Σ_j a_sj k_j, computed in ``buffer`` → (13, K)."""
    combine(A[s], k2[:s], out=buffer)
    buffer *= h
    buffer += y.reshape(-1)
    return buffer.reshape(y.shape)



class _StepControl:
    """The step-size control of one integration (mutable: the time loop is a recurrence).

    ``h`` is the controller's step size (from the initial step's estimate); within a segment,
    ``landing`` is a step size that ends at a drag sign change, ``predicted`` whether that
    size was predicted from the previous step's interpolant (else found by a rejection,
    and then exact), and ``rejected_here`` whether the step being found had a rejection.
    """

    __slots__ = ("h", "landing", "max_step_s", "predicted", "rejected_here", "runs")

    h: float
    landing: float | None
    predicted: bool
    rejected_here: bool

    def __init__(self, runs: int, max_step_s: float, h: float) -> None:
        self.runs, self.max_step_s, self.h = runs, max_step_s, h

    def start_segment(self) -> None:
        """A segment starts: the size no larger than ``max_step_s``, no landing."""
        self.h = min(self.h, self.max_step_s)
        self.landing, self.predicted, self.rejected_here = None, False, False

    def trial(self, remaining: float) -> tuple[float, bool, bool, bool]:
        """The next attempt with ``remaining`` s left in the segment: ``(h_try, last,
        lands, exact_landing)`` (``lands``: it is the landing; ``exact_landing``: one
        located on a rejected step's own interpolant, which needs no check)."""
        h, landing = self.h, self.landing
        if landing is not None and landing < remaining:
            h_try, last = landing, False
        elif h >= remaining:
            h_try, last = remaining, True
        elif h > 0.5 * remaining:
            # Two equal steps rather than one step and a sliver.
            h_try, last = 0.5 * remaining, False
        else:
            h_try, last = h, False
        # A landing located on this step's own interpolant after a rejection is exact;
        # one predicted from the previous step is checked like any other step.
        lands = landing is not None and h_try == landing
        exact_landing = lands and not self.predicted
        self.landing, self.predicted = None, False
        return h_try, last, lands, exact_landing

    def reject(self, h_try: float, err: float, theta: float | None) -> None:
        """A rejected step: land on the sign change at ``theta`` of it, or shrink."""
        self.rejected_here = True
        if theta is not None:
            self.landing = theta * h_try
        else:
            self.h = h_try * max(_MIN_FACTOR, _SAFETY * err**_ERROR_EXPONENT)

    def accept(self, h_try: float, err: float, lands: bool) -> None:
        """An accepted step of ``h_try`` with error ``err``: the next size."""
        h = self.h
        factor = math.inf if err == 0.0 else _SAFETY * err**_ERROR_EXPONENT
        # A step cut short by the segment end with a tiny error, or by a landing of a
        # single run (which sees every sign change), says little about the next one:
        # keep the controller's larger size then (after a landing, no larger than it
        # was: a short step's tiny error would otherwise grow the next one past what
        # the error control had found). In a batch a landing follows a rejection that
        # other runs' kinks may share: the usual caution applies.
        landed = lands and self.runs == 1
        cut_short = h_try < h and (landed or factor >= _MAX_FACTOR)
        capped = 1.0 if self.rejected_here and not landed else math.inf
        h_next = h_try * min(factor, _MAX_FACTOR, capped)
        if cut_short:
            h_next = min(h, h_next) if landed else max(h, h_next)
        self.h = min(h_next, self.max_step_s)
        self.rejected_here = False

    def predict(self, landing: float | None) -> None:
        """The next step's size predicted to end on a sign change (None: none found)."""
        self.landing = landing
        self.predicted = landing is not None


def integrate(
    stepper: Stepper,
    on_segment: Callable[[float, float], SegmentFunction],
    restart_times_s: np.ndarray,
    y0: np.ndarray,
    t_end_s: float,
    samples: np.ndarray,
    *,
    rtol: float,
    atol: float,
    max_step_s: float,
    max_steps: int,
    progress: Callable[[float], None] | None = None,
    loops: Any = None,
) -> Integration:
    """Integrate from 0 to t_end, restarted at every restart time.

    Parameters
    ----------
    stepper : Stepper
        The arithmetic of each step on its own state type; this loop is the step-size
        control.
    on_segment : callable
        ``on_segment(lo, hi)`` gives the forcing σ on [lo, hi] (one-sided at the ends).
    restart_times_s : (J,)
        Where σ or its derivative may be discontinuous: no step straddles one.
    y0 : (n, K)
    samples : (S,)
        Non-decreasing times in [0, t_end]: served by the dense output, or exactly when
        they fall on a step's end.
    progress : callable, optional
        Called with the fraction of [0, t_end] done after every accepted step.
    loops : optional
        Sampled feedback (:class:`odinc.integrate.feedback.LoopController`): at every segment
        start ``loops.segment(lo, state (n, K), σ)`` gives the segment's forcing (its
        measurement instants must be restart times).

    Returns
    -------
    Integration
    """
    rhs = stepper
    runs = y0.shape[1]
    bounds = segment_bounds(restart_times_s, t_end_s)
    out = np.empty((y0.shape[0], samples.size, runs))
    times = samples.tolist()
    si = bisect_right(times, 0.0)
    out[:, :si] = y0[:, None, :]
    y = rhs.state(y0)
    control: _StepControl | None = None  # from the first segment's initial step
    f = None
    prev_sigma_end = np.zeros(0)  # σ at the end of the previous segment (none before the first)
    steps = rejected = 0
    # The guard counts the steps beyond those the schedule forces (one per segment, one per
    # max_step_s at rest): a legitimate 20 h survey of 25 000 knots needs some 100 000.
    forced = bounds.size - 1 + math.ceil(t_end_s / max_step_s)
    limit = max_steps + 4 * forced

    for lo, hi in pairwise(bounds.tolist()):
        sig = on_segment(lo, hi)
        if loops is not None:
            sig = loops.segment(lo, rhs.column(y), sig)
        sigma_lo = sig(np.array([lo]))
        # The derivative carried over from the last step stays valid when σ is continuous
        # at the restart (the knots of a schedule); after a jump it is recomputed.
        if f is None or np.max(np.abs(sigma_lo - prev_sigma_end)) > 1e-13 * (
            1.0 + np.max(np.abs(prev_sigma_end))
        ):
            f = rhs.derivative(y, sigma_lo)
        if control is None:
            control = _StepControl(runs, max_step_s,
                                   rhs.initial_step(y, f, sigma_lo, hi - lo, rtol, atol))
        control.start_segment()
        t = lo
        while t < hi:
            h_try, last, lands, exact_landing = control.trial(hi - t)
            if h_try <= 1e-12 * max(1.0, abs(t)):
                raise RuntimeError(
                    f"simulate: step size underflow at t = {t:.9g} s "
                    f"(h = {h_try:.3g} s); the dynamics are stiff or not finite there"
                )
            y_new, err, worst_run = rhs.attempt(y, f, t, h_try, sig, rtol, atol)
            # A step across a drag sign change is redone to end there (the controller's
            # size is kept for the step after); a landing that fails shrinks as usual.
            # A single run lands on every sign change that matters. In a batch the runs
            # change sign at scattered times, and landing on each would cost a step per
            # run and crossing: only a rejected step lands, on the worst run's crossing;
            # the error control handles the others (benchmarks/bench_simulate_kernel.py).
            theta = None
            if not exact_landing and (err >= 1.0 or runs == 1):
                theta = rhs.kink(y, y_new, f, h_try, worst_run, atol)
                if theta is not None and not 1e-9 * max(1.0, abs(t)) < theta * h_try < 0.99 * h_try:
                    theta = None
            if err >= 1.0 or theta is not None:
                rejected += 1
                control.reject(h_try, err, theta)
                continue
            steps += 1
            if steps > limit:
                raise RuntimeError(
                    f"more than {limit} integration steps before t = {t:.9g} s of "
                    f"{t_end_s:.9g} s (the schedule's {bounds.size - 1} segments need about "
                    f"{forced}): the dynamics are stiff or not finite there"
                )
            control.accept(h_try, err, lands)
            t_new = hi if last else t + h_try
            # Samples in this step: exact at its end, dense output strictly inside.
            sj = bisect_right(times, t_new, si)
            interpolated = False
            if sj > si:
                n_inside = bisect_left(times, t_new, si, sj) - si
                if n_inside:
                    x = (samples[si : si + n_inside] - t) / h_try
                    out[:, si : si + n_inside] = rhs.dense(y, y_new, h_try, x)
                    interpolated = True
                if sj > si + n_inside:
                    out[:, si + n_inside : sj] = rhs.column(y_new)[:, None, :]
                si = sj
            # One run: where the interpolant is at hand, size the next step to end on the
            # next drag sign change rather than find it by a rejection.
            if interpolated and t_new < hi:
                control.predict(rhs.predicted_crossing(y, h_try, min(control.h, hi - t_new), atol))
            y, f = rhs.accept(y_new)
            t = t_new
            if progress is not None:
                progress(t / t_end_s)
        prev_sigma_end = sig(np.array([hi]))
    final = rhs.column(y)
    if si < samples.size:
        out[:, si:] = final[:, None, :]
    return Integration(out, final, IntegrationStats(steps, rejected, rhs.evaluations))
