"""What the peer readers (`ros2_read.py`, `rerun_read.py`) print: their values as JSON."""

import math


def clean(v):
    """For JSON: NaN and infinities (nothing to report, as a mirror's controller) are null."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    return v
