"""Camera rays, receivers, shading from SH lighting, tone mapping and image files.

Receivers (:mod:`.receivers`) are analytic planes and spheres, and triangle meshes (Embree rays,
hit points recomputed in double precision, interpolated vertex normals); each intersects the
camera rays itself.  A pixel is shaded when its first hit is a
receiver point inside the grid domain; pixels that see a light show its radiance, and all
others are background.  Only shaded pixels enter the error figures.

Shading of a receiver point p with normal n, seen along v, reflected direction r:

    radiance_c = albedo_c sum_lm D_l L_lm,c(p) Y_lm(n) + specular_c sum_lm G_l L_lm,c(p) Y_lm(r),

D_l = Lambda_l/pi of the clamped cosine (Lambertian) and G_l = Lambda_l of the normalised
Phong lobe (n+1)/(2 pi) max(cos, 0)^n (:mod:`derive.shading`), each summed only over the bands
the material needs (:mod:`derive.scene.run.planner`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..grid import lighting
from ..geometry import occupancy
from ..model.receivers import ray_sphere_distance


@dataclass
class Hits:
    """What each pixel sees: ``shaded`` pixels (flat indices) with their receiver index,
    position, normal and reflected direction; ``light_pixels`` with the light's index."""
    width: int
    height: int
    shaded: np.ndarray
    receiver: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    reflected: np.ndarray
    light_pixels: np.ndarray
    light_index: np.ndarray


def camera_rays(camera):
    """Origin (3,) and unit directions (H*W, 3), row-major from the top-left pixel centre."""
    eye, target, up = (np.array(v, float) for v in (camera.position, camera.target, camera.up))
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    half = math.tan(math.radians(camera.fov) / 2)
    aspect = camera.width / camera.height
    xs = (2 * (np.arange(camera.width) + 0.5) / camera.width - 1) * half * aspect
    ys = (1 - 2 * (np.arange(camera.height) + 0.5) / camera.height) * half
    gx, gy = np.meshgrid(xs, ys)
    dirs = forward + gx.reshape(-1, 1) * right + gy.reshape(-1, 1) * true_up
    return eye, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def trace(scene) -> Hits:
    cam = scene.camera
    eye, dirs = camera_rays(cam)
    n_pix = len(dirs)
    best = np.full(n_pix, np.inf)
    what = np.full(n_pix, -1)                         # receiver k, or -(light j) - 2
    normal = np.zeros((n_pix, 3))
    for k, rec in enumerate(scene.receivers):
        t, rec_normal = rec.intersect(eye, dirs)
        closer = t < best
        best[closer], what[closer], normal[closer] = t[closer], k, rec_normal[closer]
    for j, light in enumerate(scene.lights):
        t = ray_sphere_distance(eye, dirs, light.center, light.radius)
        closer = t < best
        best[closer], what[closer] = t[closer], -j - 2
    lo, hi = np.array(scene.grid.min), np.array(scene.grid.max)
    on_receiver = np.flatnonzero(what >= 0)
    p = eye + best[on_receiver, None] * dirs[on_receiver]
    inside = np.all((p >= lo) & (p <= hi), axis=1)
    shaded, p = on_receiver[inside], p[inside]
    receiver = what[shaded]
    normal = normal[shaded]
    view = dirs[shaded]
    facing = np.einsum("ij,ij->i", view, normal)
    normal[facing > 0] *= -1                           # planes and meshes are lit on the side the camera sees
    cos = -np.einsum("ij,ij->i", view, normal)
    reflected = view + 2 * cos[:, None] * normal
    reflected /= np.linalg.norm(reflected, axis=1, keepdims=True)
    lights = np.flatnonzero(what <= -2)
    return Hits(cam.width, cam.height, shaded, receiver, p, normal, reflected, lights, -what[lights] - 2)


def cells_meeting_receivers(receivers):
    """keep(lo, hi) -> bool (n,): the boxes (one lattice of one size per call, as the grid asks)
    that meet a receiver surface, conservatively (:func:`occupancy.cells_meeting`).  The
    receivers' occupancy is taken over the box that bounds the boxes asked about, and kept for
    later calls whose boxes lie inside it: the grid's first call asks for its root cells."""
    held: dict = {}

    def keep(lo, hi):
        lo, hi = np.asarray(lo, float).reshape(-1, 3), np.asarray(hi, float).reshape(-1, 3)
        if not len(lo):
            return np.zeros(0, bool)
        box_lo, box_hi = lo.min(axis=0), hi.max(axis=0)
        if not held or np.any(box_lo < held["lo"]) or np.any(box_hi > held["hi"]):
            held.update(lo=box_lo, hi=box_hi, occupancy=occupancy.Occupancy.merge(
                rec.occupancy(box_lo, box_hi) for rec in receivers))
        return occupancy.cells_meeting(held["occupancy"], lo, hi)
    return keep


class Shader:
    """Per receiver, the shading weights per SH coefficient (3, Ld^2) and (3, Lg^2)."""

    def __init__(self, scene, plan, kernels: lighting.KernelCalls):
        self.scene, self.plan, self.kernels = scene, plan, kernels

    def shade(self, hits: Hits, coefficients: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Outgoing radiance (P, 3) of the shaded pixels ``rows`` (all when None) from their
        lighting coefficients (P, 3, B)."""
        rows = np.arange(len(hits.shaded)) if rows is None else rows
        out = np.zeros((len(rows), 3))
        receiver = hits.receiver[rows]
        for k, rec in enumerate(self.scene.receivers):
            sel = np.flatnonzero(receiver == k)
            if not len(sel):
                continue
            weights = self.plan.materials[rec.name]
            coeff = coefficients[sel]
            lb = weights.diffuse_bands
            y = self.kernels("sh", hits.normal[rows[sel]], lb)[0]
            out[sel] += np.asarray(rec.material.albedo)[None, :] * np.einsum(
                "pci,i,pi->pc", coeff[:, :, :lb * lb], weights.diffuse, y)
            if weights.glossy_bands:
                lg = weights.glossy_bands
                y = self.kernels("sh", hits.reflected[rows[sel]], lg)[0]
                out[sel] += np.asarray(rec.material.specular)[None, :] * np.einsum(
                    "pci,i,pi->pc", coeff[:, :, :lg * lg], weights.glossy, y)
        return out


def assemble(hits: Hits, shaded_radiance: np.ndarray, scene) -> np.ndarray:
    """(H, W, 3) linear radiance: shaded pixels, lights at their radiance, background 0."""
    img = np.zeros((hits.width * hits.height, 3))
    img[hits.shaded] = shaded_radiance
    img[hits.light_pixels] = np.array([scene.lights[j].radiance for j in hits.light_index]).reshape(-1, 3)
    return img.reshape(hits.height, hits.width, 3)


GAMMA = 2.2
"""The display's gamma (tone_map); display-referred grid estimates weigh by its slope."""


def tone_map(radiance: np.ndarray, exposure: float) -> np.ndarray:
    """Display values in [0, 1]: exposure, clamp, gamma 2.2."""
    return np.clip(radiance * exposure, 0.0, 1.0) ** (1 / GAMMA)


def image_error(display: np.ndarray, reference: np.ndarray, hits: Hits) -> dict:
    """RMSE and PSNR (peak 1) of display values over the shaded pixels, all channels."""
    return display_error(display.reshape(-1, 3)[hits.shaded], reference.reshape(-1, 3)[hits.shaded])


def display_error(a: np.ndarray, b: np.ndarray) -> dict:
    """RMSE and PSNR (peak 1) of display values a against b (pixels, 3), all channels."""
    rmse = float(np.sqrt(np.mean((a - b) ** 2))) if len(a) else 0.0
    psnr = float("inf") if rmse == 0 else 20 * math.log10(1.0 / rmse)
    return {"rmse": rmse, "psnr": psnr}


def pyplot():
    """matplotlib.pyplot on the headless Agg backend (imported only when images are made)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def write_png(path, rgb: np.ndarray) -> None:
    pyplot().imsave(path, np.clip(rgb, 0, 1), metadata={"Software": None})


def heat_map(error: np.ndarray, vmax: float) -> np.ndarray:
    """RGB of |error| (H, W) on the inferno colour map, 0 .. vmax."""
    import matplotlib
    cmap = matplotlib.colormaps["inferno"]
    return cmap(np.clip(error / vmax, 0, 1) if vmax > 0 else np.zeros_like(error))[..., :3]


def cell_picture(hits: Hits, leaf: np.ndarray, depth: np.ndarray, max_depth: int) -> np.ndarray:
    """RGB picture of the grid cells each shaded pixel falls in: colour = depth, black edges."""
    import matplotlib
    h, w = hits.height, hits.width
    ids = np.full(h * w, -1)
    ids[hits.shaded] = leaf
    lv = np.full(h * w, -1.0)
    lv[hits.shaded] = depth[leaf]
    cmap = matplotlib.colormaps["viridis"]
    rgb = cmap(np.clip(lv / max(max_depth, 1), 0, 1))[..., :3]
    rgb[lv < 0] = 0.5
    ids = ids.reshape(h, w)
    edge = np.zeros((h, w), bool)
    edge[:, 1:] |= ids[:, 1:] != ids[:, :-1]
    edge[1:, :] |= ids[1:, :] != ids[:-1, :]
    rgb = rgb.reshape(h, w, 3)
    rgb[edge & (ids >= 0)] = 0.0
    return rgb
