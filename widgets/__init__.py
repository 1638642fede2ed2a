"""Reusable Qt views (video, timeline, plots, lists): they take models in, emit signals, own no data."""
