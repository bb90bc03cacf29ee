"""``python -m odinc``: the same as the ``odinc`` command."""

from .cli import main

main()
