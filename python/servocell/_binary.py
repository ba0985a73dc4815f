"""Where the ``servocell`` command-line binary is.

A wheel carries the binary of its own build inside the package
(``servocell/bin/servocell``, as PyBullet and MuJoCo ship theirs), so the
command line, ``python -m servocell`` and :mod:`servocell.distributed` work
from the wheel alone, with no Rust toolchain. ``$SERVOCELL_BIN`` overrides
it; a package built without the binary (``pip install ./python`` from a
checkout) falls back to the ``servocell`` on ``PATH``.
"""

import os
import pathlib
import shutil
from typing import Optional

#: The binary a wheel bundles (scripts/build-python.sh puts it there).
BUNDLED = pathlib.Path(__file__).resolve().parent / "bin" / "servocell"


def find_binary(binary: Optional[os.PathLike] = None) -> str:
    """The servocell binary: ``binary``, else ``$SERVOCELL_BIN``, else the
    one this package bundles, else the one on ``PATH``."""
    found = binary or os.environ.get("SERVOCELL_BIN")
    if not found and BUNDLED.is_file():
        found = BUNDLED
    if not found:
        found = shutil.which("servocell")
    if not found:
        raise FileNotFoundError(
            "no servocell binary: this package was built without one (pip install ./python); "
            "pass binary=..., set SERVOCELL_BIN, or put servocell on PATH "
            "(cargo install --path . from the repository, or target/release/servocell)"
        )
    path = pathlib.Path(found)
    if not path.is_file():
        raise FileNotFoundError(f"no servocell binary at {path}")
    return str(path.resolve())
