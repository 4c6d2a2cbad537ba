"""Repair the ``[docs]`` back-links of ``sphinx.ext.viewcode`` for objects documented elsewhere.

viewcode links every object of a module's source page to ``page#<refname>.<name>``, with one
``refname`` per module: the module name under which the first object of that module was
documented. A module whose public objects are documented as ``dobc_control.<name>`` (the
reference) and whose internal ones as ``dobc_control.<module>.<name>`` (the internals page) then
gets back-links to anchors that do not exist, which land at the top of the page. After the build,
each back-link whose anchor is missing from its target page is pointed at the one anchor of that
page that names the same object under its full module path.
"""

from __future__ import annotations

import html
import re
from pathlib import Path

BACKLINK = re.compile(r'(<a class="viewcode-back" href=")([^"#]+)#([^"]+)(")')
ANCHOR = re.compile(r'\bid="([^"]+)"')


def _fix_page(path: Path, ids_of) -> None:
    text = path.read_text(encoding="utf-8")

    def repair(match: re.Match) -> str:
        target = (path.parent / html.unescape(match.group(2))).resolve()
        anchor = html.unescape(match.group(3))
        ids = ids_of(target)
        if not ids or anchor in ids:
            return match.group(0)
        parts = anchor.split(".")
        for k in range(1, len(parts)):
            tail = "." + ".".join(parts[k:])
            found = sorted(i for i in ids if i.endswith(tail) and i.startswith(parts[0] + "."))
            if len(found) == 1:
                return f"{match.group(1)}{match.group(2)}#{html.escape(found[0])}{match.group(4)}"
        return match.group(0)

    fixed = BACKLINK.sub(repair, text)
    if fixed != text:
        path.write_text(fixed, encoding="utf-8")


def repair_backlinks(app, exception) -> None:
    if exception is not None or app.builder.format != "html":
        return
    cache: dict[Path, set[str]] = {}

    def ids_of(target: Path) -> set[str]:
        if target not in cache:
            cache[target] = (
                set(ANCHOR.findall(target.read_text(encoding="utf-8")))
                if target.is_file()
                else set()
            )
        return cache[target]

    for page in Path(app.outdir, "_modules").rglob("*.html"):
        _fix_page(page, ids_of)


def setup(app):
    app.connect("build-finished", repair_backlinks)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
