"""Generated documentation: the README's method table comes from ``integrators.METHODS``
so that the two cannot disagree (STYLE: tables generated from the registry).

``python -m validation.docs`` rewrites the block between the markers in README.md;
``tests/validation/test_docs.py`` fails when the README is out of date.
"""

from __future__ import annotations

import pathlib
import re
import sys

START, END = "<!-- methods:start -->", "<!-- methods:end -->"
README = pathlib.Path(__file__).resolve().parent.parent / "README.md"


def method_table():
    """Markdown: one row per registered method (citation by key), then the cited references
    (``integrators.method_table_markdown``, the one generator of the table)."""
    import integrators

    return integrators.method_table_markdown()


def render(text):
    block = f"{START}\n{method_table()}\n{END}"
    if START not in text:
        raise ValueError(f"README has no {START} … {END} block")
    return re.sub(re.escape(START) + r".*?" + re.escape(END), lambda _m: block, text, flags=re.S)


def main():
    text = README.read_text()
    new = render(text)
    if new != text:
        README.write_text(new)
        print(f"updated the method table in {README}")
    else:
        print("README method table is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
