"""sRGB previews: the transfer function against colour-science, and no heavy imports on the render path."""

import subprocess
import sys
import warnings

import numpy as np

from raster.output.preview import srgb_encode


def test_srgb_encoding_equals_colour_sciences_on_the_whole_range():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    v = np.concatenate([np.linspace(0, 0.01, 1001), np.linspace(0.01, 1, 10001)])
    expected = colour.cctf_encoding(v, function="sRGB")
    assert np.abs(srgb_encode(v) - expected).max() <= 1e-12


def test_rendering_and_writing_a_preview_imports_neither_colour_science_nor_matplotlib_nor_mitsuba(tmp_path):
    code = ("import sys, raster; s = raster.load_scene('scenes/cornell.toml').with_size((16, 12)); "
            "img = raster.render(s); raster.write_exr(sys.argv[1] + '/a.exr', img); "
            "raster.write_png(sys.argv[1] + '/a.png', img.rgb); "
            "print(sorted(m for m in ('colour', 'matplotlib', 'mitsuba', 'drjit') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_an_image_shows_itself_in_a_notebook_as_its_srgb_preview():
    import imageio.v3 as iio

    import raster
    from raster.output.preview import to_srgb8

    img = raster.render(raster.load_scene("scenes/cornell.toml").with_size((24, 16)))
    png = img._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.array_equal(iio.imread(png, extension=".png"), to_srgb8(img.rgb))
