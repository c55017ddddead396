"""ROS map_server map files: load a YAML + image, save in map_saver's form.

The pixel rule is map_server's (nav2_map_server map_io.cpp, ROS 1 map_server alike):
RGB is averaged to gray, ``p = (255 - gray) / 255`` (``gray / 255`` with ``negate``);
``p >= occupied_thresh`` is occupied (100), ``p <= free_thresh`` is free (0), anything
else unknown (-1) in trinary mode or a linear 0..100 value in scale mode; pixels with
alpha < 255 are unknown. In raw mode the gray value is the cell value (0..100, else
unknown). The image's row 0 is the map's top edge.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from robot_app.errors import MapError
from robot_app.files import read_text, write_atomic
from robot_app.planning.grid import (
    OCC_FREE,
    OCC_OCCUPIED,
    OCC_UNKNOWN,
    CellState,
    OccupancyGrid,
)

MODES = ("trinary", "scale", "raw")
#: the most pixels a map image may have: a building's floor at 5 cm fits many times over
MAX_MAP_PIXELS = 100_000_000
#: the coarsest map resolution (m/px); coarser is no map a robot can plan on
MAX_RESOLUTION_M = 10.0
REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")

#: map_saver's thresholds and pixel values
SAVE_OCCUPIED_THRESH = 0.65
SAVE_FREE_THRESH = 0.196
PIXEL_OCCUPIED, PIXEL_UNKNOWN, PIXEL_FREE = 0, 205, 254


class _MapYamlLoader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``1e-3`` (PyYAML follows YAML
    1.1, which reads them as strings; map_server's yaml-cpp reads them as numbers)."""


_MapYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)?(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def yaml_float(value: float) -> str:
    """A float as text that PyYAML and yaml-cpp both read back exactly."""
    text = repr(float(value))
    mantissa, e, exponent = text.partition("e")
    if e and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"
    return text


def _number(where: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(f"{where}: {name} = {value!r}: must be a number")
    value = float(value)
    if not math.isfinite(value):
        raise MapError(f"{where}: {name} = {value}: must be finite")
    return value


def read_map_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Parse and validate a map_server YAML; returns the checked values.

    Keys: ``image`` (resolved against the YAML's folder), ``resolution`` (m/px, > 0),
    ``origin`` [x, y, yaw], ``negate`` (0/1), ``occupied_thresh`` and ``free_thresh``
    in [0, 1] with free < occupied, optional ``mode`` (default trinary).
    """
    where = str(path)
    text = read_text(path, MapError, "map file")
    try:
        doc = yaml.load(text, Loader=_MapYamlLoader)
    except yaml.YAMLError as exc:
        raise MapError(f"{where}: malformed YAML ({exc})".replace("\n", " ")) from None
    if not isinstance(doc, dict):
        raise MapError(f"{where}: must be a YAML mapping with keys {', '.join(REQUIRED_KEYS)}")
    missing = [k for k in REQUIRED_KEYS if k not in doc]
    if missing:
        raise MapError(f"{where}: missing key(s) {', '.join(missing)} "
                       f"(a map_server YAML needs {', '.join(REQUIRED_KEYS)})")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise MapError(f"{where}: image = {image!r}: must be a file name")
    resolution = _number(where, "resolution", doc["resolution"])
    if not 0 < resolution <= MAX_RESOLUTION_M:
        raise MapError(f"{where}: resolution = {resolution}: must be above 0 and at most "
                       f"{MAX_RESOLUTION_M:g} (m/px)")
    origin = doc["origin"]
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise MapError(f"{where}: origin = {origin!r}: must be [x, y, yaw]")
    origin = tuple(_number(where, f"origin[{i}]", v) for i, v in enumerate(origin))
    negate = doc["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{where}: negate = {negate!r}: must be 0 or 1")
    occ = _number(where, "occupied_thresh", doc["occupied_thresh"])
    free = _number(where, "free_thresh", doc["free_thresh"])
    for name, v in (("occupied_thresh", occ), ("free_thresh", free)):
        if not 0.0 <= v <= 1.0:
            raise MapError(f"{where}: {name} = {v}: must be within [0, 1]")
    if free >= occ:
        raise MapError(f"{where}: free_thresh = {free} must be below occupied_thresh = {occ}")
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise MapError(f"{where}: mode = {mode!r}: must be one of {', '.join(MODES)}")
    image_path = Path(image) if Path(image).is_absolute() else Path(path).parent / image
    return {"image": image_path, "resolution": resolution, "origin": origin,
            "negate": bool(negate), "occupied_thresh": occ, "free_thresh": free, "mode": mode}


def read_image(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read a map image as (gray 0..255 float64, alpha 0..255 uint8).

    RGB(A) is averaged to gray as map_server does; 16-bit images are scaled to 0..255.
    """
    where = str(path)
    try:
        with warnings.catch_warnings():
            # PIL's own warning threshold lies below MAX_MAP_PIXELS, which is enforced here
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(path)
        with im:
            # the header's size, before a single pixel is decoded
            if im.width * im.height > MAX_MAP_PIXELS:
                raise MapError(f"{where}: {im.width} x {im.height} pixels: a map may have at "
                               f"most {MAX_MAP_PIXELS:,} (say 10 000 x 10 000: 500 m square "
                               f"at 5 cm)")
            im.load()
            mode = im.mode
            if mode == "P":
                im = im.convert("RGBA")
                mode = "RGBA"
            elif mode == "1":
                im = im.convert("L")
                mode = "L"
            arr = np.asarray(im)
    except FileNotFoundError:
        raise MapError(f"{where}: no such image file") from None
    except UnidentifiedImageError:
        raise MapError(f"{where}: not a readable image (expected PGM or PNG)") from None
    except Image.DecompressionBombError:
        raise MapError(f"{where}: more pixels than a map may have ({MAX_MAP_PIXELS:,})"
                       ) from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise MapError(f"{where}: truncated or corrupt image ({exc})") from None
    if arr.size == 0:
        raise MapError(f"{where}: image has no pixels")
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        gray = arr.astype(np.float64) * (255.0 / 65535.0)
        alpha = np.full(arr.shape, 255, dtype=np.uint8)
    elif mode == "L":
        gray = arr.astype(np.float64)
        alpha = np.full(arr.shape, 255, dtype=np.uint8)
    elif mode == "LA":
        gray = arr[..., 0].astype(np.float64)
        alpha = arr[..., 1].astype(np.uint8)
    elif mode in ("RGB", "RGBA"):
        gray = arr[..., :3].astype(np.float64).mean(axis=2)
        alpha = (arr[..., 3] if mode == "RGBA"
                 else np.full(arr.shape[:2], 255)).astype(np.uint8)
    else:
        raise MapError(f"{where}: unsupported image mode {mode} (use gray, RGB or RGBA)")
    return gray, alpha


def occupancy_from_pixels(gray: np.ndarray, alpha: np.ndarray, *, negate: bool,
                          occupied_thresh: float, free_thresh: float,
                          mode: str = "trinary") -> np.ndarray:
    """map_server's rule: image pixels -> int8 cell values (see module docstring)."""
    if mode == "raw":
        shade = np.rint(gray)
        data = np.where((shade >= 0) & (shade <= 100), shade, OCC_UNKNOWN)
        return data.astype(np.int8)
    p = gray / 255.0 if negate else (255.0 - gray) / 255.0
    data = np.full(gray.shape, OCC_UNKNOWN, dtype=np.int8)
    if mode == "scale":
        ratio = (p - free_thresh) / (occupied_thresh - free_thresh)
        data[:] = np.clip(np.rint(ratio * 100.0), 0, 100).astype(np.int8)
    data[p >= occupied_thresh] = OCC_OCCUPIED
    data[p <= free_thresh] = OCC_FREE
    data[alpha < 255] = OCC_UNKNOWN
    return data


def load_map(path: str | os.PathLike[str]) -> OccupancyGrid:
    """Load a map_server map from its YAML file."""
    meta = read_map_yaml(path)
    gray, alpha = read_image(meta["image"])
    data = occupancy_from_pixels(gray, alpha, negate=meta["negate"],
                                 occupied_thresh=meta["occupied_thresh"],
                                 free_thresh=meta["free_thresh"], mode=meta["mode"])
    return OccupancyGrid(data=data, resolution=meta["resolution"], origin=meta["origin"],
                         source=str(path))


def load_bare_image(path: str | os.PathLike[str], resolution: float = 0.05,
                    free_min_gray: int = 250) -> OccupancyGrid:
    """Load a map image that has no YAML (the ipa room-segmentation maps).

    Gray (channel mean) ``>= free_min_gray`` is free, darker is occupied; the origin is
    (0, 0, 0) and ``resolution`` is in m/px.
    """
    if not resolution > 0:
        raise MapError(f"{path}: resolution = {resolution}: must be above 0 (m/px)")
    gray, alpha = read_image(path)
    data = np.where(gray >= free_min_gray, OCC_FREE, OCC_OCCUPIED).astype(np.int8)
    data[alpha < 255] = OCC_UNKNOWN
    return OccupancyGrid(data=data, resolution=float(resolution), source=str(path))


def load_any(path: str | os.PathLike[str], bare_resolution: float = 0.05,
             bare_free_min_gray: int = 250) -> OccupancyGrid:
    """A map_server YAML, or a bare image read by :func:`load_bare_image`."""
    if Path(path).suffix.lower() in (".yaml", ".yml"):
        return load_map(path)
    return load_bare_image(path, bare_resolution, bare_free_min_gray)


def _write_pgm(path: Path, pixels: np.ndarray) -> None:
    h, w = pixels.shape
    header = f"P5\n# CREATOR: robot-app map_saver form\n{w} {h}\n255\n".encode("ascii")
    write_atomic(path, header + np.ascontiguousarray(pixels, dtype=np.uint8).tobytes())


def save_map(grid: OccupancyGrid, yaml_path: str | os.PathLike[str]) -> Path:
    """Write ``grid`` as map_saver does: a PGM of 0 / 205 / 254 and its YAML.

    The image sits beside the YAML with the same stem. A trinary grid round-trips
    losslessly through :func:`load_map`. Returns the YAML path.
    """
    yaml_path = Path(yaml_path)
    image_path = yaml_path.with_suffix(".pgm")
    state = grid.state
    pixels = np.full(grid.shape, PIXEL_UNKNOWN, dtype=np.uint8)
    pixels[state == CellState.FREE] = PIXEL_FREE
    pixels[state == CellState.OCCUPIED] = PIXEL_OCCUPIED
    try:
        yaml_path.parent.mkdir(parents=True, exist_ok=True)
        _write_pgm(image_path, pixels)
        doc = (f"image: {image_path.name}\n"
               f"mode: trinary\n"
               f"resolution: {yaml_float(grid.resolution)}\n"
               f"origin: [{', '.join(yaml_float(v) for v in grid.origin)}]\n"
               f"negate: 0\n"
               f"occupied_thresh: {SAVE_OCCUPIED_THRESH}\n"
               f"free_thresh: {SAVE_FREE_THRESH}\n")
        write_atomic(yaml_path, doc.encode("utf-8"))
    except OSError as exc:
        raise MapError(f"{yaml_path}: cannot write map ({exc})") from None
    return yaml_path


__all__ = ["load_map", "load_bare_image", "load_any", "save_map", "read_map_yaml",
           "read_image", "occupancy_from_pixels", "OCC_FREE", "OCC_OCCUPIED", "OCC_UNKNOWN"]
