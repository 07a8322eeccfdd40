"""Decide what a scene needs computed, with a reason for each decision.

* **Bands.**  A material needs the bands whose convolution factor matters: the smallest L
  with |Lambda_l|/|Lambda_0| <= sh.band_tolerance for every l >= L (diffuse: the clamped
  cosine, whose factors fall like l^-5/2; glossy: the Phong lobe, about exp(-l^2/(2n))), at
  most the 16 bands that are generated.  The lighting carries the largest L any material
  needs; each material's shading sums only its own bands.  ``sh.bands`` = N overrides.
* **Levels.**  The reference image needs values only.  A uniform grid interpolates with
  gradients, so its vertices need the gradient level; only the adaptive grid's error estimate
  needs Hessians.  Each level maps to the generated kernel of exactly that level and L.
* **Lights.**  With grid.cull_tolerance t, a grid vertex skips the lights of smallest bound
  on their shaded contribution (:mod:`derive.scene.grid.lighting`) over the region where the
  vertex's value is used, as many as keep the skipped bounds' sum at most t.  The reference
  is never culled: it is the full computation the culling is checked against.
* **Cells.**  Only cells that are ever shaded are built: those holding a shading point (grid.occupancy
  = "pixels") or meeting a receiver surface ("surfaces"); a dense uniform grid (grid.uniform_cells =
  "all") keeps every cell of the box.  The sentence reads the builders' own GridOptions.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ... import shading
from ...conventions import MAX_BANDS, Level
from ..grid import lighting
from .grid_options import GridOptions


@dataclass(frozen=True)
class MaterialPlan:
    """Shading of one receiver: bands and per-coefficient factors, diffuse and glossy."""
    diffuse_bands: int
    diffuse: np.ndarray
    glossy_bands: int                     # 0 without a glossy lobe
    glossy: np.ndarray


@dataclass(frozen=True)
class Decision:
    topic: str
    choice: str
    reason: str


@dataclass
class Plan:
    scene: object
    bands: int
    materials: dict
    band_weights: np.ndarray              # (3, bands): W_cl, the largest over receivers
    kernel_bound: np.ndarray              # (3,): K_c
    grids: tuple                          # which grids to build: "uniform", "adaptive"
    levels: dict                          # what -> lighting Level
    cull: object                          # (light peaks (N,), tolerance) or None: every light
    decisions: list = field(default_factory=list)

    def kernels(self) -> list:
        """The generated kernels this plan calls: (kernel name, bands, what for)."""
        out = [(level.kernel, self.bands, what) for what, level in self.levels.items()]
        shading_bands = sorted({b for m in self.materials.values() for b in (m.diffuse_bands, m.glossy_bands) if b})
        out += [("sh", b, "shading (normal / reflected direction)") for b in shading_bands]
        return out


def _bands_for(kernel_name: str, factor, tolerance: float):
    needed, ratio, at = shading.bands_needed(factor, tolerance)
    capped = min(needed, MAX_BANDS)
    reason = f"{kernel_name}: |Lambda_l/Lambda_0| <= {tolerance:g} for l >= {needed}"
    if needed > MAX_BANDS:
        reason = (f"{kernel_name}: needs {needed} bands for |Lambda_l/Lambda_0| <= {tolerance:g}; "
                  f"capped at {MAX_BANDS}, the most generated (truncation left: {ratio:.3g} at l = {at})")
    elif needed > 1:
        prev = abs(float(factor(needed - 1)) / float(factor(0)))
        reason += f" (largest left {ratio:.3g} at l = {at}; l = {needed - 1} has {prev:.3g})"
    return capped, reason


def _material_plan(material, bands_override, tolerance, decisions, name) -> MaterialPlan:
    if bands_override is not None:
        ld = bands_override
        decisions.append(Decision(f"bands[{name}]", f"diffuse L = {ld}", "sh.bands is set in the scene"))
    else:
        ld, why = _bands_for("clamped cosine", shading.clamped_cosine_factor, tolerance)
        decisions.append(Decision(f"bands[{name}]", f"diffuse L = {ld}", why))
    lg = 0
    if material.glossy:
        if bands_override is not None:
            lg = bands_override
        else:
            lg, why = _bands_for(f"Phong n = {material.exponent:g}",
                                 lambda l: shading.phong_factor(l, material.exponent), tolerance)
            decisions.append(Decision(f"bands[{name}]", f"glossy L = {lg}", why))
    glossy = shading.per_coefficient(shading.glossy_factors(lg, material.exponent)) if lg else np.zeros(0)
    return MaterialPlan(ld, shading.per_coefficient(shading.diffuse_factors(ld)), lg, glossy)


def band_weights(scene, materials: dict, bands: int) -> np.ndarray:
    """W_cl = max over receivers of albedo_c |D_l| + specular_c |G_l| (0 beyond their bands)."""
    w = np.zeros((3, bands))
    for rec in scene.receivers:
        m = materials[rec.name]
        per = np.zeros((3, bands))
        per[:, :m.diffuse_bands] += np.outer(rec.material.albedo, np.abs(shading.diffuse_factors(m.diffuse_bands)))
        if m.glossy_bands:
            per[:, :m.glossy_bands] += np.outer(rec.material.specular,
                                                np.abs(shading.glossy_factors(m.glossy_bands, rec.material.exponent)))
        w = np.maximum(w, per)
    return w


def _level_choice(level: Level) -> str:
    """A level decision as --explain prints it: the level and its kernel, e.g. "grad (sh_grad)"."""
    return f"{level} ({level.kernel})"


def make_plan(scene, compare: bool = False) -> Plan:
    decisions: list[Decision] = []
    materials = {rec.name: _material_plan(rec.material, scene.sh.bands, scene.sh.band_tolerance, decisions, rec.name)
                 for rec in scene.receivers}
    bands = max(max(m.diffuse_bands, m.glossy_bands) for m in materials.values())
    decisions.append(Decision("bands", f"lighting L = {bands} ({bands * bands} coefficients)",
                              "the most any material needs; each material's shading sums only its own bands"))
    weights = band_weights(scene, materials, bands)
    bound = lighting.kernel_bound(weights)

    mode = scene.grid.mode
    grids = ("uniform", "adaptive") if compare else {"none": (), "uniform": ("uniform",), "adaptive": ("adaptive",)}[mode]
    why_grids = "--compare builds both at equal construction time" if compare else f"grid.mode = {mode!r}"
    levels = {}
    if scene.outputs.image or scene.outputs.irradiance:
        levels["reference"] = Level.VALUE
        decisions.append(Decision("level[reference]", _level_choice(Level.VALUE),
                                  "exact per-pixel lighting needs no derivatives"))
    scheme, metric = scene.grid.interpolation, scene.grid.metric
    if "uniform" in grids:
        if scheme == "trilinear":
            levels["uniform grid"] = Level.VALUE
            decisions.append(Decision("level[uniform grid]", _level_choice(Level.VALUE),
                                      f"{why_grids}; trilinear interpolation reads only the vertices' values, and a "
                                      "uniform grid is never refined, so no gradient or Hessian"))
        else:
            levels["uniform grid"] = Level.GRAD
            decisions.append(Decision("level[uniform grid]", _level_choice(Level.GRAD),
                                      f"{why_grids}; {scheme} interpolation needs gradients at vertices, and a uniform "
                                      "grid is never refined, so no Hessian"))
    if "adaptive" in grids:
        levels["adaptive grid"] = Level.HESSIAN
        why_metric = ("the error estimate 1/8 sum_a |H_aa| h_a^2 needs the Hessian diagonal (the kernel forms only "
                      "the diagonal)" if metric == "diagonal" else
                      f"the {metric} metric needs every Hessian's largest-magnitude eigenvalue, so the full Hessians")
        decisions.append(Decision("level[adaptive grid]", _level_choice(Level.HESSIAN), f"{why_grids}; {why_metric}"))
    if not grids:
        decisions.append(Decision("grid", "none", f"{why_grids}: no gradients or Hessians are evaluated"))

    n = len(scene.lights)
    tol = scene.grid.cull_tolerance
    lights = lighting.Lights.from_scene(scene.lights)
    peaks = lighting.light_peaks(lights, bound)
    cull = (peaks, tol) if tol > 0 else None
    if cull is None:
        decisions.append(Decision("lights", f"all {n} lights at every vertex", "grid.cull_tolerance = 0"))
    elif grids:
        # what that means before any vertex exists: at the domain's corners and centre
        lo, hi = np.array(scene.grid.min), np.array(scene.grid.max)
        probes = np.vstack([np.array([[lo, hi][(k >> a) & 1][a] for a in range(3)]) for k in range(8)] + [(lo + hi) / 2])
        distance = np.linalg.norm(probes[:, None, :] - lights.centers[None], axis=2)
        skips = lighting.skipped_lights(distance, np.zeros(len(probes)), lights.radii, peaks, tol).sum(axis=1)
        decisions.append(Decision(
            "lights", f"per vertex, skip the faintest lights up to cull_tolerance = {tol:g}",
            f"a light's shaded contribution is at most max_c(radiance_c K_c) Omega(d) (K = "
            f"{', '.join(f'{k:.3g}' for k in bound)}); a vertex skips the lights of smallest bound over its cells "
            f"while their sum stays <= {tol:g}; at the domain's corners {int(skips[:8].min())}..{int(skips[:8].max())} "
            f"and at its centre {int(skips[8])} of {n} lights would be skipped"))
    if grids:
        decisions.append(Decision("cells", *GridOptions.of(scene).cells(tuple(grids))))
    return Plan(scene, bands, materials, weights, bound, grids, levels, cull, decisions)


def explain(plan: Plan) -> str:
    s = plan.scene
    lines = [f"scene {s.name!r} ({s.source}): {len(s.lights)} lights, {len(s.receivers)} receivers, "
             f"{s.camera.width}x{s.camera.height} image", ""]
    width = max(len(d.topic) for d in plan.decisions)
    for d in plan.decisions:
        lines.append(f"{d.topic.ljust(width)}  {d.choice}")
        lines.append(f"{' ' * width}    because {d.reason}")
    lines.append("")
    lines.append("kernels called (generated/python/shh_kernels):")
    for name, bands, what in plan.kernels():
        lines.append(f"  {name} L={bands}: {what}")
    return "\n".join(lines) + "\n"
