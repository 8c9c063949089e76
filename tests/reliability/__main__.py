"""``python tests/reliability --write``: regenerate docs/reliability.md from the table."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from reliability import render  # noqa: E402

PAGE = HERE.parent.parent / "docs" / "reliability.md"

if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        PAGE.write_text(render())
        print(f"wrote {PAGE}")
    else:
        sys.stdout.write(render())
