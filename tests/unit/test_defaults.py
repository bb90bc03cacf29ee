"""The tables of defaults (odinc/_defaults.py, each layer's defaults module, odinc.api.defaults):
every entry is the value the code uses and says why."""

from odinc._defaults import Default, comment_reasons
from odinc.api import defaults


def test_every_default_has_its_reason():
    table = defaults()
    assert len(table) > 90
    assert [name for name, d in table.items() if not d.reason] == []


def test_the_values_are_the_modules_own():
    from odinc.compiler.shooting import fit
    from odinc.integrate import defaults as integrate
    from odinc.mission import limits

    table = defaults()
    assert table["compiler.shooting.fit.AIM"].value is fit.AIM
    assert table["integrate.defaults.MONTE_CARLO_TOLERANCE"].value == integrate.MONTE_CARLO_TOLERANCE
    assert table["mission.limits.MAX_DURATION_S"].value == limits.MAX_DURATION_S
    assert table["mission.discretise.method"].value == "shooting"


def test_a_prefix_selects_and_str_is_the_table():
    shooting = defaults("compiler.shooting.")
    assert shooting and all(name.startswith("compiler.shooting.") for name in shooting)
    text = str(defaults("integrate.defaults.DEFAULT_MAX_STEP_S"))
    assert text.startswith("integrate.defaults.DEFAULT_MAX_STEP_S = 1.0\n    Default largest step, s.")


def test_comment_reasons():
    source = '''
#: Documented above.
A = 1
B = 2  # beside
# A section: both below
C = 3
D = 4

E = 5
'''
    assert comment_reasons(source) == {"A": "Documented above.", "B": "beside",
                                       "C": "A section: both below", "D": "A section: both below",
                                       "E": ""}
    assert str(Default("x.Y", 2, "")) == "x.Y = 2"


def test_the_defaults_the_code_gives_are_in_the_table_in_the_files_units():
    """The thruster preset, the loops' rates and noise and the empty lists (no failed
    thruster, no loop) have no plain field default (a preset, a table by loop, a factory)
    and were missing from the table (found by reviews). They are listed
    under their key paths, in the file's units: a mission that writes the table's values
    gets the same loops, bit for bit, as one that leaves them out."""
    from conftest import mission

    from odinc.cli.loops import feedback_of
    from odinc.compiler.build import vehicle_model

    table = defaults("mission.")
    names = ("depth", "roll", "pitch", "yaw")
    plain = mission([{"kind": "hold", "duration_s": 2}], feedback={"loops": list(names)})
    assert table["mission.thrusters.preset"].value == plain.thrusters.preset == "odin8"
    none = mission([{"kind": "hold", "duration_s": 2}])  # the lists a mission gets (a review)
    assert table["mission.thrusters.failed"].value == none.thrusters.failed == []
    assert "mission.feedback.loops" in table and table["mission.feedback.loops"].value == []
    written = {}
    for name in names:
        keys = ("noise_m", "rate_noise_m_s") if name == "depth" else ("noise_deg", "rate_noise_deg_s")
        written[name] = {k: table[f"mission.feedback.{name}.{k}"].value
                         for k in ("rate_hz", *keys)}
    spelled = mission([{"kind": "hold", "duration_s": 2}],
                      feedback={"loops": list(names), **written})
    loops = [feedback_of(names, m.feedback, m.vehicle.resolved(), vehicle_model(m), None, None)
             for m in (plain, spelled)]
    assert repr(loops[0]) == repr(loops[1])  # floats to their last bit (Loop is no value record)
    assert table["mission.feedback.position.noise_m"].value == 0.1
    assert "mission.feedback.position.rate_hz" not in table  # no default: ODIN has no fix
