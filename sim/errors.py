"""The project's one error type for user mistakes.

Every layer raises `InputError` for bad input (a file, a field, an option); the CLI turns it into one
line on stderr and exit code 2. It lives in sim/ because sim/ is the package every other one imports.
"""


class InputError(ValueError):
    """Bad user input: the message says what, where and why, in one line."""

    exit_code = 2
