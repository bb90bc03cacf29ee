"""``python -m odinc``: the same as the ``odinc`` command."""

from odinc.cli.app import main

main()
