"""The researcher's analysis (no Qt): ensembles, differences, per-phone errors, closure, lag, tidy CSV.

`tokens` picks what to look at, `ensembles` samples it on a time axis normalised to the phone,
`scores` compares synthesised with measured, `figures` turns results into `core.plots.PlotData`
(drawn by matplotlib for files and by pyqtgraph in the GUI), `tidy` writes long CSV for R.
"""
from .ensembles import (LEVEL, MEASURED, Band, Curves, Ensemble, difference, ensemble,
                        mean_band, tau_grid)
from .figures import difference_plot, ensemble_plot, source_color
from .models import load_model_file, load_models, model_labels
from .scores import (CLOSURE_FRACTION, ClosureRate, ClosureReport, LagRow, PhoneError,
                     closure_phones, closure_report, lag_curve, lag_report, opening_spec,
                     phone_error_table)
from .tidy import COLUMNS, tidy_csv_text, write_tidy_csv
from .tokens import Selection, Token, find_tokens, make_selection, parse_context

__all__ = ["LEVEL", "MEASURED", "Band", "Curves", "Ensemble", "difference", "ensemble",
           "mean_band", "tau_grid", "difference_plot", "ensemble_plot", "source_color",
           "load_model_file", "load_models", "model_labels", "CLOSURE_FRACTION", "ClosureRate",
           "ClosureReport", "LagRow", "PhoneError", "closure_phones", "closure_report",
           "lag_curve", "lag_report", "opening_spec", "phone_error_table", "COLUMNS",
           "tidy_csv_text", "write_tidy_csv", "Selection", "Token", "find_tokens",
           "make_selection", "parse_context"]
