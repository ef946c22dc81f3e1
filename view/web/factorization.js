// A factorization: every component's weight map (W's column) and its row of H, with the error
// of the first k components and of all but one, computed by the library from the input.
import { api, el, show } from './view.js';

const fmt = (v) => (v === undefined ? '–' : Number(v).toPrecision(4));

export async function build(app, info) {
  const K = info.rank;
  const big = el('img', { id: 'weights-big', alt: 'weight map' });
  const plot = el('img', { id: 'component-plot', alt: 'component' });
  const caption = el('div', { class: 'figure', id: 'component-caption' });
  const cards = el('div', { class: 'cards' });
  const table = el('table', { id: 'errors' },
    el('tr', {}, el('th', {}, 'component'), el('th', {}, 'error of 0..k'), el('th', {}, 'error without k'),
       ...(info.singular_values ? [el('th', {}, 'σ')] : []),
       ...(info.explained_variance_ratio ? [el('th', {}, 'explained variance')] : [])));
  const rows = [];
  const select = async (k) => {
    cards.querySelectorAll('.card').forEach((c, i) => c.classList.toggle('selected', i === k));
    rows.forEach((r, i) => r.classList.toggle('selected', i === k));
    const [w, h] = await Promise.all([
      api('factorization/weights.png', { query: { component: k }, as: 'blob' }),
      api('factorization/component.png', { query: { component: k }, as: 'blob' })]);
    await Promise.all([show(big, w.blob), show(plot, h.blob)]);
    const e = info.errors;
    caption.textContent = `component ${k}` + (e ? `: the first ${k + 1} components leave ${fmt(e.first[k])} of the data, ` +
      `all but this one ${fmt(e.without[k])}` : '');
    document.body.dataset.component = String(k);
  };
  for (let k = 0; k < K; ++k) {
    const img = el('img', { alt: 'weights ' + k });
    const card = el('div', { class: 'card', onclick: () => select(k) }, img, el('div', {}, 'k = ' + k));
    cards.append(card);
    api('factorization/weights.png', { query: { component: k }, as: 'blob' }).then((r) => show(img, r.blob));
    const e = info.errors;
    const row = el('tr', { onclick: () => select(k) }, el('td', {}, String(k)), el('td', {}, e ? fmt(e.first[k]) : '–'),
      el('td', {}, e ? fmt(e.without[k]) : '–'),
      ...(info.singular_values ? [el('td', {}, fmt(info.singular_values[k]))] : []),
      ...(info.explained_variance_ratio ? [el('td', {}, fmt(info.explained_variance_ratio[k]))] : []));
    rows.push(row);
    table.append(row);
  }
  const summary = `${info.method}: ${info.rows} × ${info.columns} data, rank ${K}` +
    (info.relative_error !== undefined ? `, relative error ${fmt(info.relative_error)}` : '') +
    (info.grid ? `, rows on a ${info.grid[1]} × ${info.grid[0]} grid` : '') +
    (info.errors_unavailable ? ` · errors per component unavailable: ${info.errors_unavailable}` : '');
  const panels = [
    el('section', { class: 'panel' }, el('h2', {}, 'Weight maps'), el('div', { class: 'figure' }, summary), cards),
    el('section', { class: 'panel' }, el('h2', {}, 'Selected component'), big, plot, caption),
    el('section', { class: 'panel' }, el('h2', {}, 'What each component explains'), table)];
  if (info.clusters && info.grid) {
    const labels = el('img', { id: 'labels', alt: 'cluster labels' });
    api('factorization/labels.png', { as: 'blob' }).then((r) => show(labels, r.blob));
    panels.push(el('section', { class: 'panel' }, el('h2', {}, 'Cluster labels'), labels));
  }
  app.append(...panels);
  if (K > 0) await select(0);
}
