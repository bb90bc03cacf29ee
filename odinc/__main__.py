"""``python -m odinc``: the same as the ``odinc`` command."""

from odinc.cli.app import main

if __name__ == "__main__":  # importing it (pytest's doctest collection) runs nothing
    main()
