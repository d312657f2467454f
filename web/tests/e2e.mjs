// The browser test: a real Chromium (Debian's, headless, driven by playwright-core) against a
// server with the simulated tracker on an ephemeral port, used as an experimenter would: log
// in, create a participant and a session, capture the two-stage boresight, record three trials
// including a repeat, see live frames arrive, open the cue screen, run a pca job and see its
// figure. Screenshots go to $HANDLAB_ARTIFACTS (default build/test-artifacts).
//   node web/tests/e2e.mjs HANDLAB_BINARY
import { execFileSync, spawn } from 'node:child_process';
import { mkdirSync, mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { gunzipSync } from 'node:zlib';

import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
const web = path.resolve(here, '..');
const binary = process.argv[2];
const artifacts = process.env.HANDLAB_ARTIFACTS ?? path.resolve(web, '..', 'build', 'test-artifacts');
mkdirSync(artifacts, { recursive: true });
const dir = mkdtempSync(path.join(tmpdir(), 'handlab-e2e-'));
const db = path.join(dir, 'h.sqlite');

function check(condition, what) {
  if (!condition) throw new Error(`check failed: ${what}`);
}

const token = execFileSync(binary, ['token', 'create', '--role', 'admin', '--db', db, '--name', 'e2e'])
  .toString().trim().split('\n').pop();
const server = spawn(binary, ['serve', '--db', db, '--port', '0', '--web', web], { stdio: ['ignore', 'pipe', 'pipe'] });
let serverLog = '';
server.stderr.on('data', (d) => { serverLog += d; });
const base = await new Promise((resolve, reject) => {
  let out = '';
  server.stdout.on('data', (d) => {
    out += d;
    const m = out.match(/listening on (http:\/\/[0-9.]+:[0-9]+)/);
    if (m) resolve(m[1]);
  });
  server.on('exit', (code) => reject(new Error(`the server exited (${code}): ${serverLog}`)));
  setTimeout(() => reject(new Error('the server did not start')), 20000);
});

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
    '--disable-component-update', '--no-first-run'],
});
let failed = false;
try {
  // The simulated tracker 10× faster than real time: a 5 s trial takes half a second.
  const put = await fetch(`${base}/api/v1/trackers/simulated`, {
    method: 'PUT',
    headers: { Authorization: `Bearer ${token}`, 'Content-Type': 'application/json' },
    body: JSON.stringify({ kind: 'simulated', speed: 10 }),
  });
  check(put.ok, `configure the simulated tracker: ${put.status}`);

  // The reference study (participants P01, P02) and a sensor-reduction network trained on it,
  // for the reduced-sensor view later.
  const headers = { Authorization: `Bearer ${token}`, 'Content-Type': 'application/json' };
  const study = gunzipSync(readFileSync(path.resolve(web, '..', 'tests', 'data', 'reference-2p', 'reference-2p.wide.csv.gz')));
  const imported = await fetch(`${base}/api/v1/imports`, {
    method: 'POST', headers: { Authorization: `Bearer ${token}`, 'Content-Type': 'text/csv' }, body: study });
  check(imported.ok, `import the reference study: ${imported.status} ${await imported.text()}`);
  const six = ['T_IP', 'I_MCP', 'I_PIP', 'M_MCP', 'L_MCP', 'L_PIP'];
  const reduction = await (await fetch(`${base}/api/v1/jobs`, {
    method: 'POST', headers,
    body: JSON.stringify({ type: 'sensor-reduction', participants: ['P01', 'P02'], params: { input_joints: six, epochs: 5 } }),
  })).json();

  const context = await browser.newContext({ viewport: { width: 1400, height: 1000 } });
  const page = await context.newPage();
  const consoleErrors = [];
  // Script errors; the refused requests this test makes on purpose show up as failed loads.
  page.on('console', (m) => {
    if (m.type() === 'error' && !m.text().startsWith('Failed to load resource')) consoleErrors.push(m.text());
  });
  page.on('pageerror', (e) => consoleErrors.push(e.message));

  // Security headers on the page itself.
  const response = await page.goto(base + '/');
  const csp = response.headers()['content-security-policy'] ?? '';
  check(csp.includes("script-src 'self'"), `a strict Content-Security-Policy (got "${csp}")`);
  check(response.headers()['content-type'].startsWith('text/html'), 'index.html is text/html');
  for (const [file, type] of [['js/app.js', 'text/javascript'], ['vendor/three.module.js', 'text/javascript'],
    ['style.css', 'text/css']]) {
    const r = await fetch(`${base}/${file}`);
    check(r.ok && r.headers.get('content-type').startsWith(type), `${file} is served as ${type}`);
    check(r.headers.get('cache-control') === 'no-cache', `${file} is revalidated`);
  }

  // A wrong token is refused with the server's problem title, beside the form.
  await page.fill('#token', 'x'.repeat(40));
  await page.click('#login button[type=submit]');
  await page.locator('#login .error').filter({ hasText: 'Unauthorized' }).waitFor();
  await page.fill('#token', token);
  await page.click('#login button[type=submit]');
  await page.getByRole('heading', { name: 'Participants' }).waitFor();

  // A participant, with a bad code first: the schema's message is shown.
  await page.fill('input[name=code]', 'not a code!');
  await page.click('form.card button[type=submit]');
  await page.locator('form.card .error').filter({ hasText: '/code' }).waitFor();
  await page.fill('input[name=code]', 'S01');
  await page.click('form.card button[type=submit]');
  await page.getByRole('cell', { name: 'S01', exact: true }).waitFor();
  // Edit it: a bad age range is refused with its field, a good one is kept.
  await page.getByRole('button', { name: 'edit S01' }).click();
  await page.fill('form.edit input[name=age_range]', 'twenty');
  await page.click('form.edit button[type=submit]');
  await page.locator('form.edit .error').filter({ hasText: '/age_range' }).waitFor();
  await page.fill('form.edit input[name=age_range]', '20-29');
  await page.click('form.edit button[type=submit]');
  await page.getByRole('cell', { name: '20-29' }).waitFor();

  // Protocols: the default opens for editing; a broken one is refused where it is broken.
  await page.click('nav a[href="#/protocols"]');
  await page.getByRole('heading', { name: 'Protocols' }).waitFor();
  const doc = JSON.parse(await page.locator('textarea').inputValue());
  check(doc.name === 'shenoy2022' && doc.movements.length === 36, 'the default protocol is shown');
  doc.name = 'short';
  doc.trials_per_movement = 0;
  await page.fill('textarea', JSON.stringify(doc));
  await page.getByRole('button', { name: 'Save as a new version' }).click();
  await page.locator('section .error').filter({ hasText: '/trials_per_movement' }).waitFor();
  await page.click('nav a[href="#/participants"]');
  await page.getByRole('cell', { name: 'S01', exact: true }).waitFor();
  await page.getByRole('row', { name: /^S01/ }).getByRole('button', { name: 'New session' }).click();
  await page.getByRole('heading', { name: /^Session \d+$/ }).waitFor();

  // Two-stage boresight: the simulated hand settles in its first second; capture again while
  // the server says to hold still.
  for (const stage of [1, 2]) {
    for (let attempt = 0; ; ++attempt) {
      await page.getByRole('button', { name: `Capture stage ${stage}` }).click();
      await page.waitForTimeout(400);
      const error = await page.locator('section .error').first();
      if (!(await error.isVisible())) break;
      check(attempt < 10, `boresight stage ${stage} captured (${await error.textContent()})`);
    }
  }
  await page.getByText('Boresight: both stages captured.').waitFor();

  const progress = page.locator('p.progress');
  const startNext = page.getByRole('button', { name: /^Start next/ });
  // One trial: started by `trigger` once the runner is ready, ended when its quality is shown.
  const record = async (trigger) => {
    await page.locator('p.quality').evaluate((e) => { e.textContent = ''; });
    await page.waitForFunction(() => !document.querySelector('button[aria-keyshortcuts="N"]').disabled);
    await trigger();
    await page.locator('p.quality').filter({ hasText: /Trial \d+ done/ }).waitFor({ timeout: 20000 });
  };
  const progressIs = (pattern) => page.waitForFunction(
    (p) => new RegExp(p).test(document.querySelector('p.progress').textContent), pattern, { timeout: 20000 });
  await record(() => startNext.click());
  await progressIs('^1 done');
  await record(() => page.keyboard.press('n'));  // the keyboard shortcut
  await progressIs('^2 done');
  await record(() => page.getByRole('button', { name: /^Repeat/ }).click());
  await progressIs('^2 done, .* 1 repeats');
  await record(() => startNext.click());
  await progressIs('^3 done');
  const frames = Number(await page.locator('.hand').getAttribute('data-live-frames'));
  check(frames > 10, `live frames arrived (${frames})`);
  check(Number(await page.locator('.hand').getAttribute('data-frames-drawn')) > 10, 'the hand was drawn');
  check((await progress.textContent()).includes('1 repeats'), 'the repeat is counted');
  await page.screenshot({ path: path.join(artifacts, 'console.png') });
  // Reduced-sensor mode: with the network attached, the predicted hand is drawn beside.
  const sessionId = Number(page.url().split('/').pop());
  for (let i = 0; ; ++i) {
    const job = await (await fetch(`${base}/api/v1/jobs/${reduction.id}`, { headers })).json();
    if (job.status === 'succeeded') break;
    check(i < 600 && !['failed', 'cancelled'].includes(job.status), `the sensor-reduction job succeeds (${job.status} ${job.error})`);
    await new Promise((r) => setTimeout(r, 100));
  }
  const attach = await fetch(`${base}/api/v1/sessions/${sessionId}/model`, {
    method: 'PUT', headers, body: JSON.stringify({ job_id: reduction.id }) });
  check(attach.ok, `attach the model: ${attach.status}`);
  await page.waitForFunction(() => document.querySelector('.hand').dataset.hands === 'measured predicted');
  await page.screenshot({ path: path.join(artifacts, 'predicted.png') });

  const [bids] = await Promise.all([page.waitForEvent('download'), page.getByRole('link', { name: 'Motion-BIDS' }).click()]);
  check(bids.suggestedFilename().endsWith('-bids.tar'), `the BIDS export downloads (${bids.suggestedFilename()})`);

  // Replay of the repeated trial's first attempt, beside its second.
  const sessionUrl = page.url();
  await page.getByRole('link', { name: 'replay attempt 1 of P1 trial 2' }).click();
  await page.getByRole('heading', { name: /^Trial \d+: P1, trial 2, attempt 1 \(rejected\)$/ }).waitFor();
  const start = await page.locator('span.time').textContent();
  await page.getByRole('button', { name: 'Play' }).click();
  await page.waitForFunction((s) => document.querySelector('span.time').textContent !== s, start);
  await page.getByRole('button', { name: 'Pause' }).click();
  await page.locator('input[aria-label=frame]').fill('250');
  await page.locator('span.time').filter({ hasText: /^2\.50 s of 4\.99 s$/ }).waitFor();
  await page.screenshot({ path: path.join(artifacts, 'replay.png') });
  await page.goto(sessionUrl);
  await page.getByRole('heading', { name: /^Session \d+$/ }).waitFor();

  // The cue screen, in its own window.
  const [cue] = await Promise.all([
    context.waitForEvent('page'),
    page.getByRole('button', { name: 'Open the participant cue screen' }).click(),
  ]);
  await cue.waitForLoadState();
  await page.getByRole('button', { name: /^Start next/ }).click();
  await cue.locator('#trial').filter({ hasText: 'trial' }).waitFor({ timeout: 20000 });
  await cue.screenshot({ path: path.join(artifacts, 'cue.png') });
  await cue.close();

  // A tracker that cannot connect: the runner says why, beside the control, and stays usable.
  await fetch(`${base}/api/v1/trackers/desk`, {
    method: 'PUT', headers, body: JSON.stringify({ kind: 'liberty', device: '/dev/handlab-no-such-device' }) });
  const other = await (await fetch(`${base}/api/v1/sessions`, {
    method: 'POST', headers, body: JSON.stringify({ participant_id: 3, tracker: 'desk' }) })).json();
  await page.goto(`${base}/#/session/${other.id}`);
  await page.getByRole('button', { name: 'Capture stage 1' }).click();
  await page.locator('section .error').filter({ hasText: 'Service Unavailable' }).waitFor();
  await page.locator('p.tracker').filter({ hasText: /Tracker desk: (error|reconnecting|connecting)/ }).waitFor();
  await page.screenshot({ path: path.join(artifacts, 'tracker-down.png') });
  check(await page.getByRole('button', { name: 'Capture stage 2' }).isEnabled(), 'the runner stays usable');

  // A pca job over the session, and its figure.
  await page.goto(base + '/#/results');
  await page.getByRole('heading', { name: 'New analysis' }).waitFor();
  await page.selectOption('select[aria-label="job type"]', 'pca');
  await page.locator('fieldset label').filter({ hasText: 'max_k' }).waitFor();
  await page.getByRole('button', { name: 'Start job' }).click();
  await page.getByRole('heading', { name: /^Job \d+$/ }).waitFor();
  await page.locator('p.job-status').filter({ hasText: 'succeeded' }).waitFor({ timeout: 60000 });
  const scree = page.locator('img[data-figure="scree"]');
  await scree.waitFor();
  await page.waitForFunction(() => {
    const img = document.querySelector('img[data-figure="scree"]');
    return img && img.complete && img.naturalWidth > 0;
  });
  await page.screenshot({ path: path.join(artifacts, 'results.png'), fullPage: true });
  check(consoleErrors.length === 0, `no errors in the page's console: ${consoleErrors.join('; ')}`);
  console.log(`browser test passed: ${frames} live frames; screenshots in ${artifacts}`);
} catch (e) {
  failed = true;
  for (const p of browser.contexts().flatMap((c) => c.pages()))
    await p.screenshot({ path: path.join(artifacts, `failure-${Date.now()}.png`) }).catch(() => {});
  console.error(e.stack ?? e.message);
  console.error(serverLog.slice(-2000));
} finally {
  await browser.close();
  server.kill('SIGTERM');
  rmSync(dir, { recursive: true, force: true });
}
process.exit(failed ? 1 : 0);
