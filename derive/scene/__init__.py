"""Spherical-light scenes: the application the SH Hessian exists for.

Every module, in the order the data flows (the package has no import cycle: a checked contract,
``[tool.importlinter]`` in pyproject.toml; it imports neither ``derive.codegen`` nor ``derive.bench``):

The scene model
* :mod:`.tables`        the TOML table reader: key paths, unknown keys with a suggestion, strict
  scalars, ranges and vectors, :class:`~.tables.SceneError`;
* :mod:`.materials`     Phong materials and their table;
* :mod:`.receivers`     planes, spheres and meshes, each reading its own table;
* :mod:`.schema`        scene files validated into frozen dataclasses (reference:
  ``scenes/schema.md``; packaged scenes in ``scenes/``);
* :mod:`.planner`       what the scene needs computed, with a reason each (bands, levels, lights,
  cells); ``shh scene --explain`` prints it.

Geometry
* :mod:`.meshes`        triangle-mesh receivers: trimesh files and shapes, Embree rays;
* :mod:`.occupancy`     what a receiver occupies inside a box, as the cells a grid keeps.

The lighting grid
* :mod:`.lighting`      SH lighting of many spherical lights with gradients and Hessians, through
  the generated kernels (compiled where built, else NumPy; counted);
* :mod:`.strategies`    the grid's strategies, each named once: schemes, metrics, rules;
* :mod:`.interpolation` how a grid cell interpolates its corners (Taylor blend, trilinear,
  tricubic Hermite);
* :mod:`.grid`          uniform and adaptive (octree) grids: the NumPy oracle;
* :mod:`.native_grid`   the C++ builder (``shh::grid``) behind the same interface;
* :mod:`.packed`        a grid and the shaded pixels as the flat buffers the lookups read;
* :mod:`.lookup`        the C++ lookup in the extension, and its cost per pixel.

Rendering
* :mod:`.render`        camera rays, diffuse and glossy shading;
* :mod:`.exact`         the exact unshadowed shading of spherical lights (no SH truncation);
* :mod:`.figures`       the images, the comparison panel and the sweep plot.

The run
* :mod:`.simulate`      the grids, timings, the equal-time comparison and the sweep (``shh scene``);
* :mod:`.results`       what a run measured, as dataclasses (``to_dict()``: the JSON);
* :mod:`.report`        the Markdown and JSON reports.

The studies
* :mod:`.order`         the interpolation schemes' order of accuracy (``shh interpolation-order``);
* :mod:`.stability`     what keeps a grid bounded near small lights (``shh stability``);
* :mod:`.calibration`   a scene's dense uniform-grid curve, what paper-class scenes are calibrated by;
* :mod:`.paper_table`   the paper's results table, side by side (``shh paper-table``);
* :mod:`.estimators`    which error estimate places the vertices best (``shh estimators``).
"""
