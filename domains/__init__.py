"""Bundled domains written by the psalm project."""
