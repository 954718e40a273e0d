// The VE station's page in a real browser (issue 18): Debian's chromium, headless, driven by
// puppeteer-core, against a running `telementor pair --web`.
//   node web_page_test.mjs BUILD_DIR SOURCE_DIR OUT_DIR
// Checks: the mentor's page loads with no console error, shows both styluses, receives
// frames at >= 30 Hz, with the remote as the hrtc received it; a predictor switch made with the page's controls reaches the hrtc (the
// hrtc's own status, in the frames, shows the new predictor); the observer's page offers no
// commands and the station refuses one sent over its socket anyway, as it does for a site
// page without the token; a page reconnects by itself when its station is killed and pair
// restarts it. Writes screenshots to OUT_DIR (ve_page_mentor.png, ve_page_observer.png).
// Exit 0 = pass, 1 = fail, 77 = skipped (no chromium or no npm packages: said why).
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

const [buildDir, sourceDir, outDir] = process.argv.slice(2);
if (!buildDir || !sourceDir || !outDir) {
  console.error('usage: node web_page_test.mjs BUILD_DIR SOURCE_DIR OUT_DIR');
  process.exit(2);
}
const webDir = path.join(sourceDir, 've_station/web');
const CHROMIUM = process.env.TELEMENTOR_CHROMIUM || '/usr/bin/chromium';
if (!fs.existsSync(CHROMIUM)) {
  console.log(`SKIP: no chromium at ${CHROMIUM} (tools/install-deps.sh installs Debian's chromium)`);
  process.exit(77);
}
let puppeteer;
try {
  puppeteer = createRequire(path.join(webDir, 'package.json'))('puppeteer-core');
} catch (e) {
  console.log(`SKIP: puppeteer-core not installed in ${webDir}/node_modules (tools/install-deps.sh runs npm ci): ${e.message}`);
  process.exit(77);
}

fs.rmSync(outDir, { recursive: true, force: true });
fs.mkdirSync(outDir, { recursive: true });
const runDir = path.join(outDir, 'pair');
const failures = [];
const begin = Date.now();
const stamp = () => `${((Date.now() - begin) / 1000).toFixed(1).padStart(5)} s`;
const check = (ok, what) => { console.log(`${stamp()} ${ok ? 'ok  ' : 'FAIL'} ${what}`); if (!ok) failures.push(what); };
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
async function until(what, fn, timeoutMs, pollMs = 50) {
  const end = Date.now() + timeoutMs;
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() > end) throw new Error(`timed out after ${timeoutMs} ms waiting for ${what}`);
    await sleep(pollMs);
  }
}

// The session: 80 ms each way so the delayed and the predicted remote are apart on screen.
const pair = spawn(path.join(buildDir, 'tools/telementor'),
  ['pair', '--web', '--duration', '600s', '--delay', '80ms', '--predictor', 'adaptive', '--out-dir', runDir,
   '--configs', path.join(sourceDir, 'configs')],
  { stdio: ['ignore', 'pipe', 'pipe'], detached: true });
let pairOut = '';
pair.stdout.on('data', (d) => { pairOut += d; });
pair.stderr.on('data', (d) => { pairOut += d; });
let pairDone = null;
const pairExit = new Promise((resolve) => pair.on('exit', (code, sig) => { pairDone = { code, sig }; resolve(pairDone); }));

let browser = null;
const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'telementor-chromium-'));
// Started with pair, not after it: on a loaded 2-core machine chromium takes seconds to start.
const browserReady = puppeteer.launch({
  executablePath: CHROMIUM,
  headless: true,
  userDataDir: profile,
  // No network lookups (this machine has no internet; chromium hangs on them otherwise);
  // WebGL on the CPU (SwiftShader), as there is no GPU.
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--enable-unsafe-swiftshader', '--window-size=1024,640'],
});
browserReady.catch(() => {});

async function main() {
  const urls = await until('the three page URLs from pair', () => {
    if (pairDone) throw new Error(`pair exited early (${JSON.stringify(pairDone)})`);
    const found = Object.fromEntries([...pairOut.matchAll(/^pair: web (\w+) (\S+)$/gm)].map((m) => [m[1], m[2]]));
    return found.mentor && found.trainee && found.observer ? found : null;
  }, 15000);
  console.log(`pages: ${JSON.stringify(urls)}`);
  check(/\?token=[0-9a-f]{32}$/.test(urls.mentor) && !urls.observer.includes('token'),
        'site pages carry a command token, the observer page none');

  browser = await browserReady;
  console.log(`${stamp()} chromium is up`);
  const errors = { mentor: [], observer: [] };
  const open = async (url, who) => {
    const page = await browser.newPage();
    await page.setViewport({ width: 1024, height: 640 });
    page.on('console', (m) => { if (m.type() === 'error') errors[who]?.push(`console: ${m.text()}`); });
    page.on('pageerror', (e) => errors[who]?.push(`page error: ${e.message}`));
    page.on('requestfailed', (r) => errors[who]?.push(`request failed: ${r.url()}`));
    page.on('response', (r) => { if (r.status() >= 400) errors[who]?.push(`HTTP ${r.status()}: ${r.url()}`); });
    await page.goto(url, { waitUntil: 'load', timeout: 120000 });
    await page.waitForFunction(() => window.__ve && window.__ve.connected, { timeout: 120000 });
    return page;
  };
  const ve = (page) => page.evaluate(() => {
    const v = window.__ve;
    return { connected: v.connected, connects: v.connects, frames: v.frames, hello: v.hello, styluses: v.styluses,
             hrtc: v.frame && v.frame.hrtc, participants: v.frame ? v.frame.participants.length : 0 };
  });
  const bothStyluses = async (who, page) => {
    const s = await until(`both styluses on the ${who}'s page`, async () => {
      const v = await ve(page);
      return v.styluses.mentor?.visible && v.styluses.trainee?.visible ? v : null;
    }, 30000).catch((e) => ({ error: e.message }));
    check(!s.error, `${who}'s page shows both styluses ${s.error ? s.error : JSON.stringify(s.styluses)}`);
  };

  // One page at a time: a WebGL page rendered on the CPU takes a core of a 2-core machine.
  const mentor = await open(urls.mentor, 'mentor');
  await bothStyluses('mentor', mentor);

  // Frames at >= 30 Hz, counted by the page over 2 s.
  const f0 = (await ve(mentor)).frames;
  const t0 = Date.now();
  await sleep(2000);
  const rate = ((await ve(mentor)).frames - f0) / ((Date.now() - t0) / 1000);
  console.log(`frames received by the mentor's page: ${rate.toFixed(1)} Hz`);
  check(rate >= 30, `the mentor's page receives >= 30 frames/s (${rate.toFixed(1)})`);

  // The remote as received is the hrtc's own played-out sample (measured, not rebuilt by the
  // page): about T_d^max old when the status was taken (+ the playout-to-servo phase). The
  // link measures T_d^max and moves it: right after it grows, the samples still playing were
  // scheduled under the old value and are younger than the new one by the step (CI saw 92.6 ms
  // against a fresh 94 under load). So the check looks for a frame that shows it, over 5 s;
  // a page that showed anything else would never pass.
  let rx = null;
  const received = await until('a frame whose remote is the hrtc\'s played-out sample', async () => {
    rx = await mentor.evaluate(() => ({ r: window.__ve.received, h: window.__ve.frame && window.__ve.frame.hrtc }));
    const tdMax = rx.h?.link?.td_max_ms;
    return rx.r?.source === 'measured' && rx.r.age_ms >= tdMax - 1 && rx.r.age_ms <= tdMax + 10 ? rx : null;
  }, 5000).catch(() => null);
  check(received !== null,
        `the mentor's page shows the trainee as its hrtc received it (${JSON.stringify(rx?.r)}, T_d^max ${rx?.h?.link?.td_max_ms} ms)`);

  // A predictor switch from the page's controls reaches the hrtc.
  const before = (await ve(mentor)).hrtc?.predictor;
  const target = before === 'kf4' ? 'first-order' : 'kf4';
  check((await ve(mentor)).hello?.commands === true, "the mentor's page (with its token) has command rights");
  await mentor.select('#cmd-predictor', target);
  await mentor.click('#cmd-set-predictor');
  const reply = await until('the reply to the predictor command',
    () => mentor.evaluate(() => window.__ve.lastReply), 15000).catch((e) => ({ ok: false, text: e.message }));
  check(reply.ok === true, `the station answers the page's predictor command: ${reply.text}`);
  const switched = await until(`the hrtc's status to show predictor ${target}`,
    async () => (await ve(mentor)).hrtc?.predictor === target, 10000).catch(() => false);
  check(switched, `the hrtc's status shows predictor ${target} (was ${before})`);
  await mentor.screenshot({ path: path.join(outDir, 've_page_mentor.png') });
  check(errors.mentor.length === 0, `no console error on the mentor's page ${JSON.stringify(errors.mentor)}`);
  await mentor.close();

  // A site page opened without its token is read-only: the station refuses its command.
  const bare = await browser.newPage();
  await bare.goto(urls.mentor.replace(/\?token=.*$/, ''), { waitUntil: 'load', timeout: 120000 });
  await bare.waitForFunction(() => window.__ve && window.__ve.hello, { timeout: 120000 });
  const bareReply = await bare.evaluate(() => window.__ve.send('predictor none'));
  check(bareReply.ok === false && /token/.test(bareReply.text), `a site page without the token is refused: ${bareReply.text}`);
  await sleep(300);
  check((await ve(bare)).hrtc?.predictor === target, `the refused command changed nothing (predictor still ${target})`);
  await bare.close();

  // The observer cannot command: no controls, and the station refuses what its socket sends.
  const observer = await open(urls.observer, 'observer');
  await bothStyluses('observer', observer);
  const obs = await ve(observer);
  check(obs.hello?.commands === false, `the observer's page is read-only (${obs.hello?.read_only_reason})`);
  check(await observer.$eval('#commands', (e) => e.hidden), "the observer's page shows no command controls");
  const refused = await observer.evaluate(() => window.__ve.send('predictor none'));
  check(refused.ok === false && /read-only/.test(refused.text), `the observer's command is refused: ${refused.text}`);
  await observer.screenshot({ path: path.join(outDir, 've_page_observer.png') });
  check(errors.observer.length === 0, `no console error on the observer's page ${JSON.stringify(errors.observer)}`);

  // Kill the observer's station: pair restarts it on the same port, the page reconnects.
  errors.observer = null;  // a dropped socket is logged by the browser while the station is down
  const pid = Number(fs.readFileSync(path.join(runDir, 'observer_web.pid'), 'utf8'));
  const framesBefore = (await ve(observer)).frames;
  process.kill(pid, 'SIGKILL');
  const back = await until('the observer page to reconnect', async () => {
    const v = await ve(observer);
    return v.connects >= 2 && v.connected && v.frames > framesBefore + 30 ? v : null;
  }, 30000).catch((e) => ({ error: e.message }));
  check(!back.error, `the observer's page reconnects by itself after its station restarts ${back.error || `(${back.connects} connects)`}`);
  await observer.close();
}

let crashed = null;
try {
  await main();
} catch (e) {
  crashed = e;
}
if (browser) await browser.close().catch(() => {});
fs.rmSync(profile, { recursive: true, force: true });
if (crashed) check(false, `test aborted: ${crashed.stack || crashed}`);
// pair runs for up to 600 s, and pages get 2 min to open, so that a machine loaded with other
// builds still gets through the checks (an idle one opens a page in ~2 s); once they are
// done, SIGTERM to its process group stops the hrtcs and stations (each exits cleanly on it).
if (!pairDone) {
  try { process.kill(-pair.pid, 'SIGTERM'); } catch { /* already gone */ }
}
const exit = await pairExit;
check(crashed !== null || exit.code === 0 || exit.sig === 'SIGTERM', `pair ran until stopped (${JSON.stringify(exit)})`);
if (failures.length) {
  console.log(`--- pair's output:\n${pairOut}`);
  console.log(`${failures.length} check(s) failed`);
  process.exit(1);
}
console.log('all checks passed');
