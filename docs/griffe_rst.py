"""A griffe extension for the API reference: the docstrings' reStructuredText habits as
Markdown, so mkdocstrings renders them as the source reads.

- Sphinx roles (``:class:`~fleetlight.core.types.Zone```, ``:meth:`update```) become code
  spans, the last component only where the role says ``~``;
- doctest examples (``>>>`` lines and their output, up to a blank line) become fenced
  ``pycon`` blocks, highlighted as a Python session.

Double-backtick literals are already Markdown code spans. Loaded by mkdocs.yml
(``extensions: [docs/griffe_rst.py]``); the docstrings themselves stay as they are.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|mod|data|exc|obj|const):`(~?)([^`]+)`")


def _role(m: re.Match[str]) -> str:
    tilde, target = m.groups()
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


def _fence_doctests(text: str) -> str:
    out: list[str] = []
    in_example = False
    for line in text.split("\n"):
        starts = line.lstrip().startswith(">>>")
        if starts and not in_example:
            out.append("```pycon")
            in_example = True
        elif in_example and not line.strip():
            out.append("```")
            in_example = False
        out.append(line)
    if in_example:
        out.append("```")
    return "\n".join(out)


def markdown(text: str) -> str:
    """A docstring's text as Markdown.

    >>> markdown("See :class:`~fleetlight.core.types.Zone` and :func:`run`.")
    'See `Zone` and `run`.'
    >>> markdown(">>> 1 + 1\\n2\\n\\nAfter.").split("\\n")
    ['```pycon', '>>> 1 + 1', '2', '```', '', 'After.']
    """
    return _fence_doctests(_ROLE.sub(_role, text))


class RstToMarkdown(griffe.Extension):
    """Rewrites every loaded object's docstring once, before it is parsed."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
