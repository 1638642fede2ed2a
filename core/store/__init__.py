"""The project store: one .vlab SQLite file holding recordings, tracks, alignments, features,
the viseme database, models and evaluations (see docs/CONTRACTS.md, "Project store")."""
from __future__ import annotations

from .files import SUFFIX, ProjectExists
from .markers import Correction
from .migrations import APPLICATION_ID, MIGRATIONS, SCHEMA_VERSION
from .project import Project, ProjectEvents
from .signals import StoreEvent, Topic

__all__ = ["APPLICATION_ID", "MIGRATIONS", "SCHEMA_VERSION", "SUFFIX", "Correction", "Project",
           "ProjectEvents", "ProjectExists", "StoreEvent", "Topic"]
