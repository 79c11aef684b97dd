"""Harpia package."""
