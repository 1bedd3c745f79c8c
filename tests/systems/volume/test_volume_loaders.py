"""Volume loaders: the real files in ../shared/data, round trips of files written here, bad files."""
from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

import designgallery as dg
from designgallery.systems.volume import VolumeError, load_volume, loader_for

# -- the real files ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def manifest(shared_data):
    return json.loads((shared_data / "manifest.json").read_text())


@pytest.mark.data
def test_iron_protein_in_three_forms(shared_data, manifest):
    d = shared_data / "protein_density"
    ref = np.fromfile(d / "ironProt_68x68x68_u8.raw", np.uint8).reshape(68, 68, 68)  # [z, y, x] per README
    for name in ("ironProt.vtk", "ironProt.nhdr", "ironProt_68x68x68_u8.raw"):
        v = load_volume(d / name)
        assert v.shape == tuple(manifest["protein_density/ironProt_68x68x68_u8.raw"]["shape_zyx"])
        assert v.spacing == (1.0, 1.0, 1.0) and v.value_range == (0.0, 255.0)
        np.testing.assert_array_equal(v.data, ref)
        assert abs(v.data.mean() - 13.1) < 0.05 and np.count_nonzero(v.data == 0) == 207_733


@pytest.mark.data
def test_head_ct_nhdr(shared_data, manifest):
    m = manifest["ct_head_vtk_headsq/headsq_64x64x93_i16le.raw"]
    v = load_volume(shared_data / "ct_head_vtk_headsq" / "headsq.nhdr")
    assert v.shape == tuple(m["shape_zyx"]) and v.spacing == pytest.approx(tuple(m["spacing_mm_xyz"]))
    assert v.value_range == tuple(m["value_range"])
    raw = np.fromfile(shared_data / "ct_head_vtk_headsq" / "headsq_64x64x93_i16le.raw", "<i2").reshape(93, 64, 64)
    np.testing.assert_array_equal(v.data, raw)
    r = load_volume(shared_data / "ct_head_vtk_headsq" / "headsq_64x64x93_i16le.raw")  # finds headsq.nhdr
    assert r.spacing == v.spacing and r.source.endswith("headsq.nhdr")
    ct = dg.system("ct", data=str(shared_data / "ct_head_vtk_headsq" / "headsq.nhdr"))
    assert ct._offset(v) == -1024.0  # stored as CT number + 1024 (README §2c)


def _nifti1_from_bytes(path):
    """Voxels ``[z, y, x]``, pixdim and sform translation of a gzipped NIfTI-1 file, read
    from its bytes per the NIfTI-1 header layout (no nibabel): sizeof_hdr at 0, dim at 40,
    datatype at 70, pixdim at 76, vox_offset at 108, scl_slope/inter at 112, srow_x/y/z at 280."""
    b = gzip.decompress(path.read_bytes())
    assert np.frombuffer(b, "<i4", 1, 0)[0] == 348  # little-endian NIfTI-1
    dim = np.frombuffer(b, "<i2", 8, 40)
    assert dim[0] == 3 and np.frombuffer(b, "<i2", 1, 70)[0] == 8  # 3-D, DT_INT32
    slope, inter = np.frombuffer(b, "<f4", 2, 112)
    assert slope in (0.0, 1.0) or np.isnan(slope)  # README: no scl scaling
    nx, ny, nz = (int(d) for d in dim[1:4])
    off = int(np.frombuffer(b, "<f4", 1, 108)[0])
    data = np.frombuffer(b, "<i4", nx * ny * nz, off).reshape(nz, ny, nx)  # x fastest on disk
    srow = np.frombuffer(b, "<f4", 12, 280).reshape(3, 4)
    return data, tuple(float(x) for x in np.frombuffer(b, "<f4", 3, 80)), tuple(float(x) for x in srow[:, 3])


@pytest.mark.data
def test_abdomen_ct_nifti(shared_data, manifest):
    m = manifest["ct_abdomen_pelvis_totalseg/example_ct.nii.gz"]
    path = shared_data / "ct_abdomen_pelvis_totalseg" / "example_ct.nii.gz"
    v = load_volume(path)
    assert v.shape == tuple(m["shape_xyz"][::-1]) and v.spacing == (3.0, 3.0, 3.0)
    assert v.value_range == tuple(m["value_range"])
    assert v.origin == pytest.approx((-177.956, 11.319, 94.302), abs=1e-3)  # README
    raw, pixdim, translation = _nifti1_from_bytes(path)
    np.testing.assert_array_equal(v.data, raw)  # every voxel, in [z, y, x]
    assert v.spacing == pixdim and v.origin == pytest.approx(translation, abs=1e-9)
    assert v.meta["format"] == "nifti" and v.meta["dtype"] == m["dtype"]
    body = v.data[v.data > -500]  # README: fat ≈ 45.5 %, soft tissue ≈ 45.7 %, bone ≈ 3.0 % of the body
    assert abs(np.mean((body >= -200) & (body < -30)) - 0.455) < 0.01
    assert abs(np.mean(body >= 200) - 0.030) < 0.005
    assert dg.system("ct", data=str(v.source))._offset(v) == 0.0


@pytest.mark.data
def test_mrc_axis_order_against_gemmi(shared_data, manifest):
    import gemmi
    path = shared_data / "protein_density" / "EMD-3001.map"
    m = manifest["protein_density/EMD-3001.map"]
    v = load_volume(path)
    assert v.shape == (73, 25, 43)  # stored (sections 25 along y, rows 43 along x, columns 73 along z)
    assert v.spacing == pytest.approx(tuple(m["voxel_A"]), rel=1e-6)
    assert v.value_range == pytest.approx((-0.368, 0.722), abs=1e-3)
    g = gemmi.read_ccp4_map(str(path))
    g.setup(float("nan"), gemmi.MapSetup.ReorderOnly)  # gemmi's own reordering to [x, y, z]
    np.testing.assert_array_equal(v.data, np.transpose(np.array(g.grid, copy=False), (2, 1, 0)))
    # nxstart, nystart, nzstart = 0, -21, -12 along columns (z), rows (x), sections (y)
    assert v.origin == pytest.approx((-21 * m["voxel_A"][0], -12 * m["voxel_A"][1], 0.0), rel=1e-5)


def _readme_density(path):
    """The simulated density of shared/data/README.md §1, its recipe run verbatim with gemmi:
    ``(rho [x, y, z], grid spacing, box corner, atoms)``."""
    import gemmi
    st = gemmi.read_structure(str(path))
    st.remove_waters()
    st.remove_hydrogens()
    xyz = np.array([a.pos.tolist() for ch in st[0] for r in ch for a in r])
    mn = xyz.min(0) - 5
    st[0].transform_pos_and_adp(gemmi.Transform(gemmi.Mat33(), gemmi.Vec3(*(-mn))))
    st.cell = gemmi.UnitCell(*(xyz.max(0) + 5 - mn), 90, 90, 90)
    st.spacegroup_hm = "P 1"
    dc = gemmi.DensityCalculatorX()
    dc.d_min = 2.0
    dc.rate = 1.5
    dc.grid.setup_from(st)
    dc.put_model_density_on_grid(st[0])
    return np.array(dc.grid, copy=True), tuple(dc.grid.spacing), tuple(mn), len(xyz)


@pytest.mark.data
@pytest.mark.parametrize("name", ["3GQP.pdb", "2LYZ.pdb"])
def test_structures_become_the_readme_density(shared_data, name):
    v = load_volume(shared_data / "protein_density" / name)
    rho, spacing, corner, atoms = _readme_density(shared_data / "protein_density" / name)
    np.testing.assert_array_equal(v.data, np.transpose(rho, (2, 1, 0)).astype(np.float32))
    assert v.spacing == pytest.approx(spacing, rel=1e-12) and v.origin == pytest.approx(corner, rel=1e-12)
    assert v.meta["atoms"] == atoms and v.units == "e/A^3"
    if name == "3GQP.pdb":  # the README's own numbers for this recipe
        assert v.shape == (120, 120, 120) and max(v.spacing) < 0.7 and min(v.spacing) > 0.55
        assert v.meta["atoms"] == 4576 and v.value_range[1] == pytest.approx(7.85, abs=0.01)
        assert abs(np.mean(v.data > 0.5) - 0.052) < 0.003


@pytest.mark.data
def test_mmcif_gives_the_same_density_as_pdb(shared_data, tmp_path):
    import gemmi
    st = gemmi.read_structure(str(shared_data / "protein_density" / "2LYZ.pdb"))
    st.setup_entities()
    st.make_mmcif_document().write_file(str(tmp_path / "2lyz.cif"))
    a = load_volume(shared_data / "protein_density" / "2LYZ.pdb")
    b = load_volume(tmp_path / "2lyz.cif")
    assert a.shape == b.shape and a.spacing == pytest.approx(b.spacing)
    np.testing.assert_allclose(a.data, b.data, atol=1e-3 * a.value_range[1])


# -- files written here -----------------------------------------------------------------

def _vol(shape=(5, 6, 7), seed=0, lo=-1000, hi=2000):
    return np.random.default_rng(seed).integers(lo, hi, shape).astype(np.int16)


def test_raw_json_and_named_raw(tmp_path):
    a = _vol()
    a.astype(">i2").tofile(tmp_path / "b.raw")
    (tmp_path / "b.json").write_text(json.dumps({"data_file": "b.raw", "sizes": [7, 6, 5], "type": "int16",
                                                 "endian": "big", "spacing": [0.5, 1, 2], "units": "HU",
                                                 "origin": [-4.0, 2.5, 9.0]}))
    for p in (tmp_path / "b.json", tmp_path / "b.raw"):  # the .raw finds its same-stem header
        v = load_volume(p)
        np.testing.assert_array_equal(v.data, a)
        assert v.spacing == (0.5, 1.0, 2.0) and v.units == "HU" and v.origin == (-4.0, 2.5, 9.0)
    a.astype("<i2").tofile(tmp_path / "x_7x6x5_i16le.raw")
    v = load_volume(tmp_path / "x_7x6x5_i16le.raw")
    np.testing.assert_array_equal(v.data, a)
    assert v.spacing == (1.0, 1.0, 1.0) and v.origin == (0.0, 0.0, 0.0)  # the name gives no geometry
    a.astype(">i2").tofile(tmp_path / "y_7x6x5_i16be.raw")
    np.testing.assert_array_equal(load_volume(tmp_path / "y_7x6x5_i16be.raw").data, a)


def test_nrrd_attached_and_detached(tmp_path):
    import nrrd
    a = _vol(seed=1)
    hdr = {"spacings": [0.8, 0.9, 2.5]}
    nrrd.write(str(tmp_path / "a.nrrd"), a, hdr, index_order="C")
    nrrd.write(str(tmp_path / "d.nhdr"), a, hdr, index_order="C", detached_header=True)
    for name in ("a.nrrd", "d.nhdr"):
        v = load_volume(tmp_path / name)
        np.testing.assert_array_equal(v.data, a)
        assert v.spacing == pytest.approx((0.8, 0.9, 2.5))
    sp = {"space": "left-posterior-superior", "space directions": np.diag([0.7, 0.7, 3.0]),
          "space origin": [1.0, 2.0, 3.0]}
    nrrd.write(str(tmp_path / "s.nrrd"), a, sp, index_order="C")
    v = load_volume(tmp_path / "s.nrrd")
    np.testing.assert_array_equal(v.data, a)
    assert v.spacing == pytest.approx((0.7, 0.7, 3.0)) and v.origin == (1.0, 2.0, 3.0)
    # the header pynrrd wrote lists sizes x fastest: the file's own order is [x, y, z]
    assert list(nrrd.read_header(str(tmp_path / "s.nrrd"))["sizes"]) == [7, 6, 5]


def test_nifti_round_trip(tmp_path):
    import nibabel as nib
    a = _vol(seed=2)  # [z, y, x]
    affine = np.diag([1.5, 2.0, 3.0, 1.0])
    affine[:3, 3] = [-20.0, 7.5, 100.0]
    img = nib.Nifti1Image(np.transpose(a, (2, 1, 0)), affine)
    img.header.set_slope_inter(0.5, -10)
    nib.save(img, tmp_path / "v.nii.gz")
    v = load_volume(tmp_path / "v.nii.gz")
    assert v.spacing == (1.5, 2.0, 3.0) and v.origin == (-20.0, 7.5, 100.0)
    np.testing.assert_array_equal(v.data, a * 0.5 - 10)  # halves of integers: exact in float32


def _write_dicom_series(folder, a, spacing, intercept=-1024.0, shuffle=True, origin=(0.0, 0.0, 0.0)):
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
    series = generate_uid()
    order = np.random.default_rng(0).permutation(len(a)) if shuffle else range(len(a))
    for n, k in enumerate(order):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID, ds.SOPInstanceUID = meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID
        ds.Modality, ds.SeriesInstanceUID, ds.InstanceNumber = "CT", series, n + 1
        ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
        ds.ImagePositionPatient = [float(origin[0]), float(origin[1]), float(origin[2] + k * spacing[2])]
        ds.PixelSpacing = [spacing[1], spacing[0]]  # row spacing (y), column spacing (x)
        ds.SliceThickness = spacing[2]
        ds.Rows, ds.Columns = a.shape[1], a.shape[2]
        ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 0
        ds.RescaleIntercept, ds.RescaleSlope = intercept, 1.0
        ds.PixelData = (a[k] - intercept).astype("<u2").tobytes()
        ds.save_as(folder / f"slice{n:03d}.dcm", enforce_file_format=True)


def test_dicom_series_round_trip(tmp_path):
    a = _vol((6, 8, 9), seed=3)
    _write_dicom_series(tmp_path, a, (0.6, 0.7, 2.5), origin=(-12.5, 30.0, -80.0))
    for p in (tmp_path, tmp_path / "slice000.dcm"):
        v = load_volume(p)
        np.testing.assert_array_equal(v.data, a)  # sorted by position, not by file name
        assert v.spacing == pytest.approx((0.6, 0.7, 2.5)) and v.units == "HU"
        assert v.origin == pytest.approx((-12.5, 30.0, -80.0))  # the first slice's position


def test_mrc_round_trip_with_permuted_axes(tmp_path):
    import mrcfile
    a = np.random.default_rng(4).normal(size=(4, 5, 6)).astype(np.float32)  # [z, y, x]
    with mrcfile.new(tmp_path / "v.mrc") as m:
        m.set_data(a)
        m.voxel_size = (0.5, 0.6, 0.7)
    v = load_volume(tmp_path / "v.mrc")
    np.testing.assert_array_equal(v.data, a)
    assert v.spacing == pytest.approx((0.5, 0.6, 0.7))
    with mrcfile.new(tmp_path / "p.mrc") as m:  # stored with columns along y, rows along z, sections along x
        m.set_data(np.ascontiguousarray(np.transpose(a, (2, 0, 1))))  # [x, z, y]
        m.header.mapc, m.header.mapr, m.header.maps = 2, 3, 1
        # sampling and voxel size are per crystallographic axis X, Y, Z, whatever the storage order
        m.header.mx, m.header.my, m.header.mz = 6, 5, 4
        m.voxel_size = (0.5, 0.6, 0.7)
    p = load_volume(tmp_path / "p.mrc")
    np.testing.assert_array_equal(p.data, a)
    assert p.spacing == pytest.approx((0.5, 0.6, 0.7))


def _write_vtk(path, a, spacing, binary=True, word="SPACING"):
    nz, ny, nx = a.shape
    head = (f"# vtk DataFile Version 3.0\nwritten by a test\n{'BINARY' if binary else 'ASCII'}\n"
            f"DATASET STRUCTURED_POINTS\nDIMENSIONS {nx} {ny} {nz}\n{word} {spacing[0]} {spacing[1]} {spacing[2]}\n"
            f"ORIGIN 1 2 3\nPOINT_DATA {a.size}\nSCALARS density short 1\nLOOKUP_TABLE default\n").encode()
    body = a.astype(">i2").tobytes() if binary else (" ".join(map(str, a.ravel())) + "\n").encode()
    path.write_bytes(head + body)


def test_vtk_binary_and_ascii(tmp_path):
    a = _vol(seed=5)
    _write_vtk(tmp_path / "b.vtk", a, (0.5, 1.0, 1.5))
    _write_vtk(tmp_path / "a.vtk", a, (0.5, 1.0, 1.5), binary=False, word="ASPECT_RATIO")
    for name in ("b.vtk", "a.vtk"):
        v = load_volume(tmp_path / name)
        np.testing.assert_array_equal(v.data, a)
        assert v.spacing == (0.5, 1.0, 1.5) and v.origin == (1.0, 2.0, 3.0)


def test_system_on_any_supported_file(tmp_path):
    import nrrd
    a = (np.random.default_rng(6).random((10, 11, 12)) * 255).astype(np.int16)
    _write_vtk(tmp_path / "p.vtk", a, (1, 1, 1))
    nrrd.write(str(tmp_path / "p.nrrd"), a, {"spacings": [1.0, 1.0, 1.0]}, index_order="C")
    a.astype("<i2").tofile(tmp_path / "p_12x11x10_i16le.raw")   # the reference: bare bytes
    X = dg.system("protein", data=str(tmp_path / "p.vtk"), width=32, height=32).space.sample(3, rng=0)
    maps = {}
    for name in ("p.vtk", "p.nrrd", "p_12x11x10_i16le.raw"):
        s = dg.system("protein", data=str(tmp_path / name), width=32, height=32)
        np.testing.assert_array_equal(load_volume(tmp_path / name).data, a)
        maps[name] = s.map(X)
    assert maps["p.vtk"].shape == (3, len(s.output_names))
    np.testing.assert_array_equal(maps["p.vtk"], maps["p_12x11x10_i16le.raw"])
    np.testing.assert_array_equal(maps["p.nrrd"], maps["p_12x11x10_i16le.raw"])
    assert not np.allclose(maps["p.vtk"][0], maps["p.vtk"][1])  # the mapping does depend on the input


# -- bad files --------------------------------------------------------------------------

def test_truncated_and_bad_files_name_the_file(tmp_path):
    a = _vol(seed=7)
    _write_vtk(tmp_path / "t.vtk", a, (1, 1, 1))
    raw = (tmp_path / "t.vtk").read_bytes()
    (tmp_path / "t.vtk").write_bytes(raw[:-10])
    with pytest.raises(VolumeError, match=r"t\.vtk.*truncated"):
        load_volume(tmp_path / "t.vtk")
    a.astype("<i2").tofile(tmp_path / "r.raw")
    (tmp_path / "r.json").write_text(json.dumps({"data_file": "r.raw", "sizes": [7, 6, 6], "type": "int16"}))
    with pytest.raises(VolumeError, match=r"r\.raw: truncated"):
        load_volume(tmp_path / "r.json")
    (tmp_path / "h.nhdr").write_text("NRRD0004\ntype: short\ndimension: 3\nsizes: 7 6 9\nencoding: raw\n"
                                     "endian: little\ndata file: r.raw\n")
    with pytest.raises(VolumeError, match=r"r\.raw: truncated"):
        load_volume(tmp_path / "h.nhdr")
    import nibabel as nib
    nib.save(nib.Nifti1Image(a.astype(np.int32), np.eye(4)), tmp_path / "n.nii.gz")
    blob = gzip.decompress((tmp_path / "n.nii.gz").read_bytes())
    (tmp_path / "n.nii").write_bytes(blob[: len(blob) // 2])
    with pytest.raises(VolumeError, match=r"n\.nii"):
        load_volume(tmp_path / "n.nii")
    import mrcfile
    with mrcfile.new(tmp_path / "m.mrc") as m:
        m.set_data(a.astype(np.float32))
    (tmp_path / "m.mrc").write_bytes((tmp_path / "m.mrc").read_bytes()[:1100])
    with pytest.raises(VolumeError, match=r"m\.mrc"):
        load_volume(tmp_path / "m.mrc")
    (tmp_path / "e.pdb").write_text("HEADER    NOTHING\nEND\n")
    with pytest.raises(VolumeError, match=r"e\.pdb"):
        load_volume(tmp_path / "e.pdb")
    with pytest.raises(VolumeError, match="unknown volume format"):
        loader_for(tmp_path / "x.png")
    with pytest.raises(VolumeError, match="no such file"):
        load_volume(tmp_path / "missing.nrrd")
    (tmp_path / "j.json").write_text(json.dumps({"data_file": "r.raw", "type": "int16"}))
    with pytest.raises(VolumeError, match="sizes"):
        load_volume(tmp_path / "j.json")
