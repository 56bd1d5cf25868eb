"""Where the bundled models and scenario files live, in a checkout and in an installed wheel."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


class ResourceError(FileNotFoundError):
    """A bundled model or scenario file that does not exist."""


def _data_dir(name: str) -> Path:
    # A wheel installs models/ and diagrams/ inside the package; a checkout has them beside it.
    for candidate in (_PACKAGE / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise ResourceError(f"pinch_drake data folder '{name}' not found next to {_PACKAGE}")


def model_path(relative: str) -> Path:
    """A file under models/, e.g. ``model_path('sdf/cube.sdf')``."""
    path = _data_dir("models") / relative
    if not path.is_file():
        raise ResourceError(f"model file not found: {path}")
    return path


def diagram_path(name: str) -> Path:
    """A bundled scenario by name (``sim_cube``) or file name (``sim_cube.yaml``)."""
    folder = _data_dir("diagrams")
    path = folder / (name if name.endswith(".yaml") else f"{name}.yaml")
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in folder.glob("*.yaml")))
        raise ResourceError(f"scenario not found: '{name}' (no such file; bundled: {known})")
    return path
