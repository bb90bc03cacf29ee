"""``odinc schema``: the JSON Schema of the mission format."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import typer


def schema() -> None:
    """Print the JSON Schema of the mission format."""
    import json

    from odinc.mission.json_schema import mission_json_schema

    typer.echo(json.dumps(mission_json_schema(), indent=2))

