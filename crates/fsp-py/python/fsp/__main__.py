"""``python -m fsp ...`` is the ``fsp`` command."""

from ._cli import main

main()
