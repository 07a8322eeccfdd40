"""Rendering: camera rays, diffuse and glossy shading (:mod:`.render`), the exact unshadowed shading
of spherical lights (:mod:`.exact`), the images and panels (:mod:`.figures`)."""
