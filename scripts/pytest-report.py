"""Fails a pytest run that passed by accident: no tests collected, or tests skipped that this run
should have run. Reads the JUnit XML report pytest wrote (``--junitxml``).

    python scripts/pytest-report.py REPORT.xml

A skip is allowed only in a lean run (``VPP_LEAN=1``: no stable-baselines3/torch), and only when
its reason names what the lean venv lacks. Every skip is listed either way.
"""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET

LEAN_REASONS = ("stable_baselines3", "stable-baselines3", "torch", "VPP_LEAN")


def main(path: str) -> int:
    root = ET.parse(path).getroot()
    cases = root.findall(".//testcase")
    lean = bool(os.environ.get("VPP_LEAN"))
    skipped, unexpected = [], []
    for case in cases:
        skip = case.find("skipped")
        if skip is None:
            continue
        name = f"{case.get('classname')}::{case.get('name')}"
        reason = skip.get("message", "")
        skipped.append(f"{name}: {reason}")
        if not (lean and any(r in reason for r in LEAN_REASONS)):
            unexpected.append(f"{name}: {reason}")
    print(f"pytest report: {len(cases)} tests, {len(skipped)} skipped ({'lean' if lean else 'full'} run)")
    for line in skipped:
        print(f"  skipped {line}")
    if not cases:
        print("no tests ran: the run proves nothing", file=sys.stderr)
        return 1
    if unexpected:
        print(f"{len(unexpected)} tests skipped that this run must run:", file=sys.stderr)
        for line in unexpected:
            print(f"  {line}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
