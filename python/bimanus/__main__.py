"""``python -m bimanus``: the ``bimanus`` command."""

from ._cli import main

main()
