"""Shared by every layer: atomic writes, numeric bounds, where products live."""
