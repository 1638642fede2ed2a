"""The perceptual A/B test (thesis §7.3, Fig. 7.5; METHOD §8): design, answers, analysis."""
from __future__ import annotations

from .analysis import (Analysis, BradleyTerry, PairResult, RaterStats, analyse,
                       analyse_responses, bradley_terry, sign_test, table_text, wilson_interval)
from .design import ORIGINAL, TRIAL_COLUMNS, Design, Trial, make_design, read_trials, write_trials
from .responses import (CHOICES, RESPONSE_COLUMNS, RaterSession, Response, check_rater_name,
                        read_raters, read_responses)
from .testdir import AbTest, is_test_folder

__all__ = [
    "Analysis", "BradleyTerry", "PairResult", "RaterStats", "analyse", "analyse_responses",
    "bradley_terry", "sign_test", "table_text", "wilson_interval", "ORIGINAL", "TRIAL_COLUMNS",
    "Design", "Trial", "make_design", "read_trials", "write_trials", "CHOICES",
    "RESPONSE_COLUMNS", "RaterSession", "Response", "check_rater_name", "read_raters",
    "read_responses", "AbTest", "is_test_folder",
]
