"""The project's one error type for user mistakes.

Every layer raises `InputError` for bad input (a file, a field, an option); the CLI turns it into one
line on stderr and exit code 2. It lives in sim/ because sim/ is the package every other one imports.
"""


class InputError(ValueError):
    """Bad user input: the message says what, where and why, in one line."""

    exit_code = 2


def read_text(path, what: str) -> str:
    """A user's text file, or an `InputError` naming it: not found, a folder, or not text."""
    from pathlib import Path

    path = Path(path)
    try:
        return path.read_text()
    except FileNotFoundError:
        raise InputError(f"{path}: {what} not found") from None
    except (IsADirectoryError, UnicodeDecodeError):
        raise InputError(f"{path}: not a {what} (expected text)") from None


def read_toml(path, what: str) -> dict:
    """A user's TOML file, parsed, or an `InputError` saying what and where."""
    import tomllib

    try:
        return tomllib.loads(read_text(path, what))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
