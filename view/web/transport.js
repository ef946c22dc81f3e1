// A transport: paint a projector pattern over the dual image (the scene seen from the
// projector) and see the camera image it makes; paint camera-side light and see the dual
// image. Every image is the server's T p or T^T c, as aptk relight and aptk dual compute it.
import { api, control, download, el, failed, pump, show, status, displayWidth } from './view.js';

/** A paintable plane of w x h values in [0, 1], drawn as a tinted overlay. */
class Plane {
  constructor(w, h, fill, tint) {
    this.w = w; this.h = h; this.tint = tint;
    this.values = new Float32Array(w * h).fill(fill);
  }
  disc(cx, cy, radius, value) {
    const r = Math.max(0.5, radius);
    for (let y = Math.max(0, Math.floor(cy - r)); y <= Math.min(this.h - 1, Math.ceil(cy + r)); ++y)
      for (let x = Math.max(0, Math.floor(cx - r)); x <= Math.min(this.w - 1, Math.ceil(cx + r)); ++x)
        if ((x + 0.5 - cx) ** 2 + (y + 0.5 - cy) ** 2 <= r * r) this.values[y * this.w + x] = value;
  }
  stroke(from, to, radius, value) {
    const steps = Math.max(1, Math.ceil(Math.hypot(to[0] - from[0], to[1] - from[1]) / Math.max(0.5, radius / 2)));
    for (let i = 0; i <= steps; ++i)
      this.disc(from[0] + (to[0] - from[0]) * i / steps, from[1] + (to[1] - from[1]) * i / steps, radius, value);
  }
  draw(canvas, visible) {
    const ctx = canvas.getContext('2d');
    const img = ctx.createImageData(this.w, this.h);
    if (visible)
      for (let i = 0; i < this.values.length; ++i) {
        img.data[4 * i] = this.tint[0]; img.data[4 * i + 1] = this.tint[1]; img.data[4 * i + 2] = this.tint[2];
        img.data[4 * i + 3] = Math.round(255 * 0.55 * this.values[i]);
      }
    ctx.putImageData(img, 0, 0);
  }
}

/** An image with a paint overlay at native resolution, both enlarged by whole pixels. */
function paintable(w, h, title) {
  const [dw, dh] = displayWidth(w, h);
  const img = el('img', { width: dw, height: dh, alt: title });
  const canvas = el('canvas', { class: 'overlay', width: w, height: h });
  canvas.style.width = dw + 'px';
  canvas.style.height = dh + 'px';
  return { img, canvas, box: el('div', { class: 'stack' }, img, canvas) };
}

export async function build(app, info) {
  const P = info.projector, C = info.camera;
  const pattern = new Plane(P.width, P.height, 0, [255, 196, 0]);
  const light = new Plane(C.width, C.height, 1, [0, 200, 255]);
  const state = { projectorView: 0, cameraView: 0, exposure: 1, radius: Math.max(1, Math.round(P.width / 16)),
                  value: 1, target: 'pattern', showPattern: true, relit: 0, dual: 0 };

  const left = paintable(P.width, P.height, 'dual image');
  const right = paintable(C.width, C.height, 'relit camera image');
  left.box.id = 'projector';
  right.box.id = 'camera';
  const relitFigure = el('div', { class: 'figure', id: 'relit-figure' });
  const dualFigure = el('div', { class: 'figure', id: 'dual-figure' });

  const views = (n, key, id) => {
    const s = el('select', { id, onchange: () => { state[key] = Number(s.value); relight(); dual(); } });
    for (let v = 0; v < n; ++v) s.append(el('option', { value: v }, String(v)));
    return s;
  };
  const query = (extra = {}) => ({ projector_view: state.projectorView, camera_view: state.cameraView,
                                   exposure: state.exposure, ...extra });
  const note = (figure, headers, what) => {
    const s = JSON.parse(headers.get('X-Aptk-Stats') || '{}');
    figure.textContent = `${what}: largest ${Number(s.largest).toPrecision(4)}`;
    figure.dataset.pictureScale = String(s.picture_scale);
    if (s.negative_pixels > 0) {
      figure.append(el('span', { class: 'warn' },
        ` · ${s.negative_pixels} negative pixels (down to ${Number(s.most_negative).toPrecision(3)}): clipped in the picture, kept in PFM`));
    }
  };

  const relight = pump(async () => {
    const { blob, headers } = await api('transport/relight', { method: 'POST', body: pattern.values, query: query(), as: 'blob' });
    await show(right.img, blob);
    note(relitFigure, headers, `camera ${state.cameraView} under the pattern`);
  }, () => { document.body.dataset.relit = String(++state.relit); });
  const dual = pump(async () => {
    const { blob, headers } = await api('transport/dual', { method: 'POST', body: light.values, query: query(), as: 'blob' });
    await show(left.img, blob);
    note(dualFigure, headers, `projector ${state.projectorView} seen, lit from camera ${state.cameraView}`);
  }, () => { document.body.dataset.dual = String(++state.dual); });

  const redraw = () => {
    pattern.draw(left.canvas, state.showPattern);
    light.draw(right.canvas, state.target === 'light');
  };

  // Painting: left button paints the brush value, right button or Shift paints black.
  const paintOn = (canvas, plane, target, update) => {
    let last = null;
    const at = (e) => {
      const r = canvas.getBoundingClientRect();
      return [(e.clientX - r.left) / r.width * plane.w, (e.clientY - r.top) / r.height * plane.h];
    };
    canvas.addEventListener('contextmenu', (e) => e.preventDefault());
    canvas.addEventListener('pointerdown', (e) => {
      if (state.target !== target) return;
      canvas.setPointerCapture(e.pointerId);
      last = at(e);
      plane.disc(last[0], last[1], state.radius, e.button === 2 || e.shiftKey ? 0 : state.value);
      redraw(); update();
    });
    canvas.addEventListener('pointermove', (e) => {
      if (!last) return;
      const p = at(e);
      plane.stroke(last, p, state.radius, e.buttons === 2 || e.shiftKey ? 0 : state.value);
      last = p;
      redraw(); update();
    });
    const end = () => { last = null; };
    canvas.addEventListener('pointerup', end);
    canvas.addEventListener('pointercancel', end);
  };
  paintOn(left.canvas, pattern, 'pattern', relight);
  paintOn(right.canvas, light, 'light', dual);

  const grid = el('div', { class: 'controls' });
  const target = control(grid, 'paint', el('select', { id: 'target', onchange: () => { state.target = target.value; redraw(); } },
    el('option', { value: 'pattern' }, 'projector pattern (left)'), el('option', { value: 'light' }, 'camera-side light (right)')));
  const radius = control(grid, 'brush radius', el('input', { id: 'radius', type: 'range', min: 0.5, max: Math.max(P.width, C.width) / 2,
    step: 0.5, value: state.radius, oninput: () => { state.radius = Number(radius.value); } }));
  const value = control(grid, 'brush value', el('input', { id: 'value', type: 'range', min: 0, max: 1, step: 1 / 255, value: 1,
    oninput: () => { state.value = Number(value.value); } }));
  const exposure = control(grid, 'exposure', el('input', { id: 'exposure', type: 'range', min: -6, max: 6, step: 0.25, value: 0,
    oninput: () => { state.exposure = 2 ** Number(exposure.value); relight(); dual(); } }));
  control(grid, 'projector view', views(P.views, 'projectorView', 'projector-view'));
  control(grid, 'camera view', views(C.views, 'cameraView', 'camera-view'));
  const showPattern = control(grid, 'show pattern', el('input', { type: 'checkbox', checked: '', onchange: () => {
    state.showPattern = showPattern.checked; redraw(); } }));

  const fill = (plane, v, update) => () => { plane.values.fill(v); redraw(); update(); };
  const loader = el('input', { type: 'file', accept: '.png,.pfm,.exr', style: 'display:none', onchange: async () => {
    const f = loader.files[0];
    if (!f) return;
    try {
      const values = await api('transport/decode', { method: 'POST', body: await f.arrayBuffer(), as: 'buffer',
        query: { width: P.width, height: P.height, name: f.name } });
      pattern.values.set(new Float32Array(values).map((v) => Math.min(1, Math.max(0, v))));
      redraw(); relight();
      status('loaded ' + f.name);
    } catch (e) { failed(e); }
    loader.value = '';
  } });
  const save = (path, body, name, extra) => async () => {
    try {
      const { blob } = await api(path, { method: 'POST', body, query: query(extra), as: 'blob' });
      download(blob, name);
      status('saved ' + name);
    } catch (e) { failed(e); }
  };
  const buttons = el('div', { class: 'buttons' },
    el('button', { id: 'clear', onclick: fill(pattern, 0, relight) }, 'black pattern'),
    el('button', { id: 'flood', onclick: fill(pattern, 1, relight) }, 'white pattern'),
    el('button', { id: 'light-flood', onclick: fill(light, 1, dual) }, 'uniform camera light'),
    el('button', { onclick: () => loader.click() }, 'load pattern…'), loader,
    el('button', { id: 'save-pattern', onclick: save('transport/pattern.png', pattern.values, 'pattern.png') }, 'save pattern (16-bit PNG)'),
    el('button', { id: 'save-image', onclick: save('transport/relight', pattern.values, 'relit.png', { download: 1 }) }, 'save image (PNG)'),
    el('button', { id: 'save-image-pfm', onclick: save('transport/relight', pattern.values, 'relit.pfm', { format: 'pfm' }) }, 'save image (linear PFM)'),
    el('button', { id: 'save-dual', onclick: save('transport/dual', light.values, 'dual.png', { download: 1 }) }, 'save dual (PNG)'),
    el('button', { id: 'save-dual-pfm', onclick: save('transport/dual', light.values, 'dual.pfm', { format: 'pfm' }) }, 'save dual (linear PFM)'));

  const describe = `${info.format} transport: projector ${P.width} × ${P.height} (${P.views} view${P.views > 1 ? 's' : ''}), ` +
    `camera ${C.width} × ${C.height} (${C.views} view${C.views > 1 ? 's' : ''})` + (info.coaxial ? ', coaxial' : '') +
    (info.entries !== undefined ? `, ${info.entries} entries` : '');
  app.append(
    el('section', { class: 'panel' }, el('h2', {}, 'Projector: the dual image, and the pattern you paint'), left.box, dualFigure),
    el('section', { class: 'panel' }, el('h2', {}, 'Camera: the scene under the pattern'), right.box, relitFigure),
    el('section', { class: 'panel side' }, el('h2', {}, 'Brush and views'), el('div', { class: 'figure' }, describe), grid, buttons));
  redraw();
  await Promise.all([relight(), dual()]);
}
