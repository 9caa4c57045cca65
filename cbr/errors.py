"""The CBR package's errors; the CLI turns each into one line and exit status 2."""

from __future__ import annotations


class CBRError(Exception):
    """Base of every error the CBR engine raises on bad input."""


class CaseFileError(CBRError):
    """A case file that does not parse or validate; `errors` holds one line per problem."""

    def __init__(self, errors: list[str]) -> None:
        super().__init__(
            errors[0] if len(errors) == 1 else f"{len(errors)} errors:\n" + "\n".join(errors)
        )
        self.errors = errors


class ProblemError(CBRError):
    """A retrieval problem (JSON) that is malformed."""
