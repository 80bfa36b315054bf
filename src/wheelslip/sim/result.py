"""SimResult: the time series of one simulation plus the metadata needed to reproduce it."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class SimResult:
    """Recorded channels of one run, sampled every controller period.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times (s).
    channels : dict[str, ndarray]
        One array of shape (n,) per channel, SI units (see ``docs/channels.md`` and the CSV header).
    meta : dict
        Scenario, controller, seed, config hash, package version, step sizes.
    """

    t: np.ndarray
    channels: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(
                f"no channel {name!r}; have: {', '.join(sorted(self.channels))}"
            ) from None

    def __contains__(self, name: str) -> bool:
        return name == "t" or name in self.channels

    def wheels(self, prefix: str) -> np.ndarray:
        """Stack the four wheel channels ``{prefix}_FL .. {prefix}_RR`` into shape (n, 4)."""
        return np.column_stack([self[f"{prefix}_{w}"] for w in ("FL", "FR", "RL", "RR")])

    @property
    def dt(self) -> float:
        """Sample period (s)."""
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")

    def to_pandas(self):
        """A :class:`pandas.DataFrame` with a ``t`` column and one column per channel."""
        import pandas as pd

        return pd.DataFrame({"t": self.t, **self.channels})

    def to_csv(self, path: str | Path) -> Path:
        """Write all channels to CSV (what race engineers open); returns the path.

        Floats as the shortest string that reads back to the same number (replayable), NaN as
        an empty field: the bytes pandas' ``to_csv`` writes, without importing pandas (0.3-0.5
        s) or its per-row csv writer. Channels that are not all float64 go through pandas."""
        path = Path(path)
        cols = [self.t, *self.channels.values()]
        names = ["t", *self.channels]
        plain = all(isinstance(c, np.ndarray) and c.dtype == np.float64 and c.ndim == 1
                    for c in cols)
        if not plain or any(set(n) & set(',"\r\n') for n in names):  # (pandas quotes these)
            self.to_pandas().to_csv(path, index=False)
            return path
        table = np.column_stack(cols)
        # Python's float repr: the shortest round-trip string, the one numpy's ``astype(str)``
        # and pandas write, at half the cost of numpy's; NaN ("nan", the only field with those
        # letters) as an empty field
        row = ",".join(["%r"] * len(cols))
        lines = [row % tuple(r) for r in table.tolist()]
        if np.isnan(table).any():
            lines = [line.replace("nan", "") for line in lines]
        path.write_text("\n".join([",".join(names), *lines]) + "\n", encoding="utf-8")
        return path

    def to_parquet(self, path: str | Path) -> Path:
        """Write all channels to Parquet (needs pyarrow); returns the path."""
        path = Path(path)
        self.to_pandas().to_parquet(path, index=False)
        return path

    def write_meta(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.meta, indent=2, sort_keys=True, default=str) + "\n")
        return path
