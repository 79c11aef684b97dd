"""The PDDL model shipped with Harpia: harpia_domain.pddl (package data)."""

from __future__ import annotations

from importlib import resources


def domain_text() -> str:
    """The text of pddl/harpia_domain.pddl, the mission domain."""
    return resources.files("harpia.pddl").joinpath("harpia_domain.pddl").read_text(encoding="utf-8")
