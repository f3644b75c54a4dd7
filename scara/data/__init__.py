"""Data shipped inside the package: the reference SCARA's URDF and the seed scenarios.

The files are package data (``scara/data/robots/scara/scara.urdf`` and its README,
``scara/data/scenarios/*.toml``), found with :mod:`importlib.resources`, so that an installed
package (``pip install .``, not editable) finds them without a checkout. In a checkout,
``robots/scara/scara.urdf`` and ``scenarios/*.toml`` are relative symbolic links to these
files: editing either path edits the one file the package reads. The two trees have the same
shape (``robots/`` beside ``scenarios/``), so a path relative to a study file works from both.

Only paths here, no loading: :func:`scara.load_robot` and :func:`scara.trajectory.load` read
the files.
"""

from __future__ import annotations

import atexit
import contextlib
from importlib import resources
from pathlib import Path
from typing import Any

from scara.core.errors import InputError

#: The reference SCARA, relative to the data folder.
URDF = "robots/scara/scara.urdf"
#: The reference SCARA with Coulomb friction on its joints (the demanding scenario's plant),
#: made by :func:`scara.urdf.write_variant` with ``coulomb=COULOMB_VARIANT`` [N m, N m, N, N m]
#: (about 3 % of each effort limit).
URDF_COULOMB = "robots/scara/scara_coulomb.urdf"
COULOMB_VARIANT = {"joint1": 6.0, "joint2": 3.0, "joint3": 10.0, "joint4": 0.6}
#: The seed study and its path, relative to the data folder.
SEED_STUDY = "scenarios/seed_study.toml"
SEED_PATH = "scenarios/seed_path.toml"

_EXTRACTED = contextlib.ExitStack()  # files extracted from a zipped install, kept until exit
atexit.register(_EXTRACTED.close)


def path(name: str) -> Path:
    """The real file path of the shipped data file ``name`` (``"scenarios/seed_path.toml"``).

    For an ordinary install (a wheel unpacked into site-packages, or a checkout) this is the
    file itself. For a package imported from a zip archive the file is extracted once with
    :func:`importlib.resources.as_file` and kept until the interpreter exits (a study file's
    relative paths then do not reach its siblings: install the package unzipped).

    Raises:
        InputError: ``name`` is not a shipped file; the message lists the files.
    """
    res = resources.files(__name__).joinpath(*name.split("/"))
    if not res.is_file():
        raise InputError(f"scara ships no data file {name!r}; it ships: {', '.join(available())}")
    if isinstance(res, Path):
        return res
    return _EXTRACTED.enter_context(resources.as_file(res))


def available() -> list[str]:
    """Every shipped data file, as ``"folder/file"`` names that :func:`path` accepts."""
    names: list[str] = []

    def walk(node: Any, prefix: str) -> None:
        for child in node.iterdir():
            if child.is_dir():
                if child.name != "__pycache__":
                    walk(child, f"{prefix}{child.name}/")
            elif prefix and not child.name.endswith((".py", ".pyc")):
                names.append(f"{prefix}{child.name}")

    walk(resources.files(__name__), "")
    return sorted(names)
