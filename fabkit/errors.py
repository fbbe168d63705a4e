"""Errors that reach the user: each carries one line that names what is wrong and what to do.

The command line maps them to exit codes: :class:`InputError` -> 2 (bad input or options),
:class:`SolverFailed` -> 1 (no valid result within the budget); a product check that does not
hold is exit 1 too, decided by the command from the check results. Anything else is a bug.
"""

from __future__ import annotations


class FabkitError(Exception):
    """Base class of every error fabkit raises on purpose."""

    exit_code = 2


class InputError(FabkitError):
    """Bad input file, model name or option: one line, exit status 2, nothing written."""

    exit_code = 2


class SolverFailed(FabkitError):
    """The solver could not produce a valid result within its budget (exit status 1)."""

    exit_code = 1
