"""pytest fixtures for cached Mitsuba references, registered through the ``pytest11``
entry point ``raster_validation``, so any project with this package installed has them.

Fixtures (session-scoped)
-------------------------
mitsuba_variant : the :class:`validation.variant.Choice` in use (selecting it loads Mitsuba).
reference_cache : the :class:`validation.cache.ReferenceCache` (``--reference-cache DIR``
    or the default folder outside the source tree).
mitsuba_reference : ``get(scene, plugins="textbook", spp=1, shadows=False, emitter_samples=1,
    seed=None)`` returning a :class:`validation.Reference`, from the cache when the scene
    and the settings are unchanged, rendered (and stored) otherwise;
    ``--refresh-references`` renders every one.
assert_matches_mitsuba : ``check(scene, raster_scene=None, thresholds=None, **render_options)``,
    :func:`validation.assert_matches_mitsuba` with references from that cache and the
    report of a failure written under pytest's temporary folder.

Nothing here imports Mitsuba until a fixture is used.
"""

from __future__ import annotations

import pytest


def pytest_addoption(parser):
    group = parser.getgroup("raster-validation", "Mitsuba references (validation package)")
    group.addoption("--reference-cache", metavar="DIR", default=None,
                    help="folder of cached Mitsuba references (default: $VALIDATION_CACHE_DIR, "
                    "$XDG_CACHE_HOME/raster-validation or ~/.cache/raster-validation)")
    group.addoption("--refresh-references", action="store_true", default=False,
                    help="render every Mitsuba reference again instead of reading the cache")


@pytest.fixture(scope="session")
def mitsuba_variant():
    from .variant import chosen

    return chosen()


@pytest.fixture(scope="session")
def reference_cache(pytestconfig):
    from .cache import ReferenceCache

    return ReferenceCache(pytestconfig.getoption("--reference-cache"),
                          refresh=pytestconfig.getoption("--refresh-references"))


@pytest.fixture(scope="session")
def mitsuba_reference(reference_cache, mitsuba_variant):
    def get(scene, plugins="textbook", spp=1, shadows=False, emitter_samples=1, seed=None):
        return reference_cache.get(scene, plugins=plugins, spp=spp, shadows=shadows,
                                   emitter_samples=emitter_samples, seed=seed)

    return get


@pytest.fixture
def assert_matches_mitsuba(reference_cache, mitsuba_variant, tmp_path_factory, request):
    from .assertion import assert_matches_mitsuba as check

    title = request.node.name

    def run(scene, raster_scene=None, *, thresholds=None, **render_options):
        return check(scene, raster_scene, thresholds=thresholds, cache=reference_cache, title=title,
                     report=tmp_path_factory.mktemp("mitsuba-report"), **render_options)

    return run
