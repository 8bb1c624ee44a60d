"""Mitsuba plugins written in Python: the textbook lobe, the textbook point and spot lights, an
area light's textbook patch, and the integrator that makes the pixel-centre reference.

* ``textbook`` BSDF: ``eval`` returns the textbook's reflected fraction times the cosine,
  ``k_d (N.L) + k_s spec`` with ``spec = (N.H)^ns`` (Blinn) or ``(V.R)^ns`` (Phong), zero
  where ``N.L <= 0``, the specular term zero where its cosine is <= 0 (raster/illumination.py).
  ``N`` is the shading normal, flipped towards the viewer on a two-sided surface seen
  from behind its winding (the raster's rule, by the geometric normal).
* ``textbook_point`` emitter: an isotropic point at ``position`` whose ``sample_direction``
  weight is ``I_l f(d)``, with ``f`` the raster's attenuation (raster/lights.py).
  Under Mitsuba's ``direct`` integrator a point's contribution is weight x ``eval``,
  so the pair gives exactly ``f(d) I_l [k_d (N.L) + k_s spec]``.
* ``textbook_spot`` emitter: Warn's spotlight, the ``textbook_point`` weight times
  ``cos^p(gamma)`` inside the cone ``gamma <= cutoff`` and the flaps, 0 outside
  (raster/lights/spot.py); the light frame is Mitsuba's own ``look_at(position, target, up)``.
* ``textbook_patch`` emitter: one sample of an area light (raster/lights/area.py), a
  point at ``position`` on a surface of unit normal ``normal`` whose weight is
  ``I max(0, cos theta) / d^2`` (``I = intensity``, theta at the patch from its normal);
  an area light's textbook twin is one patch per sample.
* :class:`ReferenceIntegrator`: at each camera ray, every emitter evaluated in turn (no
  light selection, so no noise) at a fixed set of 2-D samples (one, the centre of the
  sample space, unless asked; optionally shifted by the sampler's own 2-D sample at each
  camera sample, as a Monte Carlo renderer samples its lights), shadow rays optional,
  the ambient term ``k_a I_a`` and
  any emission seen from the front added as constants per object, and the per-pixel
  records as AOV channels. A shadow ray passes transparent surfaces (``k_t > 0``): it is
  traced on from each one it meets, each multiplying what arrives by ``k_t`` (a closed
  transparent object once per passage, where the ray leaves it: the model's one layer),
  an opaque one stopping it; a sample's blocked fraction is 1 minus that product.

The plugins are registered with :func:`register` once the variant is set.
"""

from __future__ import annotations

import numpy as np

ATTENUATION_MODES = ("inverse-square", "none", "quadratic")


def register(mi):
    """Register the ``textbook`` BSDF and the ``textbook_point``, ``textbook_spot`` and
    ``textbook_patch`` emitters for the current variant."""
    bsdf_class, point_class, spot_class, patch_class = _classes(mi)
    mi.register_bsdf("textbook", lambda props: bsdf_class(props))
    mi.register_emitter("textbook_point", lambda props: point_class(props))
    mi.register_emitter("textbook_spot", lambda props: spot_class(props))
    mi.register_emitter("textbook_patch", lambda props: patch_class(props))


def _classes(mi):
    import drjit as dr

    def zeros(cls):
        """A record with every field set (Mitsuba's vectorized calls need all of them)."""
        return dr.zeros(cls) if dr.is_array_v(mi.Float) else cls()

    class TextbookBSDF(mi.BSDF):
        """The textbook's diffuse + specular lobe (see the module docstring).

        Properties: ``kd``, ``ks`` (RGB), ``ns`` (float), ``specular`` ("blinn" | "phong"),
        ``two_sided`` (bool).
        """

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.kd = mi.Color3f(props.get("kd", [0.5, 0.5, 0.5]))
            self.ks = mi.Color3f(props.get("ks", [0.0, 0.0, 0.0]))
            self.ns = float(props.get("ns", 32.0))
            self.phong = props.get("specular", "blinn") == "phong"
            self.two_sided = bool(props.get("two_sided", False))
            sides = mi.BSDFFlags.FrontSide | (mi.BSDFFlags.BackSide if self.two_sided else 0)
            self.m_components = [mi.BSDFFlags.DiffuseReflection | sides, mi.BSDFFlags.GlossyReflection | sides]
            self.m_flags = self.m_components[0] | self.m_components[1]

        def _side(self, si):
            """+1, or -1 where a two-sided surface is seen from behind its winding."""
            if not self.two_sided:
                return mi.Float(1.0)
            behind = dr.dot(si.n, si.to_world(si.wi)) < 0
            return dr.select(behind, mi.Float(-1.0), mi.Float(1.0))

        def eval(self, ctx, si, wo, active=True):
            s = self._side(si)
            n_dot_l = s * wo.z
            if self.phong:
                cos_spec = 2.0 * n_dot_l * (s * si.wi.z) - dr.dot(si.wi, wo)
            else:
                half = si.wi + wo
                length = dr.norm(half)
                cos_spec = dr.select(length > 0, s * half.z / dr.maximum(length, 1e-30), 0.0)
            spec = dr.select(cos_spec > 0, dr.power(dr.maximum(cos_spec, 1e-30), self.ns), 0.0)
            value = self.kd * n_dot_l + self.ks * spec
            return dr.select(active & (n_dot_l > 0), mi.Spectrum(value), mi.Spectrum(0.0))

        def pdf(self, ctx, si, wo, active=True):
            cos = self._side(si) * wo.z
            return dr.select(active & (cos > 0), cos / dr.pi, 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            """Cosine-weighted directions on the lit side (used only by BSDF sampling)."""
            s = self._side(si)
            local = mi.warp.square_to_cosine_hemisphere(sample2)
            bs = zeros(mi.BSDFSample3f)
            bs.wo = mi.Vector3f(local.x, local.y, s * local.z)
            bs.pdf = local.z / dr.pi
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
            bs.sampled_component = mi.UInt32(0)
            ok = active & (bs.pdf > 0)
            weight = self.eval(ctx, si, bs.wo, ok) / dr.maximum(bs.pdf, 1e-30)
            return bs, dr.select(ok, weight, mi.Spectrum(0.0))

        def traverse(self, callback):
            pass

        def to_string(self):
            return (f"TextbookBSDF[kd={self.kd}, ks={self.ks}, ns={self.ns}, "
                    f"specular={'phong' if self.phong else 'blinn'}, two_sided={self.two_sided}]")

    class TextbookPointLight(mi.Emitter):
        """Isotropic point light with the textbook's attenuation.

        Properties: ``position`` (point), ``intensity`` (RGB ``I_l``), ``attenuation``
        ("inverse-square" | "none" | "quadratic") and, for "quadratic", ``a0``, ``a1``, ``a2``.
        """

        def __init__(self, props):
            mi.Emitter.__init__(self, props)
            self.position = mi.Point3f(props.get("position"))
            self.intensity = mi.Color3f(props.get("intensity", [1.0, 1.0, 1.0]))
            self.mode = props.get("attenuation", "inverse-square")
            if self.mode not in ATTENUATION_MODES:
                raise ValueError(f"textbook_point attenuation: expected one of {ATTENUATION_MODES}, got {self.mode!r}")
            self.coefficients = tuple(float(props.get(k, 0.0)) for k in ("a0", "a1", "a2"))
            self.m_flags = +mi.EmitterFlags.DeltaPosition

        def attenuation(self, d):
            """f(d) for distances d."""
            if self.mode == "inverse-square":
                return 1.0 / (d * d)
            if self.mode == "none":
                return 1.0 + 0.0 * d
            a0, a1, a2 = self.coefficients
            return dr.minimum(1.0, 1.0 / (a0 + a1 * d + a2 * d * d))

        def factor(self, p, to_light, dist):
            """The weight over ``intensity`` towards the point ``p``, at ``-to_light`` (unit) and
            ``dist`` from the light."""
            return self.attenuation(dist)

        def sample_direction(self, it, sample, active=True):
            to_light = self.position - it.p
            dist = dr.norm(to_light)
            ds = zeros(mi.DirectionSample3f)
            ds.p = mi.Point3f(self.position)
            ds.n = mi.Normal3f(0.0)
            ds.d = to_light / dist
            ds.dist = dist
            ds.time = it.time
            ds.pdf = 1.0
            ds.delta = True
            weight = self.intensity * self.factor(it.p, ds.d, dist)
            return ds, dr.select(active, mi.Spectrum(weight), mi.Spectrum(0.0))

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)

        def eval_direction(self, it, ds, active=True):
            return mi.Spectrum(0.0)

        def eval(self, si, active=True):
            return mi.Spectrum(0.0)

        def bbox(self):
            p = mi.ScalarPoint3f(np.asarray(self.position).ravel()[:3])
            return mi.ScalarBoundingBox3f(p, p)

        def traverse(self, callback):
            pass

        def to_string(self):
            return f"TextbookPointLight[position={self.position}, intensity={self.intensity}, {self.mode}]"

    class TextbookSpotLight(TextbookPointLight):
        """Warn's spotlight: the point light's weight times ``cos^p(gamma)`` inside the cone
        and the flaps, 0 outside.

        Properties as ``textbook_point``, and ``target``, ``up`` (points), ``exponent`` (p),
        ``cutoff`` (cone half-angle in degrees), flap bounds ``x0``, ``x1``, ``y0``, ``y1``,
        ``z0``, ``z1`` (light-frame coordinates; each one absent = unbounded).
        """

        def __init__(self, props):
            TextbookPointLight.__init__(self, props)
            position = np.asarray(self.position, dtype=np.float64).ravel()[:3]
            to_world = mi.ScalarTransform4f().look_at(origin=position.tolist(), target=list(props.get("target")),
                                                      up=list(props.get("up")))
            self.to_local = mi.Transform4f(to_world.inverse())
            self.exponent = float(props.get("exponent", 0.0))
            self.cutoff = float(props.get("cutoff", 90.0))
            self.cos_cutoff = float(np.cos(np.radians(self.cutoff)))
            bounds = [(k, float(props.get(f"{axis}0", -np.inf)), float(props.get(f"{axis}1", np.inf)))
                      for k, axis in enumerate("xyz")]
            self.bounds = [b for b in bounds if np.isfinite(b[1:]).any()]

        def factor(self, p, to_light, dist):
            local = self.to_local @ p
            cos = local.z / dr.maximum(dr.norm(local), 1e-30)
            inside = cos >= self.cos_cutoff
            for k, low, high in self.bounds:
                inside &= (local[k] >= low) & (local[k] <= high)
            warn = dr.select(inside, dr.power(dr.maximum(cos, 1e-30), self.exponent), 0.0)
            return self.attenuation(dist) * warn

        def to_string(self):
            return (f"TextbookSpotLight[position={self.position}, intensity={self.intensity}, {self.mode}, "
                    f"exponent={self.exponent}, cutoff={self.cutoff}, bounds={self.bounds}]")

    class TextbookPatch(TextbookPointLight):
        """One sample of an area light: a point at ``position`` on a surface of unit
        ``normal``, of weight ``intensity max(0, cos theta) / d^2`` (theta from the normal).

        Properties: ``position`` (point), ``normal`` (vector), ``intensity`` (RGB).
        """

        def __init__(self, props):
            TextbookPointLight.__init__(self, props)
            self.normal = mi.Vector3f(props.get("normal"))

        def factor(self, p, to_light, dist):
            return dr.maximum(-dr.dot(self.normal, to_light), 0.0) / (dist * dist)

        def to_string(self):
            return f"TextbookPatch[position={self.position}, normal={self.normal}, intensity={self.intensity}]"

    return TextbookBSDF, TextbookPointLight, TextbookSpotLight, TextbookPatch


def reference_integrator(mi, *, eye, objects, lights, ambient, background, shadows, emission=None,
                         samples=((0.5, 0.5),), transmission=None, closed=None, rotate=False):
    """The pixel-centre reference integrator (see the module docstring).

    Parameters
    ----------
    eye : (3,) camera position: ``depth`` is measured from it (Mitsuba's rays start on
        the near-clip plane).
    objects : list of shape ids, in ``scene.objects`` order (AOV ``object_id`` is the index).
    lights : per light of ``scene.lights``, the ids of the emitters that make it (one, or
        one per sample of an area light); AOVs ``shadow<i>``, ``L<i>``, ``S<i>``.
    ambient : (n_objects, 3) the constant term ``k_a I_a`` of each object.
    background : (3,) radiance of rays that hit nothing.
    shadows : whether the radiance channels honour the shadow rays.
    emission : (n_objects, 3) radiance each object shows from the front of its surface
        (by the geometric normal), or None.
    samples : (M, 2) the 2-D samples every emitter is evaluated at, the results averaged
        (a delta light gives the same value at each).
    rotate : at each camera sample, shift every sample by the sampler's next 2-D sample
        (mod 1, a Cranley-Patterson rotation): each camera sample sees its own random copy
        of the sample set (from ``(0.5, 0.5)`` alone: one uniform random sample).
    transmission, closed : per object, in ``objects`` order, its k_t (default 0: opaque) and
        whether it is closed (one layer per passage of a shadow ray); see the module docstring.

    AOV channels, in order: object_id (-1 = none), face (mesh triangle, -1 = none), depth
    (distance from the eye, 0 = none), position x y z, normal x y z (the shading normal
    the textbook BSDF uses), then per light: shadow<i> (the blocked fraction of the
    light's shadow rays: 1 or 0 for a point light and opaque occluders; a sample that the
    shading normal faces away from counts as not blocked, as in the raster), the light's contribution
    L<i>.r, L<i>.g, L<i>.b (never shadowed) and S<i>.r, S<i>.g, S<i>.b (its shadowed
    contribution: the samples whose shadow rays get through).
    """
    import drjit as dr

    wide = dr.is_array_v(mi.Float)
    eye = mi.Point3f(np.asarray(eye, dtype=np.float64))
    ambient = [mi.Color3f(a) for a in np.asarray(ambient, dtype=np.float64)]
    emission = None if emission is None else [mi.Color3f(e) for e in np.asarray(emission, dtype=np.float64)]
    background = mi.Color3f(np.asarray(background, dtype=np.float64))
    samples = np.asarray(samples, dtype=np.float64).reshape(-1, 2)
    object_index = {name: k for k, name in enumerate(objects)}
    light_index = {name: i for i, ids in enumerate(lights) for name in ids}
    n_lights = len(lights)
    transmission = [0.0] * len(objects) if transmission is None else [float(t) for t in transmission]
    closed = [False] * len(objects) if closed is None else [bool(c) for c in closed]

    def same(si_shape, shape):
        if wide:
            return si_shape == mi.ShapePtr(shape)
        return si_shape is not None and si_shape == shape

    def blocked_fraction(scene, si, ds, active):
        """1 - the fraction of the light at ``ds.p`` that reaches ``si`` through the surfaces between."""
        ray = si.spawn_ray_to(ds.p)
        if not any(transmission):
            return dr.select(scene.ray_test(ray, active), 1.0, 0.0)

        def step(ray, passed, active):
            hit = scene.ray_intersect(ray, active)
            met = active & hit.is_valid()
            factor = mi.Float(0.0)
            for shape in scene.shapes():
                k = object_index[shape.id()]
                if transmission[k] > 0:
                    on = same(hit.shape, shape)
                    if closed[k]:                # one layer: k_t where the ray leaves the object
                        on &= dr.dot(hit.n, ray.d) > 0
                        factor = dr.select(same(hit.shape, shape), 1.0, factor)
                    factor = dr.select(on, transmission[k], factor)
            passed = dr.select(met, passed * factor, passed)
            return hit.spawn_ray_to(ds.p), passed, met & (passed > 0)

        _, passed, _ = dr.while_loop((ray, mi.Float(1.0), mi.Bool(active)), lambda ray, passed, active: active, step)
        return 1.0 - passed

    class ReferenceIntegrator(mi.SamplingIntegrator):
        def __init__(self):
            mi.SamplingIntegrator.__init__(self, mi.Properties())

        def aov_names(self):
            names = ["object_id", "face", "depth", "px", "py", "pz", "nx", "ny", "nz"]
            for i in range(n_lights):
                names += [f"shadow{i}", f"L{i}.r", f"L{i}.g", f"L{i}.b", f"S{i}.r", f"S{i}.g", f"S{i}.b"]
            return names

        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(ray, active)
            valid = active & si.is_valid()
            if not wide and not valid:           # scalar variants: one ray, and si.bsdf() needs a hit
                miss = [-1.0, -1.0] + [0.0] * 7 + [0.0] * (7 * n_lights)
                return mi.Spectrum(background), True, miss
            object_id = mi.Float(-1.0)
            radiance = mi.Color3f(0.0)
            two_sided = mi.Bool(False)
            facing = dr.dot(si.n, -ray.d)
            front = facing > 0
            for shape in scene.shapes():
                k = object_index[shape.id()]
                hit = valid & same(si.shape, shape)
                object_id = dr.select(hit, k, object_id)
                constant = ambient[k] if emission is None else ambient[k] + dr.select(front, emission[k], 0.0)
                radiance = dr.select(hit, constant, radiance)
                if shape.bsdf().flags() & mi.BSDFFlags.BackSide:
                    two_sided |= hit
            normal = dr.select(two_sided & (facing < 0), -si.sh_frame.n, si.sh_frame.n)
            ctx = mi.BSDFContext()
            bsdf = si.bsdf(ray)
            # (emitters of no scene light, such as the constant environment, are left out)
            emitters = [(e, light_index[e.id()]) for e in scene.emitters() if e.id() in light_index]
            count = np.bincount([i for _, i in emitters], minlength=n_lights) * len(samples)

            shift = sampler.next_2d(valid) if rotate else None

            def step(u, state):
                """``state`` (blocked, unshadowed, shadowed per light) plus every emitter at sample ``u``."""
                state = list(state)
                if shift is not None:
                    u = u + shift
                    u = u - dr.floor(u)
                for emitter, i in emitters:
                    ds, weight = emitter.sample_direction(si, u, valid)
                    value = dr.select(valid, mi.Color3f(weight * bsdf.eval(ctx, si, si.to_local(ds.d), valid)), 0.0)
                    # a sample the point faces away from (shading normal) is unlit, not marked
                    faces = valid & (dr.dot(normal, ds.d) > 0)
                    blocked = dr.select(faces, blocked_fraction(scene, si, ds, faces), 0.0)
                    # new arrays, not +=: Dr.Jit adds in place, and the initial zeros are shared
                    state[3 * i] = state[3 * i] + blocked
                    state[3 * i + 1] = state[3 * i + 1] + value
                    state[3 * i + 2] = state[3 * i + 2] + (1.0 - blocked) * value
                return tuple(state)

            state = (mi.Float(0.0), mi.Color3f(0.0), mi.Color3f(0.0)) * n_lights
            if wide and len(samples) > 1:        # one symbolic loop over the samples
                table = [mi.Float(samples[:, 0]), mi.Float(samples[:, 1])]

                def body(j, *state):
                    u = mi.Point2f(dr.gather(mi.Float, table[0], j), dr.gather(mi.Float, table[1], j))
                    return (j + 1,) + step(u, state)

                _, *state = dr.while_loop((mi.UInt32(0),) + state, lambda j, *state: j < len(samples), body)
            else:
                for u in samples:
                    state = step(mi.Point2f(float(u[0]), float(u[1])), state)
            per_light = []
            for i in range(n_lights):
                blocked, unshadowed, shadowed = state[3 * i:3 * i + 3]
                blocked = blocked / max(count[i], 1)
                unshadowed, shadowed = unshadowed / len(samples), shadowed / len(samples)
                radiance = radiance + (shadowed if shadows else unshadowed)
                per_light.append((blocked, unshadowed, shadowed))
            radiance = dr.select(valid, radiance, background)
            depth = dr.select(valid, dr.norm(si.p - eye), 0.0)
            face = dr.select(valid, mi.Float(si.prim_index), -1.0)
            p = dr.select(valid, si.p, mi.Point3f(0.0))
            normal = dr.select(valid, normal, mi.Normal3f(0.0))
            aovs = [object_id, face, depth, p.x, p.y, p.z, normal.x, normal.y, normal.z]
            for blocked, unshadowed, shadowed in per_light:
                aovs += [blocked, unshadowed.x, unshadowed.y, unshadowed.z, shadowed.x, shadowed.y, shadowed.z]
            return mi.Spectrum(radiance), mi.Bool(True), aovs

        def to_string(self):
            return (f"ReferenceIntegrator[{len(objects)} objects, {n_lights} lights, {len(samples)} emitter samples, "
                    f"shadows={shadows}]")

    logger = mi.logger()
    level = logger.log_level()
    logger.set_log_level(mi.LogLevel.Error)      # scalar variants warn that Python integrators are slow
    try:
        return ReferenceIntegrator()
    finally:
        logger.set_log_level(level)
