"""Decision trees for dynamic visemes (METHOD §4): MD-CART, KM-CART and SS-CART, one tree per channel.

The thesis's models; `core.models` is the registry that puts them beside the newer families.
"""
from __future__ import annotations

from .framework import ALGORITHMS, TreeParams
from .model_io import SCHEMA, VERSION, Leaf, Model, Node, Tree
from .training import FORCED_TIERS, Algorithm, TreeWarning, train

__all__ = ["train", "TreeParams", "Model", "Tree", "Node", "Leaf", "TreeWarning", "ALGORITHMS",
           "SCHEMA", "VERSION", "FORCED_TIERS", "Algorithm"]
