"""Notices: what a reader or a stage did not take as given, so that nothing is lost silently.

A :class:`Notice` says what was skipped, dropped, read in a way the user did not spell out, or
replaced by a fallback, how many of how many, and why. Sources return theirs from
:meth:`ross.datasets.sources.base.Recording.notices`; label generation adds its own, prints every
one on the console (``ross labels: <sequence>: skipped 1 of 5 radar scans: ...``) and writes them
into ``labels_report.json`` (``sequences.<name>.notices``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class Notice:
    """One thing not taken as given.

    Attributes:
        action: ``skipped`` | ``dropped`` | ``fell back for`` | ``read``.
        count: how many ``items`` it concerns.
        items: what was counted (``radar scans``, ``lidar points``, ...).
        reason: why, and what to set to change it.
        of: out of how many (None when not known).
    """

    action: str
    count: int
    items: str
    reason: str
    of: int | None = None

    def line(self) -> str:
        """``skipped 1 of 5 radar scans: <reason>``."""
        of = f" of {self.of}" if self.of is not None else ""
        return f"{self.action} {self.count}{of} {self.items}: {self.reason}"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def notice_lines(notices: Iterable[Notice | Mapping[str, Any]]) -> list[str]:
    """The console line of each notice (a :class:`Notice` or its :meth:`~Notice.to_dict`)."""
    return [(n if isinstance(n, Notice) else Notice(**n)).line() for n in notices]


def few(values: Iterable[Any], limit: int = 3) -> str:
    """``a, b, c`` or ``a, b, c, ... (12 in all)``: a short list for a notice's reason."""
    values = list(values)
    head = ", ".join(str(v) for v in values[:limit])
    return head if len(values) <= limit else f"{head}, ... ({len(values)} in all)"
