"""odinc.cli.malloc: glibc's malloc thresholds, set once, never over the user's own."""

from __future__ import annotations

import sys

import pytest

from odinc.cli import malloc as allocator


@pytest.fixture
def fresh(monkeypatch):
    monkeypatch.setattr(allocator, "_tuned", None)
    for name in allocator._USER_SETTINGS:
        monkeypatch.delenv(name, raising=False)
    return allocator


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_the_thresholds_are_set_once_on_glibc(fresh, monkeypatch):
    import ctypes

    calls = []
    real = ctypes.CDLL(None).mallopt
    monkeypatch.setattr(ctypes, "CDLL", lambda _: type("libc", (), {"mallopt": staticmethod(
        lambda param, value: calls.append((param, value)) or real(param, value))}))
    assert fresh.tune_allocator() is True
    assert calls == [(-1, fresh.TRIM_THRESHOLD_BYTES), (-3, fresh.MMAP_THRESHOLD_BYTES)]
    assert fresh.tune_allocator() is True and len(calls) == 2  # once per process


@pytest.mark.parametrize("setting", allocator._USER_SETTINGS)
def test_the_users_own_malloc_settings_are_left_alone(fresh, monkeypatch, setting):
    monkeypatch.setenv(setting, "1")
    assert fresh.tune_allocator() is False
