"""Reading a small JSON file that a user gives (a route, a tuning file, a log's sidecar),
with the package's one-line refusals. Imports only the standard library and `errors`, so
every layer may use it (the log reader stays NumPy- and JAX-free)."""

import json
from pathlib import Path

from .errors import InputError


def read_json(path, fix: str, *, flag: str | None = None, noun: str = ""):
    """The parsed JSON value of the file at `path`; each reader checks its own schema.

    A file that cannot be used is refused with one `InputError` line naming the file (its
    name), the cause and `fix`:
    `NAME: no such file; check the FLAG path` (or `...; FIX` without a flag),
    `NAME: [NOUN ]is not UTF-8 JSON text; FIX`,
    `NAME: [NOUN ]is not valid JSON (line L column C: what); FIX`,
    `NAME: cannot read [the NOUN|it] (the system's reason)` (a folder, no permission).

    **Arguments:**
    - path: the file
    - fix: what the user should do about a file that is not JSON
    - flag: the command-line flag that named the file, for the message of a missing one
    - noun: what the file is ("sidecar"), or "" to name it by its file name only

    **Returns:** the parsed value (dict, list, number, ...).
    """
    path = Path(path)
    what = f"{noun} " if noun else ""
    try:
        text = path.read_text(encoding="utf-8")
        return json.loads(text)
    except FileNotFoundError:
        hint = f"check the {flag} path" if flag else fix
        raise InputError(f"{path.name}: no such file; {hint}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path.name}: {what}is not UTF-8 JSON text; {fix}") from None
    except json.JSONDecodeError as e:
        raise InputError(
            f"{path.name}: {what}is not valid JSON (line {e.lineno} column {e.colno}: "
            f"{e.msg}); {fix}"
        ) from None
    except OSError as e:
        it = f"the {noun}" if noun else "it"
        raise InputError(f"{path.name}: cannot read {it} ({e.strerror})") from None
