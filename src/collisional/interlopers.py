"""Interlopers of an observed family: members its breakup cannot have made.

Two rules, applied in this order to the members above the completeness limit:

``"larger than the largest remnant"``
    A breakup's largest remnant is its largest body, so every member larger than the family's
    named parent body is an interloper. The named parent is the lowest-numbered member (the
    naming convention of the Nesvorny et al. 2015 catalogue: Karin -> (832) Karin) unless
    ``largest_remnant`` names another asteroid number; it needs member numbers.
``"top outlier"``
    Continuity of the SFD at its top. Below the largest remnant the m largest fragments
    D_1 >= ... >= D_m >= D_m+1 (m <= 30, all above completeness) of a power-law SFD have
    log-spacings S_k = k ln(D_k / D_k+1) that are independent exponentials of one mean (the
    Renyi representation of Pareto order statistics). The j largest fragments (j = 1 ...
    ``max_outliers``) sit above a break when T_j = S_j / mean(S_j+1 ... S_m) is improbably
    large: P(T_j >= t) = (1 + t / (m - j))^-(m - j) (T_j ~ F(2, 2(m - j))). The largest j with
    P < ``p_value`` / ``max_outliers`` (Bonferroni over j) is flagged. The default p_value = 1e-4
    is set by simulated breakups, whose SFDs often have a few large fragments above a break:
    with it, 2 % of families drawn from the Durda et al. (2007) runs lose fragments (10 % at
    0.01). A single body is then flagged only far above the next fragment (about 30 times for a
    cumulative slope -4, 100 times for -3: under a power law of slope q a body r times the next
    has probability r^q); groups of 2-3 bodies sooner.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collisional.family_data import ObservedMembers
from fits.sfd import CumulativeSFD
from fits.units import in_range, positive

#: Fragments used by the top-outlier test (the largest ones above completeness).
TOP_FRAGMENTS = 30

#: Fewest spacings left below the tested group for the top-outlier test to run.
MIN_SPACINGS = 10

RULES = ("larger than the largest remnant", "top outlier")


@dataclass(frozen=True)
class Interloper:
    """A flagged member: asteroid ``number`` (None when unknown), ``diameter`` [m], ``rule`` and why."""

    number: int | None
    diameter: float
    rule: str
    detail: str

    def label(self) -> str:
        return f"({self.number})" if self.number is not None else "member"


@dataclass(frozen=True)
class InterloperReport:
    """Result of :func:`find_interlopers`: the flagged members, the kept ones and what each rule did."""

    flagged: tuple
    kept: ObservedMembers
    largest_remnant: tuple | None   # (number, diameter [m]) of the named parent's largest remnant
    rules: dict                     # rule -> "applied" or why it was not
    completeness: float
    p_value: float

    def summary(self) -> str:
        lines = [f"interlopers ({len(self.flagged)} flagged; rules: {', '.join(RULES)}):"]
        if self.largest_remnant is not None:
            num, d = self.largest_remnant
            lines.append(f"  largest remnant of the named parent: ({num}), D = {d / 1e3:.3g} km")
        for rule, state in self.rules.items():
            if state != "applied":
                lines.append(f"  rule '{rule}' not applied: {state}")
        for x in self.flagged:
            lines.append(f"  {x.label()} D = {x.diameter / 1e3:.3g} km: {x.rule} ({x.detail})")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        lr = None if self.largest_remnant is None else {"number": self.largest_remnant[0],
                                                        "diameter_m": self.largest_remnant[1]}
        return {"flagged": [{"number": x.number, "diameter_m": x.diameter, "rule": x.rule, "detail": x.detail}
                            for x in self.flagged],
                "largest_remnant": lr, "rules": dict(self.rules), "completeness_m": self.completeness,
                "p_value": self.p_value, "members_kept": int(self.kept.diameter.size)}


def _as_members(observed) -> ObservedMembers | str:
    """Members from ``observed``, or why a cumulative table cannot be read as one."""
    if isinstance(observed, ObservedMembers):
        return observed
    if isinstance(observed, CumulativeSFD):
        n = np.round(observed.number)
        if not np.allclose(observed.number, n, rtol=0.0, atol=1e-9):
            return "the observed SFD is a sampled curve (non-integer N), not a list of members"
        counts = np.diff(n, prepend=0.0).astype(np.int64)
        return ObservedMembers(np.repeat(observed.diameter, counts), None, observed.source)
    d = np.atleast_1d(np.asarray(positive(observed, "m", "observed"), dtype=np.float64))
    return ObservedMembers(d, None, "diameters")


def top_outlier_p_values(fragments, max_outliers: int = 3) -> np.ndarray:
    """P(T_j >= observed) for the groups of the j = 1 ... ``max_outliers`` largest of ``fragments``
    (diameters, largest first; see the module docstring); NaN where too few spacings remain."""
    d = np.sort(np.asarray(fragments, dtype=np.float64))[::-1][:TOP_FRAGMENTS + 1]
    m = d.size - 1
    out = np.full(max_outliers, np.nan)
    if m < 1:
        return out
    k = np.arange(1, m + 1)
    s = k * np.log(d[:-1] / d[1:])
    for j in range(1, max_outliers + 1):
        rest = s[j:]
        if rest.size < MIN_SPACINGS or not np.mean(rest) > 0:
            continue
        t = s[j - 1] / np.mean(rest)
        out[j - 1] = (1.0 + t / rest.size) ** -rest.size
    return out


def find_interlopers(observed, completeness, *, largest_remnant="lowest-numbered", p_value: float = 1e-4,
                     max_outliers: int = 3) -> InterloperReport:
    """Flag the interlopers of an observed family (rules in the module docstring).

    ``observed``: :class:`~collisional.family_data.ObservedMembers` (with asteroid numbers, from
    :func:`~collisional.family_data.load_observed_members`), a cumulative table of integer counts
    or member diameters [m]. ``completeness`` [m]: only members above it are tested.
    ``largest_remnant``: the asteroid number of the named parent's largest remnant,
    ``"lowest-numbered"`` (default) or None (rule off). Members below completeness are kept as they are.
    """
    c = float(positive(completeness, "m", "completeness"))
    p_value = float(in_range(p_value, "", "p_value", 1e-9, 0.5))
    max_outliers = int(in_range(max_outliers, "", "max_outliers", 1, 10))
    members = _as_members(observed)
    if isinstance(members, str):
        empty = ObservedMembers(np.empty(0), None, "")
        return InterloperReport((), empty, None, {r: members for r in RULES}, c, p_value)
    d, num = members.diameter, members.number
    keep = np.ones(d.size, bool)
    flagged = []
    rules = {}
    lr = None
    if largest_remnant is None:
        rules[RULES[0]] = "switched off"
    elif num is None:
        rules[RULES[0]] = "the members have no asteroid numbers"
    else:
        lr_number = int(num.min()) if largest_remnant == "lowest-numbered" else int(largest_remnant)
        where = np.flatnonzero(num == lr_number)
        if where.size == 0:
            raise ValueError(f"largest_remnant ({lr_number}) is not a member of the family in {members.source}")
        d_lr = float(d[where[0]])
        lr = (lr_number, d_lr)
        for i in np.flatnonzero(d > d_lr):
            keep[i] = False
            flagged.append(Interloper(int(num[i]), float(d[i]), RULES[0],
                                      f"{d[i] / d_lr:.3g} x the largest remnant ({lr_number})"))
        rules[RULES[0]] = "applied"
    order = np.argsort(-d, kind="stable")
    top = [i for i in order if keep[i] and d[i] >= c]
    if lr is not None:
        top = [i for i in top if num[i] != lr[0]]
    else:
        top = top[1:]  # the largest member is the largest remnant, one body, not a sample
    p = top_outlier_p_values(d[top], max_outliers)
    if np.all(np.isnan(p)):
        rules[RULES[1]] = (f"fewer than {MIN_SPACINGS + 2} fragments above completeness "
                           f"({len(top)}, completeness {c / 1e3:g} km)")
    else:
        rules[RULES[1]] = "applied"
        hits = np.flatnonzero(p < p_value / max_outliers)
        if hits.size:
            j = int(hits[-1]) + 1
            for i in top[:j]:
                keep[i] = False
                flagged.append(Interloper(None if num is None else int(num[i]), float(d[i]), RULES[1],
                                          f"the {j} largest fragment(s) above a break in the SFD, "
                                          f"p = {p[j - 1]:.2g}"))
    kept = ObservedMembers(d[keep], None if num is None else num[keep], members.source)
    return InterloperReport(tuple(flagged), kept, lr, rules, c, p_value)
