"""Uploaded files as a field: the plain-text folder's files, one GeoJSON/KML/TASKDATA file, or
a shapefile (one .zip, or its .shp, .dbf and .prj uploaded together).

A pure function of bytes (:func:`upload_definition`), run in the server's worker process, where
a large file takes seconds of pure Python to parse (``api.reads.prepare_upload`` checks and plans
it there too).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from rowpilot.field.derive import FORM_OPTIONS, DeriveOptions, complete
from rowpilot.field.errors import FieldError, Where
from rowpilot.field.io import format_of, parse_file
from rowpilot.field.model import FieldDefinition
from rowpilot.field.shapefile import MEMBERS, read_shapefile
from rowpilot.field.textdir import (
    FIELD_FILE,
    HEADLAND_FILES,
    PATH_FILE,
    SETTINGS_FILE,
    definition_from_texts,
)

FOLDER_FILES = (FIELD_FILE, *HEADLAND_FILES, PATH_FILE, SETTINGS_FILE)
DOCUMENTS = (".geojson", ".json", ".kml", ".xml", ".zip", ".shp")
#: A shapefile's files uploaded together; the indexes and metadata GIS writes beside them
#: (.sbn, .qix, .shp.xml) are taken and ignored.
SHAPEFILE_FILES = (*MEMBERS, ".sbn", ".sbx", ".qix", ".qmd", ".xml")


def upload_definition(
    files: list[tuple[str, bytes]],
    name: str | None,
    feature: int | str | None = None,
    derive: DeriveOptions | None = None,
) -> FieldDefinition:
    """The field definition in uploaded files (``(file name, bytes)``); ``name`` wins over the
    files' own name; ``feature`` picks one field of several in a GeoJSON or KML file.

    Raises:
        FieldError: naming the file and the line or feature of the problem.
    """
    if not files:
        raise FieldError(Where("upload"), "no file uploaded")
    names = [n for n, _ in files]
    if len(files) == 1 and not names[0].lower().endswith((".txt", ".toml")):
        fname, data = files[0]
        if not fname.lower().endswith(DOCUMENTS):
            format_of(Path(fname))  # raises: names the format it does not know
        defn = parse_file(data, fname, format_of(Path(fname)), feature, derive, FORM_OPTIONS)
        if name or defn.name in ("", "field"):
            defn = replace(defn, name=name or Path(fname).stem)
        return defn
    if any(n.lower().endswith(".shp") for n in names):
        defn = _shapefile_files(files, feature, derive)
        return replace(defn, name=name) if name else defn
    unknown = [n for n in names if n not in FOLDER_FILES]
    if unknown:
        raise FieldError(
            Where(unknown[0]),
            "not a file of the field folder (field.txt, headland1.txt, headland2.txt, path.txt, "
            "field.toml) — upload either the folder's files, one GeoJSON/KML/TASKDATA file or a "
            "shapefile",
        )
    texts = {}
    for fname, data in files:
        try:
            texts[fname] = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise FieldError(Where(fname), f"not UTF-8 text ({exc.reason})") from None
    defn = definition_from_texts(texts, name or "field")
    if derive is not None:
        defn = complete(defn, derive, FORM_OPTIONS)
    if name and defn.name != name:  # the upload's name wins over field.toml's
        defn = replace(defn, name=name)
    return defn


def _shapefile_files(
    files: list[tuple[str, bytes]], feature: int | str | None, derive: DeriveOptions | None
) -> FieldDefinition:
    """A shapefile uploaded as its files side by side (several: the one of Polygons)."""
    names = [n for n, _ in files]
    unknown = [n for n in names if not n.lower().endswith(SHAPEFILE_FILES)]
    if unknown:
        raise FieldError(
            Where(unknown[0]),
            "not a file of a shapefile (.shp, .dbf, .prj, .shx, .cpg) — upload either the "
            "shapefile's files or one .zip of them",
        )
    shps = [n for n in names if n.lower().endswith(".shp")]
    display = shps[0] if len(shps) == 1 else "upload"
    return read_shapefile(dict(files), display).definition(feature, derive, FORM_OPTIONS)
