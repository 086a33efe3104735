"""DataFrames with the package's index convention (shared by every ``to_pandas``)."""

from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np


def require(what: str) -> Any:
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(f"{what} needs pandas: pip install pandas (or pip install \"wsnav[pandas]\")") from None
    return pd


def frame(data: Dict[str, Any], stamp_ns: Any, index: Optional[str], what: str = "to_pandas()") -> Any:
    """``data`` as a DataFrame. ``index="datetime"``: a UTC ``DatetimeIndex`` named ``time``
    from ``stamp_ns``, and a ``t_s`` column (seconds since the first row) after ``stamp_ns``;
    ``index=None``: a ``RangeIndex`` and the same columns."""
    pd = require(what)
    if index not in ("datetime", None):
        raise ValueError(f"index must be 'datetime' or None, not {index!r}")
    stamps = np.asarray(stamp_ns, dtype=np.int64)
    out: Dict[str, Any] = {}
    for k, v in data.items():
        out[k] = v
        if k == "stamp_ns":
            out["t_s"] = (stamps - stamps[0]) * 1e-9 if stamps.size else np.zeros(0)
    if index is None:
        return pd.DataFrame(out)
    return pd.DataFrame(out, index=pd.DatetimeIndex(pd.to_datetime(stamps, unit="ns", utc=True), name="time"))
