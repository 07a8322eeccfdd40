"""``shh view``: a WebGL2 page that shades a scene from its lighting grids with the emitted GLSL ES lookup.

* :mod:`.page`   builds the grids and writes the page's folder (static files, scene, grid files, shaders);
* :mod:`.serve`  serves a folder on 127.0.0.1, and drives it in headless Chromium (screenshots, tests);
* ``static/``    the page itself: ``index.html``, ``viewer.js`` (plain WebGL2, a small orbit camera of
  its own) and the viewer's shaders (``shade.vert``, ``shade.frag``, ``lines.*``).
"""
