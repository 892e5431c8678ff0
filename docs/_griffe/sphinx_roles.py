"""A griffe extension for the API pages: the docstrings' Sphinx roles as cross-references.

The code's docstrings name other objects the Sphinx way (``:class:`State```, ``:func:`~a.b```,
``:data:`KEY_STATE```). Rendered as Markdown those would read ":class:" before the name; this
turns each into an *optional* autoref (``<autoref identifier=... optional>``): a link where the
object has an API page, plain code where it has none (an optional reference never fails the
strict build; links written in the pages themselves are not optional and do).

A bare name is looked up beside the object (its class, then its module), a dotted name as
written; ``~`` shows the last part only, as in Sphinx.
"""

from __future__ import annotations

import html
import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|data|attr|mod|obj|exc|const):`(~?)([\w.]+)(\(\))?`")


class SphinxRoles(griffe.Extension):
    """Rewrite the roles of every docstring once the object tree is complete."""

    def on_object(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.is_alias or obj.docstring is None:
            return
        obj.docstring.value = ROLE.sub(lambda m: _ref(obj, m), obj.docstring.value)


def _ref(obj: griffe.Object, m: re.Match[str]) -> str:
    short, name, call = m.group(1), m.group(2), m.group(3) or ""
    title = name.rsplit(".", 1)[-1] if short else name
    identifier = name
    if "." not in name or name.split(".")[0] not in ("sim", "server", "app", "bench"):
        scope = obj if obj.is_class or obj.is_module else obj.parent
        while scope is not None:
            if name.split(".")[0] in scope.members:
                identifier = f"{scope.path}.{name}"
                break
            scope = scope.parent
    return (
        f'<autoref identifier="{html.escape(identifier)}" optional>'
        f"<code>{html.escape(title + call)}</code></autoref>"
    )
