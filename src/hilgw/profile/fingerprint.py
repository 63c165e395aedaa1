"""One profile's fingerprint: the SHA-256 of its validated settings as canonical JSON.

The run catalog stores it with every run and the test protocol prints it, so the two
must be one function: the same settings give the same hash whatever the YAML's layout,
comments or ``extends`` chain (the hash is taken of the validated model's dump).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any


def profile_hash(resolved: dict[str, Any]) -> str:
    """SHA-256 of ``resolved`` (a profile's ``model_dump(mode="json")``), canonical JSON."""
    text = json.dumps(resolved, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
