"""A griffe extension for the package's docstrings (mkdocs.yml, mkdocstrings `extensions`).

The docstrings are Kidger style, in Markdown: `**Arguments:**` followed directly by `- name:
...` bullets, with no blank line between. Python-Markdown starts a list only after a blank
line, so the bullets would run into one paragraph; this inserts the blank line before the
first bullet of each list when the site is built. The source docstrings are not changed.
"""

import griffe


def _spaced(text: str) -> str:
    out: list[str] = []
    for line in text.splitlines():
        is_item = line.lstrip().startswith(("- ", "* ")) and not line.startswith("    ")
        prev = out[-1] if out else ""
        prev_item = prev.lstrip().startswith(("- ", "* ")) or (prev.startswith("  ") and out)
        if is_item and prev.strip() and not prev_item:
            out.append("")
        out.append(line)
    return "\n".join(out)


class KidgerLists(griffe.Extension):
    def on_instance(self, *, obj, **kwargs):
        if obj.docstring is not None:
            obj.docstring.value = _spaced(obj.docstring.value)
