"""The style of SVG elements as far as choosing and placing an outline needs it (``display``,
``visibility``, ``fill``, ``fill-rule``, ``stroke``, ``transform``), from an element's
``style`` attribute, the file's ``<style>`` sheets (selectors ``.class``, ``#id`` and ``tag``,
as Illustrator and Inkscape write them; other selectors are not read) and its presentation
attributes, in the order CSS gives them: an ``!important`` declaration of the style, then of
the sheet's most specific rule (the later of equals), then the style's, the sheet's and last
the attribute."""
from __future__ import annotations

import re

__all__ = ["Styles", "parse_colour"]

# the SVG colour keywords a drawing program writes most (the CSS basic colours)
_NAMED = {"black": "000000", "white": "ffffff", "red": "ff0000", "lime": "00ff00", "green": "008000",
          "blue": "0000ff", "yellow": "ffff00", "cyan": "00ffff", "aqua": "00ffff", "magenta": "ff00ff",
          "fuchsia": "ff00ff", "gray": "808080", "grey": "808080", "silver": "c0c0c0", "maroon": "800000",
          "olive": "808000", "purple": "800080", "teal": "008080", "navy": "000080", "orange": "ffa500"}
_RGB = re.compile(r"rgba?\(\s*([\d.]+)(%?)\s*[,\s]\s*([\d.]+)(%?)\s*[,\s]\s*([\d.]+)(%?)\s*(?:[,/][^)]*)?\)")

_COMMENT = re.compile(r"/\*.*?\*/", re.S)
# @media print { ... } and other at-rule blocks: not the screen's rules; not read
_AT_BLOCK = re.compile(r"@[^{};]*\{(?:[^{}]*\{[^{}]*\})*[^{}]*\}")
_RULE = re.compile(r"([^{}]+)\{([^{}]*)\}")
_SIMPLE = re.compile(r"([.#]?)([A-Za-z_][\w-]*)")


_IMPORTANT = re.compile(r"!\s*important\s*$", re.I)


def _declarations(text: str) -> tuple[dict[str, str], dict[str, str]]:
    """``name: value; ...`` -> ({name: value}, {name: value} of those marked !important),
    names lower-case, values without the mark."""
    normal, important = {}, {}
    for item in text.split(";"):
        name, colon, value = item.partition(":")
        if colon:
            marked = _IMPORTANT.search(value.strip())
            (important if marked else normal)[name.strip().lower()] = _IMPORTANT.sub("", value.strip()).strip()
    return normal, important


class Styles:
    """The ``<style>`` sheets of the SVG whose root element is ``root``."""

    def __init__(self, root):
        # (specificity, order) -> declarations, by selector key ("#id", ".class", "tag")
        self._rules: dict[str, list[tuple[tuple[int, int], dict[str, str]]]] = {}
        self._cache: dict = {}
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
        return self._declared(element).get(name)

    def _declared(self, element) -> dict[str, str]:
        """Every property the element itself sets: its attributes, then the sheet's matching
        rules from the least specific (the later of equals over the earlier), then its style
        attribute; worked out once per element (the walk asks for several properties)."""
        declared = self._cache.get(element)
        if declared is None:
            declared = dict(element.attrib)
            rules = []
            if self._rules:
                keys = [element.tag.rsplit("}", 1)[-1]] + [f".{c}" for c in element.get("class", "").split()]
                if element.get("id"):
                    keys.append(f"#{element.get('id')}")
                ranked = sorted(rank_rule for key in keys for rank_rule in self._rules.get(key, []))
                rules = [rule for _, rule in ranked]
            style = _declarations(element.get("style", ""))
            for normal, _ in rules:
                declared.update(normal)
            declared.update(style[0])
            for _, important in rules:
                declared.update(important)
            declared.update(style[1])
            self._cache[element] = declared
        return declared

    def hidden(self, element) -> bool:
        """display: none: the element and its children are not drawn."""
        value = self.value(element, "display")
        return value is not None and value.strip().lower() == "none"



def parse_colour(text: str | None) -> tuple[float, float, float] | None:
    """An SVG paint (#rgb, #rrggbb, rgb(...), a basic colour name) as (r, g, b) in [0, 1]; None
    for none, a gradient (url(...)), currentColor and what else it cannot say."""
    if text is None:
        return None
    key = text.strip().lower()
    key = "#" + _NAMED[key] if key in _NAMED else key
    match = re.fullmatch(r"#([0-9a-f]{3}|[0-9a-f]{6})", key)
    if match:
        digits = match.group(1) if len(match.group(1)) == 6 else "".join(c * 2 for c in match.group(1))
        return tuple(int(digits[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
    match = _RGB.fullmatch(key)
    if match:
        values = [float(match.group(i)) / (100.0 if match.group(i + 1) else 255.0) for i in (1, 3, 5)]
        return tuple(min(max(v, 0.0), 1.0) for v in values)
    return None
