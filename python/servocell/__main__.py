"""``python -m servocell ARGS...`` and the ``servocell`` console script: the
command line (``servocell run``, ``sweep``, ``report``, ...) of the binary
this package carries (see :mod:`servocell._binary`), with its arguments,
exit code and signals."""

import os
import sys

from ._binary import find_binary


def main() -> None:
    # This function is also the `servocell` console script on PATH: a
    # package without a bundled binary must not find and exec itself.
    if os.environ.get("_SERVOCELL_EXEC") == "1":
        sys.exit(
            "servocell: this Python package carries no servocell binary and the one on PATH is "
            "its own console script; build one (cargo install --path .) or set SERVOCELL_BIN"
        )
    binary = find_binary()
    os.environ["_SERVOCELL_EXEC"] = "1"
    # exec: the binary becomes this process, so Ctrl-C, SIGTERM and the exit
    # code (2 for bad input, 130 when interrupted) are the binary's own.
    os.execv(binary, [binary, *sys.argv[1:]])


if __name__ == "__main__":
    main()
