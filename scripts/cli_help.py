"""Write the command line's own ``--help`` into docs/user/cli.md, or check that the page shows it.

Each ``## `COMMAND` ...`` section of the page holds one ``text`` block, the output of
``drake-energy-ctrl COMMAND --help`` at a width of 100 columns; this script rewrites those
blocks (``--check``: exits 1 and names the commands whose block is stale).

    python scripts/cli_help.py            # rewrite the page
    python scripts/cli_help.py --check    # what tests/test_docs.py asks
"""

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "docs" / "user" / "cli.md"
SECTION = re.compile(r"^## `(?P<command>[a-z-]+)`.*?\n```text\n(?P<help>.*?)```\n", re.S | re.M)


def command_help(command: str) -> str:
    env = {**os.environ, "COLUMNS": "100"}
    out = subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", command, "--help"], capture_output=True,
                         text=True, env=env, check=True, cwd=PAGE.parents[2]).stdout
    return out if out.endswith("\n") else out + "\n"


def render(text: str) -> tuple[str, list[str]]:
    """The page with every help block current, and the commands whose block changed."""
    stale = []

    def fresh(m: re.Match) -> str:
        current = command_help(m["command"])
        if current != m["help"]:
            stale.append(m["command"])
        return m[0][: m.start("help") - m.start()] + current + "```\n"

    return SECTION.sub(fresh, text), stale


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a block is stale, write nothing")
    args = parser.parse_args()
    text = PAGE.read_text()
    new, stale = render(text)
    if args.check:
        if stale:
            print(f"docs/user/cli.md: stale --help of {', '.join(stale)} (run python scripts/cli_help.py)")
            return 1
        return 0
    PAGE.write_text(new)
    print(f"rewrote {', '.join(stale) or 'nothing'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
