"""What every command shares: exit codes, user errors, and writes that never leave partial files."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

EXIT_USER_ERROR = 2
EXIT_FAILED = 1


class UserError(Exception):
    """A problem with the command's input: printed as one line, no traceback."""


def write_atomically(path: str, write) -> None:
    """Calls write(tmp_path), then renames: a failed write leaves no partial file at path."""
    target = Path(path)
    if not target.parent.exists():
        raise UserError(f"{path}: folder {target.parent} does not exist")
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=target.suffix)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes the file private; give it a normal file's mode
    try:
        write(tmp)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_json(path: str, data: dict) -> None:
    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
    write_atomically(path, write)
