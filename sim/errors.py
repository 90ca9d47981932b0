"""The project's one error type for user mistakes.

Every layer raises `InputError` for bad input (a file, a field, an option); the CLI turns it into one
line on stderr and exit code 2. It lives in sim/ because sim/ is the package every other one imports.
"""

import functools
import itertools
import re


class InputError(ValueError):
    """Bad user input: the message says what, where and why, in one line.

    A library speaks of its own fields (`hold_s`, `safety_radius_m`: what a gRPC client or a caller
    of the library set); `fields` lists the ones the message names, so the CLI can say its flag
    instead (dock.cli.CLI_FLAGS: `--hold`, `--safety-radius`)."""

    exit_code = 2

    def __init__(self, message: str = "", fields: tuple[str, ...] = ()):
        super().__init__(message)
        self.fields = tuple(fields)


def field_error(field: str, detail: str) -> InputError:
    """An `InputError` about one field: "<field> <detail>", e.g. "hold_s 4000: must be in [0, 3600] s"."""
    return InputError(f"{field} {detail}", (field,))


def special_kind(path) -> str:
    """'a named pipe', 'a socket', 'a character device' or 'a block device' when `path` is one
    (following symlinks), else "" (a regular file, a folder, or nothing there)."""
    import os
    import stat

    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return ""
    for test, name in ((stat.S_ISFIFO, "a named pipe"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):  # fmt: skip
        if test(mode):
            return name
    return ""


def check_regular(path, what: str) -> None:
    """InputError at once for a named pipe or a device given as a file (opening a pipe without a
    writer waits forever, and the readers seek and read files more than once)."""
    kind = special_kind(path)
    if kind:
        raise InputError(f"{path}: {kind}, not a regular file: a {what} is read with seeks (copy it to a file first)")


def read_text(path, what: str) -> str:
    """A user's text file, or an `InputError` naming it: not found, a folder, a pipe or device, or
    not text."""
    from pathlib import Path

    path = Path(path)
    check_regular(path, what)
    try:
        return path.read_text()
    except FileNotFoundError:
        raise InputError(f"{path}: {what} not found") from None
    except (IsADirectoryError, UnicodeDecodeError):
        raise InputError(f"{path}: not a {what} (expected text)") from None


MAX_NESTING = 64  # levels of nested objects/arrays (tables) any user file may have


def read_toml(path, what: str) -> dict:
    """A user's TOML file, parsed, or an `InputError` saying what and where."""
    return parse_toml(read_text(path, what), str(path))


def parse_toml(text: str, where: str) -> dict:
    """TOML text, parsed and at most MAX_NESTING deep, or an `InputError` naming `where`."""
    import tomllib

    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML ({' '.join(str(exc).split())})") from None
    except RecursionError:
        raise InputError(f"{where}: nested deeper than the limit of {MAX_NESTING} levels") from None
    check_nesting(doc, where)
    return doc


def parse_json(text: str, where: str):
    """JSON text, parsed and at most MAX_NESTING deep, or an `InputError` naming `where` (a deeply
    nested document would otherwise end in a RecursionError, here or in the code that walks it)."""
    import json

    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    except RecursionError:
        raise InputError(f"{where}: nested deeper than the limit of {MAX_NESTING} levels") from None
    if json_depth(text) > MAX_NESTING:
        raise InputError(f"{where}: nested deeper than the limit of {MAX_NESTING} levels")
    return doc


_BRACKET_STEP = {"[": 1, "{": 1, "]": -1, "}": -1}


@functools.cache
def _json_patterns():  # compiled on first use: this module is imported at every start-up
    return re.compile(r'"(?:[^"\\]|\\.)*"'), re.compile(r"[^\[\]{}]+")  # a string; not a bracket


def json_depth(text: str) -> int:
    """How deep valid JSON text nests objects and arrays, from its brackets outside strings: at C
    speed (regular expressions, a running sum), where walking the parsed document visited each of a
    map's ~10 000 vertex pairs (~20 ms of `dock map info`)."""
    strings, not_brackets = _json_patterns()
    brackets = not_brackets.sub("", strings.sub("", text))
    return max(itertools.accumulate(map(_BRACKET_STEP.__getitem__, brackets)), default=0)


def check_nesting(doc, where: str) -> None:
    """InputError when `doc` (parsed JSON/TOML) nests objects or arrays deeper than MAX_NESTING."""
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING:
            raise InputError(f"{where}: nested deeper than the limit of {MAX_NESTING} levels")
        children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))


def output_path(path, option: str, kind: str = "file"):
    """Check where a command will write before it does any work; returns the path to write.

    Refuses (InputError) an empty name, a name longer than the file system takes, a symlink loop, a
    missing folder, one that cannot be written (a probe file is created and removed: permissions,
    read-only and special file systems such as /proc), an existing file that cannot be written
    (permissions, immutable), and a folder where a file is wanted or a file where a folder is. A
    symlink is written through: the path returned is its target, so the link stays. `kind="folder"`
    accepts an existing folder or one whose parent exists.
    """
    from pathlib import Path

    text = str(path)
    if not text.strip() or Path(text).name in ("", ".", ".."):
        raise InputError(f"{option} {text!r}: needs a {kind} name")
    p = Path(text)
    _check_name_length(p, p.parent, option, text)
    try:
        if p.is_symlink():
            p = p.resolve(strict=False)
    except (OSError, RuntimeError) as exc:
        raise InputError(f"{option} {text}: cannot follow the link ({_why(exc)})") from None
    if kind == "file" and p.is_dir():
        raise InputError(f"{option} {text}: is a folder, not a file")
    if kind == "folder" and p.exists() and not p.is_dir():
        raise InputError(f"{option} {text}: exists and is not a folder")
    parent = p if (kind == "folder" and p.is_dir()) else p.parent
    if not parent.is_dir():
        raise InputError(f"{option} {text}: folder {parent} does not exist")
    _probe_folder(parent, option, text)
    if kind == "file" and p.exists():
        try:
            with open(p, "r+b"):  # opened for writing, nothing written: refuses immutable files too
                pass
        except OSError as exc:
            raise InputError(f"{option} {text}: cannot be written ({_why(exc)})") from None
    return p


def _why(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or " ".join(str(exc).split())


def _check_name_length(p, parent, option: str, text: str) -> None:
    import os

    try:
        limit = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(p.name.encode()) > limit:
        raise InputError(f"{option} {text}: the name is longer than the {limit} bytes the file system takes")


def _probe_folder(parent, option: str, text: str) -> None:
    """Create and remove a file in `parent`: what the OS would refuse late, refused now."""
    import os
    import tempfile

    try:
        fd, probe = tempfile.mkstemp(prefix=".dock-probe-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{option} {text}: folder {parent} is not writable ({_why(exc)})") from None


def check_departure(unix_s: float, where: str) -> float:
    """A departure time [s since the Unix epoch]: finite, 0 (= now) or within 1970..2200."""
    import math

    if not math.isfinite(unix_s) or not (unix_s == 0 or 0 < unix_s < 7.3e9):
        raise InputError(
            f"{where} {unix_s!r}: must be seconds since the Unix epoch (0 = now), up to the year 2200"
        )
    return float(unix_s)


def parse_departure(text: str | None, option: str = "--depart") -> float:
    """`--depart UNIX|ISO-8601` (an ISO time without a zone is UTC) as s since the epoch; None = 0 (now)."""
    import datetime as dt

    if text is None:
        return 0.0
    try:
        number = float(text)
    except ValueError:
        number = None
    if number is not None:
        return check_departure(number, option)
    try:
        when = dt.datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        raise InputError(
            f"{option} {text!r}: expected seconds since the Unix epoch or an ISO-8601 time"
        ) from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=dt.UTC)
    return check_departure(when.timestamp(), option)
