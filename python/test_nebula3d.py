"""Tests of the Python module (issue #15): render, project and reconstruct
equal the CLI's, the arrays' layout, and ValueError for bad arrays.

Run by CTest (tests/CMakeLists.txt) with PYTHONPATH=build/python and
NEB_EXE=the nebula3d program; `scripts/test` runs CTest.
"""
import json
import os
import subprocess

import numpy as np
import pytest

import nebula3d

EXE = os.environ.get("NEB_EXE", "nebula3d")


def cli(*args):
    subprocess.run([EXE, *map(str, args)], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def rel(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300)


@pytest.fixture
def phantom(tmp_path):
    path = tmp_path / "ml.nrrd"
    cli("phantom", "marschner-lobb", "--size", 18, "-o", path)
    return path


def blob(h=40, w=48):
    r, c = np.mgrid[0:h, 0:w]
    return (np.exp(-((c - w / 2) ** 2 / 60.0 + (r - h / 2) ** 2 / 30.0)) + 0.02).astype(np.float32)


def test_volume_layout_is_z_y_x(tmp_path):
    v = np.zeros((5, 4, 3), np.float32)  # nz=5, ny=4, nx=3
    v[1, 2, 0] = 7  # voxel x=0, y=2, z=1
    nebula3d.write_volume(str(tmp_path / "v.nrrd"), v, voxel_size=0.5)
    back, meta = nebula3d.read_volume(str(tmp_path / "v.nrrd"), with_metadata=True)
    assert back.shape == (5, 4, 3) and back.dtype == np.float32
    assert meta["voxel_size"] == 0.5
    np.testing.assert_array_equal(back, v)
    text = (tmp_path / "v.nrrd").read_bytes()
    assert b"sizes: 3 4 5" in text
    raw = np.frombuffer(text[text.index(b"\n\n") + 2:], "<f4")
    assert raw[0 + 3 * (2 + 4 * 1)] == 7  # x fastest on disk


@pytest.mark.parametrize("ext", [".nrrd", ".fits", ".vti", ".rawvolume"])
def test_write_read_each_format(tmp_path, ext):
    v = np.random.default_rng(1).random((6, 5, 4), dtype=np.float32) + 0.1
    p = str(tmp_path / ("v" + ext))
    nebula3d.write_volume(p, v)
    np.testing.assert_array_equal(nebula3d.read_volume(p), v)


def test_render_equals_cli(tmp_path, phantom):
    v = nebula3d.read_volume(str(phantom))
    for opts in [dict(), dict(azimuth=30, elevation=20, size=(40, 32)),
                 dict(azimuth=-50, perspective=True, absorption=0.1, size=(36, 36), fov=50),
                 dict(fisheye=True, distance=0, size=(32, 32))]:
        args = []
        for k, val in opts.items():
            if val is True:
                args.append("--" + k)
            elif k == "size":
                args += ["--size", f"{val[0]}x{val[1]}"]
            else:
                args += ["--" + k, val]
        out = tmp_path / "r.fits"
        cli("render", phantom, "-o", out, *args)
        ref = nebula3d.read_image(str(out))
        img = nebula3d.render(v, **opts)
        assert img.shape == ref.shape
        assert rel(img, ref) < 1e-5, opts


def test_project_equals_cli_and_backproject_is_its_transpose(tmp_path, phantom):
    v = nebula3d.read_volume(str(phantom))
    views = nebula3d.symmetry_views("axial", views=5, size=18, axis_angle=20, seed=3)
    doc = {"volume": {"size": [18, 18, 18], "voxel_size": 1.0},
           "views": [dict(view, image=f"p{k}.fits") for k, view in enumerate(views)]}
    (tmp_path / "views.json").write_text(json.dumps(doc))
    cli("project", phantom, "--views-file", tmp_path / "views.json", "--out-dir", tmp_path / "proj")
    images = nebula3d.project(v, views)
    assert len(images) == 5
    for k, img in enumerate(images):
        ref = nebula3d.read_image(str(tmp_path / "proj" / f"p{k}.fits"))
        assert img.shape == (18, 18)
        assert rel(img, ref) < 1e-6
    # <A x, y> = <x, Aᵀ y>
    rng = np.random.default_rng(4)
    ys = [rng.random(im.shape, dtype=np.float32) for im in images]
    aty = nebula3d.backproject(ys, views, v.shape)
    lhs = sum(float(np.vdot(a.astype(np.float64), y)) for a, y in zip(images, ys))
    rhs = float(np.vdot(v.astype(np.float64), aty))
    assert abs(lhs / rhs - 1) < 1e-5
    volume, read = nebula3d.read_views(str(tmp_path / "views.json"))
    assert volume["size"] == [18, 18, 18] and len(read) == 5
    assert read[0]["constraint"] is True


def test_reconstruct_from_numpy_equals_cli_on_fits(tmp_path, monkeypatch):
    img = blob()
    nebula3d.write_image(str(tmp_path / "in.fits"), img)
    opts = dict(size=16, views=8, iterations=2, axis_angle=10, seed=5)
    cli("reconstruct", tmp_path / "in.fits", "-o", tmp_path / "cli.nrrd", "-q",
        *[x for k, val in opts.items() for x in ("--" + k.replace("_", "-"), val)])
    ref, ref_meta = nebula3d.read_volume(str(tmp_path / "cli.nrrd"), with_metadata=True)
    # In memory (issue #24): no file anywhere, neither in TMPDIR nor here.
    scratch, here = tmp_path / "tmp", tmp_path / "cwd"
    scratch.mkdir()
    here.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    monkeypatch.chdir(here)
    calls = []
    got, meta = nebula3d.reconstruct(img, progress=lambda what, done, total: calls.append((what, done, total)),
                                     with_metadata=True, **opts)
    assert list(scratch.iterdir()) == [] and list(here.iterdir()) == []
    assert got.shape == (16, 16, 16)
    assert rel(got, ref) < 1e-6
    assert calls and calls[-1][1] == calls[-1][2]
    assert meta["size"] == 16
    for key in ("nebula3d_input_box", "nebula3d_axis_angle", "nebula3d_centre", "nebula3d_nebula_radius"):
        assert meta["keys"][key] == ref_meta["keys"][key], key
    # The record: the input box, centre and axis parsed from the keys, the
    # levels, a residual per channel, the timers; no WCS for an array.
    assert meta["input_box"] == [int(x) for x in ref_meta["keys"]["nebula3d_input_box"].split()]
    assert meta["centre"] == tuple(float(x) for x in ref_meta["keys"]["nebula3d_centre"].split())
    assert meta["axis_angle"] == pytest.approx(10.0)
    assert meta["levels"] == [16] and len(meta["residuals"]) == 1 and 0 <= meta["residuals"][0] < 0.1
    assert meta["timers"]["solve"] > 0 and meta["wcs"] == []
    # Options: the library's table. True and False set a flag; unknown
    # options and bad values are ValueErrors naming them.
    nebula3d.reconstruct(img, size=12, views=4, keep_stars=True, crop="none", linear=False)
    with pytest.raises(ValueError, match="no option 'no_such'"):
        nebula3d.reconstruct(img, size=12, no_such=3)
    with pytest.raises(ValueError, match="--size"):
        nebula3d.reconstruct(img, size=0)
    with pytest.raises(ValueError, match="--views must be an integer"):
        nebula3d.reconstruct(img, size=12, views="many")
    with pytest.raises(ValueError, match="no output="):
        nebula3d.reconstruct(img, size=12, output="x.nrrd")


def fits_with_wcs(path, data):
    """A FITS image written by hand (rows in FITS order, bottom first) with a
    TAN WCS, and an object shaped as an astropy HDU of it (.data, .header.cards
    with .image), so that the test needs no astropy."""
    cards = ["SIMPLE  =                    T", "BITPIX  =                  -32", "NAXIS   =                    2",
             f"NAXIS1  = {data.shape[1]:20d}", f"NAXIS2  = {data.shape[0]:20d}",
             "CTYPE1  = 'RA---TAN'", "CTYPE2  = 'DEC--TAN'", "CRPIX1  =                 24.5",
             "CRPIX2  =                 20.5", "CRVAL1  =              283.396", "CRVAL2  =               33.029",
             "CDELT1  =            -0.000277", "CDELT2  =             0.000277", "OBJECT  = 'test'"]
    header = "".join(c.ljust(80) for c in cards + ["END"])
    header += " " * (-len(header) % 2880)
    body = data.astype(">f4").tobytes()
    body += b"\0" * (-len(body) % 2880)
    path.write_bytes(header.encode() + body)

    class Card:
        def __init__(self, image):
            self.image = image.ljust(80)

    class Header:
        pass

    class HDU:
        pass
    hdu = HDU()
    hdu.data, hdu.header = data, Header()
    hdu.header.cards = [Card(c) for c in cards]
    return hdu


def test_fits_path_and_hdu_keep_their_wcs(tmp_path):
    # issue #24: a FITS path, or an astropy HDU, keeps its WCS in the record:
    # the cards resampled to the volume (CRPIX moved into the box and scaled),
    # the same from both, and the same volume.
    data = np.flipud(blob())  # FITS rows go up
    data[0, 0] = np.nan  # a blank pixel: masked from the file, and from the HDU alike
    hdu = fits_with_wcs(tmp_path / "wcs.fits", data)
    opts = dict(size=16, views=8, iterations=1, seed=3)
    from_path, meta_path = nebula3d.reconstruct(str(tmp_path / "wcs.fits"), with_metadata=True, **opts)
    from_hdu, meta_hdu = nebula3d.reconstruct(hdu, with_metadata=True, **opts)
    assert rel(from_hdu, from_path) < 1e-6
    wcs = {c[:8].strip(): c for c in meta_path["wcs"]}
    assert set(wcs) >= {"CTYPE1", "CTYPE2", "CRPIX1", "CRPIX2", "CRVAL1", "CDELT1"} and "OBJECT" not in wcs
    assert meta_hdu["wcs"] == meta_path["wcs"]
    x0 = meta_path["input_box"][0]
    scale = (meta_path["input_box"][2] - x0) / 16
    crpix1 = float(wcs["CRPIX1"].split("=")[1].split("/")[0])
    assert crpix1 == pytest.approx((24.5 - x0 - 0.5) / scale + 0.5, abs=1e-3)
    assert float(wcs["CDELT1"].split("=")[1].split("/")[0]) == pytest.approx(-0.000277 * scale, rel=1e-4)


def test_reconstruction_steps_through_the_levels():
    # nebula3d.Reconstruction (issue #24): a notebook steps the run level by
    # level; its result is reconstruct's, bit for bit.
    img = blob()
    opts = dict(size=32, solve_size=16, views=8, iterations=2, keep_stars=True)
    rec = nebula3d.Reconstruction(img, **opts)
    assert rec.steps == 2 and rec.steps_done == 0 and not rec.done
    first = rec.step()
    assert first["stage"] == "fista" and first["level_size"] == 16 and first["iterations"] == 2
    assert rec.iterate().shape == (16, 16, 16)
    second = rec.step()
    assert second["stage"] == "hold" and second["level_size"] == 32 and 0 <= second["constraint_residual"] < 0.05
    assert rec.done and rec.iterate().shape == (32, 32, 32)
    with pytest.raises(ValueError, match="no step left"):
        rec.step()
    volume, meta = rec.finish()
    alone = nebula3d.reconstruct(img, **opts)
    assert np.array_equal(volume, alone)
    assert meta["levels"] == [32, 16] and meta["size"] == 32
    assert np.array_equal(rec.finish()[0], volume)  # finish() again gives the same


def test_compare_equals_the_cli_json(tmp_path):
    # The scoring lives in the library (issue #24): Python's compare gives
    # the document `compare --json` writes, and the sheet it shows.
    nebula3d.write_image(str(tmp_path / "in.png"), blob())
    cli("reconstruct", tmp_path / "in.png", "-o", tmp_path / "v.nrrd", "-q", "--size", 16, "--views", 8,
        "--iterations", 3)
    cli("compare", tmp_path / "in.png", tmp_path / "v.nrrd", "-o", tmp_path / "sheet.png", "--json", tmp_path / "c.json")
    with open(tmp_path / "c.json") as f:
        ref = json.load(f)
    got = nebula3d.compare(str(tmp_path / "in.png"), str(tmp_path / "v.nrrd"), sheet=True)
    sheet = got.pop("sheet")
    assert got == ref
    assert sheet.shape == (16, 5 * 16, 3) or sheet.shape == (16, 5 * 16)
    assert 0 < ref["detail"] and len(ref["novel_views"]) == 3
    with pytest.raises(ValueError, match="tile"):
        nebula3d.compare(str(tmp_path / "in.png"), str(tmp_path / "v.nrrd"), tile=-1)


def test_bad_arrays_raise_value_error():
    good = blob(12, 12)
    v = np.ones((8, 8, 8), np.float32)
    for bad, match in [(np.ones(5, np.float32), "dimensions"), (np.ones((2, 2, 2, 2, 2)), "dimensions"),
                       (np.zeros((0, 4), np.float32), "empty"), (np.full((4, 4), np.nan), "NaN"),
                       (np.full((4, 4), np.inf), "NaN or infinity"), (np.ones((4, 4, 2)), "channels"),
                       (np.array([["a", "b"]]), "numeric")]:
        with pytest.raises(ValueError, match=match):
            nebula3d.reconstruct(bad, size=8)
    with pytest.raises(ValueError, match="dimensions"):
        nebula3d.render(np.ones((4, 4), np.float32))
    with pytest.raises(ValueError, match="NaN"):
        bad_v = v.copy()
        bad_v[1, 2, 3] = np.nan
        nebula3d.render(bad_v)
    with pytest.raises(ValueError, match="voxel_size"):
        nebula3d.render(v, voxel_size=0)
    with pytest.raises(ValueError, match="backend"):
        nebula3d.render(v, backend="gpu")
    with pytest.raises(ValueError):
        nebula3d.project(v, [{"direction": [0, 0, 0]}])
    # Other dtypes are converted, non-contiguous arrays copied: same answers.
    as_int = (v * 3).astype(np.int32)
    np.testing.assert_allclose(nebula3d.render(as_int), nebula3d.render(v * 3), rtol=1e-6)
    wide = np.ones((8, 8, 16), np.float64)
    np.testing.assert_allclose(nebula3d.render(wide[:, :, ::2]), nebula3d.render(v), rtol=1e-6)
    assert nebula3d.render(good[None].repeat(4, 0)).shape == (12, 12)


def test_mask_keyword_masks_a_disc():
    # mask="X,Y,R" is reconstruct --mask: a bright blob beside the nebula,
    # masked, leaves the volume as the nebula alone would (Cli.MaskedDiscsGetNoWeight).
    y, x = np.mgrid[:48, :64]
    nebula = 0.5 * np.exp(-((x - 32) ** 2 + (y - 24) ** 2) / (2 * 7.0 ** 2))
    spot = 0.4 * np.exp(-((x - 42) ** 2 + (y - 16) ** 2) / (2 * 2.5 ** 2))
    common = dict(symmetry="spherical", size=24, views=8, iterations=2, crop="none", quiet=True)
    plain = nebula3d.reconstruct(nebula.astype(np.float32), **common)
    spotted = nebula3d.reconstruct((nebula + spot).astype(np.float32), **common)
    masked = nebula3d.reconstruct((nebula + spot).astype(np.float32), mask="42,16,7", **common)
    assert spotted.sum() > 1.05 * plain.sum()
    assert abs(masked.sum() / plain.sum() - 1) < 0.03
    with pytest.raises(ValueError, match="--mask must be X,Y,R"):
        nebula3d.reconstruct(nebula.astype(np.float32), mask="42,16", **common)


def test_missing_file_raises_value_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        nebula3d.read_volume(str(tmp_path / "nothing.nrrd"))
    with pytest.raises(ValueError):
        nebula3d.read_image(str(tmp_path / "nothing.png"))


def test_info_lists_the_cpu():
    assert "cpu: " in nebula3d.info()


def test_the_gil_is_released_while_computing():
    # While one thread reconstructs, this one keeps counting. With the GIL held
    # for the calls it would count only between them (a switch interval, 5 ms,
    # each), a few per cent of the time at most.
    import threading
    import time
    t0, rate_count = time.perf_counter(), 0
    while time.perf_counter() - t0 < 0.05:
        rate_count += 1
    rate = rate_count / 0.05  # counts per second alone
    img = blob()
    done = threading.Event()
    def work():  # calls until half a second has gone, however fast the machine
        start = time.perf_counter()
        while time.perf_counter() - start < 0.5:
            nebula3d.reconstruct(img, size=40, views=32, iterations=2)
        done.set()

    worker = threading.Thread(target=work)
    counted = 0
    t0 = time.perf_counter()
    worker.start()
    while worker.is_alive():
        time.perf_counter()
        counted += 1
    elapsed = time.perf_counter() - t0
    assert done.is_set()
    assert counted > 0.1 * rate * elapsed, (counted, rate, elapsed)


def test_two_threads_reconstruct_at_once():
    # Each run reports to its own callback and gives the answer it gives alone.
    import threading
    img_a, img_b = blob(), blob(36, 44)
    ref_a = nebula3d.reconstruct(img_a, size=20, views=8)
    ref_b = nebula3d.reconstruct(img_b, size=20, views=8)
    out, calls = {}, {"a": [], "b": []}

    def run(name, img):
        out[name] = nebula3d.reconstruct(img, size=20, views=8,
                                         progress=lambda what, done, total: calls[name].append(done))

    threads = [threading.Thread(target=run, args=("a", img_a)), threading.Thread(target=run, args=("b", img_b))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    np.testing.assert_array_equal(out["a"], ref_a)
    np.testing.assert_array_equal(out["b"], ref_b)
    assert calls["a"] and calls["b"]
    assert calls["a"] == sorted(calls["a"]) and calls["b"] == sorted(calls["b"])
