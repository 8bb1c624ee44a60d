"""The basic illumination model, shared by every visibility method and shading mode.

    I = k_a I_a + sum_i I_li sum_s (1 - blocked_is) f_is [ k_d (N . L_is) + k_s spec_is ]

summed over the lights ``i`` and each light's samples ``s`` (one for point, directional
and spot lights): ``f`` is the arriving intensity's scale (the attenuation ``f(d)`` and
the light's own model, :class:`raster.lights.LightSamples`), ``blocked`` the fraction
of the sample that a shadow method finds blocked (0 without shadows). ``spec`` is
``(N . H)^ns`` (Blinn, ``H = (L + V) / |L + V|``) or ``(V . R)^ns`` (Phong,
``R = 2 (N . L) N - L``); every light term is zero where ``N . L <= 0`` and the specular
term zero where its cosine is negative. All vectors are unit length: ``N`` the shading
normal, ``L`` towards the light, ``V`` towards the eye. RGB coefficients multiply per
channel.

For unit ``L`` and ``V``, ``|L + V| = sqrt(2 + 2 L . V)`` and ``V . R = 2 (N . L)(N . V) - L . V``,
so a light's term needs only the three cosines N.L, N.V and L.V. Because ``k_d`` and
``k_s`` are constant over a surface, each light's term is ``I_l (k_d a + k_s b)`` with
two scalars per point, ``a = sum_s f (N . L)`` and ``b = sum_s f spec``
(:func:`light_terms`): what Gouraud and flat shading evaluate at vertices and polygons
and interpolate or repeat. Computed in the float type of the inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..arrays import dot


def light_terms(samples, normal, to_eye, ns, phong, unblocked=None, n_dot_v=None) -> tuple[np.ndarray, np.ndarray]:
    """One light's diffuse and specular scalars ``a``, ``b`` (n,) at n points.

    Parameters
    ----------
    samples : the light's :class:`raster.lights.LightSamples` at the points.
    normal, to_eye : (n, 3) unit shading normals and unit vectors towards the eye.
    ns : (n,) or (1,) specular exponents; phong : (n,) or (1,) bool, Phong's V.R instead of
        Blinn's N.H ((1,): the same for every point).
    unblocked : (S, n) the unblocked fraction of each sample, or None (all of it).
    n_dot_v : (n,) ``N . V`` if already known (it is the same for every light).
    """
    direction = samples.direction
    n_dot_l = dot(direction, normal)
    if n_dot_v is None:
        n_dot_v = dot(normal, to_eye)
    weight = samples.scale if unblocked is None else samples.scale * unblocked
    weight = np.where(n_dot_l > 0, weight, 0)
    cos_spec = _specular_cosine(n_dot_l, n_dot_v, dot(direction, to_eye), phong)
    spec = power(np.maximum(cos_spec, 0, out=cos_spec), ns)
    if not np.all(ns > 0):                                      # 0 ** 0 = 1 where the cosine is negative
        spec = np.where(cos_spec > 0, spec, 0)
    a, b = weight * n_dot_l, weight * spec
    return (a[0], b[0]) if len(a) == 1 else (a.sum(axis=0), b.sum(axis=0))


def _specular_cosine(n_dot_l, n_dot_v, l_dot_v, phong):
    """(S, n) Blinn's N.H or, where ``phong``, V.R, from the three cosines (a new array)."""
    blinn = None
    if not np.all(phong) or not np.size(phong):                 # no points: an empty array, not None
        # |L + V| = sqrt(2 + 2 L.V); where it rounds to 0 (L = -V), N.H is at most 1 all the same
        length = np.multiply(l_dot_v, 2)
        length += 2
        np.sqrt(np.maximum(length, np.finfo(length.dtype).tiny, out=length), out=length)
        blinn = n_dot_l + n_dot_v
        blinn /= length
        np.minimum(blinn, 1, out=blinn)
    if not np.any(phong):
        return blinn
    mirror = 2 * n_dot_l * n_dot_v - l_dot_v
    return mirror if blinn is None else np.where(phong, mirror, blinn)


def power(base, exponent) -> np.ndarray:
    """``base ** exponent`` for bases >= 0 (0 ** 0 = 1): by repeated squaring when every
    exponent is the same integer (much faster than NumPy's float power), else by exp and log."""
    first = exponent.flat[0] if np.size(exponent) else 0
    if np.all(exponent == first) and float(first).is_integer() and 0 <= first < 1 << 16:
        k = int(first)
        if k == 0:
            return np.ones_like(base)
        square, result = base.copy(), None
        while True:                     # square holds base ** (2 ** i) for the i-th bit of k
            if k & 1:
                if result is None:
                    result = square if k == 1 else square.copy()
                else:
                    result *= square
            k >>= 1
            if not k:
                return result
            square *= square
    with np.errstate(divide="ignore", invalid="ignore"):      # log(0) and 0 * log(0), replaced
        return np.where(base > 0, np.exp(exponent * np.log(base)), np.where(exponent == 0, 1, 0)).astype(base.dtype)


@dataclass
class Terms:
    """The model's terms at n points: ``ambient`` (n, 3) = k_a I_a and ``direct`` (L, n, 3),
    each light's term (shadows applied)."""

    ambient: np.ndarray
    direct: np.ndarray

    @property
    def radiance(self) -> np.ndarray:
        """(n, 3) the ambient term plus every light's."""
        return self.ambient + self.direct.sum(axis=0)


def illuminate(points, normals, to_eye, object_ids, materials, lights, ambient, blocked=None) -> Terms:
    """The illumination model at surface points.

    Parameters
    ----------
    points, normals, to_eye : (n, 3) world positions, unit normals, unit vectors to the eye.
    object_ids : (n,) index into the arrays of ``materials`` (``Scene.materials``).
    lights : the scene's lights; ambient : (3,) I_a.
    blocked : (n, number of lights) fraction of each light blocked, or None.
    """
    ka, kd, ks = materials["ka"][object_ids], materials["kd"][object_ids], materials["ks"][object_ids]
    ns, phong = materials["ns"][object_ids], materials["phong"][object_ids]
    direct = np.zeros((len(lights),) + np.shape(points))
    for i, light in enumerate(lights):
        unblocked = None if blocked is None else (1 - blocked[:, i])[None]
        a, b = light_terms(light.samples(points), normals, to_eye, ns, phong, unblocked)
        direct[i] = light_rgb(light.intensity, kd, ks, a, b)
    return Terms(ambient=ka * ambient, direct=direct)


def light_rgb(colour, kd, ks, a, b) -> np.ndarray:
    """(n, 3) one light's radiance ``I_l (k_d a + k_s b)`` from its scalars (n,)."""
    out = kd * a[:, None]
    out += ks * b[:, None]
    out *= colour.astype(out.dtype)
    return out
