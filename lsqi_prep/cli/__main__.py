"""``python -m lsqi_prep.cli``: the same as the ``lsqi-prep`` command."""

from . import main

main()
