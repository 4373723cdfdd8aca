"""The ``axcal`` console command of the wheel: the Rust CLI's own code
(``axcal._axcal.run_cli``), so ``pip install ./python`` gives the same
``axcal`` command as ``cargo install --path .``."""

import sys

from . import _axcal


def main() -> None:
    """Runs ``axcal`` on ``sys.argv`` and exits with its status."""
    sys.stdout.flush()
    sys.exit(_axcal.run_cli(["axcal"] + sys.argv[1:]))


if __name__ == "__main__":
    main()
