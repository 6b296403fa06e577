// bimanus offline GLB viewer: parses the GLB scenes bimanus writes (indexed triangles with
// POSITION and a material colour per mesh), draws them with WebGL (flat shading) or, where
// WebGL is unavailable, a 2D-canvas painter's renderer; drag to orbit, wheel to zoom.
// Writes data-status="ok" on each canvas it drew and data-viewers-ok on <body>.
(function () {
  'use strict';
  var errors = [];
  window.addEventListener('error', function (e) {
    errors.push(String(e.message));
    document.body.setAttribute('data-js-errors', errors.join(' | '));
  });

  function b64ToBytes(s) {
    var bin = atob(s.replace(/\s+/g, ''));
    var out = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }

  function parseGlb(bytes) {
    var dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    if (dv.getUint32(0, true) !== 0x46546c67) throw new Error('not a GLB file');
    if (dv.getUint32(4, true) !== 2) throw new Error('GLB version is not 2');
    var off = 12, json = null, bin = null;
    while (off + 8 <= bytes.byteLength) {
      var len = dv.getUint32(off, true), type = dv.getUint32(off + 4, true);
      var chunk = bytes.subarray(off + 8, off + 8 + len);
      if (type === 0x4e4f534a) json = JSON.parse(new TextDecoder().decode(chunk));
      else if (type === 0x004e4942) bin = chunk;
      off += 8 + len;
    }
    if (!json) throw new Error('GLB has no JSON chunk');
    var comps = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
    function accessor(i) {
      var a = json.accessors[i], v = json.bufferViews[a.bufferView];
      var start = (v.byteOffset || 0) + (a.byteOffset || 0), n = a.count * comps[a.type];
      if (a.componentType === 5126) return new Float32Array(bin.slice(start, start + 4 * n).buffer);
      if (a.componentType === 5125) return new Uint32Array(bin.slice(start, start + 4 * n).buffer);
      if (a.componentType === 5123) return new Uint16Array(bin.slice(start, start + 2 * n).buffer);
      throw new Error('unsupported component type ' + a.componentType);
    }
    var parts = [];
    var scene = json.scenes[json.scene || 0];
    scene.nodes.forEach(function (ni) {
      var node = json.nodes[ni];
      if (node.mesh === undefined) return;
      json.meshes[node.mesh].primitives.forEach(function (p) {
        if (p.mode !== undefined && p.mode !== 4) return;
        var pos = accessor(p.attributes.POSITION);
        var idx = p.indices !== undefined ? accessor(p.indices) : null;
        var mat = p.material !== undefined ? json.materials[p.material] : {};
        var c = (mat.pbrMetallicRoughness || {}).baseColorFactor || [0.8, 0.8, 0.8, 1];
        parts.push({ name: node.name || '', pos: pos, idx: idx, colour: c });
      });
    });
    return parts;
  }

  // Flattens the parts into one unindexed triangle soup with face normals and colours.
  function soup(parts) {
    var n = 0;
    parts.forEach(function (p) { n += p.idx ? p.idx.length : p.pos.length / 3; });
    var pos = new Float32Array(n * 3), nrm = new Float32Array(n * 3), col = new Float32Array(n * 3);
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity], k = 0;
    parts.forEach(function (p) {
      var m = p.idx ? p.idx.length : p.pos.length / 3;
      for (var t = 0; t + 2 < m; t += 3) {
        var v = [];
        for (var j = 0; j < 3; j++) {
          var i = p.idx ? p.idx[t + j] : t + j;
          v.push([p.pos[3 * i], p.pos[3 * i + 1], p.pos[3 * i + 2]]);
        }
        var e1 = sub(v[1], v[0]), e2 = sub(v[2], v[0]), fn = norm(cross(e1, e2));
        for (j = 0; j < 3; j++) {
          for (var a = 0; a < 3; a++) {
            pos[3 * k + a] = v[j][a]; nrm[3 * k + a] = fn[a]; col[3 * k + a] = p.colour[a];
            lo[a] = Math.min(lo[a], v[j][a]); hi[a] = Math.max(hi[a], v[j][a]);
          }
          k++;
        }
      }
    });
    var centre = [0, 1, 2].map(function (a) { return (lo[a] + hi[a]) / 2; });
    var radius = Math.max(1e-6, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
    return { pos: pos, nrm: nrm, col: col, count: k, centre: centre, radius: radius };
  }

  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function norm(a) { var l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }

  // Camera: orbit about the scene centre, z up. Returns eye and the view basis.
  function camera(s, view) {
    var cp = Math.cos(view.pitch), d = view.dist * s.radius;
    var dir = [cp * Math.cos(view.yaw), cp * Math.sin(view.yaw), Math.sin(view.pitch)];
    var eye = [s.centre[0] + d * dir[0], s.centre[1] + d * dir[1], s.centre[2] + d * dir[2]];
    var f = norm(sub(s.centre, eye));
    var r = norm(cross(f, [0, 0, 1]));
    var u = cross(r, f);
    return { eye: eye, f: f, r: r, u: u, near: Math.max(1e-4, d - 2 * s.radius), far: d + 2 * s.radius };
  }

  function mvp(cam, aspect) {
    var fov = 40 * Math.PI / 180, t = 1 / Math.tan(fov / 2), n = cam.near, fa = cam.far;
    // view rows (column-major output for WebGL)
    var V = [cam.r, cam.u, [-cam.f[0], -cam.f[1], -cam.f[2]]];
    var tv = V.map(function (row) { return -dot(row, cam.eye); });
    var P = [t / aspect, t, (fa + n) / (n - fa), 2 * fa * n / (n - fa)];
    var m = new Float32Array(16);
    for (var c = 0; c < 3; c++) {
      m[4 * c + 0] = P[0] * V[0][c];
      m[4 * c + 1] = P[1] * V[1][c];
      m[4 * c + 2] = P[2] * V[2][c];
      m[4 * c + 3] = -V[2][c];
    }
    m[12] = P[0] * tv[0]; m[13] = P[1] * tv[1]; m[14] = P[2] * tv[2] + P[3]; m[15] = -tv[2];
    return m;
  }

  function webglRenderer(canvas, s) {
    var gl = canvas.getContext('webgl', { preserveDrawingBuffer: true, antialias: true });
    if (!gl) return null;
    function shader(type, src) {
      var sh = gl.createShader(type);
      gl.shaderSource(sh, src); gl.compileShader(sh);
      if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(sh));
      return sh;
    }
    var prog = gl.createProgram();
    gl.attachShader(prog, shader(gl.VERTEX_SHADER,
      'attribute vec3 p; attribute vec3 n; attribute vec3 c; uniform mat4 m; uniform vec3 l;' +
      'varying vec3 vc; void main(){ gl_Position = m * vec4(p, 1.0);' +
      ' vc = c * (0.35 + 0.65 * abs(dot(n, l))); }'));
    gl.attachShader(prog, shader(gl.FRAGMENT_SHADER,
      'precision mediump float; varying vec3 vc; void main(){ gl_FragColor = vec4(vc, 1.0); }'));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    gl.useProgram(prog);
    [['p', s.pos], ['n', s.nrm], ['c', s.col]].forEach(function (a) {
      var b = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, b);
      gl.bufferData(gl.ARRAY_BUFFER, a[1], gl.STATIC_DRAW);
      var loc = gl.getAttribLocation(prog, a[0]);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
    });
    var um = gl.getUniformLocation(prog, 'm'), ul = gl.getUniformLocation(prog, 'l');
    gl.enable(gl.DEPTH_TEST);
    return {
      name: 'webgl',
      draw: function (view) {
        var cam = camera(s, view);
        gl.viewport(0, 0, canvas.width, canvas.height);
        gl.clearColor(0.97, 0.97, 0.97, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
        gl.uniformMatrix4fv(um, false, mvp(cam, canvas.width / canvas.height));
        var l = norm([cam.f[0] - 0.4 * cam.u[0] + 0.3 * cam.r[0], cam.f[1] - 0.4 * cam.u[1] + 0.3 * cam.r[1], cam.f[2] - 0.4 * cam.u[2] + 0.3 * cam.r[2]]);
        gl.uniform3fv(ul, l);
        gl.drawArrays(gl.TRIANGLES, 0, s.count);
        var err = gl.getError();
        if (err !== gl.NO_ERROR) throw new Error('WebGL error ' + err);
      }
    };
  }

  function canvas2dRenderer(canvas, s) {
    var ctx = canvas.getContext('2d');
    if (!ctx) return null;
    return {
      name: 'canvas2d',
      draw: function (view) {
        var cam = camera(s, view), W = canvas.width, H = canvas.height;
        var t = 1 / Math.tan(20 * Math.PI / 180), sc = 0.5 * Math.min(W, H) * t;
        var l = norm([cam.f[0] - 0.4 * cam.u[0], cam.f[1] - 0.4 * cam.u[1], cam.f[2] - 0.4 * cam.u[2]]);
        ctx.fillStyle = '#f7f7f7'; ctx.fillRect(0, 0, W, H);
        var tris = [];
        for (var k = 0; k < s.count; k += 3) {
          var pts = [], z = 0;
          for (var j = 0; j < 3; j++) {
            var q = sub([s.pos[3 * (k + j)], s.pos[3 * (k + j) + 1], s.pos[3 * (k + j) + 2]], cam.eye);
            var depth = Math.max(1e-6, dot(q, cam.f));
            pts.push([W / 2 + sc * dot(q, cam.r) / depth, H / 2 - sc * dot(q, cam.u) / depth]);
            z += depth;
          }
          tris.push([z, k, pts]);
        }
        tris.sort(function (a, b) { return b[0] - a[0]; });
        tris.forEach(function (tr) {
          var k = tr[1], n = [s.nrm[3 * k], s.nrm[3 * k + 1], s.nrm[3 * k + 2]];
          var sh = 0.35 + 0.65 * Math.abs(dot(n, l));
          var c = [0, 1, 2].map(function (a) { return Math.round(255 * Math.min(1, s.col[3 * k + a] * sh)); });
          ctx.fillStyle = ctx.strokeStyle = 'rgb(' + c.join(',') + ')';
          ctx.beginPath(); ctx.moveTo(tr[2][0][0], tr[2][0][1]);
          ctx.lineTo(tr[2][1][0], tr[2][1][1]); ctx.lineTo(tr[2][2][0], tr[2][2][1]);
          ctx.closePath(); ctx.fill(); ctx.stroke();
        });
      }
    };
  }

  function setup(canvas) {
    var data = document.getElementById(canvas.getAttribute('data-glb'));
    if (!data) throw new Error('no scene data ' + canvas.getAttribute('data-glb'));
    var s = soup(parseGlb(b64ToBytes(data.textContent)));
    if (s.count === 0) throw new Error('scene has no triangles');
    var r = null;
    try { r = webglRenderer(canvas, s); } catch (e) { console.warn('bimanus-viewer: WebGL failed, using 2D canvas: ' + e.message); r = null; }
    if (!r) {
      // A canvas that gave a WebGL context cannot give a 2D one: swap in a fresh canvas.
      if (canvas.getContext('webgl')) {
        var fresh = canvas.cloneNode(false);
        canvas.parentNode.replaceChild(fresh, canvas);
        canvas = fresh;
      }
      r = canvas2dRenderer(canvas, s);
    }
    if (!r) throw new Error('neither WebGL nor a 2D canvas is available');
    var view = { yaw: 0.35, pitch: 0.5, dist: 3.0 };
    var pending = false;
    function redraw() {
      if (pending) return;
      pending = true;
      requestAnimationFrame(function () { pending = false; r.draw(view); });
    }
    var drag = null;
    canvas.addEventListener('pointerdown', function (e) { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener('pointerup', function () { drag = null; });
    canvas.addEventListener('pointermove', function (e) {
      if (!drag) return;
      view.yaw -= 0.01 * (e.clientX - drag[0]);
      view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + 0.01 * (e.clientY - drag[1])));
      drag = [e.clientX, e.clientY];
      redraw();
    });
    canvas.addEventListener('wheel', function (e) {
      e.preventDefault();
      view.dist = Math.max(1.2, Math.min(20, view.dist * Math.exp(0.001 * e.deltaY)));
      redraw();
    }, { passive: false });
    r.draw(view);
    var rect = canvas.getBoundingClientRect();
    canvas.setAttribute('data-status', 'ok');
    canvas.setAttribute('data-renderer', r.name);
    canvas.setAttribute('data-triangles', String(s.count / 3));
    canvas.setAttribute('data-rect', [rect.left + window.scrollX, rect.top + window.scrollY, rect.width, rect.height].map(Math.round).join(','));
  }

  var ok = 0, failed = 0;
  Array.prototype.forEach.call(document.querySelectorAll('canvas.viewer'), function (c) {
    try { setup(c); ok++; } catch (e) {
      failed++;
      c.setAttribute('data-status', 'error: ' + e.message);
      console.error('bimanus-viewer: ' + e.message);
    }
  });
  document.body.setAttribute('data-viewers-ok', String(ok));
  document.body.setAttribute('data-viewers-failed', String(failed));
  console.log('bimanus-viewer: ' + ok + ' ok, ' + failed + ' failed');
})();
