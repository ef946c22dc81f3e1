// End-to-end test of `aptk view` in Debian's Chromium, driven by playwright-core.
//   node tests/browser/view.test.mjs --aptk build/cli/aptk --work DIR
// Exit 77 (ctest's SKIP) when Chromium or playwright-core is missing, saying which.
// Checks: a painted pattern's camera image is `aptk relight`'s of the saved pattern (the
// picture on the page and the linear PFM); a dragged curve, saved, is `aptk tree edit` with
// the same values; the factorization page lists every component with the library's errors.
// Screenshots of each page go to WORK/*.png.
import { execFileSync, spawn } from 'node:child_process';
import { existsSync, mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import path from 'node:path';

const arg = (name, fallback) => {
  const i = process.argv.indexOf(name);
  return i > 0 ? process.argv[i + 1] : fallback;
};
const aptk = path.resolve(arg('--aptk', 'build/cli/aptk'));
const work = path.resolve(arg('--work', 'build/browser-test'));
const chromiumPath = process.env.APTK_CHROMIUM || '/usr/bin/chromium';

function skip(why) {
  console.log('SKIPPED: ' + why);
  process.exit(77);
}
if (Number(process.versions.node.split('.')[0]) < 20) skip(`Node.js ${process.versions.node} is older than 20, which playwright-core needs`);
if (!existsSync(chromiumPath)) skip(`no Chromium at ${chromiumPath} (install Debian's chromium, or set APTK_CHROMIUM)`);
let chromium;
try {
  ({ chromium } = await import('playwright-core'));
} catch (e) {
  skip('playwright-core is not installed (scripts/install-deps installs it into tests/browser/node_modules)');
}

mkdirSync(work, { recursive: true });
// Files by their names in WORK (the pages, and so the screenshots, show them as given).
process.chdir(work);
const file = (name) => name;
const run = (...args) => execFileSync(aptk, args, { encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
let failures = 0;
function check(ok, what) {
  console.log((ok ? 'ok   ' : 'FAIL ') + what);
  if (!ok) failures += 1;
}

/** Starts aptk view on `target` and resolves with its URL once it is printed. */
function serve(target) {
  const child = spawn(aptk, ['view', target, '--json'], { stdio: ['ignore', 'pipe', 'inherit'] });
  let out = '';
  return new Promise((resolve, reject) => {
    child.stdout.on('data', (d) => {
      out += d;
      try { resolve({ child, url: JSON.parse(out).url }); } catch (e) { /* not complete yet */ }
    });
    child.on('exit', (code) => reject(new Error(`aptk view ${target} exited with ${code}`)));
  });
}

function readPfm(p) {
  const b = readFileSync(p);
  const header = b.subarray(0, 64).toString('latin1').split('\n');
  const [w, h] = header[1].split(' ').map(Number);
  const offset = header.slice(0, 3).join('\n').length + 1;
  const channels = header[0] === 'PF' ? 3 : 1;
  const values = new Float32Array(b.buffer.slice(b.byteOffset + offset, b.byteOffset + offset + w * h * channels * 4));
  return { w, h, values };
}

/** Waits until the page has no update under way. */
async function settled(page) {
  await page.waitForFunction(() => document.body.dataset.busy === '0', null, { timeout: 20000 });
}

async function drag(page, selector, from, to, steps = 12) {
  const box = await page.locator(selector).boundingBox();
  await page.mouse.move(box.x + from[0] * box.width, box.y + from[1] * box.height);
  await page.mouse.down();
  for (let i = 1; i <= steps; ++i)
    await page.mouse.move(box.x + (from[0] + (to[0] - from[0]) * i / steps) * box.width,
                          box.y + (from[1] + (to[1] - from[1]) * i / steps) * box.height);
  await page.mouse.up();
}

/** The red channel of pictures, decoded by the browser (so both go through the same decoder). */
async function pixels(page, sources) {
  return page.evaluate(async (srcs) => {
    const out = [];
    for (const src of srcs) {
      const img = new Image();
      img.src = src;
      await img.decode();
      const c = document.createElement('canvas');
      c.width = img.naturalWidth; c.height = img.naturalHeight;
      const ctx = c.getContext('2d');
      ctx.drawImage(img, 0, 0);
      const d = ctx.getImageData(0, 0, c.width, c.height).data;
      out.push(Array.from({ length: c.width * c.height }, (_, i) => d[4 * i]));
    }
    return out;
  }, sources);
}

async function savedDownload(page, button, name) {
  const [dl] = await Promise.all([page.waitForEvent('download'), page.click(button)]);
  const p = file(name);
  await dl.saveAs(p);
  return p;
}

const browser = await chromium.launch({
  executablePath: chromiumPath,
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
         '--disable-component-update', '--disable-sync'],
});
const servers = [];
try {
  // ---- a transport: paint, relight, compare with aptk relight
  run('dataset', 'scene', '-o', file('scene.h5'), '--projector', '32x32', '--camera', '48x40', '-q');
  const s1 = await serve(file('scene.h5'));
  servers.push(s1.child);
  const page = await browser.newPage({ acceptDownloads: true, viewport: { width: 1400, height: 900 } });
  page.on('pageerror', (e) => check(false, 'page error: ' + e.message));
  await page.goto(s1.url);
  await page.waitForSelector('body[data-ready="1"]');
  await settled(page);
  await drag(page, '#projector canvas', [0.2, 0.3], [0.8, 0.6]);
  await settled(page);
  const relitCount = Number(await page.evaluate(() => document.body.dataset.relit));
  check(relitCount >= 2, `the camera image updated while painting (${relitCount} updates)`);
  await page.screenshot({ path: file('view-transport.png') });

  const patternPng = await savedDownload(page, '#save-pattern', 'pattern.png');
  const relitPfm = await savedDownload(page, '#save-image-pfm', 'relit.pfm');
  run('relight', file('scene.h5'), '--pattern', patternPng, '-o', file('relight-ref.pfm'), '-q');
  const a = readPfm(relitPfm), b = readPfm(file('relight-ref.pfm'));
  let maxDiff = 0, maxRef = 0, lit = 0;
  for (let i = 0; i < b.values.length; ++i) {
    maxDiff = Math.max(maxDiff, Math.abs(a.values[i] - b.values[i]));
    maxRef = Math.max(maxRef, Math.abs(b.values[i]));
    lit += b.values[i] > 0;
  }
  check(a.w === 48 && a.h === 40 && a.values.length === b.values.length, 'the saved image is the camera\'s size (48 x 40)');
  check(lit > 20 && maxRef > 0, `the painted pattern lights the scene (${lit} pixels lit)`);
  check(maxDiff <= 1e-6 * maxRef, `saved image = aptk relight of the saved pattern (max difference ${maxDiff}, largest ${maxRef})`);

  // The picture on the page: aptk relight --exposure (the page's picture scale) makes the same PNG.
  const scale = await page.evaluate(() => document.getElementById('relit-figure').dataset.pictureScale);
  run('relight', file('scene.h5'), '--pattern', patternPng, '--exposure', scale, '-o', file('relight-ref.png'), '-q');
  const shown = await page.evaluate(() => document.querySelector('#camera img').src);
  const refUrl = 'data:image/png;base64,' + readFileSync(file('relight-ref.png')).toString('base64');
  const [p1, p2] = await pixels(page, [shown, refUrl]);
  let worst = 0;
  for (let i = 0; i < p2.length; ++i) worst = Math.max(worst, Math.abs(p1[i] - p2[i]));
  check(p1.length === p2.length && worst <= 1, `the picture shown = aptk relight --exposure ${scale} (worst ${worst} levels)`);

  // Camera-side light: the dual image changes as it is painted.
  const dualBefore = Number(await page.evaluate(() => document.body.dataset.dual));
  await page.selectOption('#target', 'light');
  await page.click('#light-flood');
  await drag(page, '#camera canvas', [0.5, 0.1], [0.5, 0.9]);
  await settled(page);
  const dualAfter = Number(await page.evaluate(() => document.body.dataset.dual));
  check(dualAfter > dualBefore, `the dual image updated while painting camera light (${dualAfter - dualBefore} updates)`);
  await page.screenshot({ path: file('view-transport-light.png') });

  // ---- an H-matrix transport of a two-view coaxial rig: the second views
  run('dataset', 'symmetric', '-o', file('symmetric.h5'), '--size', '16x16', '--views', '2', '-q');
  run('acquire', 'symmetric', '--device', 'sim:' + file('symmetric.h5'), '-o', file('hmatrix.h5'), '-q', '--no-pictures');
  const sh = await serve(file('hmatrix.h5'));
  servers.push(sh.child);
  const hm = await browser.newPage({ acceptDownloads: true, viewport: { width: 1400, height: 900 } });
  hm.on('pageerror', (e) => check(false, 'page error: ' + e.message));
  await hm.goto(sh.url);
  await hm.waitForSelector('body[data-ready="1"]');
  await hm.selectOption('#projector-view', '1');
  await hm.selectOption('#camera-view', '1');
  await drag(hm, '#projector canvas', [0.3, 0.3], [0.7, 0.7]);
  await settled(hm);
  await hm.screenshot({ path: file('view-hmatrix.png') });
  const hPattern = await savedDownload(hm, '#save-pattern', 'hmatrix-pattern.png');
  const hRelit = await savedDownload(hm, '#save-image-pfm', 'hmatrix-relit.pfm');
  run('relight', file('hmatrix.h5'), '--pattern', hPattern, '--projector-view', '1', '--camera-view', '1',
      '-o', file('hmatrix-ref.pfm'), '-q');
  const ha = readPfm(hRelit), hb = readPfm(file('hmatrix-ref.pfm'));
  let hDiff = 0, hMax = 0;
  for (let i = 0; i < hb.values.length; ++i) {
    hDiff = Math.max(hDiff, Math.abs(ha.values[i] - hb.values[i]));
    hMax = Math.max(hMax, Math.abs(hb.values[i]));
  }
  check(hMax > 0 && hDiff <= 1e-6 * hMax,
        `H-matrix, projector view 1 to camera view 1: saved image = aptk relight (max difference ${hDiff}, largest ${hMax})`);

  // ---- a shade tree: drag a curve, save, compare with aptk tree edit
  run('dataset', 'svbrdf', '-o', file('svbrdf.h5'), '--width', '24', '--height', '20', '--lights', '16', '--views', '2', '-q');
  run('tree', 'build', file('svbrdf.h5'), '--materials', '2', '--terms', '2', '-o', file('tree.h5'), '-q', '--no-pictures');
  const treeBytes = readFileSync(file('tree.h5'));
  const s2 = await serve(file('tree.h5'));
  servers.push(s2.child);
  const tree = await browser.newPage({ viewport: { width: 1500, height: 1000 } });
  tree.on('pageerror', (e) => check(false, 'page error: ' + e.message));
  await tree.goto(s2.url);
  await tree.waitForSelector('body[data-ready="1"]');
  await settled(tree);
  const [before] = await pixels(tree, [await tree.evaluate(() => document.getElementById('spheres').src)]);
  await drag(tree, '#curve', [0.2, 0.5], [0.2, 0.2]);
  await settled(tree);
  await tree.fill('#save-path', file('tree-edited.h5'));
  await tree.click('#save');
  await tree.waitForSelector('body[data-saved]');
  await tree.screenshot({ path: file('view-tree.png') });
  const edits = await tree.evaluate(async () => {
    const token = new URLSearchParams(location.search).get('token');
    return (await fetch('/api/tree/edits', { headers: { 'X-Aptk-Token': token } })).json();
  });
  check(edits.length === 1 && edits[0].kind === 'curve', `one curve edit was made (${JSON.stringify(edits.map((e) => e.kind))})`);
  const [after] = await pixels(tree, [await tree.evaluate(() => document.getElementById('spheres').src)]);
  const changed = after.filter((v, i) => v !== before[i]).length;
  check(after.length === before.length && changed > 20, `the lit spheres changed with the curve (${changed} pixels)`);
  const e = edits[0];
  writeFileSync(file('curve.txt'), e.values.map(String).join('\n') + '\n');
  run('tree', 'edit', file('tree.h5'), '--curve', `${e.material}/${e.term}/${e.curve}=${file('curve.txt')}`,
      '-o', file('tree-cli.h5'), '-q', '--no-pictures');
  const same = execFileSync('/usr/bin/python3', ['-c', `
import sys, h5py, numpy as np
a, b = h5py.File(sys.argv[1]), h5py.File(sys.argv[2])
names = []
a.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
bad = [n for n in names if n not in b or not np.array_equal(a[n][()], b[n][()])]
print(len(names), ' '.join(bad))`, file('tree-edited.h5'), file('tree-cli.h5')], { encoding: 'utf8' }).trim().split(' ');
  check(Number(same[0]) > 3 && same.length === 1, `the saved tree = aptk tree edit with the same curve (${same[0]} datasets, differing: ${same.slice(1).join(' ') || 'none'})`);
  check(readFileSync(file('tree.h5')).equals(treeBytes), 'the tree being edited is left as it was, byte for byte');
  const refused = await tree.evaluate(async (input) => {
    const token = new URLSearchParams(location.search).get('token');
    const r = await fetch('/api/tree/save', { method: 'POST', headers: { 'X-Aptk-Token': token }, body: JSON.stringify({ path: input }) });
    return { status: r.status, error: (await r.json()).error };
  }, file('tree.h5'));
  check(refused.status === 400 && /being edited/.test(refused.error), `saving over the input is refused (${refused.error})`);
  check(readFileSync(file('tree.h5')).equals(treeBytes), 'and the input is still unchanged');

  // ---- a factorization: every component with the library's errors
  run('factor', file('svbrdf.h5'), '--method', 'nmf', '--rank', '3', '-o', file('nmf.h5'), '-q');
  const s3 = await serve(file('nmf.h5'));
  servers.push(s3.child);
  const fac = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  fac.on('pageerror', (e2) => check(false, 'page error: ' + e2.message));
  await fac.goto(s3.url);
  await fac.waitForSelector('body[data-component="0"]');
  await fac.click('.card:nth-child(3)');
  await fac.waitForSelector('body[data-component="2"]');
  const rows = await fac.locator('#errors tr').count();
  check(rows === 4, `the error table lists the 3 components (${rows - 1} rows)`);
  const info = await fac.evaluate(async () => {
    const token = new URLSearchParams(location.search).get('token');
    return (await (await fetch('/api/info', { headers: { 'X-Aptk-Token': token } })).json()).info;
  });
  const all = info.errors ? info.errors.first[2] : NaN;
  check(Math.abs(all - info.relative_error) <= 1e-6, `the error of all components (${all}) is the result's (${info.relative_error})`);
  await fac.screenshot({ path: file('view-factorization.png') });
} finally {
  await browser.close();
  for (const c of servers) c.kill('SIGTERM');
}
console.log(failures ? `${failures} checks failed` : 'all checks passed');
process.exit(failures ? 1 : 0);
