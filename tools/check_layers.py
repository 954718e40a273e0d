#!/usr/bin/env python3
"""Checks that the components' includes point down the layers (README, "Layout").

Each component may include its own headers and those of the components it is allowed to
use (the ones below it that it links). Any other #include "telementor/<component>/..." is
an upward or sideways dependency and fails the check, with the file and line.
Usage: tools/check_layers.py [SOURCE_DIR]   (exit 0 clean, 1 violations, 2 usage)
"""
import pathlib
import re
import sys

# component -> components it may include (besides itself). core's telementor/error.hpp is
# everyone's. Keep in step with the CMakeLists files and the README's layer table.
ALLOWED = {
    "core": set(),
    "predictor": {"core"},
    "proto": set(),
    "netem": {"core"},
    "security": {"core"},
    "link": {"core", "predictor", "proto", "netem", "security"},
    "ve_link": {"core", "predictor", "proto", "security"},
    "hrtc": {"core", "predictor", "proto", "netem", "security", "link", "ve_link"},
    "rendering": {"core", "predictor"},
    "ve_station": {"core", "predictor", "proto", "security", "ve_link"},
    "tools": {"core", "predictor", "proto", "netem", "security", "link", "ve_link", "hrtc", "rendering", "sweep"},
}
# Folders inside a component that are components of their own (tools/sweep is telementor::sweep).
NESTED = {"tools/sweep": "sweep"}
ALLOWED["sweep"] = {"core", "predictor", "proto", "netem", "security", "link", "hrtc"}

INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]telementor/([a-z_]+)/')


def component_of(root: pathlib.Path, path: pathlib.Path):
    rel = path.relative_to(root).as_posix()
    for prefix, name in NESTED.items():
        if rel.startswith(prefix + "/"):
            return name
    top = rel.split("/", 1)[0]
    return top if top in ALLOWED else None


def main() -> int:
    if len(sys.argv) > 2:
        print(__doc__, file=sys.stderr)
        return 2
    root = pathlib.Path(sys.argv[1] if len(sys.argv) == 2 else pathlib.Path(__file__).resolve().parent.parent)
    bad = 0
    checked = 0
    for path in sorted(root.rglob("*")):
        if path.suffix not in (".hpp", ".cpp", ".h") or "build" in path.relative_to(root).parts[:1]:
            continue
        comp = component_of(root, path)
        if comp is None:
            continue
        checked += 1
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            m = INCLUDE.match(line)
            if not m:
                continue
            dep = m.group(1)
            if dep != comp and dep not in ALLOWED[comp]:
                print(f"{path.relative_to(root)}:{n}: {comp} must not include telementor/{dep}/ "
                      f"(it may use: {', '.join(sorted(ALLOWED[comp])) or 'nothing of ours'})")
                bad += 1
    if checked == 0:
        print(f"check_layers: no sources under {root}", file=sys.stderr)
        return 2
    print(f"check_layers: {checked} files, {bad} upward or sideways includes")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
