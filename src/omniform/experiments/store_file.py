"""Opening a results store's file: the checks before SQLite sees it, the read-only connection, and
what an SQLite error means for a store (:class:`StoreError`)."""

from __future__ import annotations

import sqlite3
import urllib.parse
from pathlib import Path

_SQLITE_HEADER = b"SQLite format 3\x00"


class StoreError(ValueError):
    """A results store that cannot be used: ``path`` (the file) and ``reason`` (what is wrong and
    what to do). ``str(err)`` is ``results store PATH: REASON``."""

    def __init__(self, path: Path, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"results store {path}: {reason}")


def reason_of(err: sqlite3.Error) -> str:
    """What an SQLite error means for a results store, and what to do about it."""
    text = str(err)
    low = text.lower()
    if "not a database" in low:
        return "is not an SQLite database, so not a results store (give the path of a store, or a new file)"
    if "malformed" in low or "corrupt" in low:
        return (
            f"is corrupt or truncated ({text}); restore it from a copy, or start a new store "
            "(`sqlite3 STORE .recover` may save its rows)"
        )
    if "readonly" in low or "read-only" in low:
        return f"is read-only ({text}); make the file and its folder writable, or give another store"
    if "unable to open" in low:
        return (
            f"cannot be opened ({text}): its folder is missing or not writable, or the path runs "
            "through a file"
        )
    if "locked" in low or "busy" in low:
        return f"is locked by another process ({text}); wait for it, or give another store"
    if "full" in low or "i/o" in low:
        return f"cannot be written ({text}); free disk space or give a store on another disk"
    return f"SQLite failed: {text}"


def check_file(path: Path, mode: str) -> None:
    """Refuse what is no SQLite file before SQLite sees it (it opens a text file without complaint and
    fails at the first query); ``mode`` ``r`` also refuses a missing or empty file."""
    if path.is_dir():
        raise StoreError(path, "is a directory; give the path of a store file")
    if not path.exists():
        if mode == "r":
            raise StoreError(path, "no such file (write one with `omniform sweep SWEEP --store FILE`)")
        return
    try:
        with path.open("rb") as f:
            head = f.read(len(_SQLITE_HEADER))
    except OSError as err:
        raise StoreError(path, f"cannot be read ({err.strerror or err})") from None
    if not head:
        if mode == "r":
            raise StoreError(
                path, "is an empty file, not a results store (run `omniform sweep` into it first)"
            )
        return
    if head != _SQLITE_HEADER:
        raise StoreError(
            path, "is not an SQLite database, so not a results store (give a store, or a new file)"
        )


def connect(path: Path, mode: str) -> sqlite3.Connection:
    """An SQLite connection to ``path``: read-write (``a``) or read-only (``r``, no file is written)."""
    if mode == "a":
        conn = sqlite3.connect(str(path), timeout=60.0)
    else:
        uri = f"file:{urllib.parse.quote(str(path.resolve()))}?mode=ro"
        conn = sqlite3.connect(uri, uri=True, timeout=60.0)
        try:
            conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
        except sqlite3.OperationalError:
            # a WAL store in a folder the reader cannot write (no -shm file can be made):
            # read the file as it is on disk, which is all a reader without write access can see
            conn.close()
            conn = sqlite3.connect(uri + "&immutable=1", uri=True, timeout=60.0)
    conn.row_factory = sqlite3.Row
    return conn
