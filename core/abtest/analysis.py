"""Analysis of an A/B test (thesis Fig. 7.5): preferences per pair, Bradley–Terry, consistency.

Conventions (the common practice of paired-preference tests):
- Both orders of a pair are folded together: an answer is a preference for a condition, not a
  side. When a rater answered a trial twice, the later answer counts.
- Per pair, `share` is the preference for the first condition among the decided answers
  (left/right); "no preference" answers are excluded from it and from the two-sided sign test
  (scipy.stats.binomtest against 0.5), and reported as their own share of all answers.
- Every answer counts as one observation (the thesis's percentages); the sign test does not
  model that one rater gives several answers.
- Bradley–Terry (three or more conditions): maximum likelihood by Hunter's MM iteration over the
  decided answers; strengths sum to 1. When the win graph is not strongly connected the ML
  estimate does not exist, and each compared pair gets one pseudo-comparison, half a win each
  way (`regularised`).
- Consistency: for each rater and (pair, sentence) answered in both orders, whether the two
  answers name the same condition (or both say no preference); picking different conditions
  means the rater picked the same side twice.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .design import Design
from .responses import Response, latest

Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float] | None:
    """The Wilson score interval of k successes in n trials (None when n = 0)."""
    if n <= 0:
        return None
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def sign_test(k: int, n: int) -> float | None:
    """Two-sided exact binomial (sign) test of k of n against 1/2 (None when n = 0)."""
    if n <= 0:
        return None
    from scipy.stats import binomtest
    return float(binomtest(int(k), int(n), 0.5, alternative="two-sided").pvalue)


@dataclass
class PairResult:
    """The answers on one pair of conditions, both orders folded together."""

    a: str
    b: str
    wins_a: int
    wins_b: int
    none: int
    a_left: dict = field(default_factory=dict)     # {"a": wins of a, "b": .., "none": ..} when a was left

    @property
    def n(self) -> int:
        return self.wins_a + self.wins_b + self.none

    @property
    def decided(self) -> int:
        return self.wins_a + self.wins_b

    @property
    def share_a(self) -> float | None:
        return self.wins_a / self.decided if self.decided else None

    @property
    def ci_a(self) -> tuple[float, float] | None:
        return wilson_interval(self.wins_a, self.decided)

    @property
    def p_value(self) -> float | None:
        return sign_test(self.wins_a, self.decided)

    def pct(self, what: str) -> float | None:
        """Percentage of all answers that preferred a, b, or neither ("none")."""
        k = {"a": self.wins_a, "b": self.wins_b, "none": self.none}[what]
        return 100.0 * k / self.n if self.n else None

    def as_dict(self) -> dict:
        ci = self.ci_a
        return {"a": self.a, "b": self.b, "n": self.n, "wins_a": self.wins_a,
                "wins_b": self.wins_b, "none": self.none, "decided": self.decided,
                "share_a": self.share_a, "ci95_a": list(ci) if ci else None,
                "share_b": None if self.share_a is None else 1.0 - self.share_a,
                "pct_a": self.pct("a"), "pct_b": self.pct("b"), "pct_none": self.pct("none"),
                "none_share": None if not self.n else self.none / self.n,
                "sign_test_p": self.p_value, "a_left": dict(self.a_left)}


@dataclass
class BradleyTerry:
    """Bradley–Terry strengths (sum 1), ranked strongest first."""

    conditions: list[str]
    strength: list[float]
    iterations: int
    converged: bool
    regularised: bool

    @property
    def ranking(self) -> list[str]:
        order = sorted(range(len(self.conditions)), key=lambda i: (-self.strength[i], i))
        return [self.conditions[i] for i in order]

    def as_dict(self) -> dict:
        logs = np.log(np.asarray(self.strength))
        logs = logs - logs.mean()
        return {"conditions": self.conditions, "strength": self.strength,
                "log_strength": [float(x) for x in logs], "ranking": self.ranking,
                "iterations": self.iterations, "converged": self.converged,
                "regularised": self.regularised}


def _strongly_connected(wins: np.ndarray) -> bool:
    """Whether every condition can reach every other along 'beat' edges."""
    k = len(wins)
    adj = wins > 0

    def reach(a: np.ndarray) -> set[int]:
        seen, stack = {0}, [0]
        while stack:
            i = stack.pop()
            for j in np.flatnonzero(a[i]):
                if int(j) not in seen:
                    seen.add(int(j))
                    stack.append(int(j))
        return seen
    return len(reach(adj)) == k and len(reach(adj.T)) == k


def bradley_terry(conditions: list[str], wins: np.ndarray, tol: float = 1e-12,
                  max_iter: int = 100000) -> BradleyTerry | None:
    """Fit strengths from wins[i, j] = times i was preferred to j (None if the comparisons do
    not connect every condition)."""
    w = np.asarray(wins, dtype=np.float64).copy()
    k = len(conditions)
    comp = w + w.T
    if k < 2 or not _strongly_connected(comp):
        return None
    regularised = not _strongly_connected(w)
    if regularised:
        w = w + 0.5 * (comp > 0)
        comp = w + w.T
    total_wins = w.sum(axis=1)
    p = np.full(k, 1.0 / k)
    converged, it = False, 0
    for it in range(1, max_iter + 1):
        denom = (comp / (p[:, None] + p[None, :])).sum(axis=1)
        new = total_wins / denom
        new /= new.sum()
        delta = float(np.max(np.abs(new - p)))
        p = new
        if delta < tol:
            converged = True
            break
    return BradleyTerry(list(conditions), [float(x) for x in p], it, converged, regularised)


@dataclass
class RaterStats:
    """One rater: answers, side bias, and agreement between the two orders of a pair."""

    rater: str
    answers: int
    left: int
    right: int
    none: int
    mirrored: int          # (pair, sentence) answered in both orders
    same_condition: int    # both answers name the same condition
    both_none: int
    same_side: int         # different conditions: the same side both times
    one_none: int

    @property
    def agreement(self) -> float | None:
        return (self.same_condition + self.both_none) / self.mirrored if self.mirrored else None

    def as_dict(self) -> dict:
        d = asdict(self)
        d["agreement"] = self.agreement
        d["left_share"] = self.left / (self.left + self.right) if self.left + self.right else None
        return d


@dataclass
class Analysis:
    """Everything `abtest analyse` reports."""

    conditions: list[str]
    pairs: list[PairResult]
    raters: list[RaterStats]
    bt: BradleyTerry | None
    n_answers: int
    n_superseded: int
    n_trials: int

    def as_dict(self) -> dict:
        return {"conditions": self.conditions, "n_trials": self.n_trials,
                "n_raters": len(self.raters), "n_answers": self.n_answers,
                "n_superseded": self.n_superseded,
                "pairs": [p.as_dict() for p in self.pairs],
                "bradley_terry": None if self.bt is None else self.bt.as_dict(),
                "raters": [r.as_dict() for r in self.raters],
                "conventions": {
                    "share": "preference for a among decided (left/right) answers",
                    "ci": "95 % Wilson score interval of share_a",
                    "sign_test": "two-sided exact binomial test of wins_a of decided against 0.5; "
                                 "'none' answers excluded and reported as none_share",
                    "bradley_terry": "ML (MM iteration) over decided answers; strengths sum to 1",
                    "agreement": "share of (pair, sentence) answered in both orders where both "
                                 "answers name the same condition or both say no preference"}}


def analyse_responses(design: Design, responses: list[Response],
                      conditions: list[str] | None = None) -> Analysis:
    """The analysis of checked responses on a design (conditions in report order)."""
    conds = list(conditions) if conditions else design.conditions
    pos = {c: i for i, c in enumerate(conds)}
    last = latest(responses)
    answers = sorted(last.values(), key=lambda r: r.row)
    pair_of = {}
    for t in design.trials:
        a, b = sorted((t.left, t.right), key=lambda c: pos[c])
        pair_of[t.id] = (a, b)
    results: dict[tuple[str, str], PairResult] = {}
    for a, b in sorted(set(pair_of.values()), key=lambda ab: (pos[ab[0]], pos[ab[1]])):
        results[(a, b)] = PairResult(a, b, 0, 0, 0, {"a": 0, "b": 0, "none": 0})
    wins = np.zeros((len(conds), len(conds)))
    per_rater: dict[str, dict] = {}
    for r in answers:
        t = design.by_id[r.trial]
        a, b = pair_of[t.id]
        res = results[(a, b)]
        winner = None if r.choice == "none" else (t.left if r.choice == "left" else t.right)
        if winner is None:
            res.none += 1
        elif winner == a:
            res.wins_a += 1
        else:
            res.wins_b += 1
        if t.left == a:
            res.a_left["none" if winner is None else ("a" if winner == a else "b")] += 1
        if winner is not None:
            loser = b if winner == a else a
            wins[pos[winner], pos[loser]] += 1
        st = per_rater.setdefault(r.rater, {"left": 0, "right": 0, "none": 0, "verdicts": {}})
        st[r.choice] += 1
        st["verdicts"].setdefault(t.key, []).append(winner)
    raters = [_rater_stats(name, st) for name, st in sorted(per_rater.items())]
    bt = bradley_terry(conds, wins) if len(conds) >= 3 else None
    return Analysis(conds, list(results.values()), raters, bt, len(answers),
                    len(responses) - len(answers), len(design.trials))


def _rater_stats(name: str, st: dict) -> RaterStats:
    mirrored = same = both_none = same_side = one_none = 0
    for verdicts in st["verdicts"].values():
        if len(verdicts) < 2:
            continue
        mirrored += 1
        v1, v2 = verdicts[0], verdicts[1]
        if v1 is None and v2 is None:
            both_none += 1
        elif v1 is None or v2 is None:
            one_none += 1
        elif v1 == v2:
            same += 1
        else:
            same_side += 1
    n = st["left"] + st["right"] + st["none"]
    return RaterStats(name, n, st["left"], st["right"], st["none"], mirrored, same, both_none,
                      same_side, one_none)


def analyse(test) -> Analysis:
    """Read and check the test's raters and responses, then analyse them (BadInput if none)."""
    from ..errors import BadInput
    from .responses import read_raters, read_responses
    # raters.csv lists the raters `abtest run` registered; without it any rater name is taken
    raters = read_raters(test.raters_path) if test.raters_path.exists() else None
    responses = read_responses(test.responses_path, test.design, raters)
    if not responses:
        raise BadInput("no answers yet", file=str(test.responses_path),
                       hint=f"raters answer with `visemelab abtest run {test.folder} --rater NAME`")
    return analyse_responses(test.design, responses, test.conditions)


def _fmt(x: float | None, spec: str = ".1f", none: str = "-") -> str:
    return none if x is None else format(x, spec)


def table_text(an: Analysis) -> str:
    """The report printed by `abtest analyse`."""
    lines = [f"{an.n_answers} answer(s) from {len(an.raters)} rater(s) on {an.n_trials} trials"
             + (f" ({an.n_superseded} superseded by a later answer)" if an.n_superseded else "")]
    wa = max([len(f"{p.a} vs {p.b}") for p in an.pairs] + [4])
    lines.append(f"{'pair':<{wa}}  {'n':>4}  {'A %':>6}  {'none %':>6}  {'B %':>6}  "
                 f"{'A of decided [95% Wilson]':<27}  {'sign p':>7}")
    for p in an.pairs:
        ci = p.ci_a
        share = (f"{100 * p.share_a:5.1f} [{100 * ci[0]:5.1f}, {100 * ci[1]:5.1f}]"
                 if ci else "-")
        lines.append(f"{p.a + ' vs ' + p.b:<{wa}}  {p.n:>4}  {_fmt(p.pct('a')):>6}  "
                     f"{_fmt(p.pct('none')):>6}  {_fmt(p.pct('b')):>6}  {share:<27}  "
                     f"{_fmt(p.p_value, '.4g'):>7}")
    lines.append("(A is the first condition of the pair; the sign test leaves out 'none')")
    if an.bt is not None:
        lines.append("")
        lines.append("Bradley-Terry ranking" + (" (regularised: some condition never won or "
                                                 "never lost)" if an.bt.regularised else ""))
        for i, c in enumerate(an.bt.ranking, start=1):
            lines.append(f"  {i}. {c:<{wa}}  {an.bt.strength[an.bt.conditions.index(c)]:.3f}")
    if an.raters:
        lines.append("")
        wr = max(len(r.rater) for r in an.raters + [RaterStats("rater", 0, 0, 0, 0, 0, 0, 0, 0, 0)])
        lines.append(f"{'rater':<{wr}}  {'answers':>7}  {'left %':>6}  {'mirrored':>8}  "
                     f"{'agree %':>7}  {'same side':>9}")
        for r in an.raters:
            d = r.as_dict()
            ls = None if d["left_share"] is None else 100 * d["left_share"]
            ag = None if r.agreement is None else 100 * r.agreement
            lines.append(f"{r.rater:<{wr}}  {r.answers:>7}  {_fmt(ls):>6}  {r.mirrored:>8}  "
                         f"{_fmt(ag):>7}  {r.same_side:>9}")
    return "\n".join(lines) + "\n"
