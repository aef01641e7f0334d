"""Mission files (TOML) -> a validated ``Mission``: by path or bundled name, with the
formation constants a mission points at; every defect ONE line (``MissionError``)."""

from __future__ import annotations

import re
import tomllib
from importlib import resources
from pathlib import Path

import msgspec

from fmon.mission.schema import Mission


class MissionError(ValueError):
    """A mission file that cannot be used; the message is one line for the user."""


_PLACE = re.compile(r"^(?P<what>.*?)(?: - at `\$(?P<where>[^`]*)`)?$")
_FIELD = re.compile(r"^Object (?P<kind>missing required|contains unknown) field `(?P<key>[^`]*)`$")


def _one_line(source: str, err: Exception) -> str:
    """'file: [section] key: why' from a msgspec ValidationError."""
    match = _PLACE.match(str(err).replace("\n", " "))
    what = match.group("what") if match else str(err)
    parts = [p for p in ((match.group("where") or "") if match else "").split(".") if p]
    field = _FIELD.match(what)
    if field:  # name the key itself, not its parent table
        parts.append(field.group("key"))
        what = "missing" if field.group("kind") == "missing required" else "unknown"
        what += " section" if len(parts) == 1 else " key"
    if not parts:
        return f"{source}: {what}"
    section, keys = parts[0], ".".join(parts[1:])
    return f"{source}: [{section}]{' ' + keys if keys else ''}: {what}"


def bundled_dir() -> Path:
    """Where the missions shipped with fmon live."""
    return Path(str(resources.files("fmon.missions")))


def bundled_names() -> list[str]:
    return sorted(p.stem for p in bundled_dir().glob("*.toml"))


def resolve(path_or_name: str | Path) -> Path:
    """A mission file path from a path, or from the name of a bundled mission."""
    text = str(path_or_name)
    # a bare name is a bundled mission unless a FILE of that name is here (a folder named
    # like a mission -- an experiment's output -- is not a mission file)
    if text.endswith(".toml") or "/" in text or Path(text).is_file():
        return Path(text)
    path = bundled_dir() / f"{text}.toml"
    if not path.exists():
        known = ", ".join(bundled_names())
        raise MissionError(f"{text}: no such mission (bundled: {known})")
    return path


GENES = ("c1", "c2", "c3", "c4", "c5", "e3", "t1", "t2")


MAX_FILE_BYTES = 1 << 20  #: a mission or constants file larger than this is not one


def _read_text(path: Path) -> str:
    """A regular file's text, at most ``MAX_FILE_BYTES`` (OSError otherwise): never a device
    or a pipe that reads forever."""
    if not path.exists():
        raise FileNotFoundError(path)
    if not path.is_file():
        raise OSError(f"not a regular file: {path}")
    with path.open("rb") as f:
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise OSError(f"larger than {MAX_FILE_BYTES >> 20} MB: {path}")
    return data.decode("utf-8")


def _toml(text: str) -> dict:
    """``tomllib.loads``, with its other failures (nesting deep enough to exhaust the stack,
    integers of more digits than Python converts) as ``TOMLDecodeError``."""
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise tomllib.TOMLDecodeError("nested too deeply") from None
    except ValueError as err:
        if isinstance(err, tomllib.TOMLDecodeError):
            raise
        raise tomllib.TOMLDecodeError(str(err).split(";")[0]) from None


def _referenced(raw: dict, section: str, key: str, source: str) -> Path | None:
    """The file ``[section] key`` names, relative to the mission file; None if it names
    none, ``MissionError`` if it is not a file name."""
    table = raw.get(section)
    if not isinstance(table, dict) or not table.get(key):
        return None
    name = table[key]
    if not isinstance(name, str):
        raise MissionError(f"{source}: [{section}] {key}: expected a file name")
    return Path(source).parent / name


def _merge_constants(raw: dict, source: str) -> None:
    """Fill ``[formation]`` c1..t2 from the file its ``constants`` key names."""
    path = _referenced(raw, "formation", "constants", source)
    if path is None:
        return
    formation = raw["formation"]
    try:
        table = _toml(_read_text(path)).get("formation", {})
    except (OSError, UnicodeDecodeError) as err:
        raise MissionError(f"{source}: [formation] constants: cannot read {path}: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise MissionError(
            f"{source}: [formation] constants: {path}: not valid TOML: {err}"
        ) from None
    if not isinstance(table, dict):
        raise MissionError(f"{source}: [formation] constants: {path}: no [formation] table")
    unknown = sorted(set(table) - set(GENES))
    if unknown:
        raise MissionError(f"{source}: [formation] constants: {path}: unknown key `{unknown[0]}`")
    for gene in GENES:
        if gene in table:
            formation.setdefault(gene, table[gene])


def _merge_polygons(raw: dict, source: str) -> None:
    """Fill ``[fire] perimeter_polygons`` / ``unburnable_polygons`` and ``[area]
    operation_polygons`` from the GeoJSON files ``perimeter`` / ``unburnable`` /
    ``operation`` name (relative to the mission file): the mission then holds its ground
    itself."""
    from fmon.mission.geometry import GeometryError, read_polygons

    for section, key in (("fire", "perimeter"), ("fire", "unburnable"), ("area", "operation")):
        path = _referenced(raw, section, key, source)
        if path is None:
            continue
        try:
            raw[section][f"{key}_polygons"] = read_polygons(path)
        except GeometryError as err:
            raise MissionError(f"{source}: [{section}] {key}: {err}") from None


def _merge_raster(raw: dict, source: str) -> None:
    """Fill ``[fire] raster_bits`` from the image ``raster`` names (relative to the mission
    file): the cells on fire, packed, row 0 the south edge (the image's top row is north)."""
    import cv2
    import numpy as np

    from fmon.core.messages import pack_map

    path = _referenced(raw, "fire", "raster", source)
    if path is None:
        return
    area = raw.get("area") if isinstance(raw.get("area"), dict) else {}
    shape = (area.get("rows", 500), area.get("cols", 500))
    if not path.is_file() or path.stat().st_size > 64 << 20:
        raise MissionError(f"{source}: [fire] raster: {path}: not a file under 64 MB")
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise MissionError(f"{source}: [fire] raster: {path}: not an image OpenCV reads")
    if image.shape != tuple(shape):
        raise MissionError(f"{source}: [fire] raster: {path} is {image.shape[1]} x "
                           f"{image.shape[0]} pixels; the grid is {shape[1]} x {shape[0]} "
                           "cells (cols x rows)")  # fmt: skip
    raw["fire"]["raster_bits"] = pack_map(np.flipud(image > 0))


def with_perimeter(m: Mission, path: Path) -> Mission:
    """``m`` with its first fire replaced by the perimeter in the GeoJSON file ``path``
    (the ground base's ``--fire``: the fire as it is known now); ``MissionError``, one line,
    when the file or the perimeter cannot be used."""
    from fmon.mission.geometry import GeometryError, read_polygons

    try:
        polygons = read_polygons(path)
        fire = msgspec.convert(
            {**msgspec.to_builtins(m.fire), "perimeter": str(path), "perimeter_polygons": polygons,
             "initial_cells": 0, "ignitions": []},
            type=type(m.fire),
        )  # fmt: skip
        return msgspec.structs.replace(m, fire=fire)
    except GeometryError as err:
        raise MissionError(f"--fire: {err}") from None
    except (ValueError, msgspec.ValidationError) as err:
        raise MissionError(f"--fire {path}: {err}") from None


def parse(text: str, source: str = "<mission>") -> Mission:
    """Validate a mission given as TOML text (``source`` locates referenced files)."""
    try:
        raw = _toml(text)
    except tomllib.TOMLDecodeError as err:
        raise MissionError(f"{source}: not valid TOML: {err}") from None
    _merge_constants(raw, source)
    _merge_polygons(raw, source)
    _merge_raster(raw, source)
    try:
        mission = msgspec.convert(raw, type=Mission)
    except msgspec.ValidationError as err:
        raise MissionError(_one_line(source, err)) from None
    if not mission.mission.name:
        stem = Path(source).stem if source != "<mission>" else "mission"
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", stem).lstrip(".-")[:64] or "mission"
        mission = msgspec.structs.replace(
            mission, mission=msgspec.structs.replace(mission.mission, name=stem)
        )
    return mission


#: keys that name a file whose content the loaded mission holds itself (``parse``)
REFERENCES = {"formation": ("constants",), "fire": ("perimeter", "unburnable", "raster"),
              "area": ("operation",)}  # fmt: skip


def _no_none(x: object) -> object:
    if isinstance(x, dict):
        return {k: _no_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [_no_none(v) for v in x]
    return x


def digest(m: Mission) -> str:
    """SHA-256 of the mission as resolved (its files merged, overrides applied): two runs
    with one digest flew the same mission (a run's manifest records it)."""
    import hashlib

    return hashlib.sha256(msgspec.msgpack.encode(m)).hexdigest()


def to_toml(m: Mission) -> str:
    """``m`` as a self-contained mission file: every key, the files it referenced inlined
    (the constants as ``[formation]`` keys, GeoJSON polygons as ``*_polygons`` arrays of
    WGS84 rings, a raster as ``raster_bits``) and the references dropped, so the text loads
    to the same mission from anywhere. TOML has no null: keys left unset are left out."""
    import tomli_w

    raw = _no_none(msgspec.to_builtins(m))
    for section, keys in REFERENCES.items():
        for key in keys:
            raw.get(section, {}).pop(key, None)
    return tomli_w.dumps(raw)


def load(path_or_name: str | Path) -> Mission:
    """Load and validate a mission file or a bundled mission by name."""
    path = resolve(path_or_name)
    try:
        text = _read_text(path)
    except FileNotFoundError:
        raise MissionError(f"{path}: no such mission file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise MissionError(f"{path}: cannot read: {err}") from None
    return parse(text, str(path))
