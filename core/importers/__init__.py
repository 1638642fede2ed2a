"""Importers: the corpus folder format and real EMA corpora (MOCHA-TIMIT, Haskins MVIEW, XRMB)."""
from __future__ import annotations

from .channelmap import ChannelMap, load_channel_map
from .corpus import CorpusRead, read_corpus
from .csvio import read_features_csv, read_markers_csv
from .ema import EmaRead
from .haskins import read_haskins
from .mocha import read_mocha
from .xrmb import read_xrmb

__all__ = ["ChannelMap", "CorpusRead", "EmaRead", "load_channel_map", "read_corpus",
           "read_features_csv", "read_haskins", "read_markers_csv", "read_mocha", "read_xrmb"]
