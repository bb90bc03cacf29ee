"""Mutants of every shipped mission through ``odinc check`` and ``odinc compile`` (issue #13).

hypothesis draws the mission and a random source (``st.randoms``) for
:func:`mutants.mutate`; each mutant runs in this process through the Typer app, and must keep
the contract (:func:`mutants.contract_violations`: exit 0, 1 or 2, no traceback, every
stderr line located, nothing written on failure, within the bound). The examples are
derandomised, so CI runs the same ones every time; ``--fuzz-examples N`` (tests/conftest.py)
sets how many. The full survey is left to the campaign (benchmarks/fuzz_campaign.py): its
valid mutants take seconds each to compile.
"""

from __future__ import annotations

import shutil

import mutants
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

SEEDS = [p for p in mutants.MISSIONS if p.stem != "full-survey"]
#: A hang guard, not a performance figure: no mutant of these seeds comes near it.
BOUND_S = 60.0


def _settings(examples: int):
    return settings(max_examples=examples, derandomize=True, deadline=None, database=None,
                    suppress_health_check=list(HealthCheck))


#: The command-line test flies only mutants whose legs last at most this long, and at most
#: this many legs: a valid mutant of 1000 legs compiles for seconds (the campaign runs them).
CLI_MAX_PLAN_S = 400.0
CLI_MAX_LEGS = 40


def _small_or_invalid(raw: bytes) -> bool:
    from odinc.errors import MissionError
    from odinc.mission.limits import leg_duration_s
    from odinc.mission.load import parse_mission_text

    try:
        m = parse_mission_text(raw, "m.yaml", "m").mission
    except MissionError:
        return True
    return (len(m.legs) <= CLI_MAX_LEGS and sum(leg_duration_s(leg) for leg in m.legs) <= CLI_MAX_PLAN_S
            and not any(leg.kind == "bulb-survey" for leg in m.legs))


def test_mutants_are_refused_located_on_load(fuzz_examples):
    """The loader on each mutant (``parse_mission_text``, what every command runs first):
    accepted, or refused with a MissionError whose problems are all located one-line
    messages; nothing else escapes. Fast, so it runs the most examples."""
    from odinc.errors import MissionError
    from odinc.mission.load import parse_mission_text

    @_settings(2 * fuzz_examples)
    @given(st.sampled_from(mutants.MISSIONS), st.randoms(use_true_random=False))
    def run(seed, rnd):
        raw = mutants.mutate(seed.read_text(encoding="utf-8"), rnd)
        try:
            parse_mission_text(raw, "m.yaml", "m")
        except MissionError as exc:
            lines = str(exc).splitlines()
            assert len(lines) == len(exc.problems) >= 1, (raw[:300], str(exc))
            assert not mutants.contract_violations(2, "", str(exc), []), (raw[:300], str(exc))
            assert all(p.file == "m.yaml" and p.line is not None for p in exc.problems), str(exc)

    run()


def test_mutants_keep_the_contract_on_the_command_line(fuzz_examples, tmp_path):
    """``odinc check`` on each mutant, through the Typer app; those it refuses also through
    ``compile -o DIR``, which must refuse them alike and write nothing."""

    @_settings(fuzz_examples // 3 + 1)
    @given(st.sampled_from(SEEDS), st.randoms(use_true_random=False))
    def run(seed, rnd):
        raw = mutants.mutate(seed.read_text(encoding="utf-8"), rnd)
        assume(_small_or_invalid(raw))
        work = tmp_path / "w"
        shutil.rmtree(work, ignore_errors=True)
        code, out, err, _ = mutants.run_mutant(raw, work, command="check", bound_s=BOUND_S)
        assert not mutants.contract_violations(code, out, err, []), (raw[:400], err[-2000:])
        if code != 0:
            again, out, err, left = mutants.run_mutant(raw, work, bound_s=BOUND_S)
            assert again == code, (raw[:400], err[-2000:])
            assert not mutants.contract_violations(again, out, err, left), (raw[:400], err[-2000:])

    run()


def test_the_mutation_kinds_are_all_drawn():
    """The engine is not stuck on a few kinds: over 1000 seeded mutants of one mission, some
    are invalid UTF-8, some carry a BOM, CRLF, tabs, aliases or tags, some are truncated,
    some are malformed and some parse as YAML still (data-level mutations); and issue #25's
    kinds: subnormal numbers, long holds, hundreds of tiny legs."""
    import random

    import yaml

    rnd = random.Random(0)
    text = (mutants.ROOT / "missions" / "paper" / "example1-surge.yaml").read_text()
    seen = set()
    # 1000: a YAML tag comes only from one of 11 hostile scalars, drawn in 1 of 9 data kinds
    # (about 1 mutant in 100); 400 drew none on this seed.
    kinds = {"bom", "crlf", "tab", "alias", "tag", "short", "not-utf8", "yaml", "malformed",
             "subnormal", "long hold", "many tiny legs"}
    #: The kinds seen only by parsing the mutant. Once all are seen the mutants are no longer
    #: parsed (the last kind to come, a tag, is seen in the bytes, some 480 mutants later):
    #: the same mutants are drawn (parsing draws nothing) and the same kinds are checked.
    parsed = {"malformed", "yaml", "subnormal", "long hold", "many tiny legs"}
    for _ in range(1000):
        if kinds <= seen:  # every kind drawn: the rest would show nothing new
            break
        raw = mutants.mutate(text, rnd)
        seen.add("bom" if raw.startswith(b"\xef\xbb\xbf") else "")
        seen.add("crlf" if b"\r\n" in raw else "")
        seen.add("tab" if b"\t" in raw else "")
        seen.add("alias" if b"*x" in raw else "")
        seen.add("tag" if b"!!" in raw else "")
        seen.add("short" if len(raw) < len(text) // 2 else "")
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError:
            seen.add("not-utf8")
        else:
            if parsed <= seen:
                continue
            try:
                data = yaml.load(raw, Loader=mutants._LOADER)
            except Exception:  # noqa: BLE001 -- PyYAML raises ValueError too ('!!int 5.5')
                seen.add("malformed")
            else:
                if isinstance(data, dict):
                    seen.add("yaml")
                    numbers = [v for p in mutants._paths(data) for v in [mutants._get(data, p)]
                               if isinstance(v, float)]
                    seen.add("subnormal" if any(0 < abs(v) < 1e-300 for v in numbers) else "")
                    legs = data.get("legs") if isinstance(data.get("legs"), list) else []
                    seen.add("long hold" if any(isinstance(leg, dict) and leg.get("duration_s") in
                                                mutants.LONG_HOLDS_S for leg in legs) else "")
                    seen.add("many tiny legs" if len(legs) >= 100 else "")
    assert kinds <= seen, seen


def test_every_shipped_mission_truncated_at_every_line_is_refused_located_or_valid():
    """Truncation at every line of every shipped mission (the issue's YAML-level kind, done
    exhaustively rather than drawn): the loader accepts the prefix or refuses it with
    located one-line problems."""
    from odinc.errors import MissionError
    from odinc.mission.load import parse_mission_text

    for seed in mutants.MISSIONS:
        lines = seed.read_bytes().splitlines(keepends=True)
        for k in range(len(lines)):
            raw = b"".join(lines[:k])
            try:
                parse_mission_text(raw, "m.yaml", "m")
            except MissionError as exc:
                assert all(p.file == "m.yaml" and p.line is not None for p in exc.problems), (seed, k, str(exc))
                assert not mutants.contract_violations(2, "", str(exc), []), (seed, k, str(exc))
