"""The one entry point: `main(argv)` dispatches to the CLI; the GUI is one of its subcommands."""
from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Run VisemeLab with the given arguments (default: sys.argv[1:]) and return the exit code."""
    from app.cli import run  # the CLI imports only core/, so headless commands run without Qt
    return run(sys.argv[1:] if argv is None else list(argv))


if __name__ == "__main__":
    sys.exit(main())
