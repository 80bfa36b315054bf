"""Preference-based tuning: the C-GLISp optimiser (ask/tell) and its benchmark problems."""

from wheelslip.tune.cglisp import Answer, CGLISp
from wheelslip.tune.labels import PREFERENCES

__all__ = ["PREFERENCES", "Answer", "CGLISp"]
