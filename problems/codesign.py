"""Co-design on Mars and Earth from the OCP grid's best designs: results/codesign_<gravity>.json.

python problems/codesign.py            # needs results/grid_<gravity>_ocp.csv (grid_search.py)
"""

from __future__ import annotations

import sys

from trajopt.cli import main as trajopt_main


def main() -> int:
    for gravity in ("mars", "earth"):
        cmd = ["codesign", "--gravity", gravity, "--starts", "3", "--max-evaluations", "30"]
        print("trajopt " + " ".join(cmd), flush=True)
        code = trajopt_main(cmd)
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
