"""terrain_model.tiff: the project's own TIFF writer (Debian's Blender has no OpenImageIO
module); OpenImageIO (libtiff) reads back exactly the pixels written."""

import numpy as np
import pytest

from rtc_terrain.terrain_model import tiff


@pytest.mark.parametrize("dtype", [np.uint16, np.float32])
@pytest.mark.parametrize("shape", [(7, 11, 3), (7, 11, 1), (7, 11)])
def test_written_pixels_read_back_exactly(tmp_path, monkeypatch, dtype, shape):
    oiio = pytest.importorskip("OpenImageIO")
    monkeypatch.setattr(tiff, "_BLOCK_BYTES", 100)          # several row blocks
    rng = np.random.default_rng(1)
    px = (rng.integers(0, 65536, shape) if dtype == np.uint16
          else rng.normal(size=shape) * 1e3).astype(dtype)
    tiff.write_tiff(tmp_path / "t.tif", px)
    buf = oiio.ImageBuf(str(tmp_path / "t.tif"))
    spec = buf.spec()
    channels = shape[2] if len(shape) == 3 else 1
    assert (spec.width, spec.height, spec.nchannels) == (11, 7, channels)
    back = np.asarray(buf.get_pixels("uint16" if dtype == np.uint16 else "float"))
    np.testing.assert_array_equal(back.reshape(px.shape), px)


@pytest.mark.parametrize("bad", [np.zeros((4, 4, 2), np.float32), np.zeros((4, 4), np.float64),
                                 np.zeros(5, np.uint16)])
def test_rejects_what_it_cannot_write(tmp_path, bad):
    with pytest.raises(ValueError, match="expected"):
        tiff.write_tiff(tmp_path / "t.tif", bad)
    assert not (tmp_path / "t.tif").exists()
