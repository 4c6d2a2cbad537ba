"""Small Sphinx helpers for the dobc_control documentation.

The module :mod:`dobc_control.analysis.roots` lists its references once, in its module
docstring, and its functions cite them (``[BMV05]_``). numpydoc makes citation labels unique per
docstring, so a citation in one docstring cannot reach a definition in another. This extension
appends to each docstring of that module a References section with the definitions it cites,
before numpydoc processes it, and drops the list from the module docstring itself.
"""

from __future__ import annotations

import inspect
import re

_DEFINITION = re.compile(r"^\.\. \[(?P<label>[^\]]+)\]")


def _definitions(module) -> dict[str, list[str]]:
    """The citation definitions of a module docstring: label -> its lines."""
    found: dict[str, list[str]] = {}
    current = None
    for line in (inspect.getdoc(module) or "").splitlines():
        match = _DEFINITION.match(line)
        if match:
            current = match["label"]
            found[current] = [line]
        elif current is not None and line.startswith("   "):
            found[current].append(line)
        else:
            current = None
    return found


def _add_references(app, what, name, obj, options, lines):
    if what == "module":
        if name == "dobc_control.analysis.roots" and "References" in lines:
            # Shown with its functions instead, where they are cited.
            del lines[lines.index("References") :]
        return
    module = inspect.getmodule(obj)
    if module is None or module.__name__ != "dobc_control.analysis.roots":
        return
    text = "\n".join(lines)
    if re.search(r"^References\n-+$", text, re.MULTILINE):
        return
    definitions = _definitions(module)
    cited = [label for label in definitions if f"[{label}]_" in text]
    if cited:
        lines += ["", "References", "----------"]
        for label in cited:
            lines += definitions[label]


def setup(app):
    # Before numpydoc (priority 500), which renames the citations of each docstring.
    app.connect("autodoc-process-docstring", _add_references, priority=400)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
