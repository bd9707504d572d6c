"""Unit tests of controllers."""
