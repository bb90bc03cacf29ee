"""Loading and compiling a mission for a command, its errors located in the file."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
from pathlib import Path

from odinc.errors import InfeasibleError, MissionError


def load_and_compile(path: Path, *, coverage: bool = True, method=None, samples: bool = True,
                     allocate: bool = True, lost_dof=None, fit: bool | None = True, before=None,
                     workers: int = 1, dask_address: str | None = None, reference: bool = False):
    """Load, validate and compile one mission; errors come back located in the file.

    ``method`` (a :class:`odinc.cli.options.Method`, or None for the mission's own) replaces
    ``discretise.method`` (``--method``), ``lost_dof`` (an :class:`odinc.cli.options.LostDof`)
    the mission's ``lost_dof`` (``--lost-dof``); ``coverage``, ``samples`` and ``allocate`` are
    :func:`odinc.compiler.pipeline.compile_mission`'s (without ``samples``, only the thrust
    summary: ``compiled.thrusts`` is None; without ``allocate``, neither). Without ``fit``, a
    mission whose method is ``shooting`` is planned as for the fit and given the Eq. 18
    schedule the fit starts from (``odinc plan``'s preview; ``compile_mission``'s ``fit``);
    ``fit=None``: fitted only where the plan depends on the fit (``simulate -c continuous``,
    :func:`odinc.compiler.pipeline.plan_depends_on_fit`).
    ``before(loaded)``, when given, runs between the two (compile refuses its outputs that
    are not regular files there).
    ``workers`` and ``dask_address`` (``--workers``, ``--executor``, checked by
    :func:`odinc.cli.options.parallel_options`) are where the shooting fit's flights go;
    ``reference`` flies NAME.reference.csv's nominal flight there too (``compile``)."""
    from odinc.cli.malloc import tune_allocator
    from odinc.compiler.pipeline import compile_mission
    from odinc.mission.load import load_mission

    tune_allocator()  # before the arrays: glibc's thresholds for batches of a few MB
    loaded = load_mission(path)
    if before is not None:
        before(loaded)
    mission = loaded.mission
    if method is not None:
        mission = mission.with_discretise(method=method.value)
    if lost_dof is not None:
        mission = mission.with_lost_dof(lost_dof.value)
    _refuse_loops_that_cannot_act(mission, loaded)
    if fit is None:
        from odinc.compiler.pipeline import plan_depends_on_fit

        fit = plan_depends_on_fit(mission)
    from odinc.cli.progress import progress_for

    fitted = fit and mission.discretise.method == "shooting"
    bar = progress_for(f"{path.name}: shooting fit") if fitted else None
    try:
        compiled = compile_mission(mission, coverage=coverage, samples=samples, allocate=allocate,
                                   progress=bar, workers=workers, dask_address=dask_address,
                                   reference=reference, fit=fit)
    except MissionError as exc:
        raise exc.located(loaded.source.locate) from None
    except InfeasibleError as exc:  # rank lost, or no `auto` duration fits (issue #3)
        raise exc.located(str(loaded.source.file), loaded.source.locate,
                          mission=loaded.name) from None
    except OSError as exc:
        if dask_address is None:
            raise
        # distributed raises OSError: the cluster is the environment (exit 4), as in simulate.
        from odinc.errors import EnvironmentFailure

        raise EnvironmentFailure(f"odinc: --executor: cannot reach the Dask scheduler at "
                                 f"{dask_address}: {exc}") from None
    finally:
        if bar is not None:
            bar.close()
    return loaded, compiled


def _refuse_loops_that_cannot_act(mission, loaded) -> None:
    """The mission's ``feedback.loops`` (on for ``simulate``) checked against its thrusters
    by every command that loads it, before any work: a loop on an axis no working thruster
    pushes along is invalid input at ``feedback.loops`` (:func:`odinc.cli.loops.unpushable_loop`),
    so that ``check`` says so, not only ``simulate``."""
    if mission.feedback is None or not mission.feedback.loops:
        return
    from odinc.cli.loops import unpushable_loop
    from odinc.compiler.build import thruster_layout
    from odinc.errors import Problem

    try:
        layout = thruster_layout(mission)
    except MissionError as exc:
        raise exc.located(loaded.source.locate) from None
    why = unpushable_loop(tuple(mission.feedback.loops), layout)
    if why is not None:
        raise MissionError([Problem(("feedback", "loops"), why).located(
            *loaded.source.locate(("feedback", "loops")))])
