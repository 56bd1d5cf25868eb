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


def cpu_name() -> str:
    """The machine's CPU model and core count, for the records of timed runs."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()} ({os.cpu_count()} cores)"
    except OSError:
        pass
    return f"{os.cpu_count()} cores"


def check_output_path(path: str | None, option: str, suffixes: tuple[str, ...] = ()) -> None:
    """Before any work: UserError naming ``option`` unless ``path`` (None: not asked for) can be
    written: not a folder, in an existing folder we may write to, with one of ``suffixes`` when
    given."""
    if path is None:
        return
    target = Path(path)
    if target.is_dir():
        raise UserError(f"{option} {path}: is a folder; give a file name")
    if suffixes and target.suffix.lower() not in suffixes:
        raise UserError(f"{option} {path}: unknown file type '{target.suffix}' (use one of "
                        f"{', '.join(suffixes)})")
    folder = target.parent
    if not folder.is_dir():
        raise UserError(f"{option} {path}: folder {folder} does not exist")
    check_writable_folder(folder, f"{option} {path}")


def check_writable_folder(folder: Path, what: str) -> None:
    """UserError naming ``what`` unless a file can be created in ``folder`` (tried: permission
    bits do not tell for root, a read-only mount or a full disk)."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".pinch-drake-probe-")
    except OSError as e:
        raise UserError(f"{what}: cannot write in {folder} ({e.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def plot_suffixes() -> tuple[str, ...]:
    """The file types matplotlib can write (``--plot`` files)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    return tuple(f".{s}" for s in FigureCanvasAgg.get_supported_filetypes())
