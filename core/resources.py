"""Where the data tables live: the top-level `resources/` folder (installed beside `core/`)."""
from __future__ import annotations

from pathlib import Path

RESOURCES = Path(__file__).resolve().parents[1] / "resources"


def resource_path(*parts: str) -> Path:
    """Path of a file or folder inside `resources/`."""
    return RESOURCES.joinpath(*parts)
