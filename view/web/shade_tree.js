// A shade tree: drag its 1D curves, make a highlight shinier, repaint or swap weight maps,
// and see the lit spheres and the relit sample. The page keeps the list of edits; the server
// applies it to the original tree (apply_edits, as aptk tree edit) and renders the result.
import { api, control, el, failed, pump, show, status, displayWidth } from './view.js';

const FLOOR = 1e-6;  // curves are drawn and dragged on a log axis; values below this show as it

export async function build(app, info) {
  const K = info.materials;
  const state = { edits: [], curves: null, material: 0, term: 0, curve: 'h', exposure: 1, theta: 30, phi: 0,
                  brushBins: 3, weightValue: 1, radius: Math.max(1, Math.round(info.width / 16)), weights: null, version: 0 };

  const spheres = el('img', { id: 'spheres', alt: 'lit spheres of the basis materials' });
  const sample = el('img', { id: 'sample', alt: 'the relit sample' });
  const [sw, sh] = displayWidth(info.width, info.height, 320);
  sample.width = sw; sample.height = sh;
  sample.style.imageRendering = 'pixelated';
  const editList = el('ol', { id: 'edits' });

  // ---- rendering after every change of the edits
  const refresh = pump(async () => {
    const list = await api('tree/edits', { method: 'POST', body: JSON.stringify(state.edits) });
    editList.textContent = '';
    for (const d of list.edits) editList.append(el('li', {}, d));
    state.curves = await api('tree/curves');
    const q = { exposure: state.exposure };
    const [a, b] = await Promise.all([
      api('tree/spheres.png', { query: { ...q, size: 160 }, as: 'blob' }),
      api('tree/sample.png', { query: { ...q, theta: state.theta, phi: state.phi }, as: 'blob' })]);
    await Promise.all([show(spheres, a.blob), show(sample, b.blob)]);
    drawCurve();
    await loadWeights();
  }, () => { document.body.dataset.version = String(++state.version); status(`${state.edits.length} edits`); });

  /** Adds an edit, or replaces the last one when it is the same kind on the same target (a drag). */
  const edit = (e, merge) => {
    const last = state.edits[state.edits.length - 1];
    if (merge && last && merge(last)) state.edits[state.edits.length - 1] = e;
    else state.edits.push(e);
    refresh();
  };

  // ---- the curve editor: the selected curve on a log axis; drag up or down to scale it
  const curveCanvas = el('canvas', { class: 'curve', id: 'curve', width: 560, height: 280 });
  const pad = { l: 56, r: 12, t: 12, b: 32 };
  const current = () => {
    const term = state.curves.materials[state.material][state.term];
    return state.curve === 'h' ? { values: term.theta_h, x: state.curves.theta_h_degrees, name: 'θh' }
                               : { values: term.theta_d[state.curve], x: state.curves.theta_d_degrees, name: 'θd' };
  };
  const axis = (values) => {
    const logs = values.map((v) => Math.log10(Math.max(FLOOR, v)));
    let lo = Math.min(...logs), hi = Math.max(...logs);
    if (hi - lo < 1) { lo -= 0.5; hi += 0.5; }
    return { lo: lo - 0.1 * (hi - lo), hi: hi + 0.1 * (hi - lo) };
  };
  let dragAxis = null;  // the axis is frozen during a drag, so the curve follows the pointer
  const drawCurve = () => {
    if (!state.curves) return;
    const { values, x, name } = current();
    const ctx = curveCanvas.getContext('2d');
    const W = curveCanvas.width, H = curveCanvas.height;
    const ax = dragAxis || axis(values);
    const px = (i) => pad.l + (W - pad.l - pad.r) * (x[i] / 90);
    const py = (v) => pad.t + (H - pad.t - pad.b) * (1 - (Math.log10(Math.max(FLOOR, v)) - ax.lo) / (ax.hi - ax.lo));
    ctx.clearRect(0, 0, W, H);
    ctx.strokeStyle = '#ccc'; ctx.fillStyle = '#666'; ctx.font = '11px sans-serif';
    for (let d = Math.ceil(ax.lo); d <= Math.floor(ax.hi); ++d) {
      const y = pad.t + (H - pad.t - pad.b) * (1 - (d - ax.lo) / (ax.hi - ax.lo));
      ctx.beginPath(); ctx.moveTo(pad.l, y); ctx.lineTo(W - pad.r, y); ctx.stroke();
      ctx.fillText('1e' + d, 8, y + 4);
    }
    for (let deg = 0; deg <= 90; deg += 15) ctx.fillText(deg + '°', pad.l + (W - pad.l - pad.r) * deg / 90 - 8, H - 12);
    ctx.fillText(`${name} (degrees) · material ${state.material}, term ${state.term}`, W / 2 - 80, H - 1);
    ctx.strokeStyle = '#1f6feb'; ctx.lineWidth = 2; ctx.beginPath();
    values.forEach((v, i) => (i ? ctx.lineTo(px(i), py(v)) : ctx.moveTo(px(i), py(v))));
    ctx.stroke();
    ctx.fillStyle = '#1f6feb';
    values.forEach((v, i) => { ctx.beginPath(); ctx.arc(px(i), py(v), 2.5, 0, 7); ctx.fill(); });
    ctx.lineWidth = 1;
  };
  // Drag: the bin under the pointer moves by the pointer's log-distance, its neighbours by a
  // Gaussian share of it (brush width in bins); values stay >= 0.
  let drag = null;
  curveCanvas.addEventListener('pointerdown', (e) => {
    if (!state.curves) return;
    curveCanvas.setPointerCapture(e.pointerId);
    const { values, x } = current();
    const r = curveCanvas.getBoundingClientRect();
    const deg = ((e.clientX - r.left) * curveCanvas.width / r.width - pad.l) / (curveCanvas.width - pad.l - pad.r) * 90;
    let bin = 0;
    x.forEach((xi, i) => { if (Math.abs(xi - deg) < Math.abs(x[bin] - deg)) bin = i; });
    dragAxis = axis(values);
    drag = { bin, start: values.slice(), y0: e.clientY, h: r.height };
  });
  curveCanvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const { values } = current();
    const decades = -(e.clientY - drag.y0) / ((drag.h * (curveCanvas.height - pad.t - pad.b) / curveCanvas.height)) * (dragAxis.hi - dragAxis.lo);
    for (let i = 0; i < values.length; ++i) {
      const w = Math.exp(-0.5 * ((i - drag.bin) / Math.max(0.3, state.brushBins)) ** 2);
      values[i] = Math.max(0, Math.max(FLOOR, drag.start[i]) * 10 ** (decades * w));
      if (drag.start[i] === 0 && w < 0.5) values[i] = 0;
    }
    drawCurve();
    const e2 = { kind: 'curve', material: state.material, term: state.term, curve: state.curve, values: values.slice() };
    edit(e2, (l) => l.kind === 'curve' && l.material === e2.material && l.term === e2.term && l.curve === e2.curve && drag.merging);
    drag.merging = true;
  });
  const endDrag = () => { drag = null; dragAxis = null; drawCurve(); };
  curveCanvas.addEventListener('pointerup', endDrag);
  curveCanvas.addEventListener('pointercancel', endDrag);

  // ---- controls
  const select = (id, n, label, onchange) => {
    const s = el('select', { id, onchange: () => onchange(s.value) });
    for (let i = 0; i < n; ++i) s.append(el('option', { value: i }, label(i)));
    return s;
  };
  const grid = el('div', { class: 'controls' });
  control(grid, 'material', select('material', K, (k) => 'material ' + k, (v) => {
    state.material = Number(v); shinier.value = 0; drawCurve(); loadWeights(); }));
  control(grid, 'term', select('term', info.terms, (j) => 'term ' + j, (v) => { state.term = Number(v); drawCurve(); }));
  const curveSelect = el('select', { id: 'curve-kind', onchange: () => {
    state.curve = curveSelect.value === 'h' ? 'h' : Number(curveSelect.value); drawCurve(); } },
    el('option', { value: 'h' }, 'θh (highlight) curve'));
  for (let l = 0; l < info.curve_terms; ++l) curveSelect.append(el('option', { value: l }, `θd curve ${l}`));
  control(grid, 'curve', curveSelect);
  const brush = control(grid, 'drag width (bins)', el('input', { type: 'range', min: 0.3, max: 12, step: 0.1, value: state.brushBins,
    oninput: () => { state.brushBins = Number(brush.value); } }));
  const shinier = control(grid, 'shinier (log2)', el('input', { id: 'shinier', type: 'range', min: -2, max: 2, step: 0.05, value: 0,
    onchange: () => {
      const e = { kind: 'shinier', material: state.material, factor: 2 ** Number(shinier.value) };
      edit(e, (l) => l.kind === 'shinier' && l.material === e.material);
    } }));
  const lightTheta = control(grid, 'light θ', el('input', { type: 'range', min: 0, max: 85, step: 1, value: state.theta,
    onchange: () => { state.theta = Number(lightTheta.value); refresh(); } }));
  const lightPhi = control(grid, 'light φ', el('input', { type: 'range', min: -180, max: 180, step: 1, value: state.phi,
    onchange: () => { state.phi = Number(lightPhi.value); refresh(); } }));
  const exposure = control(grid, 'exposure', el('input', { type: 'range', min: -4, max: 4, step: 0.25, value: 0,
    onchange: () => { state.exposure = 2 ** Number(exposure.value); refresh(); } }));

  // ---- weight maps: paint material K's map; swap two maps
  const weightCanvas = el('canvas', { id: 'weights', class: 'overlay', width: info.width, height: info.height });
  const [ww, wh] = displayWidth(info.width, info.height, 320);
  weightCanvas.style.width = ww + 'px'; weightCanvas.style.height = wh + 'px';
  weightCanvas.style.position = 'static';
  const drawWeights = () => {
    if (!state.weights) return;
    const ctx = weightCanvas.getContext('2d');
    const img = ctx.createImageData(info.width, info.height);
    state.weights.forEach((v, i) => {
      const g = Math.round(255 * Math.min(1, Math.max(0, v)));
      img.data[4 * i] = img.data[4 * i + 1] = img.data[4 * i + 2] = g; img.data[4 * i + 3] = 255;
    });
    ctx.putImageData(img, 0, 0);
  };
  const loadWeights = async () => {
    if (painting) return;
    state.weights = new Float32Array(await api('tree/weights', { query: { material: state.material }, as: 'buffer' }));
    drawWeights();
  };
  let painting = null;
  const paintWeights = (e) => {
    const r = weightCanvas.getBoundingClientRect();
    const p = [(e.clientX - r.left) / r.width * info.width, (e.clientY - r.top) / r.height * info.height];
    const from = painting.last || p;
    const steps = Math.max(1, Math.ceil(Math.hypot(p[0] - from[0], p[1] - from[1]) / Math.max(0.5, state.radius / 2)));
    const value = e.shiftKey || e.buttons === 2 ? 0 : state.weightValue;
    for (let s = 0; s <= steps; ++s) {
      const cx = from[0] + (p[0] - from[0]) * s / steps, cy = from[1] + (p[1] - from[1]) * s / steps;
      for (let y = 0; y < info.height; ++y)
        for (let x = 0; x < info.width; ++x)
          if ((x + 0.5 - cx) ** 2 + (y + 0.5 - cy) ** 2 <= state.radius ** 2) state.weights[y * info.width + x] = value;
    }
    painting.last = p;
    drawWeights();
    const e2 = { kind: 'weights', material: state.material, values: Array.from(state.weights) };
    edit(e2, (l) => l.kind === 'weights' && l.material === e2.material && painting.merging);
    painting.merging = true;
  };
  weightCanvas.addEventListener('contextmenu', (e) => e.preventDefault());
  weightCanvas.addEventListener('pointerdown', (e) => { weightCanvas.setPointerCapture(e.pointerId); painting = {}; paintWeights(e); });
  weightCanvas.addEventListener('pointermove', (e) => { if (painting) paintWeights(e); });
  weightCanvas.addEventListener('pointerup', () => { painting = null; });
  const wgrid = el('div', { class: 'controls' });
  const wradius = control(wgrid, 'brush radius', el('input', { type: 'range', min: 0.5, max: info.width / 2, step: 0.5, value: state.radius,
    oninput: () => { state.radius = Number(wradius.value); } }));
  const wvalue = control(wgrid, 'brush weight', el('input', { type: 'range', min: 0, max: 1, step: 0.01, value: 1,
    oninput: () => { state.weightValue = Number(wvalue.value); } }));
  const other = control(wgrid, 'swap with', select('swap-with', K, (k) => 'material ' + k, () => {}));

  // ---- saving
  const path = el('input', { id: 'save-path', type: 'text', value: info.save_as });
  const saved = el('div', { class: 'figure', id: 'saved' });
  const buttons = el('div', { class: 'buttons' },
    el('button', { id: 'swap', onclick: () => edit({ kind: 'swap', material: state.material, other: Number(other.value) }) }, 'swap weight maps'),
    el('button', { id: 'undo', onclick: () => { state.edits.pop(); refresh(); } }, 'undo'),
    el('button', { id: 'reset', onclick: () => { state.edits = []; refresh(); } }, 'reset'),
    el('button', { id: 'save', class: 'primary', onclick: async () => {
      try {
        const r = await api('tree/save', { method: 'POST', body: JSON.stringify({ path: path.value }) });
        saved.textContent = `wrote ${r.output} (${r.edits.length} edits)`;
        status('saved ' + r.output);
        document.body.dataset.saved = r.output;
      } catch (e) { failed(e); }
    } }, 'save edited tree'));

  app.append(
    el('section', { class: 'panel' }, el('h2', {}, 'Basis materials (lit spheres)'), spheres,
       el('h2', {}, 'The sample under a directional light'), sample),
    el('section', { class: 'panel' }, el('h2', {}, 'Curves: drag up or down'), curveCanvas, grid),
    el('section', { class: 'panel' }, el('h2', {}, 'Weight map of the selected material'), weightCanvas, wgrid,
       el('h2', {}, 'Edits'), editList, path, buttons, saved));
  await refresh();
}
