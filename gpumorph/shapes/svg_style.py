"""The style of SVG elements as far as choosing an outline needs it: ``display`` and ``fill``,
from an element's ``style`` attribute, the file's ``<style>`` sheets (selectors ``.class``,
``#id`` and ``tag``, as Illustrator and Inkscape write them; other selectors are not read) and
its presentation attributes, in the order CSS gives them (style, then the sheet's most specific
rule, the later of equals, then the attribute)."""
from __future__ import annotations

import re

__all__ = ["Styles"]

_COMMENT = re.compile(r"/\*.*?\*/", re.S)
# @media print { ... } and other at-rule blocks: not the screen's rules; not read
_AT_BLOCK = re.compile(r"@[^{};]*\{(?:[^{}]*\{[^{}]*\})*[^{}]*\}")
_RULE = re.compile(r"([^{}]+)\{([^{}]*)\}")
_SIMPLE = re.compile(r"([.#]?)([A-Za-z_][\w-]*)")


def _declarations(text: str) -> dict[str, str]:
    """``name: value; ...`` -> {name: value}, names lower-case, values without !important."""
    out = {}
    for item in text.split(";"):
        name, colon, value = item.partition(":")
        if colon:
            out[name.strip().lower()] = re.sub(r"!\s*important\s*$", "", value.strip(), flags=re.I).strip()
    return out


class Styles:
    """The ``<style>`` sheets of the SVG whose root element is ``root``."""

    def __init__(self, root):
        # (specificity, order) -> declarations, by selector key ("#id", ".class", "tag")
        self._rules: dict[str, list[tuple[tuple[int, int], dict[str, str]]]] = {}
        order = 0
        for element in root.iter():
            if not isinstance(element.tag, str) or element.tag.rsplit("}", 1)[-1] != "style":
                continue
            sheet = _AT_BLOCK.sub("", _COMMENT.sub("", "".join(element.itertext())))
            for selectors, body in _RULE.findall(sheet):
                declarations = _declarations(body)
                for selector in selectors.split(","):
                    match = _SIMPLE.fullmatch(selector.strip())
                    if match:
                        rank = {"#": 2, ".": 1, "": 0}[match.group(1)]
                        self._rules.setdefault(selector.strip(), []).append(((rank, order), declarations))
                        order += 1

    def value(self, element, name: str) -> str | None:
        """The element's own value of the property ``name`` (not inherited), or None."""
        inline = _declarations(element.get("style", ""))
        if name in inline:
            return inline[name]
        if self._rules:
            keys = [element.tag.rsplit("}", 1)[-1]] + [f".{c}" for c in element.get("class", "").split()]
            if element.get("id"):
                keys.append(f"#{element.get('id')}")
            found = [(rank, decl[name]) for key in keys for rank, decl in self._rules.get(key, []) if name in decl]
            if found:
                return max(found)[1]
        return element.get(name)

    def hidden(self, element) -> bool:
        """display: none: the element and its children are not drawn."""
        value = self.value(element, "display")
        return value is not None and value.strip().lower() == "none"

    def no_fill(self, element, inherited: bool) -> bool:
        """Whether the element is drawn with fill: none (its own fill, else its parent's)."""
        value = self.value(element, "fill")
        return inherited if value is None else value.strip().lower() == "none"
