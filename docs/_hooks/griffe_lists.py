"""A griffe extension for the package's docstrings (mkdocs.yml, mkdocstrings `extensions`).

The docstrings are Kidger style, in Markdown: `**Arguments:**` followed directly by `- name:
...` bullets (or a numbered procedure), with no blank line between. Python-Markdown starts a
list only after a blank line, so the items would run into one paragraph; this inserts the
blank line before the first item of each list when the site is built. The source docstrings
are not changed.
"""

import re

import griffe

_ITEM = re.compile(r"(- |\* |\d+\. )")


def _spaced(text: str) -> str:
    out: list[str] = []
    for line in text.splitlines():
        prev = out[-1] if out else ""
        in_list = bool(_ITEM.match(prev)) or (prev.startswith("  ") and bool(out))
        if _ITEM.match(line) and prev.strip() and not in_list:
            out.append("")
        out.append(line)
    return "\n".join(out)


class KidgerLists(griffe.Extension):
    def on_instance(self, *, obj, **kwargs):
        if obj.docstring is not None:
            obj.docstring.value = _spaced(obj.docstring.value)
