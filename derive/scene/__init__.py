"""Spherical-light scenes: the application the SH Hessian exists for.

From a scene file to the report, in the order the data flows:

* :mod:`.schema`   TOML scene files, validated (reference: ``scenes/schema.md``; packaged
  scenes in ``scenes/``);
* :mod:`.planner`  what the scene needs computed, with a reason each (bands, levels, lights,
  cells); ``shh scene --explain`` prints it;
* :mod:`.lighting` SH lighting of many spherical lights with gradients and Hessians, through
  the generated kernels (compiled where built, else NumPy; counted);
* :mod:`.grid`     uniform and Hessian-driven adaptive (octree) lighting grids;
* :mod:`.interpolation` how a grid cell interpolates its corners (Taylor blend, trilinear,
  tricubic Hermite);
* :mod:`.meshes`   triangle-mesh receivers: trimesh files and shapes, Embree rays, the cells
  a mesh meets;
* :mod:`.render`   camera rays, receivers, diffuse and glossy shading, images;
* :mod:`.simulate` the run: the grids, timings, the equal-time comparison and the sweep
  (``shh scene``);
* :mod:`.results`  what a run measured, as dataclasses (``to_dict()``: the JSON);
* :mod:`.report`   the Markdown and JSON reports;
* :mod:`.figures`  the images, the comparison panel and the sweep plot.
"""
