// Drives the asmc workbench page (served by `asmc serve` at /) in headless
// Chromium, its camera a fake one that plays a clip of the runtime
// fixture's frames, and checks what a user would see.
//
//   node tools/browser/check_client.mjs --base URL --clip CLIP.y4m --mode plain [--screenshot OUT.png]
//   node tools/browser/check_client.mjs --base URL --clip CLIP.y4m --mode token --token TOKEN
//   node tools/browser/check_client.mjs --base URL --clip CLIP.y4m --mode unmodelled [--screenshot OUT.png]
//
// plain: the error's message, then its repair steps, then the "Fixed"
//        confirmation appear in that order; the server's own /state agrees
//        with what the page shows; "Start over" resets the session.
// token: the page asks for the token, refuses a wrong one, and runs once
//        the right one is typed in; the token stays out of URLs.
//
// Starts nothing but Chromium (CHROMIUM, default /usr/bin/chromium). Prints
// one line per phase; on failure, what the page showed. Exit 0 ok, 1 failed.

import http from 'node:http';
import https from 'node:https';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { parseArgs } from 'node:util';
import puppeteer from 'puppeteer-core';

const { values: opt } = parseArgs({
  options: {
    base: { type: 'string' },
    clip: { type: 'string' },
    mode: { type: 'string', default: 'plain' },
    token: { type: 'string' },
    screenshot: { type: 'string' },
    timeout: { type: 'string', default: '60' },
  },
});
if (!opt.base || !opt.clip || !['plain', 'token', 'unmodelled'].includes(opt.mode) || (opt.mode === 'token' && !opt.token)) {
  console.error('usage: check_client.mjs --base URL --clip CLIP.y4m --mode plain|token|unmodelled [--token T] [--screenshot OUT.png]');
  process.exit(2);
}
const base = opt.base.replace(/\/+$/, '');
const deadlineS = Number(opt.timeout);
const label = `client (${opt.mode}, ${new URL(opt.base).protocol.replace(':', '')})`;
const EVENTS = ['progress', 'skip', 'back', 'error', 'repaired', 'unknown', 'unmodelled'];

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

class Failure extends Error {}
function fail(msg) { throw new Failure(msg); }

// node:http(s) rather than fetch: over HTTPS the server presents its own
// self-signed certificate, which this check accepts as the browser does
// (--ignore-certificate-errors).
function getJson(path, token) {
  const url = new URL(path, base);
  const client = url.protocol === 'https:' ? https : http;
  const headers = token ? { Authorization: `Bearer ${token}` } : {};
  return new Promise((resolve, reject) => {
    const req = client.get(url, { headers, rejectUnauthorized: false }, (res) => {
      let body = '';
      res.setEncoding('utf8');
      res.on('data', (chunk) => { body += chunk; });
      res.on('end', () => {
        if (res.statusCode !== 200) reject(new Failure(`GET ${path} answered HTTP ${res.statusCode}`));
        else {
          try { resolve(JSON.parse(body)); } catch (e) { reject(e); }
        }
      });
    });
    req.on('error', reject);
  });
}

// What the page shows, as plain data (only what the checks need).
function snapshot() {
  const vis = (id) => {
    const e = document.getElementById(id);
    return !!e && !e.hidden && e.getClientRects().length > 0;
  };
  const text = (id) => (document.getElementById(id) || {}).innerText || '';
  const img = (id) => {
    const e = document.getElementById(id);
    return !!e && !e.hidden && e.complete && e.naturalWidth > 0;
  };
  return {
    alert: vis('alert'),
    alertMessage: text('alert-message'),
    repair: text('repair-list'),
    pictureNow: img('picture-now'),
    pictureThen: img('picture-then'),
    confirmation: vis('confirmation') ? text('confirmation') : '',
    note: vis('note') ? text('note-text') : '',
    noteKind: (document.getElementById('note') || { dataset: {} }).dataset.kind || '',
    next: text('next-step'),
    progress: text('progress'),
    state: text('state-name'),
    connection: text('connection'),
    fps: text('fps'),
    detected: text('detected'),
    camera: text('camera-status'),
    tokenForm: vis('token-form'),
    tokenError: vis('token-error') ? text('token-error') : '',
    events: Array.from(document.querySelectorAll('#log li')).map((li) => li.dataset.event),
    log: Array.from(document.querySelectorAll('#log li')).slice(0, 12).map((li) => li.innerText.replace(/\s+/g, ' ')),
    url: location.href,
    local: Object.keys(localStorage),
    violations: window.__asmcViolations || [],
  };
}

function describe(s) {
  if (!s) return '  (no snapshot)';
  return [
    `  connection: ${s.connection.trim()} | ${s.fps} | ${s.detected}`,
    `  camera status: ${s.camera || '(none)'}`,
    `  state: ${s.state} | progress: ${s.progress}`,
    `  next: ${s.next.replace(/\s+/g, ' ')}`,
    `  alert: ${s.alert ? s.alertMessage + ' / repair: ' + s.repair.replace(/\s+/g, ' ') : '(hidden)'}`,
    `  confirmation: ${s.confirmation || '(hidden)'}`,
    `  note: ${s.note ? s.noteKind + ': ' + s.note : '(hidden)'}`,
    `  token form: ${s.tokenForm ? 'shown ' + s.tokenError : 'hidden'}`,
    '  log (newest first):',
    ...s.log.map((l) => '    ' + l),
  ].join('\n');
}

async function until(page, what, test, seconds = deadlineS) {
  const end = Date.now() + seconds * 1000;
  let s;
  while (Date.now() < end) {
    s = await page.evaluate(snapshot);
    if (s.violations.length) fail(`Content-Security-Policy violations: ${s.violations.join('; ')}`);
    const r = test(s);
    if (r) return { s, r };
    await sleep(100);
  }
  fail(`timed out after ${seconds} s waiting for ${what}; the page showed:\n${describe(s)}`);
}

async function main() {
  const profile = mkdtempSync(join(tmpdir(), 'asmc-chromium-'));
  const browser = await puppeteer.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    userDataDir: profile,
    defaultViewport: { width: 1000, height: 700 },
    args: [
      '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--ignore-certificate-errors', '--autoplay-policy=no-user-gesture-required',
      '--use-fake-ui-for-media-stream', '--use-fake-device-for-media-stream',
      `--use-file-for-fake-video-capture=${opt.clip}`,
    ],
  });
  const problems = [];
  try {
    const page = await browser.newPage();
    // No entry animation: the screenshot shows the alert as it settles.
    await page.emulateMediaFeatures([{ name: 'prefers-reduced-motion', value: 'reduce' }]);
    page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
    page.on('console', (m) => { if (m.type() === 'error') problems.push(`console: ${m.text()}`); });
    await page.evaluateOnNewDocument(() => {
      window.__asmcViolations = [];
      document.addEventListener('securitypolicyviolation', (e) => {
        window.__asmcViolations.push(`${e.violatedDirective} blocked ${e.blockedURI || 'inline'}`);
      });
    });
    const modes = { plain, token: withToken, unmodelled };
    await modes[opt.mode](page);
    // A failed connection attempt logs a console error in Chromium; the
    // token run makes one on purpose. Anything else is a fault.
    const real = problems.filter((p) => !(opt.mode === 'token' && /WebSocket|401/.test(p)));
    if (real.length) fail(`the page reported errors:\n  ${real.join('\n  ')}`);
  } finally {
    await browser.close();
    rmSync(profile, { recursive: true, force: true });
  }
}

async function plain(page) {
  const health = await getJson('/health');
  const graph = await getJson('/graph');
  const err = graph.classes.find((c) => c.kind === 'error');
  if (!err) fail('the tables have no error state');
  const message = err.cause.message;
  const repair = err.repair[0];
  const session = 'browser-check';
  const t0 = Date.now();
  const secs = () => ((Date.now() - t0) / 1000).toFixed(1);
  await page.goto(`${base}/?session=${session}`, { waitUntil: 'domcontentloaded' });

  const first = await until(page, 'the first event', (s) => s.events.some((e) => EVENTS.includes(e)));
  if (!/Connected/.test(first.s.connection)) fail(`connection indicator says "${first.s.connection}"`);
  if (!/^\d+ \/ \d+ steps done$/.test(first.s.progress.trim())) fail(`progress reads "${first.s.progress}"`);
  console.log(`${label}: page loaded, camera streaming, first event after ${secs()} s (${first.s.fps.trim()})`);

  // The error: its message, then its repair, both in the alert.
  const seen = { message: null, repair: null, fixed: null };
  await until(page, `the error alert "${message}"`, (s) => {
    if (seen.message === null && s.alert && s.alertMessage.includes(message)) seen.message = Date.now();
    if (seen.repair === null && s.alert && s.repair.includes(repair)) seen.repair = Date.now();
    return seen.message !== null && seen.repair !== null;
  });
  if (seen.repair < seen.message) fail('the repair steps appeared before the error message');
  // The server's own account of the frame that is on screen: the fixture's
  // colour made it through y4m -> canvas -> JPEG -> the 64x64 detector.
  const state = await getJson(`/state?session=${session}`);
  const det = state.last && state.last.detected;
  if (state.confirmed !== err.state || !det || det.state !== err.state || det.conf < 0.8) {
    fail(`the server reports ${JSON.stringify(state.last)} while the page shows the error`);
  }
  if (health.pictures) {
    await until(page, 'both pictures of the alert', (s) => s.pictureNow && s.pictureThen, 5);
  }
  if (opt.screenshot) await page.screenshot({ path: opt.screenshot });
  console.log(`${label}: error alert after ${secs()} s with its repair step` +
    `${health.pictures ? ' and both pictures' : ''}; server: ${det.state} conf ${det.conf.toFixed(3)}` +
    `${opt.screenshot ? '; screenshot ' + opt.screenshot : ''}`);

  await until(page, 'the "Fixed" confirmation after the error', (s) => {
    if (s.confirmation.includes('Fixed')) { seen.fixed = Date.now(); return true; }
    return false;
  });
  const f = await page.evaluate(snapshot);
  if (f.alert) fail('the error alert is still shown beside the "Fixed" confirmation');
  console.log(`${label}: "Fixed" confirmation after ${secs()} s, alert gone`);

  // Start over: the socket's reset message and the page back at the start.
  const start = graph.classes[graph.start];
  await page.click('#reset');
  await until(page, 'the page to start over', (s) => s.log.some((l) => l.includes('Started over')), 10);
  console.log(`${label}: "Start over" reset the session (back at ${start.state})`);
}

// A model with an embedding output and a clip with a colour it takes for the
// start state but far from it: the "no state I know" note with the nearest
// known state, then "Fixed" once the start state is back.
async function unmodelled(page) {
  const graph = await getJson('/graph');
  const start = graph.classes[graph.start];
  const t0 = Date.now();
  const secs = () => ((Date.now() - t0) / 1000).toFixed(1);
  await page.goto(`${base}/?session=browser-unmodelled`, { waitUntil: 'domcontentloaded' });
  const r = await until(page, 'the "no state I know" note',
    (s) => s.noteKind === 'unmodelled' && /looks like no state I know/.test(s.note));
  const nearest = start.name.replace(/_/g, ' ');
  if (!r.s.note.includes(nearest)) fail(`the note "${r.s.note}" does not name the nearest state "${nearest}"`);
  if (!/something unlike/.test(r.s.detected)) fail(`the camera line reads "${r.s.detected}" during the unmodelled frames`);
  if (r.s.alert) fail('an error alert is shown for an unmodelled state');
  if (opt.screenshot) await page.screenshot({ path: opt.screenshot });
  console.log(`${label}: "no state I know" note after ${secs()} s naming "${nearest}"` +
    `${opt.screenshot ? '; screenshot ' + opt.screenshot : ''}`);
  await until(page, 'the "Fixed" confirmation once the start state is back', (s) => s.confirmation.includes('Fixed') && !s.note);
  console.log(`${label}: "Fixed" after ${secs()} s, the note gone`);
}

async function withToken(page) {
  const t0 = Date.now();
  const secs = () => ((Date.now() - t0) / 1000).toFixed(1);
  await page.goto(`${base}/`, { waitUntil: 'domcontentloaded' });
  await until(page, 'the token form', (s) => s.tokenForm, 15);

  await page.type('#token-input', opt.token + '-wrong');
  await page.click('#token-submit');
  await until(page, 'the page to refuse a wrong token', (s) => /wrong token/i.test(s.tokenError), 10);
  console.log(`${label}: the page asks for the token and refuses a wrong one (${secs()} s)`);

  await page.click('#token-input', { clickCount: 3 });
  await page.type('#token-input', opt.token);
  await page.click('#token-submit');
  const r = await until(page, 'an event after entering the token',
    (s) => !s.tokenForm && s.events.some((e) => EVENTS.includes(e)));
  if (r.s.url.includes(opt.token)) fail(`the token is in the page URL ${r.s.url}`);
  if (r.s.local.length) fail(`the page wrote to localStorage: ${r.s.local.join(', ')}`);
  const kept = await page.evaluate(() => sessionStorage.getItem('asmc.token'));
  if (kept !== opt.token) fail('the token is not kept in sessionStorage');
  console.log(`${label}: the right token connects; first event after ${secs()} s; token in sessionStorage only`);

  await page.reload({ waitUntil: 'domcontentloaded' });
  await until(page, 'an event after a reload (token kept for the tab)',
    (s) => !s.tokenForm && /Connected/.test(s.connection) && s.events.some((e) => EVENTS.includes(e)), 30);
  console.log(`${label}: a reload reconnects without asking again`);
}

main().catch((e) => {
  console.error(`FAIL ${label}: ${e instanceof Failure ? e.message : e.stack || e}`);
  process.exit(1);
});
