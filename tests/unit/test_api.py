"""The public facade (odinc.api): every name is the stage's own object, imported lazily."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import ROOT

import odinc.api


@pytest.mark.parametrize("name", odinc.api.__all__)
def test_each_name_is_the_stages_object(name):
    import importlib

    home = importlib.import_module(odinc.api._HOME[name])
    assert getattr(odinc.api, name) is getattr(home, name)


def test_all_is_what_it_serves():
    assert set(odinc.api.__all__) == set(odinc.api._HOME)
    assert set(odinc.api.__all__) <= set(dir(odinc.api))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        odinc.api.nope  # noqa: B018


def test_importing_the_facade_or_the_package_imports_no_stage():
    code = ("import sys, odinc, odinc.api; "
            "print(sorted(m for m in sys.modules if m.startswith(('odinc.', 'pydantic', 'numpy'))))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}).stdout
    assert out.strip() == "['odinc.api']"
    code = "import sys, odinc; print('odinc.api' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}).stdout
    assert out.strip() == "False"
