"""The one audited place where names and paths become SQL text.

Values always go to DuckDB as bound parameters (`?`). Where SQL has no parameter for a thing (a table
or column name, the target of COPY ... TO), it is quoted here and nowhere else: identifiers in double
quotes and literals in single quotes, each with its quote character doubled, which is how DuckDB
(like standard SQL) reads them back as exactly the original text. A NUL byte cannot be quoted
safely and is refused.
"""

from __future__ import annotations

from sim.errors import InputError


def _check(text: str, what: str) -> str:
    text = str(text)
    if "\x00" in text:
        raise InputError(f"{what} {text!r}: contains a NUL byte")
    return text


def ident(name: str) -> str:
    """A quoted SQL identifier (table or column name)."""
    return '"' + _check(name, "name").replace('"', '""') + '"'


def literal(text: str) -> str:
    """A quoted SQL string literal (for the few places that take no parameter, e.g. COPY ... TO)."""
    return "'" + _check(text, "text").replace("'", "''") + "'"
