"""`make demo`: the main job on an embedded default, a generated sparse volume."""
from __future__ import annotations

import sys

from .cli import main as cli_main


def main(argv=None) -> int:
    # gen:nbody:128 needs no data files: a user's fresh checkout has none.
    print("== hyvol info gen:nbody:256", flush=True)
    return cli_main(["info", "gen:nbody:256"])


if __name__ == "__main__":
    sys.exit(main())
