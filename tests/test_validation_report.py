"""The comparison report: the verdict first, every check beside its threshold, images at a
whole scale with colour bars and legends, EXRs and metrics.json in the folder, extra
sections; ``validation compare`` with its progress lines; and the page in a headless
browser."""

import dataclasses
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import raster
import validation
from raster import SceneError
from validation import THRESHOLDS
from validation.cli import main
from validation import Section
from validation.figures import delta_e
from validation.plots import falloff_figure
from validation.report import FAIL_COLOUR, PASS_COLOUR

SCENE_DIR = Path(__file__).resolve().parent.parent / "scenes"
SIZE = (64, 47)
FALSE_COLOUR = re.compile(r"(difference|relative_error|delta_e|visibility|shadow_\w+|falloff_lines)\.png")


def dimmer_tall_box(scene):
    """The scene with the tall box's material 10 % darker (k_a follows k_d): a wrong raster."""
    return scene.replace(objects=[o.with_material(raster.Material("dim", kd=o.material.kd * 0.9))
                                  if o.name == "tall box" else o for o in scene.objects])


@pytest.fixture(scope="module")
def cornell():
    return raster.load_scene(SCENE_DIR / "cornell.toml").with_size(SIZE)


@pytest.fixture(scope="module")
def passing(cornell, reference_cache, tmp_path_factory):
    c = validation.compare(cornell, cache=reference_cache)
    return c, validation.write_report(c, tmp_path_factory.mktemp("passing"), title="cornell")


@pytest.fixture(scope="module")
def failing(cornell, reference_cache, tmp_path_factory):
    c = validation.compare(cornell, dimmer_tall_box(cornell), cache=reference_cache)
    return c, validation.write_report(c, tmp_path_factory.mktemp("failing"), title="cornell")


def sources(index):
    return re.findall(r'<img [^>]*src="([^"]+)"', index.read_text())


def figure_html(index, name):
    return next(f for f in re.findall(r"<figure.*?</figure>", index.read_text(), re.S) if f'src="{name}"' in f)


def swatches(html):
    return [np.array(rgb, dtype=int) for rgb in re.findall(r"background:rgb\((\d+),(\d+),(\d+)\)", html)]


def test_the_page_opens_with_the_verdict_and_lists_each_failed_check_under_it(passing, failing):
    c, index = failing
    page = index.read_text()
    assert c.failures()
    banner = page[page.index('<div class="verdict fail">'):page.index("<h2>Checks</h2>")]
    assert page.index('<div class="verdict fail">') < page.index("<h2>")
    assert ">FAIL<" in banner and f"{len(c.failures())} of {len(c.checks())} checks failed" in banner
    for failure in c.failures():
        assert f"<li>{failure.replace('>', '&gt;')}</li>" in banner
    good = passing[1].read_text()
    assert '<div class="verdict pass">' in good and "verdict fail" not in good and ">PASS<" in good


def test_every_check_is_listed_beside_its_threshold(failing):
    c, index = failing
    rows = re.findall(r'<tr class="(\w+)"><td>([^<]*)</td><td class="num">([^<]*)</td><td class="num">([^<]*)</td>',
                      index.read_text())
    checks = c.checks()
    assert len(rows) == len(checks) and len(checks) > 10
    assert [status == "fail" for status, *_ in rows] == [check.failed for check in checks]
    named = {name.replace("&#x27;", "'"): (value, threshold) for _, name, value, threshold in rows}
    value, threshold = named["radiance textbook_lit: mean relative error"]
    assert float(value) == pytest.approx(c.radiance["textbook_lit"]["mean"], rel=1e-2)
    assert threshold == f"≤ {THRESHOLDS['radiance_mean']:g}"
    assert named["object-id agreement (ties left out)"][1] == f"≥ {THRESHOLDS['id_agreement']:.6f}"


def test_failures_are_the_missed_checks_and_an_exemption_waives_radiance_and_falloff(failing):
    c, _ = failing
    checks = c.checks()
    lit = next(check for check in checks if check.name == "radiance textbook_lit: mean relative error")
    assert (lit.value, lit.threshold, lit.passed, lit.rule) == (c.radiance["textbook_lit"]["mean"],
                                                                 THRESHOLDS["radiance_mean"], False, "radiance_mean")
    assert c.failures() == [check.failure for check in checks if not check.passed]
    assert c.failures(thresholds={"radiance_mean": 1.0, "radiance_p99": 1.0}) == []
    exempt = dataclasses.replace(c, exemption="a named rule")
    assert exempt.failures() == [] and all(check.exempt for check in exempt.checks() if check.rule
                                           and check.rule.startswith(("radiance", "falloff")))


def test_metrics_json_holds_every_check_threshold_and_the_verdict(failing):
    c, index = failing
    data = json.loads((index.parent / "metrics.json").read_text(),
                      parse_constant=lambda name: pytest.fail(f"non-standard JSON constant {name}"))
    assert data["verdict"] == "fail" and data["failures"] == c.failures()
    assert data["thresholds"] == THRESHOLDS
    assert [(d["name"], d["value"], d["threshold"], d["passed"]) for d in data["checks"]] == \
           [tuple(check[:4]) for check in c.checks()]
    assert data["radiance"]["textbook_lit"] == c.radiance["textbook_lit"]
    assert data["visibility"]["errors"] == c.visibility["errors"] and "kind" not in data["visibility"]
    assert data["colour_difference"]["p99"] > 0 and len(data["falloff"]) == len(c.falloff)


def test_the_folder_holds_the_rasters_and_the_references_exrs(failing):
    c, index = failing
    mine = raster.read_exr(index.parent / "raster.exr")
    np.testing.assert_array_equal(mine["rgb"], c.raster.rgb)
    theirs = raster.read_exr(index.parent / "mitsuba.exr")
    np.testing.assert_array_equal(theirs["rgb"], c.expected.astype(np.float32))
    np.testing.assert_array_equal(theirs["object_id"], c.reference.object_id)
    np.testing.assert_array_equal(theirs["shadow"], c.reference.shadow.astype(np.float32))
    np.testing.assert_array_equal(theirs["channels"]["shadowed.G"], c.reference.shadowed[..., 1].astype(np.float32))
    light = c.scene.light_names[1]
    np.testing.assert_array_equal(theirs["channels"][f"{light}.B"], c.reference.lights[..., 1, 2].astype(np.float32))
    assert "Mitsuba" in theirs["header"]["comments"] and "raster:hsr" not in theirs["header"]


def test_images_are_enlarged_by_a_whole_factor_and_drawn_pixelated(failing):
    _, index = failing
    page = index.read_text()
    assert "image-rendering: pixelated" in page
    w, h = SIZE
    shown = re.findall(r'<img class="px" src="([^"]+)" width="(\d+)" height="(\d+)"', page)
    assert len(shown) >= 8
    for name, width, height in shown:
        pixels = iio.imread(index.parent / name)
        k = int(width) // w
        assert k == 4 and pixels.shape[:2] == (int(height), int(width)) == (h * k, w * k), name
        if name != "falloff_lines.png":          # its lines are drawn inside the blocks
            blocks = pixels.reshape(h, k, w, k, 3)
            assert np.all(blocks == blocks[:, :1, :, :1]), name


def test_every_false_colour_image_has_a_colour_bar_or_a_legend(failing):
    c, index = failing
    false_colour = [name for name in sources(index) if FALSE_COLOUR.fullmatch(name)]
    assert {"difference.png", "relative_error.png", "delta_e.png", "visibility.png"} <= set(false_colour)
    for name in false_colour:
        html = figure_html(index, name)
        assert 'class="bar"' in html or 'class="legend"' in html, name
    counts = re.findall(r"\((\d+) px\)", figure_html(index, "visibility.png"))
    assert sum(map(int, counts)) == SIZE[0] * SIZE[1]
    assert f"mean threshold {THRESHOLDS['radiance_mean']:g}" in figure_html(index, "relative_error.png")


def test_the_relative_error_map_puts_a_ten_percent_error_at_its_place_on_the_log_scale(failing):
    from matplotlib import colormaps

    c, index = failing
    box = [o.name for o in c.scene.objects].index("tall box")
    where = (c.reference.object_id == box) & c.masks["away"] & ~c.masks["terminator"]
    a, b = c.raster.rgb[where].astype(np.float64), c.expected[where]
    error = np.linalg.norm(a - b, axis=1) / np.linalg.norm(b, axis=1)
    print("tall box relative error:", error.min(), error.max())
    assert np.count_nonzero(where) > 50 and np.allclose(error, 0.1, rtol=1e-4)
    # On the bar's log scale from 1e-8 to 1: 0.1 is 7/8 of the way.
    expected = np.round(colormaps["viridis"]((np.log10(error) + 8) / 8)[:, :3] * 255)
    pixels = iio.imread(index.parent / "relative_error.png")[::4, ::4][where].astype(int)
    assert np.all(pixels == expected)


def test_delta_e_of_two_greys_is_the_ciede2000_closed_form():
    # For neutral greys (a* = b* = 0) CIEDE2000 reduces to dL / S_L; Y = the linear value.
    def lightness(y):
        return 116 * y ** (1 / 3) - 16

    for dark, light, exposure in ((0.2, 0.25, 0.0), (0.05, 0.3, 1.0)):
        l1, l2 = lightness(dark * 2 ** exposure), lightness(light * 2 ** exposure)
        mean = (l1 + l2) / 2
        expected = abs(l2 - l1) / (1 + 0.015 * (mean - 50) ** 2 / np.sqrt(20 + (mean - 50) ** 2))
        measured = delta_e(np.full((2, 3, 3), dark), np.full((2, 3, 3), light), exposure)
        print(f"ΔE of greys {dark}, {light} at {exposure:+g}: {measured[0, 0]:.10f}, closed form {expected:.10f}")
        assert measured.shape == (2, 3) and np.allclose(measured, expected, rtol=1e-7, atol=0)


def test_the_falloff_lines_are_drawn_on_the_image_in_their_legend_colours(failing):
    c, index = failing
    colours = swatches(figure_html(index, "falloff_lines.png"))
    assert len(colours) == len(c.falloff) > 0
    pixels = iio.imread(index.parent / "falloff_lines.png").astype(int)
    k = 4
    owner = np.full(SIZE[::-1], -1)         # where lines cross, the one drawn last shows
    for j, p in enumerate(c.falloff):
        owner[p.pixels[:, 1], p.pixels[:, 0]] = j
    for p in c.falloff:
        x, y = p.pixels[:, 0], p.pixels[:, 1]
        centres = pixels[y * k + k // 2, x * k + k // 2]
        assert np.all(centres == np.array(colours)[owner[y, x]]), (p.light, p.axis, p.line)
    assert np.all(pixels[::k, ::k][owner < 0] == iio.imread(index.parent / "raster.png")[::k, ::k][owner < 0])


def test_the_falloff_figure_draws_both_thresholds_on_every_error_panel(passing, tmp_path):
    c, _ = passing
    fig = falloff_figure(tmp_path / "f.png", c.falloff, THRESHOLDS, np.zeros((len(c.falloff), 3), dtype=np.uint8))
    panels = [ax for ax in fig.axes if ax.get_yscale() == "log"]
    assert len(panels) == len({p.light for p in c.falloff}) == 2
    for ax in panels:
        levels = {line.get_ydata()[0] for line in ax.lines if len(set(line.get_ydata())) == 1}
        assert {THRESHOLDS["falloff_vs_mitsuba"], THRESHOLDS["falloff_vs_closed_form"]} <= levels
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_extra_sections_are_shown_after_the_main_ones(passing, tmp_path):
    c, first = passing
    ramp = np.linspace(0.0, 2.0, 32 * 24).reshape(24, 32)
    section = Section("Physical against textbook", "A dummy section: four kinds of image and two numbers.",
                      {"a map": ramp, "radiance": c.raster.rgb, "display": np.zeros((10, 20, 3), np.uint8),
                       "a file": first.parent / "raster.png"}, {"mean error": 0.0125, "method": "dummy"})
    index = validation.write_report(dataclasses.replace(c, sections=[section]), tmp_path / "r")
    page = index.read_text()
    assert page.index("<h2>Measurements</h2>") < page.index("<h2>Physical against textbook</h2>") < \
        page.index("<h2>Files</h2>")
    assert "A dummy section" in page and "<th>mean error</th><td>0.0125</td>" in page
    names = [f"section0_{j}.png" for j in range(4)]
    assert all(f'src="{name}"' in page for name in names)
    assert iio.imread(tmp_path / "r" / "section0_0.png").shape == (24 * 8, 32 * 8, 3)
    assert iio.imread(tmp_path / "r" / "section0_2.png").shape == (10 * 13, 20 * 13, 3)
    bar = figure_html(index, "section0_0.png")
    assert 'class="bar"' in bar and ">0<" in bar and ">2<" in bar
    data = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert data["sections"] == [{"title": "Physical against textbook", "sentence": section.sentence,
                                 "metrics": {"mean error": 0.0125, "method": "dummy"}}]
    with pytest.raises(SceneError, match=r"section 0 \('bad'\) image 'x': expected a PNG path"):
        validation.write_report(dataclasses.replace(c, sections=[("bad", "", {"x": np.zeros(3)}, {})]),
                                tmp_path / "bad")


def test_a_failed_assertion_writes_a_failing_report(cornell, reference_cache, tmp_path):
    with pytest.raises(validation.MitsubaMismatch) as failure:
        validation.assert_matches_mitsuba(cornell, dimmer_tall_box(cornell), cache=reference_cache,
                                          report=tmp_path / "why")
    assert f"report: {tmp_path / 'why' / 'index.html'}" in str(failure.value)
    assert json.loads((tmp_path / "why" / "metrics.json").read_text())["verdict"] == "fail"


# ----------------------------------------------------------------------------- the command line


def test_compare_writes_a_report_and_shows_progress_on_stderr(tmp_path, capsys):
    report = tmp_path / "report"
    assert main(["compare", str(SCENE_DIR / "spheres.toml"), "--size", "64x47", "--report", str(report),
                 "--check"]) == 0
    captured = capsys.readouterr()
    assert "verdict: pass" in captured.out and f"report -> {report / 'index.html'}" in captured.out
    steps = re.findall(r"^validation: +[0-9.]+ s  (.*)$", captured.err, re.M)
    assert steps[0] == "raster render" and steps[-1] == "done"
    assert {"report: falloff figure", "report: EXRs and metrics.json"} <= set(steps)
    for name in set(sources(report / "index.html")) | {"raster.exr", "mitsuba.exr", "metrics.json"}:
        assert (report / name).is_file(), name
    assert not list(report.glob(".*"))                     # no temporary files left behind
    assert main(["compare", str(SCENE_DIR / "spheres.toml"), "--size", "32x23", "--quiet"]) == 0
    assert "validation:" not in capsys.readouterr().err.replace("validation: Mitsuba variant", "")


def test_check_fails_on_a_missed_threshold(capsys, monkeypatch):
    # The raster meets every threshold on the shipped scenes: a radiance threshold of 0 is missed.
    monkeypatch.setitem(THRESHOLDS, "radiance_mean", 0.0)
    args = ["compare", str(SCENE_DIR / "spheres.toml"), "--size", "48x35", "--quiet"]
    assert main(args) == 0
    assert main(args + ["--check"]) == 1
    assert "verdict: FAIL: radiance textbook_lit" in capsys.readouterr().out


def test_ties_are_counted_not_failed(capsys):
    # At 64 x 64 the Cornell box's corner edges run exactly through pixel centres.
    assert main(["compare", str(SCENE_DIR / "cornell.toml"), "--size", "64x64", "--check"]) == 0
    out = capsys.readouterr().out
    assert "errors" in out and ", 0 errors" in out and "0 edge ties" not in out


@pytest.mark.parametrize("args, fragment", [
    (["compare", "missing.toml"], "missing.toml: scene file not found"),
    (["compare", str(SCENE_DIR / "spheres.toml"), "--report", "/proc/no/such/place"],
     "cannot create the report folder"),
])
def test_bad_input_is_one_line_and_nonzero(tmp_path, args, fragment):
    out = subprocess.run([sys.executable, "-m", "validation", *args, "--quiet"], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 2
    assert fragment in out.stderr and "Traceback" not in out.stderr
    assert [line for line in out.stderr.splitlines() if line.startswith("validation: error")] == \
           [out.stderr.splitlines()[-1]]


def test_bad_scene_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[camera]\neye = [0, 0, 1]\nfov = -3\n")
    out = subprocess.run([sys.executable, "-m", "validation", "compare", str(bad)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 2 and "fov" in out.stderr and "Traceback" not in out.stderr


# ----------------------------------------------------------------------------- in a browser

CHROMIUM = shutil.which("chromium")


def screenshot(index, png, tmp_path, size=(1200, 2000)):
    """Chromium's headless screenshot of ``index``, offline (no network, fresh profile)."""
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync", "--no-first-run",
                    f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={png}",
                    f"--window-size={size[0]},{size[1]}", index.resolve().as_uri()],
                   capture_output=True, timeout=120, check=True)
    return iio.imread(png)[..., :3].astype(int)


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian package chromium)")
@pytest.mark.parametrize("verdict", ["passing", "failing"])
def test_a_headless_browser_shows_the_page_with_its_verdict_colour(verdict, request, tmp_path):
    c, index = request.getfixturevalue(verdict)
    for name in sources(index) :
        assert (index.parent / name).is_file(), name
    shot = screenshot(index, tmp_path / "shot.png", tmp_path)

    def count(hex_colour):
        rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)])
        return int(np.count_nonzero(np.all(np.abs(shot - rgb) <= 2, axis=-1)))

    mine, other = (PASS_COLOUR, FAIL_COLOUR) if verdict == "passing" else (FAIL_COLOUR, PASS_COLOUR)
    banner = count(mine)
    distinct = len(np.unique(shot[..., 0] << 16 | shot[..., 1] << 8 | shot[..., 2]))
    print(verdict, "banner pixels:", banner, "distinct colours:", distinct)
    assert banner > 50_000 and count(other) < 20_000       # a wide banner in its colour, not the other's
    assert np.all(shot[:8, 600] == 255)                     # the page's white margin above it
    assert distinct > 2000                                  # images and text are drawn, not a blank page
    top = np.flatnonzero(np.all(np.abs(shot[:, 600] - np.array([int(mine[i:i + 2], 16) for i in (1, 3, 5)]))
                                <= 2, axis=-1))
    assert top[0] < 40                                      # the verdict comes first
