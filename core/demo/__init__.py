"""The demo corpus generator: a simulated speaker in the corpus folder format (see corpus.py)."""
from .corpus import GENERATOR, generate_corpus, is_demo_corpus
from .render import render_video

__all__ = ["GENERATOR", "generate_corpus", "is_demo_corpus", "render_video"]
