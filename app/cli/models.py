"""CLI subcommands (placeholder until implemented)."""


def register(sub) -> None:
    """Add this module's subcommands to the parser."""
