// shh view: the scene shaded from its SH lighting grid, in WebGL2 with the emitted GLSL ES lookup.
//
// Reads, from the page's folder (written by `shh view`, derive/viewer/page.py):
//   scene.json   the camera, the grid box, the receivers (triangle surfaces in scene.bin, analytic
//                spheres), the lights, the grids' files, the shaders and the reference images;
//   scene.bin    the surfaces' float32 positions and normals and uint32 triangle indices;
//   grids/*.shhgrid  the grid files (derive/scene/grid/gridfile.py);
//   shaders/     the emitted GLSL ES 3.00 value kernels and grid lookup (generated/glsl/es) and
//                shade.frag, this viewer's main(), pasted after them.
// Every pixel is shaded as `shh scene` shades it (derive/scene/render/render.py): the first
// hit of the ray through the pixel's centre, its normal turned towards the camera, the grid's
// lighting at that point through the lookup, tone mapped (exposure, clamp, gamma 2.2); spheres are
// ray-cast in the fragment shader so that their silhouettes and normals are the analytic ones.
// window.shh reports the page's state to a test driver (derive/viewer/serve.py).
"use strict";

const shh = { ready: false, frames: 0, error: null, grid: null, cells: false, frameMs: null, renderer: null };
window.shh = shh;

const TEXTURE_WIDTH = 2048;   // texels per row of the grid's data textures (WebGL2's least MAX_TEXTURE_SIZE)
const GRID_BUFFERS = [["nodes", "int"], ["leaf_corners", "int"], ["values", "float"], ["gradients", "float"],
                      ["twists", "float"], ["materials", "float"]];
// matplotlib's viridis at 9 stops, as the cell images of `shh scene` colour depth
const VIRIDIS = [[0.267, 0.005, 0.329], [0.283, 0.141, 0.458], [0.254, 0.265, 0.530], [0.207, 0.372, 0.553],
                 [0.164, 0.471, 0.558], [0.128, 0.567, 0.551], [0.135, 0.659, 0.518], [0.267, 0.749, 0.441],
                 [0.478, 0.821, 0.318], [0.741, 0.873, 0.150], [0.993, 0.906, 0.144]];

function fail(message, log) {
  shh.error = message + (log ? "\n" + log : "");
  const status = document.getElementById("status");
  status.textContent = shh.error;
  const canvas = document.getElementById("view");
  canvas.style.display = "none";
}

// --- small linear algebra (column-major 4x4) --------------------------------------------------

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const normalize = (a) => scale(a, 1 / Math.hypot(a[0], a[1], a[2]));

function multiply(a, b) {
  const out = new Float32Array(16);
  for (let c = 0; c < 4; ++c)
    for (let r = 0; r < 4; ++r) {
      let s = 0;
      for (let k = 0; k < 4; ++k) s += a[k * 4 + r] * b[c * 4 + k];
      out[c * 4 + r] = s;
    }
  return out;
}

// The camera of render.camera_rays: forward = target - eye, right = forward x up, true up = right x forward.
function viewMatrix(eye, target, up) {
  const f = normalize(sub(target, eye));
  const r = normalize(cross(f, up));
  const u = cross(r, f);
  return new Float32Array([r[0], u[0], -f[0], 0, r[1], u[1], -f[1], 0, r[2], u[2], -f[2], 0,
                           -dot(r, eye), -dot(u, eye), dot(f, eye), 1]);
}

// Vertical field of view fov (degrees), aspect width / height: a pixel centre's ray is camera_rays' ray.
function perspective(fov, aspect, near, far) {
  const f = 1 / Math.tan((fov * Math.PI) / 360);
  return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / (near - far), -1,
                           0, 0, (2 * far * near) / (near - far), 0]);
}

// --- the grid file ----------------------------------------------------------------------------

function parseGrid(buffer, path) {
  const bytes = new Uint8Array(buffer);
  const magic = String.fromCharCode(...bytes.subarray(0, 8));
  if (magic !== "SHHGRID\n") throw new Error(path + ": not a grid file");
  const words = new DataView(buffer);
  const version = words.getUint32(8, true), length = words.getUint32(12, true);
  if (version !== 1) throw new Error(path + ": grid file version " + version + ", this viewer reads 1");
  const header = JSON.parse(new TextDecoder().decode(bytes.subarray(16, 16 + length)));
  const body = 16 + length;
  const arrays = {};
  for (const [name, entry] of Object.entries(header.arrays)) {
    const count = entry.shape.reduce((a, b) => a * b, 1);
    const kind = { "<i4": Int32Array, "<f4": Float32Array }[entry.dtype];
    if (!kind) throw new Error(path + ": array " + name + " is " + entry.dtype + "; the viewer reads int32 and float32");
    arrays[name] = new kind(buffer, body + entry.offset, count);
  }
  return { header, arrays };
}

// --- WebGL ------------------------------------------------------------------------------------

function compile(gl, type, source, what) {
  const shader = gl.createShader(type);
  gl.shaderSource(shader, source);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS))
    throw new Error("the " + what + " shader failed to compile:\n" + gl.getShaderInfoLog(shader));
  return shader;
}

function link(gl, vertex, fragment, what) {
  const program = gl.createProgram();
  gl.attachShader(program, compile(gl, gl.VERTEX_SHADER, vertex, what + " vertex"));
  gl.attachShader(program, compile(gl, gl.FRAGMENT_SHADER, fragment, what + " fragment"));
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS))
    throw new Error("the " + what + " program failed to link:\n" + gl.getProgramInfoLog(program));
  return program;
}

// A buffer of the flat format as an RGBA32F or RGBA32I texture: element i in component i % 4 of
// texel i / 4, texel n at (n % TEXTURE_WIDTH, n / TEXTURE_WIDTH): the layout glsl/es/shh_grid_lNN.glsl reads.
function dataTexture(gl, array, integer) {
  const texels = Math.max(1, Math.ceil(array.length / 4));
  const rows = Math.ceil(texels / TEXTURE_WIDTH);
  if (rows > gl.getParameter(gl.MAX_TEXTURE_SIZE))
    throw new Error("a grid buffer of " + array.length + " entries does not fit in one texture here");
  const padded = new (integer ? Int32Array : Float32Array)(rows * TEXTURE_WIDTH * 4);
  padded.set(array);
  const texture = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, texture);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
  gl.texImage2D(gl.TEXTURE_2D, 0, integer ? gl.RGBA32I : gl.RGBA32F, TEXTURE_WIDTH, rows, 0,
                integer ? gl.RGBA_INTEGER : gl.RGBA, integer ? gl.INT : gl.FLOAT, padded);
  return texture;
}

function arrayBuffer(gl, target, data) {
  const buffer = gl.createBuffer();
  gl.bindBuffer(target, buffer);
  gl.bufferData(target, data, gl.STATIC_DRAW);
  return buffer;
}

const CUBE = new Float32Array([-1, -1, -1, 1, -1, -1, -1, 1, -1, 1, 1, -1, -1, -1, 1, 1, -1, 1, -1, 1, 1, 1, 1, 1]);
const CUBE_FACES = new Uint16Array([0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7,
                                    0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5]);

async function fetchOk(path, how) {
  const response = await fetch(path);
  if (!response.ok) throw new Error(path + ": " + response.status + " " + response.statusText);
  return how === "json" ? response.json() : how === "text" ? response.text() : response.arrayBuffer();
}

async function main() {
  const params = new URLSearchParams(location.search);
  const canvas = document.getElementById("view");
  const scene = await fetchOk("scene.json", "json");
  const cam = scene.camera;
  document.getElementById("title").textContent = "shh view: " + scene.name;
  canvas.width = cam.width;
  canvas.height = cam.height;
  canvas.style.width = cam.width + "px";
  canvas.style.height = cam.height + "px";
  const gl = canvas.getContext("webgl2", { antialias: false, preserveDrawingBuffer: true, alpha: false });
  if (!gl) {
    fail("This browser gives no WebGL2 context, so the grid cannot be shaded here. WebGL2 is in every current " +
         "browser; it may be turned off (chrome://gpu says why), or the page is shown by a tool without it.");
    return;
  }
  const debug = gl.getExtension("WEBGL_debug_renderer_info");
  shh.renderer = debug ? gl.getParameter(debug.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  const [bin, kernel, lookup, shade, vertex, linesVertex, linesFragment] = await Promise.all([
    fetchOk("scene.bin"), fetchOk(scene.shaders.kernel, "text"), fetchOk(scene.shaders.lookup, "text"),
    fetchOk("shaders/shade.frag", "text"), fetchOk("shaders/shade.vert", "text"),
    fetchOk("shaders/lines.vert", "text"), fetchOk("shaders/lines.frag", "text")]);
  const prefix = "#version 300 es\nprecision highp float;\nprecision highp int;\n#define SHH_GRID_TEXTURE_WIDTH " +
                 TEXTURE_WIDTH + "\n#define SHH_VIEW_BANDS " + scene.bands + "\n";
  const program = link(gl, vertex, prefix + kernel + "\n" + lookup + "\n" +
                       shade.replaceAll("SHADE_L", "shh_grid_shade_" + scene.bands), "shading");
  const lines = link(gl, linesVertex, linesFragment, "cell overlay");

  // the grids' textures, made once per grid and bound when it is shown
  const grids = {};
  for (const [name, path] of Object.entries(scene.grids)) {
    const { header, arrays } = parseGrid(await fetchOk(path), path);
    if (header.bands !== scene.bands) throw new Error(path + ": " + header.bands + " bands, the page shades " + scene.bands);
    const textures = GRID_BUFFERS.map(([buffer, kind]) => dataTexture(gl, arrays[buffer], kind === "int"));
    const d = header.domain;
    grids[name] = { header, textures, lines: cellLines(gl, header, arrays),
      ints: [...d.root, d.max_depth, header.bands, scene.schemes.indexOf(header.scheme), header.stored_twists ? 1 : 0],
      domain: [...d.lo, ...d.hi] };
  }
  const select = document.getElementById("grid");
  for (const name of Object.keys(grids)) select.add(new Option(name, name));
  shh.grid = params.get("grid") && grids[params.get("grid")] ? params.get("grid") : scene.default_grid;
  select.value = shh.grid;

  // surfaces: indexed triangles with vertex normals; spheres and lights: instanced ray-cast cubes
  const surfaces = scene.surfaces.map((s) => {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, arrayBuffer(gl, gl.ARRAY_BUFFER, new Float32Array(bin, s.positions, s.vertices * 3)));
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, arrayBuffer(gl, gl.ARRAY_BUFFER, new Float32Array(bin, s.normals, s.vertices * 3)));
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 3, gl.FLOAT, false, 0, 0);
    arrayBuffer(gl, gl.ELEMENT_ARRAY_BUFFER, new Uint32Array(bin, s.indices, s.triangles * 3));
    gl.bindVertexArray(null);
    return { vao, count: s.triangles * 3, material: s.material };
  });
  const balls = [...scene.spheres.map((s) => [...s.center, s.radius, 0, 0, 0, s.material]),
                 ...scene.lights.map((l) => [...l.center, l.radius, ...l.radiance, -1])];
  const sphereVao = gl.createVertexArray();
  gl.bindVertexArray(sphereVao);
  gl.bindBuffer(gl.ARRAY_BUFFER, arrayBuffer(gl, gl.ARRAY_BUFFER, CUBE));
  gl.enableVertexAttribArray(0);
  gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
  gl.vertexAttrib3f(1, 0, 0, 1);
  const instances = new Float32Array(balls.flat());
  gl.bindBuffer(gl.ARRAY_BUFFER, arrayBuffer(gl, gl.ARRAY_BUFFER, instances));
  const stride = 8 * 4;
  for (const [location, size, offset] of [[2, 3, 0], [3, 1, 12], [4, 3, 16], [5, 1, 28]]) {
    gl.enableVertexAttribArray(location);
    gl.vertexAttribPointer(location, size, gl.FLOAT, false, stride, offset);
    gl.vertexAttribDivisor(location, 1);
  }
  arrayBuffer(gl, gl.ELEMENT_ARRAY_BUFFER, CUBE_FACES);
  gl.bindVertexArray(null);

  const box = scene.box;
  const size = Math.hypot(...sub(box.hi, box.lo));
  const camera = { eye: cam.position.slice(), target: cam.target.slice(), up: cam.up.slice() };
  const uniform = (p, name) => gl.getUniformLocation(p, name);

  function draw() {
    const near = Math.max(1e-4 * size, 1e-3 * Math.hypot(...sub(camera.eye, camera.target)));
    const far = 4 * size + 2 * Math.hypot(...sub(camera.eye, camera.target));
    const vp = multiply(perspective(cam.fov, cam.width / cam.height, near, far),
                        viewMatrix(camera.eye, camera.target, camera.up));
    const grid = grids[shh.grid];
    gl.viewport(0, 0, cam.width, cam.height);
    gl.clearColor(0, 0, 0, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.useProgram(program);
    gl.uniformMatrix4fv(uniform(program, "view_projection"), false, vp);
    gl.uniform3fv(uniform(program, "eye"), camera.eye);
    const forward = normalize(sub(camera.target, camera.eye));
    const right = normalize(cross(forward, camera.up));
    const half = Math.tan((cam.fov * Math.PI) / 360);
    gl.uniform2f(uniform(program, "viewport"), cam.width, cam.height);
    gl.uniform3fv(uniform(program, "ray_forward"), forward);
    gl.uniform3fv(uniform(program, "ray_right"), scale(right, half * cam.width / cam.height));
    gl.uniform3fv(uniform(program, "ray_up"), scale(cross(right, forward), half));
    gl.uniform3fv(uniform(program, "box_lo"), box.lo);
    gl.uniform3fv(uniform(program, "box_hi"), box.hi);
    gl.uniform1f(uniform(program, "exposure"), scene.exposure);
    gl.uniform1iv(uniform(program, "shh_grid_header"), grid.ints);
    gl.uniform1fv(uniform(program, "shh_grid_domain"), grid.domain);
    GRID_BUFFERS.forEach(([name], unit) => {
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(gl.TEXTURE_2D, grid.textures[unit]);
      gl.uniform1i(uniform(program, "shh_grid_" + name + "_texture"), unit);
    });
    gl.disable(gl.CULL_FACE);
    gl.uniform1i(uniform(program, "spheres"), 0);
    for (const s of surfaces) {
      gl.uniform1i(uniform(program, "material"), s.material);
      gl.bindVertexArray(s.vao);
      gl.drawElements(gl.TRIANGLES, s.count, gl.UNSIGNED_INT, 0);
    }
    if (balls.length) {
      // the cubes' far faces: they cover the sphere also when the eye is inside a cube
      gl.enable(gl.CULL_FACE);
      gl.cullFace(gl.FRONT);
      gl.uniform1i(uniform(program, "spheres"), 1);
      gl.bindVertexArray(sphereVao);
      gl.drawElementsInstanced(gl.TRIANGLES, CUBE_FACES.length, gl.UNSIGNED_SHORT, 0, balls.length);
      gl.disable(gl.CULL_FACE);
    }
    if (shh.cells) {
      gl.useProgram(lines);
      gl.uniformMatrix4fv(uniform(lines, "view_projection"), false, vp);
      gl.bindVertexArray(grid.lines.vao);
      gl.drawArrays(gl.LINES, 0, grid.lines.count);
    }
    gl.bindVertexArray(null);
  }

  // One frame, timed to the end of its work (a one-pixel read waits for it).
  const probe = new Uint8Array(4);
  function frame() {
    const start = performance.now();
    draw();
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, probe);
    shh.frameMs = performance.now() - start;
    shh.frames += 1;
    document.getElementById("frame").textContent = "frame: " + shh.frameMs.toFixed(1) + " ms";
    const error = gl.getError();
    if (error !== gl.NO_ERROR) throw new Error("WebGL error " + error + " while drawing");
  }
  let pending = false;
  function redraw() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => {
      pending = false;
      try { frame(); } catch (e) { fail(e.message); }
    });
  }
  // The median of n frames' times (ms) into shh.measured, one frame per task, so that a driver's
  // polls run between frames however long a frame takes.
  shh.measure = (n) => {
    shh.measured = null;
    const times = [];
    const next = () => {
      try { frame(); } catch (e) { fail(e.message); return; }
      times.push(shh.frameMs);
      if (times.length < n) { setTimeout(next, 0); return; }
      times.sort((a, b) => a - b);
      shh.measured = times[Math.floor(n / 2)];
    };
    setTimeout(next, 0);
  };
  shh.setGrid = (name) => { shh.grid = name; select.value = name; showImages(); frame(); };
  shh.setCells = (on) => { shh.cells = on; document.getElementById("cells").checked = on; frame(); };
  shh.home = () => { Object.assign(camera, { eye: cam.position.slice(), target: cam.target.slice(), up: cam.up.slice() }); frame(); };

  select.addEventListener("change", () => shh.setGrid(select.value));
  document.getElementById("cells").addEventListener("change", (e) => shh.setCells(e.target.checked));
  document.getElementById("home").addEventListener("click", () => shh.home());
  orbitControls(canvas, camera, redraw);

  function showImages() {
    const side = document.getElementById("side");
    side.replaceChildren();
    const shown = [["reference", "reference (per pixel, shh scene)"], [shh.grid, shh.grid + " grid (C++ lookup, shh scene)"],
                   [shh.grid + "_error", "|" + shh.grid + " - reference| (shh scene)"]];
    for (const [key, caption] of shown) {
      if (!scene.images[key]) continue;
      const figure = document.createElement("figure");
      const img = new Image();
      img.src = scene.images[key];
      img.width = cam.width;
      const text = document.createElement("figcaption");
      text.textContent = caption + (key === "reference" ? "; the scene file's camera" : "");
      figure.append(img, text);
      side.append(figure);
    }
  }
  showImages();
  document.getElementById("info").textContent = scene.bands + " bands, " + scene.lights.length + " lights";
  frame();
  shh.ready = true;
}

// The leaves' edges, coloured by depth: 12 segments per leaf from its level and cell.
function cellLines(gl, header, arrays) {
  const d = header.domain, level = arrays.leaf_level, ijk = arrays.leaf_ijk;
  const base = [0, 1, 2].map((a) => (d.hi[a] - d.lo[a]) / d.root[a]);
  const data = new Float32Array(level.length * 24 * 6);
  let at = 0;
  for (let k = 0; k < level.length; ++k) {
    const h = base.map((b) => b / 2 ** level[k]);
    const lo = [0, 1, 2].map((a) => d.lo[a] + ijk[3 * k + a] * h[a]);
    const t = Math.min(1, level[k] / Math.max(d.max_depth, 1)) * (VIRIDIS.length - 1);
    const i = Math.min(Math.floor(t), VIRIDIS.length - 2), w = t - i;
    const colour = [0, 1, 2].map((c) => VIRIDIS[i][c] * (1 - w) + VIRIDIS[i + 1][c] * w);
    for (let axis = 0; axis < 3; ++axis)
      for (let corner = 0; corner < 4; ++corner) {
        const p = lo.slice();
        const [b, c] = [(axis + 1) % 3, (axis + 2) % 3];
        if (corner & 1) p[b] += h[b];
        if (corner & 2) p[c] += h[c];
        for (const end of [0, 1]) {
          const q = p.slice();
          q[axis] += end * h[axis];
          data.set([...q, ...colour], at);
          at += 6;
        }
      }
  }
  const vao = gl.createVertexArray();
  gl.bindVertexArray(vao);
  arrayBuffer(gl, gl.ARRAY_BUFFER, data);
  gl.enableVertexAttribArray(0);
  gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 24, 0);
  gl.enableVertexAttribArray(1);
  gl.vertexAttribPointer(1, 3, gl.FLOAT, false, 24, 12);
  gl.bindVertexArray(null);
  return { vao, count: level.length * 24 };
}

// Drag: orbit about the target; shift-drag or right-drag: pan; wheel: zoom.
function orbitControls(canvas, camera, redraw) {
  let last = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => { last = [e.clientX, e.clientY, e.shiftKey || e.button === 2]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { last = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!last) return;
    const dx = e.clientX - last[0], dy = e.clientY - last[1];
    last = [e.clientX, e.clientY, last[2]];
    const offset = sub(camera.eye, camera.target);
    const forward = normalize(scale(offset, -1));
    const right = normalize(cross(forward, camera.up));
    const up = cross(right, forward);
    if (last[2]) {
      const step = Math.hypot(...offset) * 0.002;
      const move = add(scale(right, -dx * step), scale(up, dy * step));
      camera.eye = add(camera.eye, move);
      camera.target = add(camera.target, move);
    } else {
      const rotate = (v, axis, angle) => {   // Rodrigues
        const c = Math.cos(angle), s = Math.sin(angle);
        return add(add(scale(v, c), scale(cross(axis, v), s)), scale(axis, dot(axis, v) * (1 - c)));
      };
      let o = rotate(offset, normalize(camera.up), -dx * 0.005);
      const r = normalize(cross(scale(o, -1), camera.up));
      const turned = rotate(o, r, -dy * 0.005);
      if (Math.abs(dot(normalize(turned), normalize(camera.up))) < 0.995) o = turned;
      camera.eye = add(camera.target, o);
    }
    redraw();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const offset = sub(camera.eye, camera.target);
    camera.eye = add(camera.target, scale(offset, Math.exp(e.deltaY * 0.001)));
    redraw();
  }, { passive: false });
}

main().catch((e) => fail("The viewer stopped: " + e.message));
