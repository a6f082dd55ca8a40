"""Errors about user input that name where the problem is: the file, the column and the row; or the config key.

Every error that means "your input or config is wrong" (rather than a bug) subclasses :class:`UserError`; the
stage wrapper (:func:`pine.runtime.run_stage`) turns each into one line on stderr and exit code 2, and needs
to know this module alone."""

from __future__ import annotations


class UserError(ValueError):
    """The input or the config cannot be used; the message says where and why, in one line."""


class InputError(UserError):
    """An input cannot be used. The message reads ``file F, column 'c', row k: cause`` (column/row when known)."""

    def __init__(self, source: str, message: str, column: str | None = None, row: int | None = None):
        where = [f"file {source}"]
        if column is not None:
            where.append(f"column {column!r}")
        if row is not None:
            where.append(f"row {row}")
        super().__init__(f"{', '.join(where)}: {message}")
        self.source, self.column, self.row = source, column, row


class VoyageInputError(InputError):
    """A voyage input cannot be used. The message names the file and the cause (and the row/column if known)."""


class ConfigError(UserError):
    """A config breaks its schema (an unknown key, a required value not given) or holds a value the stage cannot
    use. The message names the key: ``<key>: <why>`` or ``<key>=<value>: <why>``."""
