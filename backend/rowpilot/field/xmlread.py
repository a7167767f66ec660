"""What the XML field formats (KML, ISO 11783-10) share: safe parsing and text-valued settings."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from typing import Any

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser

from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import SETTING_KEYS, TEXT_SETTING_KEYS, FieldSettings
from rowpilot.field.validate import check_settings

#: A decimal number as XML text holds it (no 'nan', 'inf' or hex).
NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_PARSER_POSITION = re.compile(r": line \d+, column \d+$")


def read_xml(data: bytes, display: str, *, comments: bool = False) -> ET.Element:
    """Parse XML bytes with defusedxml (entity bombs and external entities refused).

    Raises:
        FieldError: malformed XML, naming the parser's line and column.
    """
    parser = DefusedXMLParser(target=ET.TreeBuilder(insert_comments=comments))
    try:
        parser.feed(data)
        return parser.close()
    except ET.ParseError as exc:
        line, column = exc.position
        text = _PARSER_POSITION.sub("", str(exc))
        raise FieldError(
            Where(display, line), f"malformed XML: {text} (column {column + 1})"
        ) from None
    except DefusedXmlException as exc:
        raise FieldError(
            Where(display), f"XML entities and external references are not allowed ({exc})"
        ) from None


def settings_from_text(values: dict[str, str], where: Where) -> FieldSettings:
    """Field settings from text values (absent or empty keys keep their defaults)."""
    found: dict[str, Any] = {}
    for key in SETTING_KEYS:
        value = values.get(key, "").strip()
        if not value:
            continue
        if key in TEXT_SETTING_KEYS:
            found[key] = value
        elif NUMBER.fullmatch(value):
            found[key] = float(value)
        else:
            raise FieldError(where, f"{key} must be a number, not {value!r}")
    settings = FieldSettings(**found)
    check_settings(settings, where)
    return settings
