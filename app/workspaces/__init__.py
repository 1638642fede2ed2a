"""The workspaces of the main window, in tab order, as (name, "module:Class").

Adding a workspace is one line here. Each class is a QWidget subclass built as `Class(ctx)` with
`title`, `set_recording(rec_id)` and `set_frame(n)`; optionally `menu_actions()` (QActions or
None for a separator, shown in a menu named after `title`), `toolbar_actions()` and
`shortcut_help()` ([(key, action)] for the help overlay). A module that is not there yet is
skipped, so the window never shows an empty placeholder tab.
"""
from __future__ import annotations

import importlib

WORKSPACES: tuple[tuple[str, str], ...] = (
    ("tracking", "app.workspaces.tracking:TrackingWorkspace"),
    ("alignment", "app.workspaces.alignment:AlignmentWorkspace"),
    ("models", "app.workspaces.models:ModelsWorkspace"),
    ("synthesis", "app.workspaces.synthesis:SynthesisWorkspace"),
    ("analysis", "app.workspaces.analysis:AnalysisWorkspace"),
)


def available() -> list[tuple[str, type]]:
    """(name, class) of each workspace whose module exists; import errors inside it propagate."""
    out = []
    for name, spec in WORKSPACES:
        module_name, _, cls_name = spec.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:   # not written yet: no tab
                continue
            raise
        out.append((name, getattr(module, cls_name)))
    return out
