// aptk view: the page's common parts (requests with the session token, status line,
// downloads) and the start: ask the server what the file is, then build its page.
const token = new URLSearchParams(location.search).get('token') || '';

/** A request to the server's /api/; rejects with the server's one-line error. */
export async function api(path, { method = 'GET', body, query = {}, as = 'json' } = {}) {
  const url = new URL('/api/' + path, location.origin);
  for (const [k, v] of Object.entries(query)) url.searchParams.set(k, String(v));
  const res = await fetch(url, { method, body, headers: { 'X-Aptk-Token': token } });
  if (!res.ok) {
    let message = res.status + ' ' + res.statusText;
    try { message = (await res.json()).error; } catch (e) { /* not JSON */ }
    throw new Error(message);
  }
  if (as === 'json') return res.json();
  if (as === 'buffer') return res.arrayBuffer();
  return { blob: await res.blob(), headers: res.headers };
}

export function status(text, error = false) {
  const s = document.getElementById('status');
  s.textContent = text;
  s.className = error ? 'error' : '';
}

/** Reports a failed request on the status line (the page stays usable). */
export function failed(e) { status(e.message, true); }

export function download(blob, name) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

/** document.createElement with attributes (on* as listeners) and children. */
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else if (k === 'class') e.className = v;
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}

/** A labelled row of a .controls grid. */
export function control(grid, label, input) {
  grid.append(el('label', {}, label), input);
  return input;
}

/** Replaces an <img>'s picture with a blob, freeing the old one. */
export function show(img, blob) {
  const old = img.src;
  img.src = URL.createObjectURL(blob);
  if (old.startsWith('blob:')) URL.revokeObjectURL(old);
  return new Promise((resolve) => { img.onload = resolve; img.onerror = resolve; });
}

/**
 * Runs `task` whenever asked, one at a time: asks made while it runs collapse into one more
 * run afterwards, so a page updates as fast as the server answers while the user paints.
 */
export function pump(task, onDone = () => {}) {
  let running = false, again = false;
  const go = async () => {
    if (running) { again = true; return; }
    running = true;
    busy(+1);
    do {
      again = false;
      try { await task(); onDone(); } catch (e) { failed(e); }
    } while (again);
    running = false;
    busy(-1);
  };
  return go;
}

// How many updates are under way, as body[data-busy] (0: every picture is up to date).
let busyCount = 0;
function busy(delta) {
  busyCount += delta;
  document.body.dataset.busy = String(busyCount);
}

/** Scales a canvas or image to `width` CSS pixels at its own aspect. */
export function displayWidth(w, h, target = 384) {
  const s = Math.max(1, Math.floor(target / Math.max(w, h)));
  return [w * s, h * s];
}

async function main() {
  try {
    const { kind, file, info } = await api('info');
    document.getElementById('file').textContent = file;
    document.title = 'aptk view: ' + file;
    const app = document.getElementById('app');
    app.textContent = '';
    const module = await import('./' + kind + '.js');
    await module.build(app, info);
    document.body.dataset.ready = '1';
    status('ready');
  } catch (e) {
    failed(e);
  }
}

main();
