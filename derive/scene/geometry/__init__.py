"""Geometry: triangle-mesh receivers (:mod:`.meshes`: trimesh files and shapes, Embree rays) and what a
receiver occupies inside a box (:mod:`.occupancy`: the cells a grid keeps)."""
