// The pages of `treekit view` in a real browser: headless Chromium (Debian's, driven by
// puppeteer-core; WebGL on SwiftShader, the CPU). Run by tests/viewer/view_browser_test.cpp.
//
//   node browser_test.mjs --chromium /usr/bin/chromium --out DIR [--anim PAGE] [--lod PAGE]
//
// --anim PAGE, a page of an animated GLB: it loads with no console error, no page error
//   and no request for anything outside itself; the tree is drawn (the picture differs
//   from the background alone); ?t=0 and ?t=1 differ where the tree moved, and ?t=1 is
//   the picture setTime(1) gives in the ?t=0 page (the difference is the time, not noise).
// --lod PAGE, a page of a GLB with several scenes (treekit lod): every scene is shown by
//   its button, its key and ?scene=K, the overlay's triangle count is the scene's, and the
//   first and last levels differ in count and in picture.
// Screenshots go to DIR (anim-t0.png, anim-t1.png, lod-scene0.png, ...). Prints one line a
// check and exits 1 when any failed.

import { mkdirSync, rmSync } from 'node:fs';
import { join, resolve } from 'node:path';
import { pathToFileURL } from 'node:url';
import puppeteer from 'puppeteer-core';

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
if (!args.chromium || !args.out || (!args.anim && !args.lod)) {
  console.error('usage: node browser_test.mjs --chromium PATH --out DIR [--anim PAGE] [--lod PAGE]');
  process.exit(2);
}
mkdirSync(args.out, { recursive: true });

// What works on a machine with no GPU, as root: the new headless mode, WebGL through ANGLE
// on SwiftShader (which Chromium only allows when told so), no sandbox (root cannot have
// one), /tmp for shared memory (Docker's /dev/shm is small).
export const kChromiumFlags = [
  '--headless=new',
  '--use-angle=swiftshader',
  '--enable-unsafe-swiftshader',
  '--no-sandbox',
  '--disable-dev-shm-usage',
  '--no-first-run',
  '--no-default-browser-check',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-extensions',
  '--disable-gpu-sandbox',
  '--mute-audio',
];

let failures = 0;
function check(ok, what, detail = '') {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}${detail ? ': ' + detail : ''}`);
  if (!ok) failures += 1;
  return ok;
}

const started = Date.now();
const profile = join(resolve(args.out), 'chromium-profile'); // removed at the end
const browser = await puppeteer.launch({
  executablePath: args.chromium,
  headless: true,
  args: kChromiumFlags,
  userDataDir: profile,
  protocolTimeout: 60000,
});

// Opens `file` with `query`; collects console errors and warnings, page errors and every
// request the page makes beyond itself (data: and blob: URLs are the page's own bytes).
async function open(file, query) {
  const page = await browser.newPage();
  await page.setViewport({ width: 640, height: 480, deviceScaleFactor: 1 });
  const log = { errors: [], warnings: [], requests: [] };
  const url = pathToFileURL(resolve(file)).href;
  page.on('console', (m) => {
    if (m.type() === 'error') log.errors.push(m.text());
    else if (m.type() === 'warn' || m.type() === 'warning') log.warnings.push(m.text());
  });
  page.on('pageerror', (e) => log.errors.push('page error: ' + e.message));
  page.on('request', (r) => {
    const u = r.url();
    if (u !== url + query && !u.startsWith('data:') && !u.startsWith('blob:')) log.requests.push(u);
  });
  await page.goto(url + query, { waitUntil: 'load', timeout: 60000 });
  await page.waitForFunction(() => window.treekitViewer && (window.treekitViewer.ready || window.treekitViewer.error), {
    timeout: 60000,
    polling: 50,
  });
  const state = await page.evaluate(() => ({ ...window.treekitViewer }));
  return { page, log, state };
}

function checkLog(name, log, state) {
  check(!state.error, `${name}: the viewer reports no error`, state.error || '');
  check(log.errors.length === 0, `${name}: no console or page error`, log.errors.join(' | '));
  check(log.requests.length === 0, `${name}: the page requests nothing outside itself`, log.requests.join(' '));
  if (log.warnings.length) console.log(`     ${name}: console warnings: ${log.warnings.join(' | ')}`);
}

// The canvas' pixels as RGB bytes, read back from the drawing buffer (kept:
// preserveDrawingBuffer), after `action` has run in the page and drawn its frame.
async function pixels(page, action = null, value = null) {
  const b64 = await page.evaluate(
    (action, value) => {
      const v = window.treekitViewer;
      if (action) v[action](value);
      const c = document.querySelector('canvas');
      const copy = document.createElement('canvas');
      copy.width = c.width;
      copy.height = c.height;
      const ctx = copy.getContext('2d');
      ctx.drawImage(c, 0, 0);
      const rgba = ctx.getImageData(0, 0, c.width, c.height).data;
      let s = '';
      for (let i = 0; i < rgba.length; i += 4) s += String.fromCharCode(rgba[i], rgba[i + 1], rgba[i + 2]);
      return btoa(s);
    },
    action,
    value,
  );
  const width = await page.evaluate(() => document.querySelector('canvas').width);
  return { rgb: Buffer.from(b64, 'base64'), width };
}

// Pixels whose colours differ by more than `threshold` (sum over R, G, B), and their box.
function difference(a, b, threshold = 30) {
  let count = 0;
  let x0 = Infinity, y0 = Infinity, x1 = -1, y1 = -1;
  for (let i = 0, p = 0; i < a.rgb.length; i += 3, ++p) {
    const d = Math.abs(a.rgb[i] - b.rgb[i]) + Math.abs(a.rgb[i + 1] - b.rgb[i + 1]) + Math.abs(a.rgb[i + 2] - b.rgb[i + 2]);
    if (d > threshold) {
      count += 1;
      const x = p % a.width, y = Math.floor(p / a.width);
      x0 = Math.min(x0, x);
      y0 = Math.min(y0, y);
      x1 = Math.max(x1, x);
      y1 = Math.max(y1, y);
    }
  }
  return { count, fraction: count / (a.rgb.length / 3), box: count ? `x ${x0}..${x1}, y ${y0}..${y1}` : 'none' };
}

// The model's pixels: where the picture differs from the background drawn alone.
async function modelPixels(page) {
  const withModel = await pixels(page);
  const background = await pixels(page, 'setModelVisible', false);
  await page.evaluate(() => window.treekitViewer.setModelVisible(true));
  return { withModel, background, model: difference(withModel, background) };
}

if (args.anim) {
  const t0 = await open(args.anim, '?t=0');
  checkLog('animated page ?t=0', t0.log, t0.state);
  check(t0.state.duration > 1, 'animated page: the GLB has an animation longer than 1 s', `${t0.state.duration} s`);
  check(t0.state.paused && t0.state.time === 0, 'animated page: ?t=0 stands still at 0 s');
  const a = await modelPixels(t0.page);
  check(a.model.fraction > 0.01, 'animated page: the tree is drawn (not only the background)',
        `${(100 * a.model.fraction).toFixed(1)}% of the pixels, ${a.model.box}`);
  let v = 0;
  let mean = [0, 0, 0];
  for (let i = 0; i < a.withModel.rgb.length; ++i) mean[i % 3] += a.withModel.rgb[i];
  mean = mean.map((m) => m / (a.withModel.rgb.length / 3));
  for (let i = 0; i < a.withModel.rgb.length; ++i) v += (a.withModel.rgb[i] - mean[i % 3]) ** 2;
  v /= a.withModel.rgb.length;
  check(v > 100, 'animated page: the canvas is not blank', `pixel variance ${v.toFixed(0)}`);
  await t0.page.screenshot({ path: join(args.out, 'anim-t0.png') });

  const t1 = await open(args.anim, '?t=1');
  checkLog('animated page ?t=1', t1.log, t1.state);
  check(t1.state.paused && t1.state.time === 1, 'animated page: ?t=1 stands still at 1 s');
  const b = await modelPixels(t1.page);
  await t1.page.screenshot({ path: join(args.out, 'anim-t1.png') });
  const moved = difference(a.withModel, b.withModel);
  check(moved.count > 200, 'animated page: ?t=0 and ?t=1 differ where the tree moved',
        `${moved.count} pixels, ${moved.box}`);
  const background = difference(a.background, b.background);
  check(background.count === 0, 'animated page: the background is the same at both times', `${background.count} pixels`);
  const again = await pixels(t0.page, 'setTime', 1);
  const same = difference(again, b.withModel);
  check(same.count <= moved.count / 20, 'animated page: setTime(1) in the ?t=0 page draws what ?t=1 draws',
        `${same.count} pixels differ`);
  await t0.page.bringToFront(); // a page in the background gets no animation frames
  await t0.page.keyboard.press(' ');
  const frames = await t0.page.evaluate(() => window.treekitViewer.frames);
  await new Promise((done) => setTimeout(done, 500));
  const playing = await t0.page.evaluate(() => ({ ...window.treekitViewer }));
  check(!playing.paused && playing.time !== 1 && playing.frames > frames, 'animated page: space plays the animation',
        `t ${playing.time.toFixed(2)} s, ${playing.frames - frames} frames in 0.5 s`);
  await t0.page.close();
  await t1.page.close();
}

if (args.lod) {
  const lod = await open(args.lod, '');
  checkLog('levels page', lod.log, lod.state);
  const n = lod.state.sceneCount;
  check(n >= 2, 'levels page: the GLB has several scenes', `${n}: ${lod.state.sceneNames.join(', ')}`);
  const buttons = await lod.page.$$('#tk-overlay button');
  check(buttons.length === n, 'levels page: a button a scene', `${buttons.length} buttons`);
  const shown = [];
  for (let k = 0; k < n; ++k) {
    if (k < buttons.length) await buttons[k].click();
    const info = await lod.page.evaluate(() => ({
      scene: window.treekitViewer.scene,
      triangles: window.treekitViewer.triangles,
      text: document.getElementById('tk-info').textContent,
    }));
    check(info.scene === k, `levels page: button ${k} shows scene ${k}`, info.text);
    check(info.text.includes(info.triangles.toLocaleString('en-US') + ' triangles'),
          `levels page: the overlay says scene ${k}'s triangle count`, info.text);
    const p = await pixels(lod.page);
    await lod.page.screenshot({ path: join(args.out, `lod-scene${k}.png`) });
    shown.push({ ...info, pixels: p });
  }
  const first = shown[0], last = shown[n - 1];
  check(first.triangles > last.triangles, 'levels page: the last level has fewer triangles than the first',
        `${first.triangles} > ${last.triangles}`);
  const changed = difference(first.pixels, last.pixels);
  check(changed.count > 200, 'levels page: the first and last levels look different', `${changed.count} pixels, ${changed.box}`);
  await lod.page.keyboard.press('0');
  check((await lod.page.evaluate(() => window.treekitViewer.scene)) === 0, 'levels page: key 0 shows scene 0');
  await lod.page.close();

  const direct = await open(args.lod, `?scene=${n - 1}`);
  checkLog(`levels page ?scene=${n - 1}`, direct.log, direct.state);
  check(direct.state.scene === n - 1 && direct.state.triangles === last.triangles,
        `levels page: ?scene=${n - 1} starts on the last level`, `scene ${direct.state.scene}`);
  await direct.page.close();
}

await browser.close();
rmSync(profile, { recursive: true, force: true });
console.log(`${failures === 0 ? 'passed' : failures + ' failed'} in ${((Date.now() - started) / 1000).toFixed(1)} s`);
process.exit(failures === 0 ? 0 : 1);
