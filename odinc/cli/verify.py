"""``odinc verify DIR/NAME.manifest.json``: check a compile's outputs against the SHA-256
its manifest recorded (spec 6.1), e.g. before an upload file goes to the vehicle."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
from pathlib import Path
from typing import Annotated

import typer

from odinc.cli.missions import echo


def verify(
    manifest: Annotated[Path, typer.Argument(help="A NAME.manifest.json written by odinc compile.",
                                             show_default=False, metavar="MANIFEST")],
) -> None:
    """Check the outputs listed in a NAME.manifest.json against their SHA-256.

    Exit 0 when every file matches, 1 when one is missing or differs (each named), 2 when
    the manifest cannot be read."""
    import hashlib
    import json

    from odinc.report.manifest import manifest_outputs

    try:
        data = json.loads(manifest.read_bytes())
        outputs = manifest_outputs(data)
    except FileNotFoundError:
        typer.echo(f"{manifest}: no such file", err=True)
        raise typer.Exit(2) from None
    except IsADirectoryError:
        typer.echo(f"{manifest}: is a directory; give DIR/NAME.manifest.json", err=True)
        raise typer.Exit(2) from None
    except OSError as exc:
        typer.echo(f"{manifest}: cannot read it: {exc.strerror or exc}", err=True)
        raise typer.Exit(2) from None
    except (ValueError, UnicodeDecodeError) as exc:  # json.JSONDecodeError is a ValueError
        typer.echo(f"{manifest}: {exc}", err=True)
        raise typer.Exit(2) from None
    bad = []
    for rel, digest in outputs.items():
        path = manifest.parent / rel
        try:
            actual = hashlib.sha256(path.read_bytes()).hexdigest()
        except FileNotFoundError:
            bad.append(f"{path}: missing (listed in {manifest.name})")
            continue
        except OSError as exc:
            bad.append(f"{path}: cannot read it: {exc.strerror or exc}")
            continue
        if actual != digest.lower():
            bad.append(f"{path}: SHA-256 {actual[:16]}… differs from the manifest's {digest[:16]}…")
    if bad:
        for line in bad:
            typer.echo(line, err=True)
        raise typer.Exit(1)
    name = data.get("mission", "?")
    echo(f"{manifest}: ok: {name}: the {len(outputs)} outputs match "
               f"(mission SHA-256 {str(data.get('mission_sha256', ''))[:16]}…)")
