"""Data tables as JSON (phone sets, question priorities, channel and shape-key maps, demo lexicon)."""
