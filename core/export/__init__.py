"""Animation export (METHOD §7): feature channels → shape-key values → CSV, JSON or a Blender script."""
from __future__ import annotations

from .animation import Animation, animate, check_fps, resample
from .blender import (FORMATS, blender_script_text, csv_text, json_text, read_csv,
                      write_animation, write_blender_script, write_csv, write_json)
from .shapekeys import (DEFAULT_MAP, KeyFit, ShapeKey, ShapeKeyMap, fit_from_utterances, fit_map,
                        silence_mask)

__all__ = ["Animation", "DEFAULT_MAP", "FORMATS", "KeyFit", "ShapeKey", "ShapeKeyMap", "animate",
           "blender_script_text", "check_fps", "csv_text", "fit_from_utterances", "fit_map",
           "json_text", "read_csv", "resample", "silence_mask", "write_animation",
           "write_blender_script", "write_csv", "write_json"]
