"""How every benchmark reports: print the result as JSON and save it atomically, with the machine it ran on."""
from __future__ import annotations

import json
import platform
from pathlib import Path

from graspall.dataset import atomic_write_json


def report(result: dict, out: str | Path) -> dict:
    result = {**result, "machine": {"processor": platform.processor() or platform.machine(),
                                    "python": platform.python_version()}}
    print(json.dumps(result, indent=1))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(Path(out), result)
    return result
