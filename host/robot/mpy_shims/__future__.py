"""`from __future__ import annotations` under MicroPython (its compiler ignores annotations)."""

annotations = True
