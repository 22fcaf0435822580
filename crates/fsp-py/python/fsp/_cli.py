"""The ``fsp`` console command of the pip package: the Rust CLI's ``run``."""

import sys

from ._fsp import main as _main


def main() -> None:
    sys.exit(_main())
