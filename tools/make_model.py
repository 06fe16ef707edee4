"""Regenerate juggle/model/assets/wam4_funnel.xml from the facts in juggle/model/wam4.py.

Usage: python tools/make_model.py [--check] [--out FILE]
With --check, exit 1 if the committed file is not the model the generator writes (the same
text, the numbers to 1e-12: numpy's last digit differs between builds); --out writes there.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from juggle.model.mjcf import build_wam_mjcf, same_model_text
from juggle.model.robot import DEFAULT_MJCF


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare, do not write")
    parser.add_argument("--out", type=Path, default=None, metavar="FILE",
                        help=f"write here instead of {DEFAULT_MJCF}")
    args = parser.parse_args()
    text = build_wam_mjcf()
    path = Path(DEFAULT_MJCF) if args.out is None else args.out
    if args.check:
        same = path.exists() and same_model_text(path.read_text(), text)
        print(f"{path}: {'up to date' if same else 'differs from the generator'}")
        return 0 if same else 1
    path.write_text(text)
    print(f"wrote {path} ({len(text)} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
