// fastrod view: the page's script. Written by hand on WebGL and canvas 2D (no library): it
// inflates the data block, draws the arm layers in 3-D, and plots strains and errors.
// Data layout and precision: crates/fastrod-view/src/encode.rs; guide: docs/viewer.md.
"use strict";
(() => {
  const $ = (id) => document.getElementById(id);
  const meta = JSON.parse($("fastrod-meta").textContent);
  const api = {
    ready: false, frames: meta.frames, frame: 0, drawn: 0, drawnFrame: -1, openMs: NaN,
    layers: meta.layers.map((l) => l.name), setFrame: null, probe: null, error: null,
    timings: { script: performance.now() },
  };
  window.fastrodView = api;

  function fail(err) {
    const box = $("message");
    box.hidden = false;
    box.textContent = "fastrod view: " + (err && err.message ? err.message : String(err));
    api.error = box.textContent;
    console.error(err);
  }

  // ---------------------------------------------------------------- data
  async function base64Bytes(text) {
    if (typeof Uint8Array.fromBase64 === "function") return Uint8Array.fromBase64(text);
    try {
      const res = await fetch("data:application/octet-stream;base64," + text);
      return new Uint8Array(await res.arrayBuffer());
    } catch (e) {
      const bin = atob(text);
      const out = new Uint8Array(bin.length);
      for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
      return out;
    }
  }

  async function inflate(bytes) {
    if (typeof DecompressionStream !== "function") {
      throw new Error("this browser cannot decompress the data (no DecompressionStream); use a current Firefox, Chrome, Edge or Safari");
    }
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  }

  // 16-bit codes stored as residuals of a prediction: optionally along the frame (to the
  // previous vector), then in time (order 0: none, 1: the previous frame, 2: linear
  // extrapolation 2c[t-1] - c[t-2]). Residuals are zigzag-coded (0, -1, 1, -2, ... as
  // 0, 1, 2, 3, ...) in one byte, or 255 and two bytes; value = centre[c] + step[c] * code
  // (encode.rs). Kept as codes; frames are decoded on demand.
  class Quantised {
    constructor(a, bytes) {
      const n = a.count, f = a.frame, order = a.order;
      const codes = new Int16Array(n); // assignment wraps mod 2^16, as the encoder does
      let p = a.offset;
      for (let i = 0; i < n; i++) {
        let z = bytes[p++];
        if (z === 255) { z = bytes[p] | (bytes[p + 1] << 8); p += 2; }
        codes[i] = (z >>> 1) ^ -(z & 1);
      }
      if (p !== a.offset + a.bytes) throw new Error(`array ${a.name} is damaged`);
      if (order === 1) {
        for (let i = f; i < n; i++) codes[i] += codes[i - f];
      } else if (order === 2) {
        for (let i = f; i < Math.min(2 * f, n); i++) codes[i] += codes[i - f];
        for (let i = 2 * f; i < n; i++) codes[i] += 2 * codes[i - f] - codes[i - 2 * f];
      }
      if (a.spatial) {
        // differences to the previous vector of the frame: sum them back along the frame
        const c = a.components;
        for (let base = 0; base < n; base += f) for (let j = c; j < f; j++) codes[base + j] += codes[base + j - c];
      }
      this.codes = codes;
      this.size = f;
      this.components = a.components;
      this.centre = a.centre;
      this.step = a.step;
    }
    frame(t, out) {
      const f = this.size, c = this.components, base = t * f, codes = this.codes;
      const centre = this.centre, step = this.step;
      out = out || new Float64Array(f);
      for (let j = 0; j < f; j++) {
        const k = j % c;
        out[j] = centre[k] + step[k] * codes[base + j];
      }
      return out;
    }
  }

  function decodeArrays(bytes) {
    const out = {};
    for (const a of meta.arrays) {
      if (a.type === "f32") {
        out[a.name] = new Float32Array(bytes.buffer.slice(bytes.byteOffset + a.offset, bytes.byteOffset + a.offset + 4 * a.count));
      } else if (a.type === "u8") {
        out[a.name] = bytes.subarray(a.offset, a.offset + a.count);
      } else if (a.type === "v8") {
        out[a.name] = new Quantised(a, bytes);
      } else {
        throw new Error("unknown array type " + a.type);
      }
    }
    return out;
  }

  // ---------------------------------------------------------------- small linear algebra
  const V = {
    sub: (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]],
    add: (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]],
    scale: (a, s) => [a[0] * s, a[1] * s, a[2] * s],
    dot: (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
    cross: (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
    norm: (a) => Math.hypot(a[0], a[1], a[2]),
    unit: (a) => { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; },
    axis: (i) => { const e = [0, 0, 0]; e[((i % 3) + 3) % 3] = 1; return e; },
  };
  // 4×4 matrices, column-major (WebGL's order)
  function mul4(a, b) {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      o[c * 4 + r] = s;
    }
    return o;
  }
  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), o = new Float32Array(16);
    o[0] = f / aspect; o[5] = f; o[10] = (far + near) / (near - far); o[11] = -1;
    o[14] = (2 * far * near) / (near - far);
    return o;
  }
  function ortho(halfW, halfH, near, far) {
    const o = new Float32Array(16);
    o[0] = 1 / halfW; o[5] = 1 / halfH; o[10] = -2 / (far - near); o[14] = -(far + near) / (far - near); o[15] = 1;
    return o;
  }
  // rotation (w, x, y, z) → columns d1, d2, d3
  function quatFrame(q, i) {
    let w = q[i], x = q[i + 1], y = q[i + 2], z = q[i + 3];
    const n = Math.hypot(w, x, y, z) || 1;
    w /= n; x /= n; y /= n; z /= n;
    return [
      [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)],
      [2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)],
      [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)],
    ];
  }
  function hexColor(h) {
    return [parseInt(h.slice(1, 3), 16) / 255, parseInt(h.slice(3, 5), 16) / 255, parseInt(h.slice(5, 7), 16) / 255];
  }
  function css(c, a) {
    const r = Math.round(c[0] * 255), g = Math.round(c[1] * 255), b = Math.round(c[2] * 255);
    return a === undefined ? `rgb(${r},${g},${b})` : `rgba(${r},${g},${b},${a})`;
  }
  const darker = (c, k) => c.map((v) => v * (1 - k));

  // ---------------------------------------------------------------- numbers and axes
  function niceStep(x) {
    const e = Math.floor(Math.log10(x)), f = x / Math.pow(10, e);
    return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * Math.pow(10, e);
  }
  function fmt(v) {
    if (v === 0) return "0";
    const a = Math.abs(v);
    if (a >= 1e-3 && a < 1e5) return String(parseFloat(v.toPrecision(4)));
    return v.toExponential(1).replace("e+", "e");
  }
  function metres(x) {
    const t = (s) => String(parseFloat(s));
    if (Math.abs(x) >= 1) return t(x.toFixed(3)) + " m";
    if (Math.abs(x) >= 0.01) return t((x * 100).toFixed(2)) + " cm";
    return t((x * 1000).toFixed(3)) + " mm";
  }
  function seconds(t) {
    return (Math.abs(t) >= 100 ? t.toFixed(1) : t.toFixed(3)) + " s";
  }

  // ---------------------------------------------------------------- scene
  let A; // decoded arrays
  const T = meta.frames;
  // the vertical axis (the floor is below along it); h1, h2 = the next two keep the frame
  // right-handed. Changed with the page's "up" choice (setUp).
  let vAxis = meta.vertical, h1 = (vAxis + 1) % 3, h2 = (vAxis + 2) % 3;
  let up = V.axis(vAxis);
  const length = meta.length;
  const layers = [];
  const opt = { tube: true, frames: false, markers: true, grid: true, ortho: false };
  let current = 0;

  function setupLayers() {
    meta.layers.forEach((m, i) => {
      const L = { m, index: i, visible: true, color: hexColor(m.color), truth: m.truth_like };
      if (m.arm) {
        L.n = m.arm.elements;
        L.x = A[m.position];
        L.q = A[m.quaternion];
        L.xbuf = new Float64Array(3 * (L.n + 1));
        L.samples = m.arm.director_elements;
        L.qbuf = new Float64Array(4 * L.samples.length);
        L.strain = {};
        for (const c of meta.components) if (m.strain[c.name]) L.strain[c.name] = A[m.strain[c.name]];
        if (m.model_markers) { L.mm = A[m.model_markers]; L.mmbuf = new Float64Array(L.mm.size); }
        const r = m.arm.radius;
        L.nodeRadius = new Float64Array(L.n + 1);
        for (let j = 0; j <= L.n; j++) {
          const a = r[Math.max(0, j - 1)], b = r[Math.min(L.n - 1, j)];
          L.nodeRadius[j] = j === 0 ? b : j === L.n ? a : 0.5 * (a + b);
        }
      }
      if (m.markers) {
        L.mk = m.markers;
        L.mx = A[m.markers.position];
        L.mq = A[m.markers.quaternion];
        L.valid = A[m.markers.valid];
        L.mxbuf = new Float64Array(3 * m.markers.count);
        L.mqbuf = new Float64Array(4 * m.markers.count);
      }
      if (m.error) L.error = A[m.error];
      if (m.centreline_error) { L.ce = A[m.centreline_error]; L.tip = A[m.tip_error]; }
      layers.push(L);
    });
  }

  // the arm's radius near arc length s (for marker sizes)
  function radiusAt(s) {
    for (const L of layers) {
      if (!L.n) continue;
      const se = L.m.arm.s_element;
      let k = 0;
      while (k < se.length - 1 && se[k] < s) k++;
      return L.m.arm.radius[k];
    }
    return 0.01 * length;
  }

  // ---------------------------------------------------------------- camera
  const lo = meta.bbox[0], hi = meta.bbox[1];
  const centre = [0, 1, 2].map((a) => 0.5 * (lo[a] + hi[a]));
  const extent = Math.max(V.norm(V.sub(hi, lo)), 0.2 * length, 1e-3);
  const fov = (35 * Math.PI) / 180;
  const cam = {};
  // what the camera frames: the arms and markers over all frames, and the floor grid
  function framedSphere() {
    const a = lo.slice(), b = hi.slice();
    for (const p of [world(grid.a0, grid.b0, grid.floor), world(grid.a1, grid.b1, grid.floor)]) {
      for (let i = 0; i < 3; i++) { a[i] = Math.min(a[i], p[i]); b[i] = Math.max(b[i], p[i]); }
    }
    return { centre: [0, 1, 2].map((i) => 0.5 * (a[i] + b[i])), radius: 0.5 * V.norm(V.sub(b, a)) };
  }
  function resetCamera(az, el) {
    const sphere = framedSphere();
    const aspect = viewport.w / viewport.h;
    const narrow = aspect >= 1 ? fov : 2 * Math.atan(Math.tan(fov / 2) * aspect);
    cam.target = sphere.centre;
    cam.dist = (1.0 * sphere.radius) / Math.sin(narrow / 2);
    cam.az = az === undefined ? (35 * Math.PI) / 180 : az;
    cam.el = el === undefined ? (18 * Math.PI) / 180 : el;
    requestRender();
  }
  function cameraBasis() {
    const ce = Math.cos(cam.el);
    const back = V.add(V.add(V.scale(V.axis(h1), ce * Math.cos(cam.az)), V.scale(V.axis(h2), ce * Math.sin(cam.az))), V.scale(up, Math.sin(cam.el)));
    const right = V.unit(V.cross(up, back));
    return { back, right, upc: V.cross(back, right) };
  }
  let viewport = { w: 1, h: 1, dpr: 1 };
  let matrices = null;
  function computeMatrices() {
    const { back, right, upc } = cameraBasis();
    const eye = V.add(cam.target, V.scale(back, cam.dist));
    const view = new Float32Array([
      right[0], upc[0], back[0], 0,
      right[1], upc[1], back[1], 0,
      right[2], upc[2], back[2], 0,
      -V.dot(right, eye), -V.dot(upc, eye), -V.dot(back, eye), 1,
    ]);
    const aspect = viewport.w / viewport.h;
    const near = cam.dist / 50, far = cam.dist * 50;
    const halfH = cam.dist * Math.tan(fov / 2);
    const proj = opt.ortho ? ortho(halfH * aspect, halfH, near, far) : perspective(fov, aspect, near, far);
    matrices = { view, proj, viewProj: mul4(proj, view), right, upc, back, halfH };
  }
  // world → CSS pixels (null behind the camera)
  function project(p) {
    const m = matrices.viewProj;
    const x = m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12];
    const y = m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13];
    const w = m[3] * p[0] + m[7] * p[1] + m[11] * p[2] + m[15];
    if (w <= 1e-9) return null;
    return [(x / w * 0.5 + 0.5) * viewport.w, (0.5 - y / w * 0.5) * viewport.h];
  }

  // ---------------------------------------------------------------- WebGL
  const glCanvas = $("gl");
  const gl = glCanvas.getContext("webgl", { antialias: true, alpha: false, preserveDrawingBuffer: true });
  const MESH_VS = `
attribute vec3 a_pos; attribute vec3 a_nrm; attribute float a_stripe;
uniform mat4 u_proj; uniform mat4 u_view; uniform vec4 u_model;
varying vec3 v_nrm; varying vec3 v_pos; varying float v_stripe;
void main() {
  vec4 p = u_view * vec4(a_pos * u_model.w + u_model.xyz, 1.0);
  v_pos = p.xyz; v_nrm = (u_view * vec4(a_nrm, 0.0)).xyz; v_stripe = a_stripe;
  gl_Position = u_proj * p;
}`;
  const MESH_FS = `
precision mediump float;
uniform vec3 u_color; uniform float u_alpha; uniform float u_stripe; uniform float u_ortho;
varying vec3 v_nrm; varying vec3 v_pos; varying float v_stripe;
void main() {
  vec3 n = normalize(v_nrm);
  if (!gl_FrontFacing) n = -n;
  vec3 e = u_ortho > 0.5 ? vec3(0.0, 0.0, 1.0) : normalize(-v_pos);
  vec3 l = normalize(vec3(-0.45, 0.65, 0.62));
  float diffuse = max(dot(n, l), 0.0), facing = max(dot(n, e), 0.0);
  float spec = pow(max(dot(n, normalize(l + e)), 0.0), 48.0);
  float s = u_stripe * smoothstep(0.84, 0.92, v_stripe);
  vec3 base = mix(u_color, vec3(0.97, 0.97, 0.95), 0.78 * s);
  vec3 c = base * (0.40 + 0.50 * diffuse + 0.18 * facing) + vec3(0.28) * spec;
  gl_FragColor = vec4(c, u_alpha);
}`;
  // screen-space thick lines: each segment a quad, widened in pixels, ends extended by half a
  // width so that a polyline's joints close
  const LINE_VS = `
attribute vec3 a_a; attribute vec3 a_b; attribute vec2 a_corner; attribute vec4 a_color; attribute float a_width;
uniform mat4 u_viewProj; uniform vec2 u_viewport;
varying vec4 v_color;
void main() {
  vec4 ca = u_viewProj * vec4(a_a, 1.0), cb = u_viewProj * vec4(a_b, 1.0);
  vec2 sa = ca.xy / ca.w * u_viewport * 0.5, sb = cb.xy / cb.w * u_viewport * 0.5;
  vec2 d = sb - sa; float len = length(d);
  vec2 dir = len > 1e-4 ? d / len : vec2(1.0, 0.0);
  vec2 nrm = vec2(-dir.y, dir.x);
  vec4 c = mix(ca, cb, a_corner.x);
  vec2 off = (nrm * a_corner.y + dir * (2.0 * a_corner.x - 1.0)) * 0.5 * a_width;
  c.xy += off / (u_viewport * 0.5) * c.w;
  gl_Position = c; v_color = a_color;
}`;
  const LINE_FS = `
precision mediump float; varying vec4 v_color;
void main() { gl_FragColor = v_color; }`;

  function program(vs, fs) {
    const p = gl.createProgram();
    for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(s));
      gl.attachShader(p, s);
    }
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error("program: " + gl.getProgramInfoLog(p));
    const info = { p, a: {}, u: {} };
    for (let i = 0; i < gl.getProgramParameter(p, gl.ACTIVE_ATTRIBUTES); i++) {
      const n = gl.getActiveAttrib(p, i).name;
      info.a[n] = gl.getAttribLocation(p, n);
    }
    for (let i = 0; i < gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS); i++) {
      const n = gl.getActiveUniform(p, i).name;
      info.u[n] = gl.getUniformLocation(p, n);
    }
    return info;
  }

  let meshProg, lineProg, sphere, meshBuf, lineBuf, indexCache = {};
  const SIDES = 18;

  function setupGL() {
    meshProg = program(MESH_VS, MESH_FS);
    lineProg = program(LINE_VS, LINE_FS);
    meshBuf = gl.createBuffer();
    lineBuf = gl.createBuffer();
    // a unit sphere: positions are normals; stripe off
    const rings = 10, segs = 16, v = [], idx = [];
    for (let i = 0; i <= rings; i++) {
      const th = (Math.PI * i) / rings;
      for (let j = 0; j <= segs; j++) {
        const ph = (2 * Math.PI * j) / segs;
        const p = [Math.sin(th) * Math.cos(ph), Math.sin(th) * Math.sin(ph), Math.cos(th)];
        v.push(p[0], p[1], p[2], p[0], p[1], p[2], 0);
      }
    }
    for (let i = 0; i < rings; i++) for (let j = 0; j < segs; j++) {
      const a = i * (segs + 1) + j, b = a + segs + 1;
      idx.push(a, b, a + 1, b, b + 1, a + 1);
    }
    sphere = { vbo: gl.createBuffer(), ibo: gl.createBuffer(), count: idx.length };
    gl.bindBuffer(gl.ARRAY_BUFFER, sphere.vbo);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(v), gl.STATIC_DRAW);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, sphere.ibo);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint16Array(idx), gl.STATIC_DRAW);
  }

  // indices of a tube of `nodes` rings of SIDES vertices, with a cap fan at each end
  function tubeIndices(nodes) {
    if (indexCache[nodes]) return indexCache[nodes];
    const idx = [];
    for (let j = 0; j < nodes - 1; j++) for (let s = 0; s < SIDES; s++) {
      const a = j * SIDES + s, b = j * SIDES + ((s + 1) % SIDES);
      // counter-clockwise seen from outside: (d1 → d2) × d3 points outwards
      idx.push(a, b, a + SIDES, b, b + SIDES, a + SIDES);
    }
    const capBase = nodes * SIDES;
    for (let e = 0; e < 2; e++) {
      const c = capBase + e * (SIDES + 1);
      for (let s = 0; s < SIDES; s++) {
        const p = c + 1 + s, q = c + 1 + ((s + 1) % SIDES);
        if (e === 0) idx.push(c, q, p); // the base cap faces −d3
        else idx.push(c, p, q); // the tip cap faces +d3
      }
    }
    const ibo = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint16Array(idx), gl.STATIC_DRAW);
    return (indexCache[nodes] = { ibo, count: idx.length });
  }

  // the frame (quaternion) at a fractional element index e, interpolated (nlerp) between
  // the elements whose directors the page carries (html.rs: director_elements)
  function quatAt(L, e) {
    const s = L.samples, q = L.qbuf;
    let i = 0;
    while (i < s.length - 2 && s[i + 1] < e) i++;
    const span = s[i + 1] - s[i];
    const u = span > 0 ? Math.max(0, Math.min(1, (e - s[i]) / span)) : 0;
    const a = 4 * i, b = 4 * (i + 1);
    if (s.length === 1) return [q[0], q[1], q[2], q[3]];
    const sign = q[a] * q[b] + q[a + 1] * q[b + 1] + q[a + 2] * q[b + 2] + q[a + 3] * q[b + 3] < 0 ? -1 : 1;
    return [0, 1, 2, 3].map((c) => (1 - u) * q[a + c] + u * sign * q[b + c]);
  }
  // node frames: the element frames on either side averaged (cross-sections ⟂ d3, so a
  // sheared rod shows its shear)
  function nodeFrames(L) {
    const n = L.n, frames = new Array(n + 1);
    for (let j = 0; j <= n; j++) frames[j] = quatFrame(quatAt(L, Math.max(0, Math.min(n - 1, j - 0.5))), 0);
    return frames;
  }

  function tubeVertices(L, frames) {
    const n = L.n, x = L.xbuf, nodes = n + 1;
    const out = new Float32Array((nodes * SIDES + 2 * (SIDES + 1)) * 7);
    let o = 0;
    const put = (p, nrm, stripe) => {
      out[o++] = p[0]; out[o++] = p[1]; out[o++] = p[2];
      out[o++] = nrm[0]; out[o++] = nrm[1]; out[o++] = nrm[2]; out[o++] = stripe;
    };
    for (let j = 0; j < nodes; j++) {
      const [d1, d2] = frames[j], r = L.nodeRadius[j];
      for (let s = 0; s < SIDES; s++) {
        const th = (2 * Math.PI * s) / SIDES, c = Math.cos(th), sn = Math.sin(th);
        const nrm = [c * d1[0] + sn * d2[0], c * d1[1] + sn * d2[1], c * d1[2] + sn * d2[2]];
        put([x[3 * j] + r * nrm[0], x[3 * j + 1] + r * nrm[1], x[3 * j + 2] + r * nrm[2]], nrm, c);
      }
    }
    for (const j of [0, n]) {
      const [d1, d2, d3] = frames[j], r = L.nodeRadius[j], nrm = j === 0 ? V.scale(d3, -1) : d3;
      const p0 = [x[3 * j], x[3 * j + 1], x[3 * j + 2]];
      put(p0, nrm, 0);
      for (let s = 0; s < SIDES; s++) {
        const th = (2 * Math.PI * s) / SIDES, c = Math.cos(th), sn = Math.sin(th);
        put([p0[0] + r * (c * d1[0] + sn * d2[0]), p0[1] + r * (c * d1[1] + sn * d2[1]), p0[2] + r * (c * d1[2] + sn * d2[2])], nrm, 0);
      }
    }
    return out;
  }

  function useMesh(vbo) {
    const P = meshProg;
    gl.useProgram(P.p);
    gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
    gl.enableVertexAttribArray(P.a.a_pos);
    gl.vertexAttribPointer(P.a.a_pos, 3, gl.FLOAT, false, 28, 0);
    gl.enableVertexAttribArray(P.a.a_nrm);
    gl.vertexAttribPointer(P.a.a_nrm, 3, gl.FLOAT, false, 28, 12);
    gl.enableVertexAttribArray(P.a.a_stripe);
    gl.vertexAttribPointer(P.a.a_stripe, 1, gl.FLOAT, false, 28, 24);
    gl.uniformMatrix4fv(P.u.u_proj, false, matrices.proj);
    gl.uniformMatrix4fv(P.u.u_view, false, matrices.view);
    gl.uniform1f(P.u.u_ortho, opt.ortho ? 1 : 0);
  }
  function disableMesh() {
    const P = meshProg;
    gl.disableVertexAttribArray(P.a.a_pos);
    gl.disableVertexAttribArray(P.a.a_nrm);
    gl.disableVertexAttribArray(P.a.a_stripe);
  }

  function drawTube(L, frames, alpha) {
    const verts = tubeVertices(L, frames);
    const { ibo, count } = tubeIndices(L.n + 1);
    gl.bindBuffer(gl.ARRAY_BUFFER, meshBuf);
    gl.bufferData(gl.ARRAY_BUFFER, verts, gl.DYNAMIC_DRAW);
    useMesh(meshBuf);
    const P = meshProg;
    gl.uniform4f(P.u.u_model, 0, 0, 0, 1);
    gl.uniform3fv(P.u.u_color, L.color);
    gl.uniform1f(P.u.u_alpha, alpha);
    gl.uniform1f(P.u.u_stripe, 1);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
    gl.drawElements(gl.TRIANGLES, count, gl.UNSIGNED_SHORT, 0);
    disableMesh();
  }

  function drawSpheres(list) {
    if (!list.length) return;
    useMesh(sphere.vbo);
    const P = meshProg;
    gl.uniform1f(P.u.u_stripe, 0);
    gl.uniform1f(P.u.u_alpha, 1);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, sphere.ibo);
    for (const s of list) {
      gl.uniform4f(P.u.u_model, s.p[0], s.p[1], s.p[2], s.r);
      gl.uniform3fv(P.u.u_color, s.color);
      gl.drawElements(gl.TRIANGLES, sphere.count, gl.UNSIGNED_SHORT, 0);
    }
    disableMesh();
  }

  // a batch of thick line segments: push(a, b, rgba, widthPx)
  class Lines {
    constructor() { this.data = []; }
    push(a, b, c, w) {
      const corners = [[0, -1], [1, -1], [1, 1], [0, -1], [1, 1], [0, 1]];
      for (const [x, y] of corners) this.data.push(a[0], a[1], a[2], b[0], b[1], b[2], x, y, c[0], c[1], c[2], c.length > 3 ? c[3] : 1, w);
    }
    polyline(pts, c, w) { for (let i = 0; i + 1 < pts.length; i++) this.push(pts[i], pts[i + 1], c, w); }
    draw() {
      if (!this.data.length) return;
      const P = lineProg, stride = 52;
      gl.useProgram(P.p);
      gl.bindBuffer(gl.ARRAY_BUFFER, lineBuf);
      gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(this.data), gl.DYNAMIC_DRAW);
      const attrs = [["a_a", 3, 0], ["a_b", 3, 12], ["a_corner", 2, 24], ["a_color", 4, 32], ["a_width", 1, 48]];
      for (const [n, size, off] of attrs) {
        gl.enableVertexAttribArray(P.a[n]);
        gl.vertexAttribPointer(P.a[n], size, gl.FLOAT, false, stride, off);
      }
      gl.uniformMatrix4fv(P.u.u_viewProj, false, matrices.viewProj);
      gl.uniform2f(P.u.u_viewport, glCanvas.width, glCanvas.height);
      gl.drawArrays(gl.TRIANGLES, 0, this.data.length / 13);
      for (const [n] of attrs) gl.disableVertexAttribArray(P.a[n]);
    }
  }

  // ---------------------------------------------------------------- the grid (a floor)
  let gridStep, grid;
  function setUp(axis) {
    vAxis = axis; h1 = (axis + 1) % 3; h2 = (axis + 2) % 3; up = V.axis(axis);
    gridStep = niceStep(Math.max(hi[h1] - lo[h1], hi[h2] - lo[h2], 0.3 * length) / 6);
    const pad = 0.08 * length;
    const snap = (x, upw) => (upw ? Math.ceil(x / gridStep) : Math.floor(x / gridStep)) * gridStep;
    grid = {
      a0: snap(lo[h1] - pad, false), a1: snap(hi[h1] + pad, true),
      b0: snap(lo[h2] - pad, false), b1: snap(hi[h2] + pad, true),
      floor: lo[vAxis] - 0.04 * length,
    };
  }
  setUp(vAxis);
  function world(a, b, c) { const p = [0, 0, 0]; p[h1] = a; p[h2] = b; p[vAxis] = c; return p; }

  // ---------------------------------------------------------------- drawing the 3-D view
  const overlay = $("overlay");
  const octx = overlay.getContext("2d");
  const AXIS_COLORS = [[0.84, 0.15, 0.16], [0.17, 0.63, 0.17], [0.12, 0.47, 0.71]];
  let renderQueued = false;
  function requestRender() {
    if (renderQueued) return;
    renderQueued = true;
    requestAnimationFrame(() => { renderQueued = false; render(); });
  }

  function render() {
    computeMatrices();
    const t = current;
    const dpr = viewport.dpr;
    if (gl) {
      gl.viewport(0, 0, glCanvas.width, glCanvas.height);
      gl.clearColor(0.992, 0.992, 0.988, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      gl.depthFunc(gl.LEQUAL);
      gl.disable(gl.BLEND);
      gl.depthMask(true);
    }
    const lines = new Lines(), onTop = new Lines(), spheres = [], translucent = [];
    const labels = [];
    // grid and base axes
    if (opt.grid) {
      const g = grid, major = [0.72, 0.72, 0.72, 1], minor = [0.86, 0.86, 0.86, 1];
      // label every line, or every other one when there are many; not the shared corner
      const na = Math.round((g.a1 - g.a0) / gridStep), nb = Math.round((g.b1 - g.b0) / gridStep);
      const every = Math.max(na, nb) > 8 ? 2 : 1;
      const label = (v) => fmt(parseFloat(v.toPrecision(6)));
      for (let i = 0; i <= na; i++) {
        const a = g.a0 + i * gridStep;
        lines.push(world(a, g.b0, g.floor), world(a, g.b1, g.floor), Math.abs(a) < 1e-12 ? major : minor, dpr);
        if (i % every === 0 && i < na) labels.push({ p: world(a, g.b1, g.floor), text: label(a), color: "#888", dx: 3, dy: 3 });
      }
      for (let i = 0; i <= nb; i++) {
        const b = g.b0 + i * gridStep;
        lines.push(world(g.a0, b, g.floor), world(g.a1, b, g.floor), Math.abs(b) < 1e-12 ? major : minor, dpr);
        if (i % every === 0 && i < nb) labels.push({ p: world(g.a1, b, g.floor), text: label(b), color: "#888", dx: 3, dy: 3 });
      }
      // axis titles beyond the labelled edges, away from the grid's centre on screen
      const mid = world(0.5 * (g.a0 + g.a1), 0.5 * (g.b0 + g.b1), g.floor);
      labels.push({ p: world(0.5 * (g.a0 + g.a1), g.b1, g.floor), from: mid, text: "xyz"[h1] + " [m]", color: "#555" });
      labels.push({ p: world(g.a1, 0.5 * (g.b0 + g.b1), g.floor), from: mid, text: "xyz"[h2] + " [m]", color: "#555" });
      const axisLen = niceStep(0.25 * length);
      for (let a = 0; a < 3; a++) {
        const tip = [0, 0, 0];
        tip[a] = axisLen;
        lines.push([0, 0, 0], tip, AXIS_COLORS[a], 3 * dpr);
        labels.push({ p: tip, text: "xyz"[a], color: css(AXIS_COLORS[a]), bold: true, dx: 4, dy: -4 });
      }
    }
    // this frame of every visible layer first: the markers' residuals need the estimates'
    for (const L of layers) {
      if (!L.visible) continue;
      if (L.n) {
        L.x.frame(t, L.xbuf);
        L.q.frame(t, L.qbuf);
        if (L.mm) L.mm.frame(t, L.mmbuf);
      }
      if (L.mk) {
        L.mx.frame(t, L.mxbuf);
        L.mq.frame(t, L.mqbuf);
      }
    }
    for (const L of layers) {
      if (!L.visible) continue;
      if (L.n) {
        const frames = nodeFrames(L);
        const pts = [];
        for (let j = 0; j <= L.n; j++) pts.push([L.xbuf[3 * j], L.xbuf[3 * j + 1], L.xbuf[3 * j + 2]]);
        if (L.truth) {
          lines.polyline(pts, [...darker(L.color, 0.35), 1], 2 * dpr);
          if (opt.tube) translucent.push([L, frames]);
        } else if (opt.tube && gl) {
          drawTube(L, frames, 1);
        } else {
          lines.polyline(pts, L.color, 3.5 * dpr);
        }
        if (opt.frames) {
          // at about ten of the elements whose directors the page carries
          const every = Math.max(1, Math.round(L.samples.length / 10));
          for (let i = 0; i < L.samples.length; i += every) {
            const k = L.samples[i];
            const [d1, d2, d3] = quatFrame(L.qbuf, 4 * i);
            const c = V.scale(V.add(pts[k], pts[k + 1]), 0.5);
            const len = Math.max(3.2 * L.m.arm.radius[k], 0.05 * length);
            [d1, d2, d3].forEach((d, i) => lines.push(c, V.add(c, V.scale(d, len)), AXIS_COLORS[i], 2 * dpr));
          }
        }
      }
      if (L.mk && opt.markers) {
        for (let j = 0; j < L.mk.count; j++) {
          if (!L.valid[t * L.mk.count + j]) continue;
          const p = [L.mxbuf[3 * j], L.mxbuf[3 * j + 1], L.mxbuf[3 * j + 2]];
          const r = Math.max(1.35 * radiusAt(L.mk.s[j]), 0.012 * length);
          spheres.push({ p, r, color: L.color });
          const fr = quatFrame(L.mqbuf, 4 * j), len = Math.max(4 * r, 0.07 * length);
          fr.forEach((d, i) => lines.push(p, V.add(p, V.scale(d, len)), AXIS_COLORS[i], 2.5 * dpr));
          // where each visible estimate puts this marker
          for (const E of layers) {
            if (!E.visible || !E.mm || j >= E.mmbuf.length / 3) continue;
            const q = [E.mmbuf[3 * j], E.mmbuf[3 * j + 1], E.mmbuf[3 * j + 2]];
            onTop.push(p, q, [...darker(E.color, 0.3), 0.9], 1.5 * dpr);
            onTop.push(q, q, [...darker(E.color, 0.3), 1], 5 * dpr);
          }
        }
      }
    }
    if (gl) {
      drawSpheres(spheres);
      lines.draw();
      if (translucent.length) {
        gl.enable(gl.BLEND);
        gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
        gl.depthMask(false);
        gl.enable(gl.CULL_FACE);
        for (const [L, frames] of translucent) drawTube(L, frames, 0.22);
        gl.disable(gl.CULL_FACE);
        gl.depthMask(true);
      }
      gl.disable(gl.DEPTH_TEST);
      gl.enable(gl.BLEND);
      onTop.draw();
      gl.disable(gl.BLEND);
    }
    drawOverlay(labels);
    drawStrains();
    drawCursor();
    api.drawn++;
    api.drawnFrame = t;
  }

  function drawOverlay(labels) {
    const w = viewport.w, h = viewport.h;
    octx.setTransform(viewport.dpr, 0, 0, viewport.dpr, 0, 0);
    octx.clearRect(0, 0, w, h);
    octx.textBaseline = "top";
    for (const l of labels) {
      const s = project(l.p);
      if (!s) continue;
      octx.font = (l.bold ? "bold 14px " : "11px ") + "system-ui, sans-serif";
      octx.fillStyle = l.color;
      if (l.from) {
        const c = project(l.from);
        if (!c) continue;
        const d = [s[0] - c[0], s[1] - c[1]], n = Math.hypot(d[0], d[1]) || 1;
        octx.textAlign = "center";
        octx.textBaseline = "middle";
        octx.fillText(l.text, s[0] + (d[0] / n) * 44, s[1] + (d[1] / n) * 30);
        octx.textAlign = "left";
        octx.textBaseline = "top";
      } else {
        octx.fillText(l.text, s[0] + l.dx, s[1] + l.dy);
      }
    }
    octx.font = "13px system-ui, sans-serif";
    octx.fillStyle = "#333";
    octx.fillText(`t = ${seconds(A.time[current])}   frame ${current} / ${T - 1}`, 10, 8);
    octx.fillStyle = "#777";
    const scaleText = opt.grid ? `grid ${metres(gridStep)} (labels in m), floor ${"xyz"[vAxis]} = ${metres(grid.floor)}` : "";
    octx.fillText(scaleText, 10, 26);
    // a scale bar, true in orthographic view and at the target's depth in perspective
    const pxPerM = viewport.h / (2 * matrices.halfH);
    const bar = niceStep(90 / pxPerM);
    const barPx = bar * pxPerM;
    const y = h - 18;
    octx.strokeStyle = "#333";
    octx.lineWidth = 2;
    octx.beginPath();
    octx.moveTo(10, y); octx.lineTo(10 + barPx, y);
    octx.moveTo(10, y - 5); octx.lineTo(10, y + 5);
    octx.moveTo(10 + barPx, y - 5); octx.lineTo(10 + barPx, y + 5);
    octx.stroke();
    octx.fillStyle = "#333";
    octx.textBaseline = "bottom";
    octx.fillText(metres(bar) + (opt.ortho ? "" : " (at the centre)"), 16 + barPx, y + 6);
  }

  // ---------------------------------------------------------------- charts (canvas 2D)
  class Chart {
    constructor(parent, opts) {
      this.div = document.createElement("div");
      this.div.className = "chart";
      this.canvas = document.createElement("canvas");
      this.div.appendChild(this.canvas);
      parent.appendChild(this.div);
      this.ctx = this.canvas.getContext("2d", { willReadFrequently: true });
      this.opts = opts;
      this.m = { l: 52, r: 10, t: 18, b: 28 };
    }
    resize() {
      const dpr = window.devicePixelRatio || 1;
      const w = Math.max(1, this.div.clientWidth), h = Math.max(1, this.div.clientHeight);
      this.w = w; this.h = h; this.dpr = dpr;
      this.canvas.width = Math.round(w * dpr);
      this.canvas.height = Math.round(h * dpr);
      this.static = null;
    }
    x(v) { const [a, b] = this.xr; return this.m.l + ((v - a) / (b - a)) * (this.w - this.m.l - this.m.r); }
    y(v) {
      let [a, b] = this.yr;
      if (this.opts.log) { v = Math.log10(v); a = Math.log10(a); b = Math.log10(b); }
      return this.h - this.m.b - ((v - a) / (b - a)) * (this.h - this.m.t - this.m.b);
    }
    xInv(px) { const [a, b] = this.xr; return a + ((px - this.m.l) / (this.w - this.m.l - this.m.r)) * (b - a); }
    axes(ctx) {
      const { l, r, t, b } = this.m, w = this.w, h = this.h;
      ctx.fillStyle = "#fff";
      ctx.fillRect(0, 0, w, h);
      ctx.strokeStyle = "#e6e6e6";
      ctx.fillStyle = "#555";
      ctx.lineWidth = 1;
      ctx.font = "10px system-ui, sans-serif";
      ctx.textAlign = "center";
      ctx.textBaseline = "top";
      const [x0, x1] = this.xr;
      const xs = niceStep((x1 - x0) / Math.max(2, Math.floor((w - l - r) / 70)));
      for (let k = Math.ceil(x0 / xs - 1e-9); k * xs <= x1 + 1e-9 * xs; k++) {
        const v = k * xs, px = this.x(v);
        ctx.beginPath(); ctx.moveTo(px, t); ctx.lineTo(px, h - b); ctx.stroke();
        ctx.fillText(fmt(parseFloat(v.toPrecision(6))), px, h - b + 3);
      }
      ctx.textAlign = "right";
      ctx.textBaseline = "middle";
      let [y0, y1] = this.yr;
      if (this.opts.log) {
        // decades, and 2 and 5 times them when the range spans less than three decades
        const few = Math.log10(y1 / y0) < 3;
        for (let e = Math.floor(Math.log10(y0)); e <= Math.ceil(Math.log10(y1)); e++) {
          for (const m of few ? [1, 2, 5] : [1]) {
            const v = m * Math.pow(10, e);
            if (v < y0 || v > y1) continue;
            const py = this.y(v);
            ctx.strokeStyle = m === 1 ? "#e0e0e0" : "#f0f0f0";
            ctx.beginPath(); ctx.moveTo(l, py); ctx.lineTo(w - r, py); ctx.stroke();
            ctx.fillText((m === 1 ? "" : m + "e") + (m === 1 ? "1e" + e : e), l - 4, py);
          }
        }
      } else {
        const ys = niceStep((y1 - y0) / Math.max(2, Math.floor((h - t - b) / 28)));
        for (let k = Math.ceil(y0 / ys - 1e-9); k * ys <= y1 + 1e-9 * ys; k++) {
          const v = k * ys, py = this.y(v);
          ctx.strokeStyle = Math.abs(v) < ys * 1e-6 ? "#bbb" : "#e6e6e6";
          ctx.beginPath(); ctx.moveTo(l, py); ctx.lineTo(w - r, py); ctx.stroke();
          ctx.fillText(fmt(parseFloat(v.toPrecision(6))), l - 4, py);
        }
      }
      ctx.strokeStyle = "#999";
      ctx.strokeRect(l, t, w - l - r, h - t - b);
      ctx.fillStyle = "#222";
      ctx.textAlign = "left";
      ctx.textBaseline = "top";
      ctx.font = "11px system-ui, sans-serif";
      ctx.fillText(this.opts.title, l, 3);
      ctx.textAlign = "right";
      ctx.fillStyle = "#666";
      ctx.fillText(this.opts.xlabel, w - r, 3);
    }
    line(ctx, xs, ys, color, width, dash) {
      ctx.strokeStyle = color;
      ctx.lineWidth = width;
      ctx.setLineDash(dash || []);
      ctx.beginPath();
      let run = 0;
      const dots = [];
      for (let i = 0; i < xs.length; i++) {
        const v = ys[i];
        const ok = Number.isFinite(v) && !(this.opts.log && v <= 0);
        if (!ok) { if (run === 1) dots.push(i - 1); run = 0; continue; }
        const px = this.x(xs[i]), py = this.y(v);
        if (run > 0) ctx.lineTo(px, py); else ctx.moveTo(px, py);
        run++;
      }
      if (run === 1) dots.push(xs.length - 1);
      ctx.stroke();
      ctx.setLineDash([]);
      // a point without neighbours (one frame, or between gaps) as a dot
      ctx.fillStyle = color;
      for (const i of dots) {
        ctx.beginPath();
        ctx.arc(this.x(xs[i]), this.y(ys[i]), width + 1.5, 0, 2 * Math.PI);
        ctx.fill();
      }
    }
  }

  const strainCharts = [];
  const seriesCharts = [];
  function setupCharts() {
    const box = $("strains");
    for (const c of meta.components) {
      const layersWith = layers.filter((L) => L.n && L.strain[c.name]);
      if (!layersWith.length) continue;
      const ch = new Chart(box, { title: `${c.label} [${c.unit}]`, xlabel: "s [m]" });
      let [a, b] = c.range;
      if (!(b > a)) { a -= 1; b += 1; }
      const pad = 0.06 * (b - a);
      ch.yr = [a - pad, b + pad];
      ch.xr = [0, Math.max(...layersWith.map((L) => L.m.arm.length))];
      ch.comp = c;
      strainCharts.push(ch);
    }
    if (!strainCharts.length) box.textContent = "no arm in these files";
    if (!layers.some((L) => L.n && L.truth)) $("strain-title").querySelector(".note").hidden = true;
    const sbox = $("series");
    const est = layers.filter((L) => L.error || L.ce);
    if (!est.length) {
      const d = document.createElement("div");
      d.className = "empty";
      d.textContent = "errors over time appear when a reconstruction is shown (with its recording for the centreline error)";
      sbox.appendChild(d);
      sbox.classList.add("none");
      return;
    }
    const times = A.time;
    let monotonic = true;
    for (let i = 1; i < T; i++) if (!(times[i] > times[i - 1])) { monotonic = false; break; }
    const xs = monotonic ? times : Float32Array.from({ length: T }, (_, i) => i);
    const xr = T > 1 ? [xs[0], xs[T - 1]] : [xs[0] - 1, xs[0] + 1];
    const range = (arrs, log) => {
      let a = Infinity, b = -Infinity;
      for (const arr of arrs) for (const v of arr) if (Number.isFinite(v) && (!log || v > 0)) { a = Math.min(a, v); b = Math.max(b, v); }
      if (!Number.isFinite(a)) return log ? [1e-9, 1] : [0, 1];
      if (log) return b / a < 10 ? [a / 3, b * 3] : [a / 1.5, b * 1.5];
      return [Math.min(0, a), b > a ? b * 1.08 : a + 1];
    };
    const withE = est.filter((L) => L.error);
    if (withE.length) {
      const ch = new Chart(sbox, { title: "marker error e = Φ/N_m", xlabel: monotonic ? "t [s]" : "frame", log: true });
      ch.xr = xr; ch.xs = xs;
      ch.yr = range(withE.map((L) => L.error), true);
      ch.series = withE.map((L) => ({ L, ys: L.error, width: 1.5 }));
      seriesCharts.push(ch);
    }
    const withC = est.filter((L) => L.ce);
    if (withC.length) {
      const ch = new Chart(sbox, { title: "centreline error [mm] (dotted: tip)", xlabel: monotonic ? "t [s]" : "frame" });
      ch.xr = xr; ch.xs = xs;
      const mm = (a) => Float32Array.from(a, (v) => v * 1000);
      const series = [];
      for (const L of withC) {
        series.push({ L, ys: mm(L.ce), width: 1.5 });
        series.push({ L, ys: mm(L.tip), width: 1, dash: [2, 3] });
      }
      ch.yr = range(series.map((s) => s.ys), false);
      ch.series = series;
      seriesCharts.push(ch);
    }
    for (const ch of seriesCharts) {
      let dragging = false;
      const seek = (e) => {
        const r = ch.canvas.getBoundingClientRect();
        const v = ch.xInv(e.clientX - r.left);
        let best = 0;
        for (let i = 0; i < T; i++) if (Math.abs(ch.xs[i] - v) < Math.abs(ch.xs[best] - v)) best = i;
        setFrame(best);
      };
      ch.canvas.addEventListener("pointerdown", (e) => { dragging = true; ch.canvas.setPointerCapture(e.pointerId); seek(e); });
      ch.canvas.addEventListener("pointermove", (e) => { if (dragging) seek(e); });
      ch.canvas.addEventListener("pointerup", () => { dragging = false; });
    }
  }

  function drawStrains() {
    for (const ch of strainCharts) {
      const ctx = ch.ctx;
      ctx.setTransform(ch.dpr, 0, 0, ch.dpr, 0, 0);
      ch.axes(ctx);
      const c = ch.comp;
      // the truths under the estimates
      const order = layers.filter((L) => L.visible && L.n && L.strain[c.name]).sort((a, b) => (b.truth ? 1 : 0) - (a.truth ? 1 : 0));
      for (const L of order) {
        const s = c.curvature ? L.m.arm.s_node.slice(1, L.n) : L.m.arm.s_element;
        const ys = L.strain[c.name].frame(current);
        if (L.truth) ch.line(ctx, s, ys, css(darker(L.color, 0.3)), 2, [5, 4]);
        else ch.line(ctx, s, ys, css(L.color), 2);
      }
    }
  }

  function drawCursor() {
    for (const ch of seriesCharts) {
      const ctx = ch.ctx;
      ctx.setTransform(ch.dpr, 0, 0, ch.dpr, 0, 0);
      if (!ch.static) {
        ch.axes(ctx);
        for (const s of ch.series) if (s.L.visible) ch.line(ctx, ch.xs, s.ys, css(s.L.color), s.width, s.dash);
        ch.static = ctx.getImageData(0, 0, ch.canvas.width, ch.canvas.height);
      } else {
        ctx.putImageData(ch.static, 0, 0);
      }
      const px = ch.x(ch.xs[current]);
      ctx.strokeStyle = "rgba(200,30,30,0.85)";
      ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(px, ch.m.t); ctx.lineTo(px, ch.h - ch.m.b); ctx.stroke();
      ctx.fillStyle = "#222";
      ctx.font = "10px system-ui, sans-serif";
      ctx.textAlign = "right";
      ctx.textBaseline = "top";
      // the values at the cursor, each in its layer's colour, right to left
      let x = ch.w - ch.m.r - 3;
      for (const s of ch.series.filter((s) => s.L.visible && !s.dash).reverse()) {
        const text = fmt(s.ys[current]);
        ctx.fillStyle = css(darker(s.L.color, 0.2));
        ctx.fillText(text, x, ch.m.t + 2);
        x -= ctx.measureText(text).width + 8;
      }
    }
  }

  // ---------------------------------------------------------------- timeline
  const slider = $("timeline"), playBtn = $("play"), speedSel = $("speed");
  const PLAY_ICON = "M4 2.5v11L13.5 8z", PAUSE_ICON = "M3.5 2.5h3v11h-3zM9.5 2.5h3v11h-3z";
  let playing = false, playhead = 0, lastTs = 0;
  // the median time between frames (a dataset's runs each start at t = 0)
  function frameDt() {
    const d = [];
    for (let i = 1; i < T; i++) { const x = A.time[i] - A.time[i - 1]; if (x > 0) d.push(x); }
    d.sort((a, b) => a - b);
    return d.length ? d[Math.floor(d.length / 2)] : 1 / 30;
  }
  let dt = 1 / 30;

  function setFrame(i, fromPlay) {
    i = Math.max(0, Math.min(T - 1, Math.round(i)));
    current = i;
    api.frame = i;
    if (!fromPlay) playhead = i;
    slider.value = String(i);
    $("readout").textContent = `frame ${i} / ${T - 1} · t = ${seconds(A.time[i])}`;
    requestRender();
  }
  function setPlaying(on) {
    playing = on && T > 1;
    playBtn.querySelector("path").setAttribute("d", playing ? PAUSE_ICON : PLAY_ICON);
    if (playing) {
      if (current >= T - 1) playhead = 0;
      lastTs = performance.now();
      requestAnimationFrame(tick);
    }
  }
  function tick(ts) {
    if (!playing) return;
    const elapsed = Math.max(0, (ts - lastTs) / 1000);
    lastTs = ts;
    playhead += (elapsed * parseFloat(speedSel.value)) / dt;
    if (playhead > T - 1) playhead = 0;
    setFrame(Math.floor(playhead), true);
    requestAnimationFrame(tick);
  }

  function setupControls() {
    slider.max = String(T - 1);
    slider.addEventListener("input", () => { setPlaying(false); setFrame(parseInt(slider.value, 10)); });
    playBtn.addEventListener("click", () => setPlaying(!playing));
    $("first").addEventListener("click", () => { setPlaying(false); setFrame(0); });
    $("last").addEventListener("click", () => { setPlaying(false); setFrame(T - 1); });
    $("prev").addEventListener("click", () => { setPlaying(false); setFrame(current - 1); });
    $("next").addEventListener("click", () => { setPlaying(false); setFrame(current + 1); });
    document.addEventListener("keydown", (e) => {
      const tag = e.target && e.target.tagName;
      if (tag === "SELECT" || (tag === "INPUT" && e.target.type !== "checkbox")) return;
      if (e.key === " ") { e.preventDefault(); setPlaying(!playing); }
      else if (e.key === "ArrowRight") { setPlaying(false); setFrame(current + (e.shiftKey ? 10 : 1)); }
      else if (e.key === "ArrowLeft") { setPlaying(false); setFrame(current - (e.shiftKey ? 10 : 1)); }
      else if (e.key === "Home") { setPlaying(false); setFrame(0); }
      else if (e.key === "End") { setPlaying(false); setFrame(T - 1); }
    });
    for (const k of ["tube", "frames", "markers", "grid", "ortho"]) {
      const box = $("opt-" + k);
      box.checked = opt[k];
      box.addEventListener("change", () => { opt[k] = box.checked; requestRender(); });
    }
    const upSel = $("opt-up");
    upSel.value = "xyz"[vAxis];
    upSel.addEventListener("change", () => { setUp("xyz".indexOf(upSel.value)); resetCamera(); });
    $("view-reset").addEventListener("click", () => resetCamera());
    $("view-front").addEventListener("click", () => resetCamera(0, 0));
    $("view-side").addEventListener("click", () => resetCamera(Math.PI / 2, 0));
    $("view-top").addEventListener("click", () => resetCamera(-Math.PI / 2, Math.PI / 2 - 1e-3));
    // the legend: one toggle per layer
    const legend = $("legend");
    for (const L of layers) {
      const label = document.createElement("label");
      label.title = `${L.m.file} (${L.m.role})`;
      const box = document.createElement("input");
      box.type = "checkbox";
      box.checked = true;
      box.dataset.layer = String(L.index);
      box.addEventListener("change", () => {
        L.visible = box.checked;
        for (const ch of seriesCharts) ch.static = null;
        requestRender();
      });
      const sw = document.createElement("span");
      sw.className = "swatch" + (L.mk ? " markers" : L.truth ? " truth" : "");
      if (L.mk) sw.style.borderColor = css(L.color);
      else if (L.truth) sw.style.borderTopColor = css(L.color);
      else sw.style.background = css(L.color);
      label.append(box, sw, document.createTextNode(L.m.name));
      legend.appendChild(label);
    }
    const arms = layers.filter((L) => L.n).length, rate = dt > 0 ? Math.round(1 / dt) : 0;
    $("subtitle").textContent = `${layers.length} layers · ${T} frames` + (rate ? ` · ${rate} Hz` : "") + ` · positions to ${(meta.precision.position_m * 1e6).toPrecision(2)} µm` + (arms ? "" : " · no arm");
  }

  // ---------------------------------------------------------------- mouse: orbit, pan, zoom
  function setupMouse() {
    let drag = null;
    glCanvas.addEventListener("contextmenu", (e) => e.preventDefault());
    glCanvas.addEventListener("pointerdown", (e) => {
      drag = { x: e.clientX, y: e.clientY, pan: e.button !== 0 || e.shiftKey || e.ctrlKey };
      glCanvas.setPointerCapture(e.pointerId);
      glCanvas.classList.add("dragging");
    });
    glCanvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY;
      if (drag.pan) {
        const mPerPx = (2 * cam.dist * Math.tan(fov / 2)) / viewport.h;
        const { right, upc } = cameraBasis();
        cam.target = V.add(cam.target, V.add(V.scale(right, -dx * mPerPx), V.scale(upc, dy * mPerPx)));
      } else {
        cam.az -= dx * 0.008;
        cam.el = Math.max(-Math.PI / 2 + 1e-3, Math.min(Math.PI / 2 - 1e-3, cam.el + dy * 0.008));
      }
      requestRender();
    });
    const end = () => { drag = null; glCanvas.classList.remove("dragging"); };
    glCanvas.addEventListener("pointerup", end);
    glCanvas.addEventListener("pointercancel", end);
    glCanvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      cam.dist *= Math.exp(Math.max(-200, Math.min(200, e.deltaY)) * 0.0015);
      cam.dist = Math.max(0.02 * extent, Math.min(50 * extent, cam.dist));
      requestRender();
    }, { passive: false });
    glCanvas.addEventListener("dblclick", () => resetCamera());
  }

  // ---------------------------------------------------------------- sizes
  function resize() {
    const box = $("view");
    const dpr = window.devicePixelRatio || 1;
    viewport = { w: Math.max(1, box.clientWidth), h: Math.max(1, box.clientHeight), dpr };
    for (const c of [glCanvas, overlay]) {
      c.width = Math.round(viewport.w * dpr);
      c.height = Math.round(viewport.h * dpr);
    }
    for (const ch of strainCharts.concat(seriesCharts)) ch.resize();
    requestRender();
  }

  // ---------------------------------------------------------------- start
  async function main() {
    const text = $("fastrod-data").textContent.trim();
    const packed = await base64Bytes(text);
    api.timings.base64 = performance.now();
    const bytes = await inflate(packed);
    api.timings.inflate = performance.now();
    A = decodeArrays(bytes);
    api.timings.decode = performance.now();
    dt = frameDt();
    setupLayers();
    if (gl) setupGL();
    setupCharts();
    setupControls();
    setupMouse();
    api.timings.setup = performance.now();
    new ResizeObserver(resize).observe($("view"));
    new ResizeObserver(() => { for (const ch of strainCharts.concat(seriesCharts)) ch.resize(); requestRender(); }).observe(document.body);
    resize();
    resetCamera();
    setFrame(0);
    if (!gl) fail(new Error("WebGL is not available in this browser, so the 3-D view is empty (the charts work); enable hardware acceleration or use a current browser"));
    api.setFrame = (i) => { setPlaying(false); setFrame(i); };
    api.probe = (layer, frame) => {
      const L = layers[layer];
      return L && L.x ? Array.from(L.x.frame(frame)) : null;
    };
    requestAnimationFrame(() => {
      render();
      api.openMs = performance.now();
      api.ready = true;
    });
  }
  main().catch(fail);
})();
