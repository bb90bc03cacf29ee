"""odinc/compiler/schedule/roots.py: the drive roots refined by regula falsi (Illinois) on many
sign-changing brackets at once, or on a few one float at a time with the same iterates: where
a bracket is done (narrow, converged, an exact zero), brackets refined by groups, and the
refusal when the iteration does not converge."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SECOND
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.schedule import roots as numeric
from odinc.compiler.schedule.roots import refine_roots


def test_root_refinement_converges():
    roots = refine_roots(lambda x, _: x**3 - 2.0, np.array([1.0, -3.0]), np.array([2.0, 5.0]),
                         np.array([-1.0, -29.0]), np.array([6.0, 123.0]), tol=1e-11)
    np.testing.assert_allclose(roots, [2 ** (1 / 3)] * 2, atol=1e-10)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(1e-3, 20), st.integers(0, 3),
                          st.sampled_from(["cubic", "step", "flat", "sin"])), min_size=1, max_size=12),
       st.booleans())
def test_few_brackets_refine_as_the_arrays_bit_for_bit(brackets, grouped):
    """Oracle: the array iteration (forced for every size). On a few brackets refine_roots
    iterates on floats; its roots, and every point and mask it evaluates, are the arrays'
    bit for bit, for smooth roots, jumps (where regula falsi stalls and bisects), functions
    with an exact zero on the bracket and groups refined together."""
    def f(kind, centre):
        return {"cubic": lambda x: (x - centre) ** 3 + 0.1 * (x - centre),
                "step": lambda x: np.where(x < centre, -1.0, 2.0),
                "flat": lambda x: np.where(np.abs(x - centre) < 0.3, 0.0, x - centre),
                "sin": lambda x: np.sin(x - centre)}[kind]

    lo = np.array([a - w for a, w, _, _ in brackets])
    hi = np.array([a + 1.7 * w for a, w, _, _ in brackets])
    funs = [f(kind, a) for a, _, _, kind in brackets]
    f_lo = np.array([g(np.array([x]))[0] for g, x in zip(funs, lo)])
    f_hi = np.array([g(np.array([x]))[0] for g, x in zip(funs, hi)])
    groups = np.array([g for _, _, g, _ in brackets]) if grouped else None

    def run(few):
        calls = []

        def fun(x, which):
            calls.append((x.tobytes(), np.asarray(which).tobytes()))
            idx = np.flatnonzero(which)
            return np.array([funs[i](np.array([v]))[0] for i, v in zip(idx, x)])

        old = numeric.FEW_BRACKETS
        numeric.FEW_BRACKETS = few
        try:
            roots = refine_roots(fun, lo, hi, f_lo, f_hi, tol=1e-9, groups=groups)
        finally:
            numeric.FEW_BRACKETS = old
        return roots.tobytes(), calls

    assert run(64) == run(-1)


def _calls(fun):
    """``fun(x, which)`` that records every mask it is given."""
    masks: list[list[bool]] = []

    def recorded(x, which):
        masks.append(np.asarray(which).tolist())
        return fun(x, which)

    return recorded, masks


@pytest.mark.parametrize("few", [64, -1], ids=["floats", "arrays"])
def test_a_bracket_is_done_when_narrow_or_at_an_exact_zero(monkeypatch, few):
    """f(x) = x on [−1, 1]: the first secant point is 0, where f is exactly zero, so the root
    is 0 after one evaluation; a bracket already narrower than tol is its midpoint, never
    evaluated (its mask entry is False)."""
    monkeypatch.setattr(numeric, "FEW_BRACKETS", few)
    fun, masks = _calls(lambda x, _: x)
    roots = refine_roots(fun, [-1.0, 2.0], [1.0, 2.0 + 1e-12], [-1.0, 2.0], [1.0, 2.0 + 1e-12],
                         tol=1e-9)
    assert roots.tolist() == [0.0, 2.0 + 0.5e-12]
    assert masks == [[True, False]]


@pytest.mark.parametrize("few", [64, -1], ids=["floats", "arrays"])
def test_a_group_with_an_open_bracket_evaluates_all_of_its_brackets(monkeypatch, few):
    """Brackets 0 and 1 of group 7 and bracket 2 of group 8: bracket 0 ends at once (an exact
    zero), the others iterate on. With groups, bracket 0 is still evaluated while bracket 1
    of its group is open, as when the group is refined alone; without groups only the open
    brackets are, and bracket 0 is not again."""
    monkeypatch.setattr(numeric, "FEW_BRACKETS", few)
    args = ([-1.0, 0.0, 0.0], [1.0, 3.0, 3.0], [-1.0, -2.0, -2.0], [1.0, 7.0, 7.0])

    def f(x, which):
        return np.array([v if i == 0 else v**2 - 2.0 for i, v in zip(np.flatnonzero(which), x)])

    fun, grouped = _calls(f)
    together = refine_roots(fun, *args, tol=1e-11, groups=[7, 7, 8])
    assert len(grouped) > 3 and all(m == [True, True, True] for m in grouped)
    fun, alone = _calls(f)
    apart = refine_roots(fun, *args, tol=1e-11)
    assert alone[0] == [True, True, True] and all(m == [False, True, True] for m in alone[1:])
    np.testing.assert_allclose(together, [0.0, 2**0.5, 2**0.5], atol=1e-11 * SECOND)
    assert together.tolist() == apart.tolist()


@pytest.mark.parametrize("few", [64, -1], ids=["floats", "arrays"])
def test_a_refinement_that_does_not_converge_is_refused(monkeypatch, few):
    monkeypatch.setattr(numeric, "FEW_BRACKETS", few)
    with pytest.raises(RuntimeError, match="drive root refinement did not converge"):
        refine_roots(lambda x, _: np.sin(x), [3.0], [3.5], [np.sin(3.0)], [np.sin(3.5)], tol=1e-15,
                     max_iter=2)


@settings(max_examples=10, deadline=None)
@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(0.05, 3), st.floats(0.05, 3),
                          st.floats(0.1, 5)), min_size=33, max_size=45))
def test_many_brackets_find_the_roots_brentq_finds(brackets):
    """Oracle: scipy's brentq on each bracket of g(x) = a (x − c) + (x − c)³ (one root, c),
    more brackets than FEW_BRACKETS so the arrays iterate; every root to 1e-9 s."""
    from scipy.optimize import brentq

    lo = np.array([c - w for c, w, _, _ in brackets])
    hi = np.array([c + v for c, _, v, _ in brackets])
    centre = np.array([c for c, _, _, _ in brackets])
    slope = np.array([a for _, _, _, a in brackets])

    def g(x, which):
        d = x - centre[which]
        return slope[which] * d + d**3

    every = np.ones(lo.size, dtype=bool)
    roots = refine_roots(g, lo, hi, g(lo, every), g(hi, every), tol=1e-11)
    expected = [brentq(lambda x, i=i: g(np.array([x]), np.arange(lo.size) == i)[0], lo[i], hi[i],
                       xtol=1e-13) for i in range(lo.size)]
    np.testing.assert_allclose(roots, expected, atol=1e-9 * SECOND)
