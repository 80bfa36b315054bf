"""An answer's validation: the preference (text or code) and the (feasible, satisfactory) labels."""

from __future__ import annotations

from typing import Any

import numpy as np

from wheelslip.errors import TunerError

#: Allowed preference codes: -1 candidate (B) preferred, 0 about the same, +1 best (A) preferred.
PREFERENCES = (-1, 0, 1)
#: Spellings accepted for a preference, mapped to the optimiser's code (-1: B, the new candidate,
#: preferred; 0: about the same; +1: A, the current best, preferred).
PREFERENCE_WORDS = {
    "a": 1, "a better": 1, "b": -1, "b better": -1,
    "s": 0, "same": 0, "about the same": 0, "=": 0,
}
PREFERENCE_TEXT = {1: "A better", -1: "B better", 0: "about the same"}


def parse_preference(value: Any) -> int:
    """The optimiser's code for a preference given as text (``'a'``, ``'B better'``, ``'same'``,
    ...) or as the code itself (-1, 0, +1); anything else raises TunerError."""
    if isinstance(value, str):
        code = PREFERENCE_WORDS.get(value.strip().lower())
        if code is not None:
            return code
    elif _is_code(value):
        return int(value)
    raise TunerError(
        f"preference: expected 'A better', 'B better' or 'about the same' (a / b / s, or "
        f"+1 / -1 / 0), received {value!r}"
    )


def _is_code(value: Any) -> bool:
    return (
        isinstance(value, int | np.integer)
        and not isinstance(value, bool | np.bool_)
        and int(value) in PREFERENCES
    )


def check_preference_code(pref: Any, where: str = "pref") -> int:
    """The optimiser's preference code (-1, 0 or +1, an integer, not a bool); TunerError naming
    ``where`` otherwise."""
    if not _is_code(pref):
        raise TunerError(
            f"{where}: expected -1 (candidate preferred), 0 (about the same) or +1 (best "
            f"preferred), received {pref!r}"
        )
    return int(pref)


def check_flag(v: Any, where: str) -> bool:
    """One label as a bool: True/False, or 0/1 as SQLite stores booleans; TunerError otherwise."""
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer) and int(v) in (0, 1):
        return bool(v)
    raise TunerError(f"{where}: expected True or False, received {v!r}")


def check_labels(labels: Any, where: str) -> tuple[bool, bool]:
    """``(feasible, satisfactory)`` as two bools; TunerError naming ``where`` otherwise."""
    if (
        not isinstance(labels, tuple | list)
        or len(labels) != 2
        or not all(isinstance(v, bool | np.bool_) for v in labels)
    ):
        raise TunerError(f"{where}: expected (feasible, satisfactory) as two booleans, received "
                         f"{labels!r}")
    return bool(labels[0]), bool(labels[1])


#: A three-run question's answer (``--candidates 3``): which run is best, 0 A (the best so far),
#: 1 B, 2 C, or None when none stands out (about the same).
PICK_WORDS = {
    "a": 0, "a best": 0, "b": 1, "b best": 1, "c": 2, "c best": 2,
    "s": None, "same": None, "about the same": None, "=": None,
}
PICK_TEXT = {0: "A best", 1: "B best", 2: "C best", None: "about the same"}


def parse_pick(value: Any) -> int | None:
    """The run picked as best of three, given as text (``'a'``, ``'C best'``, ``'same'``) or
    as 0, 1, 2; None for "about the same"; anything else raises TunerError."""
    if isinstance(value, str):
        key = value.strip().lower()
        if key in PICK_WORDS:
            return PICK_WORDS[key]
    elif isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_) and (
            int(value) in (0, 1, 2)):
        return int(value)
    raise TunerError(f"preference: expected the best of three, 'A', 'B', 'C' or 'about the "
                     f"same' (a / b / c / s), received {value!r}")


def pick_rows(pick: int | None) -> tuple[tuple[int, bool], tuple[int, bool]]:
    """The pairwise rows of a best-of-three answer: ``(pref, against_next)`` of B and of C.

    Each is the optimiser's code about the sample and the one it is compared with: the best
    when it is told, or, for B with ``against_next``, C (picked: C beats A and B).
    """
    return {0: ((1, False), (1, False)), 1: ((-1, False), (1, False)),
            2: ((1, True), (-1, False)), None: ((0, False), (0, False))}[pick]
