"""The one error tree of Harpia (documented here, in one place).

HarpiaError
 ├── InputError   bad input from a user or a file: exit status 2, one line naming the fault
 │    └── DecodeFailure  a message that does not decode to its topic's type (services/mesh/bus.py)
 ├── NoSolution   a well-formed question without an answer (no route, infeasible mission): exit 3
 └── MeshError    the mesh could not be reached or a peer did not answer in time: exit 4
"""

from __future__ import annotations


class HarpiaError(Exception):
    """Base of every error Harpia raises on purpose."""

    exit_code = 1


class InputError(HarpiaError):
    """Bad input: a file, field or object at fault. The message names it in one line."""

    exit_code = 2


class NoSolution(HarpiaError):
    """The input is valid but has no solution (no path, infeasible mission)."""

    exit_code = 3


class MeshError(HarpiaError):
    """The mesh is not reachable, or a service did not answer within its deadline."""

    exit_code = 4
