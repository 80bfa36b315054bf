"""Which samples of a rig's run are steady-state points: the filter of ``wheelslip tire fit``.

A rig run as it comes is not only sweeps. It starts with a warm-up (the tread heating, the load
coming up) and between sweeps the load steps and the slip angle or slip returns; there the tire
is cold or its forces lag the inputs by its relaxation length, and the steady-state Magic
Formula does not describe them. :func:`filter_samples` drops, per run (file) and in this order
(a sample counts under the first rule that takes it):

1. **warm-up**: the first ``warmup`` seconds of each run (time channel ``t``; default 0: off),
   and the samples before the tread temperature (``temp``) first comes within ``temp`` degC
   of the run's median temperature (the settled tire);
2. **transition** (time channel ``t``): a sample around which, over ``window`` seconds centred
   on it, the load changes faster than ``load_rate`` x the data's median load per second, the
   slip angle faster than ``alpha_rate`` deg/s or the slip faster than ``kappa_rate`` per
   second: the samples of a ramp between sweeps and those within half a window of it (the tire
   settling after it; before it, the sweep's last samples). Points sampled further apart than
   half the window (a grid of steady-state points) have no rate and are never transitions;
3. **off-level load** (no channel needed): a sample whose load is held, within +-
   ``level_tol`` of it, by fewer than ``level_share`` x the samples of the most-tested load of
   its run: the samples of a load ramp between the load levels (a level of noisy loads keeps
   its tails: within +-5 % of a tail sample lie many of the level's own).

:class:`FilterRules` holds the thresholds (``--filter-rules``), :class:`FilterReport` the counts
and the rules as one line (``tire fit`` prints it and writes it into the fit report).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ConfigError
from .measured import Measurements


@dataclass(frozen=True)
class FilterRules:
    """Thresholds of the rig filter (module docstring); a rule at 0 is off."""

    #: s from the start of each run dropped as warm-up (needs ``t``)
    warmup: float = 0.0
    #: degC below the run's median tread temperature that counts as warmed up (needs ``temp``)
    temp: float = 5.0
    #: s, the centred window the rates are measured over (needs ``t``)
    window: float = 0.5
    #: largest load rate of a steady point, x the median load per s
    load_rate: float = 0.2
    #: largest slip-angle rate of a steady point, deg/s
    alpha_rate: float = 10.0
    #: largest slip rate of a steady point, 1/s
    kappa_rate: float = 0.5
    #: a load held by fewer than this share of the most-tested load's samples is off-level (-)
    level_share: float = 0.05
    #: half-width of the load band counted for the off-level rule, x the sample's load (-)
    level_tol: float = 0.05


#: --filter-rules key -> FilterRules field, with the unit shown in messages.
RULE_KEYS = {
    "warmup": ("warmup", "s"), "temp": ("temp", "degC"), "window": ("window", "s"),
    "load-rate": ("load_rate", "x median load / s"), "alpha-rate": ("alpha_rate", "deg/s"),
    "kappa-rate": ("kappa_rate", "1/s"), "level-share": ("level_share", "-"),
    "level-tol": ("level_tol", "-"),
}


def parse_rules(text: str | None) -> FilterRules:
    """``--filter-rules "warmup=5,alpha-rate=8"``: the default rules with these changed.

    Raises
    ------
    ConfigError
        An unknown key, a value that is not a number >= 0, or not ``key=value``.
    """
    rules = FilterRules()
    if text is None or not text.strip():
        return rules
    changes: dict[str, float] = {}
    for item in text.split(","):
        if not item.strip():
            continue
        key, sep, value = item.partition("=")
        key = key.strip().lower()
        if not sep or key not in RULE_KEYS:
            raise ConfigError(
                f"--filter-rules: expected key=value with key one of {', '.join(RULE_KEYS)}, "
                f"got {item.strip()!r}"
            )
        try:
            v = float(value)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and v >= 0.0):
            raise ConfigError(
                f"--filter-rules: {key}: expected a number >= 0 ({RULE_KEYS[key][1]}), "
                f"got {value.strip()!r}"
            )
        changes[RULE_KEYS[key][0]] = v
    return replace(rules, **changes)


@dataclass(frozen=True)
class FilterReport:
    """What the filter dropped: counts per rule and the rules as applied (text)."""

    n_in: int
    warmup: int
    transition: int
    off_level: int
    #: how each rule was applied, or why not ("no time channel t")
    rules: dict[str, str]
    applied: bool = True

    @property
    def dropped(self) -> int:
        """Samples dropped in all."""
        return self.warmup + self.transition + self.off_level

    def line(self) -> str:
        """One line: ``dropped 312 of 3120 samples: 250 warm-up (...), 62 transitions (...)``."""
        if not self.applied:
            return f"rig filter off (--no-filter): all {self.n_in} samples fitted"
        parts = [f"{self.warmup} warm-up ({self.rules['warmup']})",
                 f"{self.transition} transitions ({self.rules['transition']})",
                 f"{self.off_level} off-level loads ({self.rules['off_level']})"]
        return f"rig filter dropped {self.dropped} of {self.n_in} samples: " + ", ".join(parts)

    def to_dict(self) -> dict:
        """JSON-ready counts and rules."""
        return {"n_in": self.n_in, "dropped": self.dropped, "warmup": self.warmup,
                "transition": self.transition, "off_level": self.off_level,
                "rules": self.rules, "applied": self.applied}


def _window_rate(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """|dx/dt| over the ``window`` s centred on each sample: the difference of the means of
    the window's later half (from the sample on) and its earlier half (up to the sample) over
    the difference of their mean times. Noise averages out (50 samples of a load with noise
    sigma at 100 Hz in 0.5 s give a rate noise of about 3 sigma per s); 0 where the sample is
    alone in its window (points sampled further apart than half the window: a grid of
    steady-state points). ``t`` non-decreasing."""
    ct, cx = np.concatenate(([0.0], np.cumsum(t))), np.concatenate(([0.0], np.cumsum(x)))
    i = np.arange(t.size)
    lo = np.searchsorted(t, t - 0.5 * window, side="left")  # earlier half: lo..i
    hi = np.searchsorted(t, t + 0.5 * window, side="right")  # later half: i..hi-1
    n_a, n_b = i + 1 - lo, hi - i
    ta, tb = (ct[i + 1] - ct[lo]) / n_a, (ct[hi] - ct[i]) / n_b
    xa, xb = (cx[i + 1] - cx[lo]) / n_a, (cx[hi] - cx[i]) / n_b
    dt = tb - ta
    rate = np.zeros(t.size)
    ok = dt > 0.0
    rate[ok] = np.abs(xb - xa)[ok] / dt[ok]
    return rate


def _warmup(m: Measurements, sel: np.ndarray, rules: FilterRules) -> np.ndarray:
    """Warm-up samples of one run (indices ``sel``, in time order) as a mask over ``sel``."""
    out = np.zeros(sel.size, dtype=bool)
    if m.t is not None and rules.warmup > 0.0:
        t = m.t[sel]
        out |= t - t[0] < rules.warmup
    if m.temp is not None and rules.temp > 0.0:
        temp = m.temp[sel]
        warm = temp >= float(np.median(temp)) - rules.temp
        first = int(np.argmax(warm))  # warm is True at least at the median sample
        out[:first] = True
    return out


def _transition(m: Measurements, sel: np.ndarray, rules: FilterRules, fz_ref: float) -> np.ndarray:
    """Transition samples of one run (mask over ``sel``): a rate beyond its limit."""
    out = np.zeros(sel.size, dtype=bool)
    if m.t is None or rules.window <= 0.0:
        return out
    t = m.t[sel]
    for x, limit in ((m.fz, rules.load_rate * fz_ref), (m.alpha, math.radians(rules.alpha_rate)),
                     (m.kappa, rules.kappa_rate)):
        if limit > 0.0:
            out |= _window_rate(t, x[sel], rules.window) > limit
    return out


def _off_level(fz: np.ndarray, rules: FilterRules) -> np.ndarray:
    """Samples of one run whose load is held by few samples (mask): the number of loads within
    +- level_tol x Fz of each sample below level_share x the largest such number."""
    if rules.level_share <= 0.0 or fz.size == 0:
        return np.zeros(fz.size, dtype=bool)
    s = np.sort(fz)
    band = rules.level_tol * fz
    count = np.searchsorted(s, fz + band, side="right") - np.searchsorted(s, fz - band, "left")
    return count < rules.level_share * count.max()


def _describe(m: Measurements, rules: FilterRules, fz_ref: float) -> dict[str, str]:
    """How each rule applies to ``m`` (for the report), or why it does not."""
    warm = []
    if rules.warmup > 0.0:
        warm.append(f"first {rules.warmup:g} s of each run" if m.t is not None
                    else f"--filter-rules warmup={rules.warmup:g} needs a time channel t")
    if rules.temp > 0.0:
        warm.append(f"until the tread temperature is within {rules.temp:g} degC of the run's "
                    "median" if m.temp is not None else "no tread-temperature channel temp")
    if m.t is None:
        trans = "no time channel t"
    elif rules.window <= 0.0:
        trans = "off (window=0)"
    else:
        lim = []
        if rules.load_rate > 0.0:
            lim.append(f"load faster than {rules.load_rate * fz_ref:.0f} N/s")
        if rules.alpha_rate > 0.0:
            lim.append(f"slip angle faster than {rules.alpha_rate:g} deg/s")
        if rules.kappa_rate > 0.0:
            lim.append(f"slip faster than {rules.kappa_rate:g}/s")
        trans = (" or ".join(lim) or "no rate limit") + f" over {rules.window:g} s"
    off = ("off (level-share=0)" if rules.level_share <= 0.0 else
           f"load held by fewer than {100 * rules.level_share:g} % of the most-tested load's "
           f"samples within +-{100 * rules.level_tol:g} %")
    return {"warmup": "; ".join(warm) or "off", "transition": trans, "off_level": off}


def filter_samples(
    m: Measurements, rules: FilterRules | None = None
) -> tuple[Measurements, FilterReport]:
    """The steady-state samples of ``m`` and what was dropped (module docstring). ``rules``
    None: the defaults. The rows of a run must be in time order (checked when read)."""
    rules = FilterRules() if rules is None else rules
    fz_ref = float(np.median(m.fz)) if len(m) else 0.0
    drop = np.zeros(len(m), dtype=np.int8)  # 0 kept, 1 warm-up, 2 transition, 3 off-level
    runs = m.runs()
    for r in np.unique(runs):
        sel = np.flatnonzero(runs == r)
        for code, mask in ((1, _warmup(m, sel, rules)),
                           (2, _transition(m, sel, rules, fz_ref)),
                           (3, _off_level(m.fz[sel], rules))):
            take = sel[mask & (drop[sel] == 0)]
            drop[take] = code
    rep = FilterReport(len(m), int(np.sum(drop == 1)), int(np.sum(drop == 2)),
                       int(np.sum(drop == 3)), _describe(m, rules, fz_ref))
    return m.subset(drop == 0), rep


def unfiltered(m: Measurements) -> FilterReport:
    """The report of a fit with the filter off (``--no-filter``)."""
    return FilterReport(len(m), 0, 0, 0, {}, applied=False)


__all__ = ["FilterReport", "FilterRules", "RULE_KEYS", "filter_samples", "parse_rules",
           "unfiltered"]
