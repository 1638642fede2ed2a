"""Shared fixtures: where ../shared is (skip with a reason when absent) and a demo corpus."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared"))


def shared_path(*parts: str) -> Path:
    """A path inside ../shared, or skip the test when it is not there (fresh clone)."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"needs {p} (../shared is absent on a fresh clone; CI has it)")
    return p


@pytest.fixture(scope="session")
def vtl_dir() -> Path:
    """The ground-truthed simulated corpus ../shared/corpus/vtl-speaker-a (read-only)."""
    return shared_path("corpus", "vtl-speaker-a")


@pytest.fixture(scope="session")
def grid_dir() -> Path:
    """The real GRID speaker s1 corpus ../shared/corpus/grid-s1 (read-only)."""
    return shared_path("corpus", "grid-s1")


@pytest.fixture(scope="session")
def realdata() -> Path:
    """Third-party recordings ../shared/realdata (read-only; never copied)."""
    return shared_path("realdata")


@pytest.fixture(scope="session")
def demo_corpus(tmp_path_factory) -> Path:
    """A small demo corpus made once per session by the project's own generator."""
    from core.demo import generate_corpus
    out = tmp_path_factory.mktemp("demo-corpus")
    generate_corpus(out, n_utterances=6, seed=0)
    return out
