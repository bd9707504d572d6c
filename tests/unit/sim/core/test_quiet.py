"""sim.core.quiet: the one place that silences library chatter."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import pytest

from sim.core.quiet import quiet_python_warnings


def test_python_warnings_are_quiet_here_and_in_child_processes(monkeypatch: pytest.MonkeyPatch) -> None:
    if sys.warnoptions:
        pytest.skip("the interpreter runs with -W: the user asked for warnings")
    monkeypatch.delenv("PYTHONWARNINGS", raising=False)
    with quiet_python_warnings(), warnings.catch_warnings(record=True) as caught:
        warnings.warn("here", UserWarning, stacklevel=1)
        child = subprocess.run(
            [sys.executable, "-c", "import warnings; warnings.warn('child')"], capture_output=True, text=True
        )
    assert not caught
    assert child.returncode == 0 and "child" not in child.stderr
    assert "PYTHONWARNINGS" not in os.environ  # restored afterwards


def test_warnings_asked_for_by_the_user_are_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTHONWARNINGS", "default")
    with quiet_python_warnings():
        child = subprocess.run(
            [sys.executable, "-c", "import warnings; warnings.warn('child')"], capture_output=True, text=True
        )
    assert "child" in child.stderr and os.environ["PYTHONWARNINGS"] == "default"
