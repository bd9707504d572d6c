"""Unit tests by package."""
