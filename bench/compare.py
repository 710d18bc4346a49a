"""Compare two result files of one bench (bench/results/*.json, written with --json):
rows matched by their text columns, each number old -> new and the ratio.

    python bench/compare.py OLD.json NEW.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import print_table  # noqa: E402


def load(path: str) -> dict:
    try:
        data = json.loads(Path(path).read_text())
        data["columns"], data["rows"]
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(f"compare: cannot read a bench result from {path} ({exc})") from None
    return data


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    old, new = load(argv[0]), load(argv[1])
    if old["bench"] != new["bench"] or old["columns"] != new["columns"]:
        print(f"compare: {argv[0]} is {old['bench']}, {argv[1]} is {new['bench']} (other columns)", file=sys.stderr)
        return 2
    cols = old["columns"]
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    # text columns (the row's key): those with no number in any row (None: not measured)
    text = [k for k in range(len(cols)) if not any(number(r[k]) for r in old["rows"] + new["rows"])]
    nums = [k for k in range(len(cols)) if k not in text]
    key = lambda r: tuple(r[k] for k in text)  # noqa: E731
    before = {key(r): r for r in old["rows"]}
    for side, d in (("old", old), ("new", new)):
        print(f"# {side}: {d.get('date')} commit {d.get('commit')}, {d.get('cpu')}, {d.get('cores')} cores, "
              f"{d.get('gl_renderer')}, Python {d.get('python')}")
    rows = []
    for r in new["rows"]:
        o = before.get(key(r))
        for k in nums:
            if o is None:
                rows.append([*key(r), cols[k], "-", r[k], "-"])
            else:
                ratio = f"{r[k] / o[k]:.2f}x" if number(o[k]) and number(r[k]) and o[k] else "-"
                rows.append([*key(r), cols[k], o[k], r[k], ratio])
    print_table([*(cols[k] for k in text), "measure", "old", "new", "new/old"], rows)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
