"""Which tokens an analysis looks at: every phone of a label, a triphone context or an attribute class."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from ..errors import BadInput
from ..model import SILENCE, Utterance
from ..phonetics import ATTRIBUTES, Inventory

WILDCARD = "*"
"""Stands for any neighbour in a context (`*-p+a`: every p before a)."""


@dataclass(frozen=True)
class Token:
    """One phone of one utterance with its neighbours (`sil` at the edges) and its interval."""

    utterance: str
    index: int                       # position of the phone in the utterance's phone tier
    left: str
    phone: str
    right: str
    start: float
    end: float

    @property
    def context(self) -> str:
        """The triphone as L-P+R."""
        return f"{self.left}-{self.phone}+{self.right}"

    @property
    def key(self) -> str:
        """A unique name of the token: utterance:index."""
        return f"{self.utterance}:{self.index}"


@dataclass(frozen=True)
class Selection:
    """What to collect: a phone, a context (L-P+R, `*` = any) and/or an attribute class."""

    phone: str | None = None
    context: tuple[str, str, str] | None = None
    attribute: str | None = None

    @property
    def label(self) -> str:
        """A short human name for titles and file rows."""
        parts = []
        if self.context is not None:
            parts.append("-".join(self.context[:2]) + "+" + self.context[2])
        elif self.phone is not None:
            parts.append(self.phone)
        if self.attribute is not None:
            parts.append(f"[{self.attribute}]")
        return " ".join(parts) or "all phones"

    def matches(self, tok: Token, inventory: Inventory) -> bool:
        """Whether a token is one of the selection."""
        if self.phone is not None and tok.phone != self.phone:
            return False
        if self.context is not None:
            for want, have in zip(self.context, (tok.left, tok.phone, tok.right)):
                if want != WILDCARD and want != have:
                    return False
        if self.attribute is not None:
            return inventory.is_known(tok.phone) and inventory.has(tok.phone, self.attribute)
        return True


def _check_phone(label: str, inventory: Inventory, what: str) -> str:
    label = label.strip()
    if label == WILDCARD:
        return label
    if not inventory.is_known(label):
        near = inventory.nearest(label)
        raise BadInput(f"unknown phone {label!r} in {what}",
                       hint=f"did you mean {near!r}? (labels are X-SAMPA)" if near
                       else "labels are X-SAMPA, e.g. p, a, S, sil")
    return label


def parse_context(text: str, inventory: Inventory | None = None) -> tuple[str, str, str]:
    """'L-P+R' → (L, P, R), each a known X-SAMPA label or `*`; BadInput otherwise."""
    inv = inventory or Inventory.default()
    t = (text or "").strip()
    if "-" not in t or "+" not in t:
        raise BadInput(f"a context is written L-P+R (e.g. a-p+a or *-p+a), not {text!r}",
                       where="--context")
    left, rest = t.split("-", 1)
    centre, right = rest.rsplit("+", 1)
    return tuple(_check_phone(p, inv, "--context") for p in (left, centre, right))  # type: ignore


def make_selection(phone: str | None = None, context: str | None = None,
                   attribute: str | None = None, inventory: Inventory | None = None) -> Selection:
    """A checked selection from the user's words (CLI options, GUI pickers)."""
    inv = inventory or Inventory.default()
    ph = _check_phone(phone, inv, "--phone") if phone else None
    ctx = parse_context(context, inv) if context else None
    if ph is not None and ctx is not None and ctx[1] not in (ph, WILDCARD):
        raise BadInput(f"--phone {ph} and --context {context} name different centre phones")
    attr = None
    if attribute:
        attr = attribute.strip().lower()
        if attr not in ATTRIBUTES:
            raise BadInput(f"unknown attribute class {attribute!r}", where="--class",
                           hint=f"choose from {', '.join(ATTRIBUTES)}")
    if ph is None and ctx is None and attr is None:
        raise BadInput("say which tokens to collect: --phone P, --context L-P+R or --class ATTR")
    return Selection(ph, ctx, attr)


def utterance_tokens(u: Utterance) -> list[Token]:
    """Every phone of an utterance as a token (neighbours `sil` at the edges)."""
    if u.alignment is None:
        return []
    ph = u.alignment.phones
    out = []
    for k, p in enumerate(ph):
        left = ph[k - 1].label if k > 0 else SILENCE
        right = ph[k + 1].label if k + 1 < len(ph) else SILENCE
        out.append(Token(u.recording.id, k, left, p.label, right, float(p.start), float(p.end)))
    return out


def find_tokens(utterances: Iterable[Utterance], selection: Selection,
                inventory: Inventory | None = None) -> list[Token]:
    """Every token of the selection in the utterances, in utterance and time order."""
    inv = inventory or Inventory.default()
    return [t for u in utterances for t in utterance_tokens(u) if selection.matches(t, inv)]


def check_channel(utterances: Sequence[Utterance], channel: str) -> None:
    """BadInput unless some utterance has a measured track of `channel`."""
    have: dict[str, None] = {}
    for u in utterances:
        if u.features is not None:
            if channel in u.features.channels:
                return
            have.update(dict.fromkeys(u.features.channels))
    raise BadInput(f"no utterance has a channel {channel!r}", where="--channel",
                   hint=f"channels: {', '.join(have) or '(none: no feature tracks)'}")
