"""The renderer's per-pixel shading, compiled (numba, ``cache=True``).

The same arithmetic as :meth:`sim.camera.render.CapsuleCameraRenderer.render_reference` (numpy),
pixel by pixel, without the temporaries: interpolated vertex normal, LED falloff and incidence,
the texture (:func:`sim.camera.texture_kernel.albedo_at`), the highlight, the tone curve and the
8-bit rounding. ``tests/camera/test_render.py`` holds the two to each other.
"""

from __future__ import annotations

import math

from numba import njit

from sim.camera.texture_kernel import albedo_at


@njit(cache=True)
def _tone(radiance, gamma):
    """8-bit value of a radiance: soft shoulder, gamma, rounding."""
    value = (1.0 - math.exp(-radiance)) ** gamma * 255.0 + 0.5
    return 255 if value >= 255.0 else (0 if value < 0.0 else int(value))


@njit(cache=True)
def shade(
    face, bary, dist, dirs, origin, faces, vertex_normals, face_normals, pixel_index,
    seed, palette, light, image, depth, face_out,
):  # fmt: skip
    """Writes the hits' pixels into ``image`` (n_px, 3) uint8, ``depth`` and ``face_out``.

    ``light``: (reference distance [m], exposure, specular, shininess).
    """
    ref, exposure, specular, shininess = light[0], light[1], light[2], light[3]
    gamma = 1.0 / 2.2
    for i in range(face.shape[0]):
        f = face[i]
        if f < 0:
            continue
        u, v, t = bary[i, 0], bary[i, 1], dist[i]
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        w0 = 1.0 - u - v
        nx = w0 * vertex_normals[a, 0] + u * vertex_normals[b, 0] + v * vertex_normals[c, 0]
        ny = w0 * vertex_normals[a, 1] + u * vertex_normals[b, 1] + v * vertex_normals[c, 1]
        nz = w0 * vertex_normals[a, 2] + u * vertex_normals[b, 2] + v * vertex_normals[c, 2]
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm < 1e-9:
            nx, ny, nz, norm = face_normals[f, 0], face_normals[f, 1], face_normals[f, 2], 1.0
        dx, dy, dz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
        cos_inc = abs(nx * dx + ny * dy + nz * dz) / norm
        r, g, bl = albedo_at(
            origin[0] + dx * t, origin[1] + dy * t, origin[2] + dz * t, seed, palette
        )
        tt = t if t > 1e-4 else 1e-4
        falloff = (ref / tt) ** 2
        highlight = specular * cos_inc**shininess
        px = pixel_index[i]
        image[px, 0] = _tone(exposure * falloff * (r * cos_inc + highlight), gamma)
        image[px, 1] = _tone(exposure * falloff * (g * cos_inc + highlight), gamma)
        image[px, 2] = _tone(exposure * falloff * (bl * cos_inc + highlight), gamma)
        depth[px] = t
        face_out[px] = f
