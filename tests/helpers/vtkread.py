"""A tiny reader of VTK XML files with raw appended data (as pyevtk writes them), for the tests:
the XML before the ``<AppendedData>`` element, and each ``DataArray`` read from its offset (a
UInt64 block size, then the values)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

VTK_TYPES = {"Float32": "f4", "Float64": "f8", "Int8": "i1", "UInt8": "u1", "Int32": "i4",
             "UInt32": "u4", "Int64": "i8", "UInt64": "u8"}


def read_vtk_xml(path: str | Path) -> tuple[ET.Element, dict[str, np.ndarray]]:
    """The file's root element (``VTKFile``, without the appended data) and its arrays, keyed
    ``"<parent element>/<array name>"`` (``"PointData/radius"``, ``"Points/points"``,
    ``"CellData/speed_field"``, ``"Coordinates/x_coordinates"``), shaped (n,) or (n, ncomp)."""
    raw = Path(path).read_bytes()
    cut = raw.index(b"<AppendedData")
    start = raw.index(b"_", raw.index(b">", cut)) + 1          # the data follow the '_'
    root = ET.fromstring(raw[:cut] + b"</VTKFile>")
    assert root.get("header_type") == "UInt64", root.attrib
    order = "<" if root.get("byte_order") == "LittleEndian" else ">"
    arrays = {}
    for parent in root.iter():
        for da in parent.findall("DataArray"):
            assert da.get("format") == "appended", da.attrib
            at = start + int(da.get("offset"))
            size = int(np.frombuffer(raw, f"{order}u8", 1, at)[0])
            dtype = np.dtype(order + VTK_TYPES[da.get("type")])
            values = np.frombuffer(raw, dtype, size // dtype.itemsize, at + 8)
            ncomp = int(da.get("NumberOfComponents", "1"))
            arrays[f"{parent.tag}/{da.get('Name')}"] = \
                values.reshape(-1, ncomp) if ncomp > 1 else values
    return root, arrays
