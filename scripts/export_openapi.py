#!/usr/bin/env python3
"""Write openapi/openapi.json from the app's own ``app.openapi()`` (never edit that file by hand).

    python scripts/export_openapi.py           # regenerate
    python scripts/export_openapi.py --check   # exit 1 if the file is stale
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "openapi" / "openapi.json"


def render() -> str:
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from app.main import create_app
    from service.config import get_settings

    # the keys-set document (every protected operation declares the bearer scheme), whatever this
    # shell's RAILDYN_API_KEYS: the served document drops security when no keys are set (app/openapi.py)
    settings = get_settings().model_copy(update={"api_keys": "export-placeholder"})
    return json.dumps(create_app(settings).openapi(), indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str]) -> int:
    text = render()
    if "--check" in argv:
        if not OUT.exists() or OUT.read_text() != text:
            print(f"{OUT.relative_to(ROOT)} is stale: run python scripts/export_openapi.py", file=sys.stderr)
            return 1
        return 0
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
