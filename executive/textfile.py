"""Reading a user's text file (a config, a tree) with one-line errors that say what is wrong with it."""

from __future__ import annotations

from pathlib import Path


def read_text_file(path: Path, what: str, error: type[ValueError]) -> str:
    """The UTF-8 text of ``path``; ``error`` (the caller's own type) names the problem: missing, a
    directory, not text, unreadable. ``what`` names the file's role in messages ("config file")."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a {what}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file (not UTF-8)") from None
    except OSError as err:
        raise error(f"{path}: cannot read: {err.strerror or err}") from None
