"""Spherical-light scenes: the application the SH Hessian exists for.

Six subpackages, from the bottom up: each imports only from those before it (a checked contract,
``[tool.importlinter]`` in pyproject.toml; no import cycle at any depth), and the method, below
the studies, imports neither ``derive.codegen`` nor ``derive.bench``.

:mod:`.geometry`
* :mod:`.geometry.meshes`     triangle-mesh receivers: trimesh files and shapes, Embree rays;
* :mod:`.geometry.occupancy`  what a receiver occupies inside a box, as the cells a grid keeps.

:mod:`.grid`, the lighting grid
* :mod:`.grid.lighting`       SH lighting of many spherical lights with gradients and Hessians,
  through the generated kernels (compiled where built, else NumPy; counted);
* :mod:`.grid.strategies`     the grid's strategies, each named once: schemes, metrics, rules;
* :mod:`.grid.interpolation`  how a grid cell interpolates its corners (Taylor blend, trilinear,
  tricubic Hermite);
* :mod:`.grid.grid`           uniform and adaptive (octree) grids: the NumPy oracle;
* :mod:`.grid.native_grid`    the C++ builder (``shh::grid``) behind the same interface;
* :mod:`.grid.packed`         a grid and the shaded pixels as the flat buffers the lookups read;
* :mod:`.grid.gridfile`       the grid file (.shhgrid): a packed grid another renderer loads;
* :mod:`.grid.lookup`         the C++ lookup in the extension, and its cost per pixel.

:mod:`.model`, the scene model (above the grid: it validates the grid settings against
:mod:`.grid.strategies`)
* :mod:`.model.tables`        the typed table reader, on msgspec: the field types (finite numbers
  in ranges, integers, choices, vectors), strict conversion, unknown keys with a suggestion, the
  messages at their key paths, ``SceneError``;
* :mod:`.model.rules`         the domain rules, in one place: what relates keys or the geometry;
* :mod:`.model.materials`     Phong materials and their table;
* :mod:`.model.receivers`     planes, spheres and meshes, each declaring and reading its own table;
* :mod:`.model.schema`        scene files validated into frozen dataclasses (reference:
  ``model/scenes/schema.md``; the packaged scenes in ``model/scenes/``);
* :mod:`.model.reference`     the reference's tables of keys, rendered from the declared tables
  (``shh scene-reference``).

:mod:`.render`
* :mod:`.render.render`       camera rays, diffuse and glossy shading;
* :mod:`.render.exact`        the exact unshadowed shading of spherical lights (no SH truncation);
* :mod:`.render.figures`      the images, the comparison panel and the sweep plot.

:mod:`.run`, ``shh scene``
* :mod:`.run.planner`         what the scene needs computed, with a reason each (bands, levels,
  lights, cells); ``shh scene --explain`` prints it;
* :mod:`.run.grid_options`    the scene's ``[grid]`` settings as the builders take them, read once (the
  planner's explanation reads the same);
* :mod:`.run.simulate`        the grids, timings, the equal-time comparison and the sweep;
* :mod:`.run.results`         what a run measured, as dataclasses (``to_dict()``: the JSON);
* :mod:`.run.report`          the Markdown and JSON reports.

:mod:`.studies`
* :mod:`.studies.order`       the interpolation schemes' order of accuracy (``shh interpolation-order``);
* :mod:`.studies.stability`   what keeps a grid bounded near small lights (``shh stability``);
* :mod:`.studies.calibration` a scene's dense uniform-grid curve, what paper-class scenes are
  calibrated by;
* :mod:`.studies.paper_table` the paper's results table, side by side (``shh paper-table``);
* :mod:`.studies.estimators`  which error estimate places the vertices best (``shh estimators``).
"""
