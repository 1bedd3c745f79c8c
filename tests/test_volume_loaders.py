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


@pytest.mark.data
def test_abdomen_ct_nifti(shared_data, manifest):
    m = manifest["ct_abdomen_pelvis_totalseg/example_ct.nii.gz"]
    v = load_volume(shared_data / "ct_abdomen_pelvis_totalseg" / "example_ct.nii.gz")
    assert v.shape == tuple(m["shape_xyz"][::-1]) and v.spacing == (3.0, 3.0, 3.0)
    assert v.value_range == tuple(m["value_range"])
    assert v.origin == pytest.approx((-177.956, 11.319, 94.302), abs=1e-3)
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


@pytest.mark.data
def test_structures_become_densities(shared_data):
    v = load_volume(shared_data / "protein_density" / "3GQP.pdb")
    assert v.shape == (120, 120, 120) and max(v.spacing) < 0.7 and min(v.spacing) > 0.55  # README recipe
    assert v.meta["atoms"] == 4576 and v.value_range[1] == pytest.approx(7.85, abs=0.01)
    assert abs(np.mean(v.data > 0.5) - 0.052) < 0.003
    lyz = load_volume(shared_data / "protein_density" / "2LYZ.pdb")
    assert lyz.value_range[0] >= 0 and lyz.value_range[1] > 1 and lyz.units == "e/A^3"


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
                                                 "endian": "big", "spacing": [0.5, 1, 2], "units": "HU"}))
    for p in (tmp_path / "b.json", tmp_path / "b.raw"):  # the .raw finds its same-stem header
        v = load_volume(p)
        np.testing.assert_array_equal(v.data, a)
        assert v.spacing == (0.5, 1.0, 2.0) and v.units == "HU"
    a.astype("<i2").tofile(tmp_path / "x_7x6x5_i16le.raw")
    np.testing.assert_array_equal(load_volume(tmp_path / "x_7x6x5_i16le.raw").data, a)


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
    assert v.spacing == pytest.approx((0.7, 0.7, 3.0)) and v.origin == (1.0, 2.0, 3.0)


def test_nifti_round_trip(tmp_path):
    import nibabel as nib
    a = _vol(seed=2)  # [z, y, x]
    img = nib.Nifti1Image(np.transpose(a, (2, 1, 0)), np.diag([1.5, 2.0, 3.0, 1.0]))
    img.header.set_slope_inter(0.5, -10)
    nib.save(img, tmp_path / "v.nii.gz")
    v = load_volume(tmp_path / "v.nii.gz")
    assert v.spacing == (1.5, 2.0, 3.0)
    np.testing.assert_allclose(v.data, a * 0.5 - 10)


def _write_dicom_series(folder, a, spacing, intercept=-1024.0, shuffle=True):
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
        ds.ImagePositionPatient = [0.0, 0.0, float(k * spacing[2])]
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
    _write_dicom_series(tmp_path, a, (0.6, 0.7, 2.5))
    for p in (tmp_path, tmp_path / "slice000.dcm"):
        v = load_volume(p)
        np.testing.assert_array_equal(v.data, a)  # sorted by position, not by file name
        assert v.spacing == pytest.approx((0.6, 0.7, 2.5)) and v.units == "HU"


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
    np.testing.assert_array_equal(load_volume(tmp_path / "p.mrc").data, a)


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
    a = (np.random.default_rng(6).random((10, 11, 12)) * 255).astype(np.int16)
    _write_vtk(tmp_path / "p.vtk", a, (1, 1, 1))
    s = dg.system("protein", data=str(tmp_path / "p.vtk"), width=32, height=32)
    assert s.map(s.space.sample(3, rng=0)).shape == (3, 24)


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
