"""Volume loaders, chosen by the file's extension.

============================  =====================================================
extension                     reader
============================  =====================================================
``.nrrd``, ``.nhdr``          NRRD via ``pynrrd`` (a ``.nhdr`` header may point at a raw file)
``.json``                     a JSON header describing a raw file (keys below)
``.raw``                      raw with a ``.json``/``.nhdr`` header next to it (same stem, or
                              one whose data file is this file), or a name such as
                              ``head_64x64x93_i16le.raw`` (sizes x, y, z; type)
``.nii``, ``.nii.gz``         NIfTI-1/2 via ``nibabel``
``.dcm`` or a folder          a DICOM series via ``pydicom`` (sorted along the slice normal)
``.mrc``, ``.map``, ``.ccp4`` MRC/CCP4 via ``mrcfile`` (axis order from mapc/mapr/maps)
``.vtk``                      VTK legacy ``STRUCTURED_POINTS`` (parsed here: ASCII header +
                              big-endian binary or ASCII values)
``.pdb``, ``.ent``, ``.cif``  a structure model, turned into a simulated electron density
``.mmcif`` (and ``.gz``)      with ``gemmi`` (the recipe in ``shared/data/README.md``)
``synthetic:NAME``            a generated volume (see ``_synthetic.py``), for demos and tests
============================  =====================================================

Every loader returns a :class:`Volume` (data ``float32 [z, y, x]``, spacing ``(dx, dy, dz)``)
and raises :class:`VolumeError` naming the file and what is wrong with it.

JSON raw header keys: ``data_file`` (relative to the header), ``sizes`` ``[nx, ny, nz]``,
``type`` (a numpy dtype such as ``"uint8"``, ``"int16"``, ``"float32"``), optional
``endian`` (``"little"``/``"big"``), ``spacing`` ``[dx, dy, dz]``, ``origin``,
``header_bytes`` (bytes to skip), ``units``.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ._volume import Volume, VolumeError

__all__ = ["load_volume", "loader_for", "LOADERS"]


def _name(path: Path) -> str:
    return path.name.lower()


def loader_for(path) -> str:
    """The name of the loader ``load_volume`` would use for ``path``."""
    s = str(path)
    if s.startswith("synthetic:"):
        return "synthetic"
    p = Path(s)
    if p.is_dir():
        return "dicom"
    n = _name(p)
    for suffixes, kind in _BY_SUFFIX:
        if n.endswith(suffixes):
            return kind
    known = ", ".join(s for suf, _ in _BY_SUFFIX for s in suf)
    raise VolumeError(f"{p}: unknown volume format (extension); supported: {known}, a DICOM folder, "
                      "or synthetic:NAME")


def load_volume(path, **options) -> Volume:
    """Load the volume at ``path`` (a file, a DICOM folder, or ``synthetic:NAME``).

    ``options`` go to the chosen loader (the density loader takes ``d_min``, ``rate``,
    ``margin``; synthetic generators take ``size``).
    """
    kind = loader_for(path)
    if kind == "synthetic":
        from ._synthetic import synthetic_volume
        return synthetic_volume(str(path)[len("synthetic:"):], **options)
    p = Path(path)
    if not p.exists():
        raise VolumeError(f"{p}: no such file or folder")
    try:
        return LOADERS[kind](p, **options)
    except VolumeError:
        raise
    except ImportError as e:
        raise ImportError(f"reading {p} needs {e.name!r}: pip install 'designgallery[volume]'") from None
    except Exception as e:  # a library's own exception: rewrap with the file name
        raise VolumeError(f"{p}: cannot read as {kind}: {type(e).__name__}: {e}") from e


# -- raw --------------------------------------------------------------------------------

def _read_raw(data_path: Path, sizes_xyz, dtype, header_path: Path, skip: int = 0) -> np.ndarray:
    nx, ny, nz = (int(s) for s in sizes_xyz)
    dtype = np.dtype(dtype)
    need = nx * ny * nz * dtype.itemsize
    if not data_path.is_file():
        raise VolumeError(f"{header_path}: its data file {data_path} does not exist")
    have = data_path.stat().st_size - skip
    if have < need:
        raise VolumeError(f"{data_path}: truncated: {nx}x{ny}x{nz} {dtype} voxels need {need} bytes "
                          f"after {skip} header bytes, the file has {max(have, 0)}")
    arr = np.fromfile(data_path, dtype=dtype, count=nx * ny * nz, offset=skip)
    return arr.reshape(nz, ny, nx)


_RAW_NAME = re.compile(r"(\d+)x(\d+)x(\d+)_(u8|i8|u16|i16|u32|i32|f32|f64)(le|be)?", re.I)
_RAW_TYPES = {"u8": "u1", "i8": "i1", "u16": "u2", "i16": "i2", "u32": "u4", "i32": "i4",
              "f32": "f4", "f64": "f8"}


def _header_for(path: Path):
    """A ``.json`` or ``.nhdr`` next to ``path`` whose data file is ``path``, or None."""
    base = path.name[:-4]
    for ext in (".json", ".nhdr"):
        side = path.with_name(base + ext)
        if side.is_file():
            return side
    for side in sorted(path.parent.glob("*.nhdr")) + sorted(path.parent.glob("*.json")):
        try:
            if side.stat().st_size > 65536:
                continue
            text = side.read_text(errors="replace")
            if side.suffix == ".json":
                h = json.loads(text)
                target = h.get("data_file", h.get("data file")) if isinstance(h, dict) else None
            else:
                m = re.search(r"^data ?file:\s*(.+?)\s*$", text, re.M)
                target = m.group(1) if m else None
        except (OSError, ValueError):
            continue
        if target and (side.parent / target).resolve() == path.resolve():
            return side
    return None


def _load_raw(path: Path, **_) -> Volume:
    side = _header_for(path)
    if side is not None:
        return (_load_json if side.suffix == ".json" else _load_nrrd)(side)
    base = path.name[:-4]
    m = _RAW_NAME.search(path.name)
    if not m:
        raise VolumeError(f"{path}: a raw file needs a header: {base}.json or {base}.nhdr next to it, "
                          "or sizes and type in its name (e.g. vol_64x64x93_i16le.raw)")
    nx, ny, nz = (int(m.group(i)) for i in (1, 2, 3))
    dt = np.dtype(_RAW_TYPES[m.group(4).lower()]).newbyteorder(">" if (m.group(5) or "le").lower() == "be" else "<")
    return Volume(_read_raw(path, (nx, ny, nz), dt, path), source=str(path), meta={"format": "raw"})


def _load_json(path: Path, **_) -> Volume:
    try:
        h = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise VolumeError(f"{path}: not a JSON header: {e}") from None
    if not isinstance(h, dict):
        raise VolumeError(f"{path}: a JSON volume header must be an object")
    for key in ("data_file", "sizes", "type"):
        if key not in h and key.replace("_", " ") not in h:
            raise VolumeError(f"{path}: JSON volume header lacks the key {key!r}")
    sizes = h["sizes"]
    if not (isinstance(sizes, list) and len(sizes) == 3 and all(int(s) == s and s > 0 for s in sizes)):
        raise VolumeError(f"{path}: key 'sizes' must be three positive integers [nx, ny, nz], got {sizes!r}")
    try:
        dt = np.dtype(h["type"])
    except TypeError:
        raise VolumeError(f"{path}: key 'type' = {h['type']!r} is not a numpy dtype") from None
    dt = dt.newbyteorder(">" if h.get("endian", "little") == "big" else "<")
    data_path = path.parent / h.get("data_file", h.get("data file"))
    data = _read_raw(data_path, sizes, dt, path, int(h.get("header_bytes", 0)))
    return Volume(data, spacing=h.get("spacing", (1, 1, 1)), origin=h.get("origin", (0, 0, 0)),
                  source=str(path), units=str(h.get("units", "")), meta={"format": "raw+json"})


# -- NRRD -------------------------------------------------------------------------------

def _load_nrrd(path: Path, **_) -> Volume:
    import nrrd
    try:
        header = nrrd.read_header(str(path))
    except nrrd.NRRDError as e:
        raise VolumeError(f"{path}: bad NRRD header: {e}") from None
    if int(header.get("dimension", 0)) != 3:
        raise VolumeError(f"{path}: expected a 3-D NRRD, header says dimension {header.get('dimension')}")
    sizes = [int(s) for s in header["sizes"]]
    if header.get("encoding", "raw") == "raw" and "data file" in header:
        dt = np.dtype(nrrd.reader._determine_datatype(header))
        _read_raw(path.parent / header["data file"], sizes, dt, path, int(header.get("byte skip", 0)))
    try:
        data, header = nrrd.read(str(path), index_order="C")
    except Exception as e:
        raise VolumeError(f"{path}: cannot read the NRRD data: {e}") from None
    if "spacings" in header:
        spacing = [float(s) for s in header["spacings"]]
    elif "space directions" in header:
        spacing = [float(np.linalg.norm(v)) for v in np.asarray(header["space directions"], float)]
    else:
        spacing = [1.0, 1.0, 1.0]
    spacing = [s if np.isfinite(s) and s > 0 else 1.0 for s in spacing]
    origin = [float(o) for o in header.get("space origin", (0, 0, 0))]
    return Volume(data, spacing=spacing, origin=origin, source=str(path),
                  meta={"format": "nrrd", "type": str(header.get("type"))})


# -- NIfTI ------------------------------------------------------------------------------

def _load_nifti(path: Path, **_) -> Volume:
    import nibabel as nib
    try:
        img = nib.load(str(path))
        arr = np.asanyarray(img.dataobj)  # applies scl_slope / scl_inter when set
    except Exception as e:
        raise VolumeError(f"{path}: cannot read as NIfTI (truncated or corrupt?): {e}") from None
    if arr.ndim == 4 and arr.shape[3] == 1:
        arr = arr[..., 0]
    if arr.ndim != 3:
        raise VolumeError(f"{path}: expected a 3-D NIfTI image, got shape {arr.shape}")
    zooms = [float(z) for z in img.header.get_zooms()[:3]]
    data = np.transpose(arr, (2, 1, 0))  # nibabel gives [x, y, z]
    units = img.header.get_xyzt_units()[0] or ""
    return Volume(data, spacing=zooms, origin=tuple(img.affine[:3, 3]), source=str(path),
                  meta={"format": "nifti", "dtype": str(img.get_data_dtype()), "space_units": units})


# -- DICOM ------------------------------------------------------------------------------

def _load_dicom(path: Path, **_) -> Volume:
    import pydicom
    from pydicom.errors import InvalidDicomError
    if path.is_file():
        ds = pydicom.dcmread(str(path))
        if int(getattr(ds, "NumberOfFrames", 1) or 1) > 1:
            return _dicom_multiframe(ds, path)
        folder, want_series = path.parent, getattr(ds, "SeriesInstanceUID", None)
    else:
        folder, want_series = path, None
    slices = []
    for f in sorted(folder.iterdir()):
        if not f.is_file():
            continue
        try:
            ds = pydicom.dcmread(str(f), force=f.suffix.lower() == ".dcm")
        except (InvalidDicomError, OSError):
            continue
        if "PixelData" not in ds:
            continue
        if want_series is not None and getattr(ds, "SeriesInstanceUID", None) != want_series:
            continue
        slices.append((f, ds))
    if not slices:
        raise VolumeError(f"{path}: no DICOM image files found")
    series = {}
    for f, ds in slices:
        series.setdefault(getattr(ds, "SeriesInstanceUID", ""), []).append((f, ds))
    slices = max(series.values(), key=len)
    if len(slices) < 2:
        raise VolumeError(f"{path}: a DICOM volume needs at least 2 slices of one series, found {len(slices)}")
    first = slices[0][1]
    orient = np.asarray(getattr(first, "ImageOrientationPatient", [1, 0, 0, 0, 1, 0]), float)
    normal = np.cross(orient[:3], orient[3:])
    if all(hasattr(ds, "ImagePositionPatient") for _, ds in slices):
        pos = np.array([float(np.dot(normal, np.asarray(ds.ImagePositionPatient, float))) for _, ds in slices])
    else:
        pos = np.array([float(getattr(ds, "InstanceNumber", i)) for i, (_, ds) in enumerate(slices)])
    order = np.argsort(pos, kind="stable")
    pos = pos[order]
    slices = [slices[i] for i in order]
    images = []
    for f, ds in slices:
        try:
            a = ds.pixel_array.astype(np.float32)
        except Exception as e:
            raise VolumeError(f"{f}: cannot decode the DICOM pixel data (truncated?): {e}") from None
        if images and a.shape != images[0].shape:
            raise VolumeError(f"{f}: slice size {a.shape} differs from {images[0].shape} of the other slices")
        images.append(a * float(getattr(ds, "RescaleSlope", 1) or 1) + float(getattr(ds, "RescaleIntercept", 0) or 0))
    dy, dx = (float(v) for v in getattr(first, "PixelSpacing", [1, 1]))
    gaps = np.diff(pos)
    if hasattr(first, "ImagePositionPatient") and np.all(gaps > 0):
        dz = float(np.median(gaps))
    else:
        dz = float(getattr(first, "SpacingBetweenSlices", 0) or getattr(first, "SliceThickness", 1) or 1)
    origin = tuple(float(v) for v in getattr(slices[0][1], "ImagePositionPatient", (0, 0, 0)))
    return Volume(np.stack(images), spacing=(dx, dy, dz), origin=origin, source=str(path),
                  units=_dicom_units(first), meta={"format": "dicom", "slices": len(images),
                                                   "rescale": _dicom_rescale(first)})


def _dicom_rescale(ds):
    """``[slope, intercept]`` as the file states them, or None when it has no rescale tags."""
    if not hasattr(ds, "RescaleIntercept") and not hasattr(ds, "RescaleSlope"):
        return None
    return [float(getattr(ds, "RescaleSlope", 1) or 1), float(getattr(ds, "RescaleIntercept", 0) or 0)]


def _dicom_units(ds) -> str:
    # a CT's stored values are Hounsfield units only through its rescale (or a RescaleType
    # saying so); without the tags they are the scanner's raw numbers, so claim nothing
    if getattr(ds, "Modality", "") != "CT":
        return ""
    if str(getattr(ds, "RescaleType", "")).upper() == "HU" or _dicom_rescale(ds) is not None:
        return "HU"
    return ""


def _dicom_multiframe(ds, path: Path) -> Volume:
    a = ds.pixel_array.astype(np.float32)
    a = a * float(getattr(ds, "RescaleSlope", 1) or 1) + float(getattr(ds, "RescaleIntercept", 0) or 0)
    dy, dx = (float(v) for v in getattr(ds, "PixelSpacing", [1, 1]))
    dz = float(getattr(ds, "SpacingBetweenSlices", 0) or getattr(ds, "SliceThickness", 1) or 1)
    return Volume(a, spacing=(dx, dy, dz), source=str(path), units=_dicom_units(ds),
                  meta={"format": "dicom-multiframe", "rescale": _dicom_rescale(ds)})


# -- MRC / CCP4 -------------------------------------------------------------------------

def _load_mrc(path: Path, **_) -> Volume:
    import mrcfile
    try:
        with mrcfile.open(str(path), permissive=True) as m:
            if m.data is None:
                raise VolumeError(f"{path}: MRC header read but the data block is missing or truncated")
            data = np.asarray(m.data, np.float32)
            h = m.header
            axes = [int(h.maps), int(h.mapr), int(h.mapc)]  # data axes 0, 1, 2 are along these (1=x)
            vs = m.voxel_size
            spacing = [float(vs.x), float(vs.y), float(vs.z)]
            start = [int(h.nxstart), int(h.nystart), int(h.nzstart)]  # along columns, rows, sections
            origin0 = [float(h.origin.x), float(h.origin.y), float(h.origin.z)]
    except VolumeError:
        raise
    except Exception as e:
        raise VolumeError(f"{path}: cannot read as MRC/CCP4 (truncated or corrupt?): {e}") from None
    if data.ndim != 3:
        raise VolumeError(f"{path}: expected a 3-D map, got shape {data.shape}")
    if sorted(axes) != [1, 2, 3]:
        axes = [3, 2, 1]
    data = np.transpose(data, (axes.index(3), axes.index(2), axes.index(1)))
    spacing = [s if s > 0 else 1.0 for s in spacing]
    st = {axes[2]: start[0], axes[1]: start[1], axes[0]: start[2]}  # axis number → start index
    origin = [origin0[i] + st[i + 1] * spacing[i] for i in range(3)]
    return Volume(data, spacing=spacing, origin=origin, source=str(path), units="density",
                  meta={"format": "mrc", "axis_order_crs": [axes[2], axes[1], axes[0]]})


# -- VTK legacy structured points -------------------------------------------------------

_VTK_TYPES = {"unsigned_char": "u1", "char": "i1", "unsigned_short": "u2", "short": "i2",
              "unsigned_int": "u4", "int": "i4", "unsigned_long": "u8", "long": "i8",
              "float": "f4", "double": "f8"}


def _load_vtk(path: Path, **_) -> Volume:
    raw = path.read_bytes()
    pos, fields = 0, {}
    lines = []
    while True:  # header lines up to and including LOOKUP_TABLE (or SCALARS if none follows)
        end = raw.find(b"\n", pos)
        if end < 0:
            raise VolumeError(f"{path}: VTK header ends before the SCALARS/LOOKUP_TABLE line")
        line = raw[pos:end].decode("latin-1").strip()
        pos = end + 1
        if len(lines) >= 2 and not line:  # blank lines after the title carry nothing
            continue
        lines.append(line)
        if len(lines) >= 4:
            word = line.split()[0].upper()
            fields.setdefault(word, line.split()[1:])
            if word == "LOOKUP_TABLE":
                break
            if word == "SCALARS":  # LOOKUP_TABLE is optional in some writers: peek
                nxt = raw[pos:raw.find(b"\n", pos)].decode("latin-1", "replace").strip().upper()
                if not nxt.startswith("LOOKUP_TABLE"):
                    break
        if len(lines) > 50:
            raise VolumeError(f"{path}: no SCALARS/LOOKUP_TABLE line in the first 50 header lines")
    if not lines[0].startswith("# vtk DataFile"):
        raise VolumeError(f"{path}: not a VTK legacy file (first line {lines[0][:40]!r})")
    fmt = lines[2].upper()
    if fields.get("DATASET", [""])[0].upper() != "STRUCTURED_POINTS":
        raise VolumeError(f"{path}: only DATASET STRUCTURED_POINTS is supported, got {fields.get('DATASET')}")
    try:
        dims = [int(v) for v in fields["DIMENSIONS"]]
        spacing = [float(v) for v in fields.get("SPACING", fields.get("ASPECT_RATIO", [1, 1, 1]))]
        origin = [float(v) for v in fields.get("ORIGIN", [0, 0, 0])]
        sc = fields["SCALARS"]
        vtype = sc[1].lower()
        ncomp = int(sc[2]) if len(sc) > 2 else 1
    except (KeyError, ValueError, IndexError) as e:
        raise VolumeError(f"{path}: bad or missing VTK header field ({e})") from None
    if vtype not in _VTK_TYPES:
        raise VolumeError(f"{path}: unsupported VTK scalar type {vtype!r}")
    if ncomp != 1:
        raise VolumeError(f"{path}: expected 1 scalar component, got {ncomp}")
    nx, ny, nz = dims
    count = nx * ny * nz
    if "POINT_DATA" in fields and int(fields["POINT_DATA"][0]) != count:
        raise VolumeError(f"{path}: POINT_DATA {fields['POINT_DATA'][0]} != DIMENSIONS product {count}")
    if fmt == "BINARY":
        dt = np.dtype(_VTK_TYPES[vtype]).newbyteorder(">")  # legacy binary is big-endian
        need = count * dt.itemsize
        if len(raw) - pos < need:
            raise VolumeError(f"{path}: truncated: {nx}x{ny}x{nz} {vtype} values need {need} bytes after "
                              f"the {pos}-byte header, the file has {len(raw) - pos}")
        arr = np.frombuffer(raw, dtype=dt, count=count, offset=pos)
    elif fmt == "ASCII":
        arr = np.array(raw[pos:].split(), dtype=np.float64)
        if arr.size < count:
            raise VolumeError(f"{path}: truncated: {count} ASCII values expected, found {arr.size}")
        arr = arr[:count]
    else:
        raise VolumeError(f"{path}: third line must be ASCII or BINARY, got {lines[2]!r}")
    return Volume(arr.reshape(nz, ny, nx), spacing=spacing, origin=origin, source=str(path),
                  meta={"format": "vtk", "title": lines[1], "type": vtype})


# -- structure model → simulated density ------------------------------------------------

def _load_structure(path: Path, d_min: float = 2.0, rate: float = 1.5, margin: float = 5.0, **_) -> Volume:
    """Simulated electron density of a model (what the paper's protein data set was).

    The molecule is boxed in a P1 cell ``margin`` Å larger than its atoms on each side, so
    no symmetry mates are added; waters and hydrogens are removed; gemmi's
    ``DensityCalculatorX`` (X-ray form factors) puts the density on a grid at resolution
    ``d_min`` Å oversampled by ``rate``.
    """
    import gemmi
    try:
        st = gemmi.read_structure(str(path))
    except Exception as e:
        raise VolumeError(f"{path}: cannot read the structure: {e}") from None
    if len(st) == 0:
        raise VolumeError(f"{path}: the structure has no models")
    st.remove_waters()
    st.remove_hydrogens()
    xyz = np.array([a.pos.tolist() for ch in st[0] for r in ch for a in r])
    if len(xyz) == 0:
        raise VolumeError(f"{path}: no atoms left after removing waters and hydrogens (truncated?)")
    mn = xyz.min(0) - margin
    st[0].transform_pos_and_adp(gemmi.Transform(gemmi.Mat33(), gemmi.Vec3(*(-mn))))
    st.cell = gemmi.UnitCell(*(xyz.max(0) + margin - mn), 90, 90, 90)
    st.spacegroup_hm = "P 1"
    dc = gemmi.DensityCalculatorX()
    dc.d_min, dc.rate = float(d_min), float(rate)
    dc.grid.setup_from(st)
    dc.put_model_density_on_grid(st[0])
    rho = np.array(dc.grid, copy=True)  # [x, y, z]
    g = dc.grid
    return Volume(np.transpose(rho, (2, 1, 0)), spacing=(g.spacing[0], g.spacing[1], g.spacing[2]),
                  origin=tuple(mn), source=str(path), units="e/A^3",
                  meta={"format": "structure", "atoms": int(len(xyz)), "d_min": d_min, "rate": rate})


_BY_SUFFIX = [
    ((".nhdr", ".nrrd"), "nrrd"),
    ((".json",), "json"),
    ((".raw",), "raw"),
    ((".nii", ".nii.gz"), "nifti"),
    ((".dcm", ".dicom"), "dicom"),
    ((".mrc", ".map", ".ccp4", ".mrcs"), "mrc"),
    ((".vtk",), "vtk"),
    ((".pdb", ".ent", ".cif", ".mmcif", ".pdb.gz", ".ent.gz", ".cif.gz", ".mmcif.gz"), "structure"),
]

LOADERS = {"nrrd": _load_nrrd, "json": _load_json, "raw": _load_raw, "nifti": _load_nifti,
           "dicom": _load_dicom, "mrc": _load_mrc, "vtk": _load_vtk, "structure": _load_structure}
