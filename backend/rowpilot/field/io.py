"""Load and save fields in any supported format, chosen by the path.

A folder is the paper's plain-text format; ``.geojson``/``.json`` GeoJSON; ``.kml`` KML;
``TASKDATA.XML`` (or any ``.xml``) ISO 11783-10; ``.zip`` or ``.shp`` an ESRI shapefile (read
only). Saving validates first and writes atomically: a failed save leaves nothing behind and an
existing field untouched.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
from pathlib import Path

from rowpilot.field import geojson, isoxml, kml, shapefile, textdir
from rowpilot.field.choice import FieldFile
from rowpilot.field.derive import CLI_OPTIONS, DeriveOptions, OptionNames, complete
from rowpilot.field.errors import FieldError, Where
from rowpilot.field.model import Field, FieldDefinition
from rowpilot.field.validate import build_field

FORMATS = ("folder", "geojson", "kml", "isoxml")
_ONE_FIELD = "picking one field of several works in GeoJSON and KML files only"


def format_of(path: Path) -> str:
    """The field format a path names."""
    suffix = path.suffix.lower()
    if suffix in (".geojson", ".json"):
        return "geojson"
    if suffix == ".kml":
        return "kml"
    if suffix == ".xml":
        return "isoxml"
    if suffix in (".zip", ".shp"):
        return "shapefile"
    if path.is_dir() or suffix == "":
        return "folder"
    raise FieldError(
        Where(str(path)),
        f"unknown field format {suffix!r} "
        "(use a folder, .geojson, .kml, TASKDATA.XML, or a shapefile: .zip or .shp)",
    )


def read_field_file(data: bytes, display: str, fmt: str) -> FieldFile:
    """Read a GeoJSON, KML or shapefile's boundaries, headlands and rows, before one field is
    picked (``FieldFile.choices`` lists them, ``FieldFile.definition`` picks one)."""
    if fmt == "geojson":
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise FieldError(Where(display), f"not UTF-8 text ({exc.reason})") from None
        return geojson.read_geojson(text, display)
    if fmt == "kml":
        return kml.read_kml(data, display)
    if fmt == "shapefile":  # a .zip; a .shp alone lacks its .dbf and .prj (see read_definition)
        if Path(display).suffix.lower() == ".shp":
            return shapefile.read_shapefile({Path(display).name: data}, display)
        return shapefile.read_shapefile_zip(data, display)
    raise FieldError(Where(display), f"a {fmt} file holds one field: it has none to pick from")


def parse_file(
    data: bytes,
    display: str,
    fmt: str,
    feature: int | str | None = None,
    derive: DeriveOptions | None = None,
    names: OptionNames = CLI_OPTIONS,
) -> FieldDefinition:
    """Parse one field file's bytes (GeoJSON, KML or ISO 11783-10).

    Args:
        data: the file's bytes.
        display: the file name used in error messages.
        fmt: one of ``FORMATS`` but folder.
        feature: which field of several in a GeoJSON or KML file: its number (from 1) or name.
        derive: derive the headlands and rows from the boundary (a farm export has none).
        names: how the caller spells the derivation's options, for messages.

    Raises:
        FieldError: naming the file and the place at fault; a ``FieldChoiceError`` listing the
            fields when there are several and ``feature`` picks none of them.
    """
    if fmt in ("geojson", "kml", "shapefile"):
        return read_field_file(data, display, fmt).definition(feature, derive, names)
    if feature is not None:
        raise FieldError(Where(display), _ONE_FIELD)
    if fmt == "isoxml":
        return complete(isoxml.parse_isoxml(data, display), derive, names)
    raise FieldError(Where(display), f"unknown field format {fmt!r}")


def read_definition(
    path: Path, feature: int | str | None = None, derive: DeriveOptions | None = None
) -> FieldDefinition:
    """Read a field definition from a folder or a file (syntax checked only); ``feature``
    picks one field of several in a GeoJSON or KML file, ``derive`` derives its headlands and
    rows from its boundary (see ``parse_file``)."""
    fmt = format_of(path)
    if fmt == "folder":
        if feature is not None:
            raise FieldError(Where(str(path)), _ONE_FIELD)
        folder = textdir.read_folder(path)
        return folder if derive is None else complete(folder, derive)
    if not path.is_file():
        raise FieldError(Where(str(path)), "file is missing")
    if fmt == "shapefile" and path.suffix.lower() == ".shp":
        files = _shapefile_files(path)
        return shapefile.read_shapefile(files, str(path)).definition(feature, derive)
    defn = parse_file(path.read_bytes(), str(path), fmt, feature, derive)
    if defn.name in ("field", ""):
        defn = dataclasses.replace(defn, name=path.stem)
    return defn


def _shapefile_files(path: Path) -> dict[str, bytes]:
    """A ``.shp`` with the files of its name beside it (``.dbf``, ``.prj``, ``.shx``, ``.cpg``)."""
    return {
        p.name: p.read_bytes()
        for p in path.parent.iterdir()
        if p.stem == path.stem and p.suffix.lower() in shapefile.MEMBERS and p.is_file()
    }


def load_field(
    path: Path, feature: int | str | None = None, derive: DeriveOptions | None = None
) -> Field:
    """Read and check a field: every geometric rule applied."""
    return build_field(read_definition(path, feature, derive))


def render(defn: FieldDefinition, fmt: str) -> dict[str, str] | str:
    """The text of a field in a format: a dict of files for a folder, else one document."""
    if fmt == "folder":
        return textdir.folder_files(defn)
    if fmt == "geojson":
        return geojson.to_geojson(defn)
    if fmt == "kml":
        return kml.to_kml(defn)
    if fmt == "isoxml":
        return isoxml.to_isoxml(defn)
    raise ValueError(f"unknown field format {fmt!r}")


def save_field(defn: FieldDefinition, dst: Path, *, overwrite: bool = False) -> Field:
    """Check a definition and write it to ``dst`` atomically, in the format ``dst`` names.

    Raises:
        FieldError: when the definition is invalid or ``dst`` exists and ``overwrite`` is off;
            nothing is written then.
    """
    checked = build_field(defn)
    fmt = format_of(dst) if dst.exists() or dst.suffix else "folder"
    if fmt not in FORMATS:  # a shapefile is read, not written
        raise FieldError(
            Where(str(dst)),
            "a shapefile is read, not written: write a folder, .geojson, .kml or TASKDATA.XML",
        )
    if dst.exists() and not overwrite:
        raise FieldError(Where(str(dst)), "already exists (pass overwrite to replace it)")
    if fmt == "folder" and (checked.definition.no_go or len(checked.headlands) > 2):
        raise FieldError(
            Where(str(dst)),
            "the folder format has no place for no-go zones and their headlands: write a "
            ".geojson, .kml or .xml file",
        )
    content = render(checked.definition, fmt)  # as checked: its name trimmed
    dst.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(content, str):
        fd, tmp = tempfile.mkstemp(prefix=f".{dst.name}.", dir=dst.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(content)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, dst)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return checked
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{dst.name}.", dir=dst.parent))
    try:
        for name, text in content.items():
            (tmpdir / name).write_text(text, encoding="utf-8")
        if dst.exists():
            old = dst.with_name(f".{dst.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(dst, old)
            os.replace(tmpdir, dst)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmpdir, dst)
    except BaseException:
        shutil.rmtree(tmpdir, ignore_errors=True)
        raise
    return checked
