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

// An accessibility audit of what a page shows now, by axe-core (WCAG 2.1 A and AA, and axe's
// best practices): every violation fails the test at its end, named with its page, rule and
// where it is.
const axeSource = readFileSync(path.resolve(web, 'node_modules', 'axe-core', 'axe.min.js'), 'utf8');
const audited = [];
const violations = [];
async function audit(page, what) {
  if (!(await page.evaluate(() => typeof window.axe !== 'undefined'))) await page.evaluate(axeSource);
  const result = await page.evaluate(() => window.axe.run(document, {
    runOnly: { type: 'tag', values: ['wcag2a', 'wcag2aa', 'wcag21a', 'wcag21aa', 'best-practice'] } }));
  for (const v of result.violations)
    violations.push(`${what}: ${v.id} (${v.impact}): ${v.help}; at ${v.nodes.slice(0, 3).map((n) => n.target.join(' ')).join(', ')}`);
  audited.push(what);
}

const token = execFileSync(binary, ['token', 'create', '--role', 'admin', '--db', db, '--name', 'e2e'])
  .toString().trim().split('\n').pop();
let serverLog = '';
// `handlab serve` on `file`, on an ephemeral port: resolves with it and its address once it
// listens, and the first-run login URL when it prints one (then, or never: within 2 s).
function serve(file) {
  const child = spawn(binary, ['serve', '--db', file, '--port', '0', '--web', web], { stdio: ['ignore', 'pipe', 'pipe'] });
  child.stderr.on('data', (d) => { serverLog += d; });
  return new Promise((resolve, reject) => {
    let out = '';
    let address = null;
    const done = () => resolve({ child, base: address, login: out.match(/log in as admin at (\S+)/)?.[1] });
    child.stdout.on('data', (d) => {
      out += d;
      address ??= out.match(/listening on (http:\/\/[0-9.]+:[0-9]+)/)?.[1];
      if (address && /log in as admin at \S+ /.test(out)) done();
      else if (address) setTimeout(done, 2000);
    });
    child.on('exit', (code) => reject(new Error(`the server exited (${code}): ${serverLog}`)));
    setTimeout(() => reject(new Error('the server did not start')), 20000);
  });
}
const { child: server, base, login: unexpected } = await serve(db);
check(unexpected === undefined, 'a database with tokens prints no login URL');

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
    '--disable-component-update', '--no-first-run'],
});
let failed = false;
const consoleErrors = [];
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

  const context = await browser.newContext({ viewport: { width: 1400, height: 900 } });
  const page = await context.newPage();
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

  // First run: a server on an empty database prints a one-time login URL; the page exchanges
  // its code for a token kept in the tab and takes it out of the address bar; a second use fails.
  {
    const first = await serve(path.join(dir, 'first.sqlite'));
    try {
      check(/^http:\/\/127\.0\.0\.1:\d+\/#login=lc_[0-9a-f]{64}$/.test(first.login ?? ''), `the login URL is printed (${first.login})`);
      const tab = await browser.newPage();
      await tab.goto(first.login);
      await tab.getByRole('heading', { name: 'Participants' }).waitFor();
      check(await tab.evaluate(() => location.hash === '' && sessionStorage.length === 1), 'the code left the address bar; the token is in the tab');
      check(await tab.getByRole('button', { name: 'Log out' }).isVisible(), 'Log out once logged in');
      await tab.evaluate(() => sessionStorage.clear());
      await tab.goto('about:blank');
      await tab.goto(first.login);
      await tab.locator('#login .error').filter({ hasText: 'used already' }).waitFor();
      check(!(await tab.getByRole('button', { name: 'Log out' }).isVisible()), 'no Log out before logging in');
      await tab.close();
    } finally {
      first.child.kill('SIGTERM');
    }
  }

  // A wrong token is refused with the server's problem title, beside the form.
  await audit(page, 'the login screen');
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
  await page.fill('form.edit input[name=hand_length_cm]', '17.5');
  await page.fill('form.edit input[name=hand_breadth_cm]', '7.6');
  await page.click('form.edit button[type=submit]');
  await page.getByRole('cell', { name: '20-29' }).waitFor();
  await page.getByRole('cell', { name: '17.5 × 7.6' }).waitFor();
  await audit(page, 'the participants page');

  // Protocols: the default opens in a form built from the schema. A new version with two
  // mistakes gets each one beside its field; fixed, it is saved.
  await page.click('nav a[href="#/protocols"]');
  await page.getByRole('heading', { name: 'Protocols' }).waitFor();
  const field = (key) => page.locator(`fieldset.fields [data-key=${key}]`);
  const name = field('name');
  check(await name.inputValue() === 'shenoy2022', 'the default protocol is open');
  check(await page.locator('table.movements tbody tr').count() === 36, 'its 36 movements are listed');
  await name.fill('short');
  await field('trials_per_movement').fill('0');
  await page.getByRole('button', { name: 'target posture of P1', exact: true }).click();
  await page.getByLabel('T_IP_flexion of P1 (degrees)', { exact: true }).fill('999');
  await page.getByRole('button', { name: 'target posture of P3' }).click();
  await page.getByLabel('I_MCP_flexion of P3 (degrees)').fill('400');
  await page.getByLabel('M_MCP_flexion of P3 (degrees)').fill('-400');
  await page.waitForFunction(() => document.querySelectorAll('.target .hand')[0]?.dataset.framesDrawn > 0);
  await page.getByRole('button', { name: 'remove O10' }).click();
  await page.getByRole('button', { name: 'Save as a new version' }).click();
  // Four causes, each beside its control (the angle of the movement whose posture is not open
  // on its Target button), and a summary listing them.
  await page.locator('fieldset.fields [data-key=trials_per_movement][aria-invalid=true] + .field-error').filter({ hasText: 'greater than or equal to 1' }).waitFor();
  await page.locator('section .error li').nth(3).waitFor();
  check(await page.locator('.movements [aria-invalid=true], .target [aria-invalid=true]').count() === 3 &&
    await page.locator('.field-error').count() === 4, 'every problem is marked beside its control');
  check(await page.locator('.field-error').filter({ hasText: /less than or equal to 180|greater than or equal to -180/ }).count() === 3, 'the angles say their limits');
  await page.screenshot({ path: path.join(artifacts, 'protocol-errors.png'), fullPage: true });
  await audit(page, 'the protocol editor showing problems');
  await field('trials_per_movement').fill('1');
  for (const [movement, angle, value] of [['P1', 'T_IP_flexion', '9'], ['P3', 'I_MCP_flexion', '40'], ['P3', 'M_MCP_flexion', '']]) {
    if (!(await page.getByLabel(`${angle} of ${movement} (degrees)`).isVisible()))
      await page.getByRole('button', { name: `target posture of ${movement}`, exact: true }).click();
    await page.getByLabel(`${angle} of ${movement} (degrees)`).fill(value);
  }
  await page.getByRole('button', { name: 'Save as a new version' }).click();
  await page.locator('p.ok').filter({ hasText: 'Saved short v1.' }).waitFor();
  await page.getByRole('cell', { name: /35 movements × 1 trials/ }).waitFor();
  await page.getByRole('button', { name: 'JSON' }).click();
  const saved = JSON.parse(await page.locator('textarea[aria-label="protocol document (JSON)"]').inputValue());
  check(saved.movements.length === 35 && saved.movements[2].target_deg.I_MCP_flexion === 40 &&
    saved.movements[0].target_deg.T_IP_flexion === 9, 'the JSON view shows the saved version');
  // A document the form cannot show stays in JSON, with the reason.
  await page.locator('textarea[aria-label="protocol document (JSON)"]').fill(JSON.stringify({ ...saved, tempo: 1 }));
  await page.getByRole('button', { name: 'Form' }).click();
  await page.locator('section .error').filter({ hasText: '/tempo is not a field of the form' }).waitFor();
  check(await page.getByRole('button', { name: 'JSON' }).getAttribute('aria-pressed') === 'true', 'the editor stays in JSON');
  // A picture for Pataka in the default protocol, from a PNG file: shown in its row, and later
  // on the cue screen beside the 3D hand. A file that is not what it says is refused.
  const picture = Buffer.from((await page.evaluate(() => {
    const c = document.createElement('canvas');
    c.width = 120;
    c.height = 90;
    const g = c.getContext('2d');
    g.fillStyle = '#e69f00';
    g.fillRect(0, 0, 120, 90);
    g.fillStyle = '#161616';
    g.fillRect(20, 30, 80, 40);
    return c.toDataURL('image/png');
  })).split(',')[1], 'base64');
  await page.getByRole('button', { name: 'pictures of shenoy2022 v1' }).click();
  await page.getByLabel('a picture for P1 Pataka (PNG or JPEG, at most 2 MB)').setInputFiles({ name: 'pataka.png', mimeType: 'image/png', buffer: picture });
  await page.waitForFunction(() => document.querySelector('img.thumb[alt="the picture of P1 Pataka"]')?.naturalWidth === 120);
  await page.locator('input[type=file]').nth(1).setInputFiles({ name: 'fake.png', mimeType: 'image/png', buffer: Buffer.from('<svg onload="alert(1)"/>') });
  await page.locator('section .error').filter({ hasText: 'not the PNG signature (at P2 Tripataka)' }).waitFor();
  await page.screenshot({ path: path.join(artifacts, 'protocol-pictures.png'), fullPage: true });
  await audit(page, 'the pictures of a protocol');
  // The same picture on every other movement, so that the cue screen shows one whichever comes.
  const stored = (await (await fetch(`${base}/api/v1/protocols`, { headers })).json()).items.find((p) => p.name === 'shenoy2022');
  for (const m of stored.document.movements.slice(1)) {
    const r = await fetch(`${base}/api/v1/protocols/${stored.id}/movements/${m.id}/picture`, {
      method: 'PUT', headers: { ...headers, 'Content-Type': 'image/png' }, body: picture });
    check(r.ok, `a picture for ${m.id}: ${r.status}`);
  }
  await page.getByRole('button', { name: 'Close the pictures' }).click();
  await page.click('nav a[href="#/participants"]');
  await page.getByRole('cell', { name: 'S01', exact: true }).waitFor();
  await page.getByRole('row', { name: /^S01/ }).getByRole('button', { name: 'New session' }).click();
  // The new session's choices, each labelled: the participant picked, a protocol, a tracker.
  check(await page.getByLabel('Participant').locator('option:checked').textContent() === 'S01', 'the participant is picked');
  await page.getByLabel('Protocol').selectOption({ label: 'shenoy2022 v1' });
  await page.getByLabel('Tracker').selectOption('simulated');
  await audit(page, 'the new-session form');
  await page.getByRole('button', { name: 'Create session' }).click();
  await page.getByRole('heading', { name: /^S01 · session \d+$/ }).waitFor();
  await page.locator('.session-summary').filter({ hasText: /^shenoy2022 v1 · tracker simulated · started .+ · 0 of 108 done · 0:0\d:\d\d elapsed$/ }).waitFor();
  // Before boresight the hand view says why it is empty.
  await page.locator('.hand-empty').filter({ hasText: 'once both boresight stages are captured' }).waitFor();
  await page.screenshot({ path: path.join(artifacts, 'before-boresight.png') });

  // Two-stage boresight: the simulated hand settles in its first second; capture again while
  // the server says to hold still.
  for (const stage of [1, 2]) {
    for (let attempt = 0; ; ++attempt) {
      await page.getByRole('button', { name: `Capture stage ${stage}` }).click();
      await page.waitForTimeout(400);
      const error = page.locator('section .error:visible');
      if ((await error.count()) === 0) break;
      check(attempt < 10, `boresight stage ${stage} captured (${await error.first().textContent()})`);
    }
  }
  await page.getByText('Boresight: both stages captured.').waitFor();
  await page.locator('.hand-empty').waitFor({ state: 'hidden' });
  // Each station's health, about once a second of frames.
  await page.locator('p.health').filter({ hasText: /^Sensor health: \d+\.\d Hz, 0 dropped in the last 1\.\d s; all 16 stations sound$/ }).waitFor();
  check(await page.locator('.stations li.station-ok').count() === 16, 'all 16 stations are shown sound');
  for (const [view, said] of [['radial', 'radial'], ['dorsal', 'dorsal'], ['own', "the participant's own"]]) {
    await page.getByRole('button', { name: `${said} view of the hand` }).click();
    await page.waitForTimeout(200);  // a frame drawn from there
    await page.locator('.hand').screenshot({ path: path.join(artifacts, `hand-${view}.png`) });
  }

  const progress = page.locator('p.progress');
  const startNext = page.getByRole('button', { name: /^Start next/ });
  const accept = page.getByRole('button', { name: /^Accept A$/ });
  const enabled = (key) => page.waitForFunction((k) => !document.querySelector(`button[aria-keyshortcuts="${k}"]`).disabled, key, { timeout: 20000 });
  // One trial: started by `trigger`, its get-ready countdown first, then recorded; it waits for
  // a verdict with its quality shown, Accept the only verdict button enabled.
  // `during` runs once the trial records.
  const record = async (trigger, during) => {
    await page.locator('p.quality').evaluate((e) => { e.textContent = ''; });
    await trigger();
    await page.locator('.countdown').filter({ hasText: /^Get ready: P\d+ in [1-3] s$/ }).waitFor({ timeout: 20000 });
    if (during) {
      await page.locator('.countdown').filter({ hasText: /^Recording P\d+: [\d.]+ s$/ }).waitFor({ timeout: 20000 });
      await during();
    }
    await page.locator('p.quality').filter({ hasText: /^P\d+ \S+ · rep \d · attempt \d recorded: \d+ frames at [\d.]+ Hz, 0 dropped, 0 damaged, all 16 stations\. Accept or repeat\?$/ }).waitFor({ timeout: 20000 });
    check(await accept.isEnabled() && await startNext.isDisabled(), 'a recorded trial waits for a verdict, nothing else starts');
  };
  const progressIs = (pattern) => page.waitForFunction(
    (p) => new RegExp(p).test(document.querySelector('p.progress').textContent), pattern, { timeout: 20000 });
  check(await accept.isDisabled() && await page.getByRole('button', { name: /^Repeat/ }).isDisabled(), 'no verdict before a trial');
  await record(() => startNext.click());
  await progressIs('^0 done, 1 to review');
  await page.screenshot({ path: path.join(artifacts, 'review.png') });
  await accept.click();
  await progressIs('^1 done, 0 to review');
  // Marked in real time: at 10× a trial records for half a second, too short a window for a
  // key press on a loaded machine.
  const speed = async (x) => {
    const r = await fetch(`${base}/api/v1/trackers/simulated`, {
      method: 'PUT', headers, body: JSON.stringify({ kind: 'simulated', speed: x }) });
    check(r.ok, `the simulated tracker at ${x}× real time: ${r.status}`);
  };
  await speed(1);
  await enabled('N');
  await page.getByLabel('Event label').fill('thumb slipped');
  await page.getByLabel('Event label').blur();  // the keys act outside inputs
  await record(() => page.keyboard.press('n'), async () => {  // the keyboard shortcuts
    await page.keyboard.press('m');  // an event mark while it records, said on the live stream
    const marks = page.getByRole('list', { name: 'event marks of the trial' });
    await marks.getByText(/^thumb slipped at \d+\.\d\d s$/).waitFor({ timeout: 10000 })
      .catch(async (e) => { throw new Error(`${e.message}\nthe page says: ${await page.locator('.sticky-controls').innerText()}\nerrors: ${consoleErrors.join('; ')}`); });
    check(await page.getByLabel('Event label').inputValue() === 'thumb slipped', 'the label stays for the next mark');
  });
  await page.keyboard.press('a');
  await progressIs('^2 done');
  await speed(10);
  // Repeat asks first; Cancel leaves the trial as it is.
  await page.getByRole('button', { name: /^Repeat/ }).click();
  await page.getByRole('group', { name: 'confirm the repeat' }).filter({ hasText: /^Repeat P1 Pataka · rep 2 · attempt 1\?/ }).waitFor();
  await page.getByRole('button', { name: 'Cancel' }).click();
  check(await page.getByRole('group', { name: 'confirm the repeat' }).isHidden(), 'cancel keeps the trial');
  await page.getByRole('button', { name: /^Repeat/ }).click();
  await page.screenshot({ path: path.join(artifacts, 'repeat-confirm.png') });
  await audit(page, 'the repeat confirmation');
  await record(() => page.getByRole('button', { name: 'Yes, repeat' }).click());
  await accept.click();
  await progressIs('^2 done, 0 to review, .* 1 repeats');
  // A note on a trial from its row of the plan.
  const row = page.locator('.plan li').filter({ hasText: /^P1 Pataka · rep 1: done/ });
  await row.getByText('Note', { exact: true }).click();
  await row.getByLabel('note on P1 Pataka · rep 1 · attempt 1').fill('thumb slipped at 3 s');
  await row.getByRole('button', { name: 'Save note' }).click();
  await page.locator('.plan li').filter({ hasText: 'Note: thumb slipped at 3 s' }).waitFor();
  // Run the plan: a rest between trials, each trial waits for its verdict; pause after one.
  await page.getByLabel('Rest between trials (s)').fill('2');
  await page.getByRole('button', { name: /^Run the plan/ }).click();
  await page.locator('p.run-state').filter({ hasText: /^Run: waiting for your verdict, trial 1 of 106$/ }).waitFor({ timeout: 20000 });
  check(await startNext.isDisabled() && await page.getByRole('button', { name: /^Run the plan/ }).isDisabled(), 'the run records, not the buttons');
  await accept.click();
  await page.locator('.countdown').filter({ hasText: /^Rest: next P\d+ in [12] s$/ }).waitFor({ timeout: 20000 });
  await page.locator('p.run-state').filter({ hasText: /^Run: waiting for your verdict, trial 2 of 106$/ }).waitFor({ timeout: 20000 });
  await page.getByRole('button', { name: /^Pause/ }).click();
  await accept.click();
  await page.locator('p.run-state').filter({ hasText: /^Run: paused, trial 3 of 106$/ }).waitFor({ timeout: 20000 });
  check(await page.locator('.plan li.current[aria-current=step]').count() === 1, 'the plan marks the current trial');
  await page.screenshot({ path: path.join(artifacts, 'run-paused.png') });
  await audit(page, 'the session runner with its run paused');
  await page.getByRole('button', { name: /^Abort run/ }).click();
  await page.locator('p.run-state').filter({ hasText: 'Run aborted.' }).waitFor();
  await progressIs('^4 done, 0 to review, 104 to do, 1 repeats');
  const frames = Number(await page.locator('.hand').getAttribute('data-live-frames'));
  check(frames > 10, `live frames arrived (${frames})`);
  check(Number(await page.locator('.hand').getAttribute('data-frames-drawn')) > 10, 'the hand was drawn');
  await page.screenshot({ path: path.join(artifacts, 'console.png') });
  await audit(page, 'the session runner');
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
  await page.getByRole('heading', { name: 'P1 Pataka · rep 2 · attempt 1 (rejected)' }).waitFor();
  const replayUrl = page.url();
  // Its second attempt beside it, picked by the same numbering.
  await page.getByLabel('beside another trial').selectOption({ label: 'P1 Pataka · rep 2 · attempt 2' });
  await page.waitForFunction(() => document.querySelector('.hand').dataset.hands === 'measured P1 Pataka · rep 2 · attempt 2');
  const start = await page.locator('span.time').textContent();
  await page.getByRole('button', { name: 'Play' }).click();
  await page.waitForFunction((s) => document.querySelector('span.time').textContent !== s, start);
  await page.getByRole('button', { name: 'Pause' }).click();
  await page.locator('input[aria-label=frame]').fill('250');
  await page.locator('span.time').filter({ hasText: /^2\.50 s of 4\.99 s$/ }).waitFor();
  await page.screenshot({ path: path.join(artifacts, 'replay.png') });
  await audit(page, 'the replay');
  await page.goto(sessionUrl);
  await page.getByRole('heading', { name: /^S01 · session \d+$/ }).waitFor();

  // The cue screen, in its own window, opened in the middle of a (real-time) trial: it counts
  // down the rest of it on the server's clock, then thanks the participant.
  await speed(1);
  await enabled('N');
  await page.getByRole('button', { name: /^Start next/ }).click();
  await page.locator('.countdown').filter({ hasText: /^Recording / }).waitFor({ timeout: 20000 });
  // The console draws the target as a ghost over the measured hand, and says which joints are
  // furthest from it.
  await page.waitForFunction(() => document.querySelector('.hand').dataset.hands.split(' ').includes('target'));
  await page.locator('p.target-gap').filter({ hasText: /^Furthest from the target: \w+ [+-]?\d+°, / }).waitFor();
  await page.locator('.hand').screenshot({ path: path.join(artifacts, 'hand-target-ghost.png') });
  const [cue] = await Promise.all([
    context.waitForEvent('page'),
    page.getByRole('button', { name: 'Open the participant cue screen' }).click(),
  ]);
  await cue.waitForLoadState();
  await cue.locator('#trial').filter({ hasText: /, trial \d of 3$/ }).waitFor({ timeout: 20000 });
  const left = await cue.locator('#countdown').textContent();
  check(/^Hold: [1-5]$/.test(left), `the cue screen counts down the trial under way (${left})`);
  // The words come first; the 3D hand with the movement's target once three.js has loaded.
  await cue.waitForFunction(() => document.getElementById('hand').dataset.hands === 'target', null, { timeout: 20000 });
  await cue.waitForFunction(() => document.getElementById('picture').naturalWidth === 120);  // the movement's own picture
  await cue.screenshot({ path: path.join(artifacts, 'cue.png') });
  await audit(cue, 'the cue screen');
  await cue.locator('#countdown').filter({ hasText: 'Thank you' }).waitFor({ timeout: 20000 });
  // Between trials it says what comes next, with that movement's authored target or none.
  await cue.locator('#trial').filter({ hasText: /^Next: P\d+ .+, trial \d of 3$/ }).waitFor();
  check(await cue.locator('#movement').textContent() === 'Rest', 'the cue screen rests between trials');
  await cue.setViewportSize({ width: 800, height: 600 });
  await cue.screenshot({ path: path.join(artifacts, 'cue-800x600.png') });
  await audit(cue, 'the cue screen at 800×600');
  await cue.close();

  // The console at 800×600: one column, nothing wider than the screen, and while a trial records
  // its countdown and Stop stay in view wherever the page is scrolled.
  await page.setViewportSize({ width: 800, height: 600 });
  await accept.click();
  await enabled('N');
  await startNext.click();
  await page.locator('.countdown').filter({ hasText: /^Recording / }).waitFor({ timeout: 20000 });
  check(await page.evaluate(() => document.documentElement.scrollWidth) <= 800, 'the console fits 800 px');
  const inView = async (locator) => {
    const box = await locator.boundingBox();
    return box && box.y >= 0 && box.y + box.height <= 600 && box.x >= 0 && box.x + box.width <= 800;
  };
  await page.locator('.plan').scrollIntoViewIfNeeded();
  check(await inView(page.locator('.countdown')) && await inView(page.getByRole('button', { name: /^Stop/ })),
    'the countdown and Stop stay in view at 800×600');
  await page.screenshot({ path: path.join(artifacts, 'console-800x600.png') });
  await audit(page, 'the session runner at 800×600');
  await page.getByRole('button', { name: /^Stop/ }).click();
  await page.locator('p.quality').filter({ hasText: /interrupted: / }).waitFor();
  await page.evaluate(() => window.scrollTo(0, 0));
  await page.setViewportSize({ width: 1400, height: 900 });

  // On a 1024×768 touch screen: the same runner, driven by taps; every control of a trial is a
  // touch target of 44 px or more (WCAG 2.5.5), and nothing is wider than the screen.
  await speed(10);
  {
    const touch = await browser.newContext({ viewport: { width: 1024, height: 768 }, hasTouch: true });
    await touch.addInitScript((t) => sessionStorage.setItem('handlab.token', t), token);
    const tablet = await touch.newPage();
    tablet.on('pageerror', (e) => consoleErrors.push(e.message));
    await tablet.goto(sessionUrl);
    await tablet.getByRole('heading', { name: /^S01 · session \d+$/ }).waitFor();
    const done = async () => Number((await tablet.locator('.progress').textContent()).match(/^(\d+) done/)[1]);
    const before = await done();
    const tap = async (name) => {
      const button = tablet.getByRole('button', { name });
      await tablet.waitForFunction((b) => !b.disabled, await button.elementHandle(), { timeout: 20000 });
      await button.tap();
    };
    await tap(/^Start next/);
    await tablet.locator('p.quality').filter({ hasText: /recorded: .+ Accept or repeat\?$/ }).waitFor({ timeout: 30000 });
    for (const name of [/^Start next/, /^Stop/, /^Accept A$/, /^Repeat/]) {
      const box = await tablet.getByRole('button', { name }).boundingBox();
      check(box.width >= 44 && box.height >= 44, `${name} is a 44 px touch target (${box.width}×${box.height})`);
    }
    await tap(/^Accept A$/);
    await tablet.locator('.progress').filter({ hasText: new RegExp(`^${before + 1} done`) }).waitFor();
    await tap('radial view of the hand');
    check(await tablet.evaluate(() => document.documentElement.scrollWidth) <= 1024, 'the console fits a 1024 px touch screen');
    await tablet.screenshot({ path: path.join(artifacts, 'console-1024x768-touch.png') });
    await audit(tablet, 'the session runner on a 1024×768 touch screen');
    await touch.close();
  }

  // A tracker that cannot connect: the runner says why, beside the control, and stays usable.
  await fetch(`${base}/api/v1/trackers/desk`, {
    method: 'PUT', headers, body: JSON.stringify({ kind: 'liberty', device: '/dev/handlab-no-such-device' }) });
  const other = await (await fetch(`${base}/api/v1/sessions`, {
    method: 'POST', headers, body: JSON.stringify({ participant_id: 3, tracker: 'desk' }) })).json();
  await page.goto(`${base}/#/session/${other.id}`);
  await page.getByRole('button', { name: 'Capture stage 1' }).click();
  // The refusal shows right under the capture buttons.
  await page.locator('.controls:has(button:text("Capture stage 1")) + .error').filter({ hasText: 'Service Unavailable' }).waitFor();
  await page.locator('p.tracker').filter({ hasText: /Tracker desk: (error|disconnected|reconnecting|connecting)/ }).waitFor();
  await page.screenshot({ path: path.join(artifacts, 'tracker-down.png') });
  await audit(page, 'the session runner with its tracker down');
  check(await page.getByRole('button', { name: 'Capture stage 2' }).isEnabled(), 'the runner stays usable');

  await page.click('nav a[href="#/sessions"]');
  await page.getByRole('link', { name: `Session ${other.id}` }).waitFor();
  await audit(page, 'the sessions page');

  // A pca job over the session, and its figure.
  await page.goto(base + '/#/results');
  await page.getByRole('heading', { name: 'New analysis' }).waitFor();
  await page.selectOption('select[aria-label="job type"]', 'pca');
  // Its parameters in words, with their defaults, and real controls (no raw keys, no JSON boxes).
  await page.getByLabel('Components for the reconstruction error (up to k)').waitFor();
  check(await page.getByLabel('Components for the reconstruction error (up to k)').inputValue() === '6', 'a field shows its default');
  check(await page.locator('fieldset.params textarea').count() === 0, 'no parameter of pca is typed as JSON');
  check(!(await page.locator('fieldset.params').textContent()).match(/SPEC|filter_hz|max_k/), 'no raw keys or SPEC sections');
  await page.getByLabel('Components for the reconstruction error (up to k)').fill('5');
  await page.getByLabel('Movement groups: grasps').uncheck();
  await page.getByLabel('Low-pass cut-off (Hz): none').check();
  await page.screenshot({ path: path.join(artifacts, 'results-form.png'), fullPage: true });
  await audit(page, 'the results page');
  await page.getByRole('button', { name: 'Start job' }).click();
  await page.getByRole('heading', { name: /^Job \d+$/ }).waitFor();
  await page.locator('p.job-status').filter({ hasText: 'succeeded' }).waitFor({ timeout: 60000 });
  const scree = page.locator('img[data-figure="scree"]');
  await scree.waitFor();
  await page.waitForFunction(() => {
    const img = document.querySelector('img[data-figure="scree"]');
    return img && img.complete && img.naturalWidth > 0;
  });
  const submitted = await (await fetch(`${base}/api/v1/jobs/${page.url().split('/').pop()}`, { headers })).json();
  check(JSON.stringify(submitted.params) === JSON.stringify({ filter_hz: null, groups: ['combined', 'postures'], max_k: 5 }),
    `the form sends what was changed, typed (${JSON.stringify(submitted.params)})`);
  // Every figure and table downloads.
  const [png] = await Promise.all([page.waitForEvent('download'),
    page.locator('figure:has(img[data-figure="scree"]) figcaption').getByRole('link', { name: 'PNG' }).click()]);
  check(png.suggestedFilename().endsWith('-scree.png'), `a figure downloads as PNG (${png.suggestedFilename()})`);
  const [csv] = await Promise.all([page.waitForEvent('download'), page.getByRole('link', { name: /\.csv$/ }).first().click()]);
  check(csv.suggestedFilename().endsWith('.csv'), `a table downloads (${csv.suggestedFilename()})`);
  await page.screenshot({ path: path.join(artifacts, 'results.png'), fullPage: true });
  await audit(page, 'a job\'s results');
  // Every page at 800×600: nothing wider than the screen, axe-core clean.
  const jobUrl = page.url();
  await page.setViewportSize({ width: 800, height: 600 });
  for (const [url, name, ready] of [
    [`${base}/#/participants`, 'participants', page.getByRole('cell', { name: 'S01', exact: true })],
    [`${base}/#/protocols`, 'protocols', page.getByRole('heading', { name: 'Protocols' })],
    [`${base}/#/sessions`, 'sessions', page.getByRole('button', { name: 'Create session' })],
    [`${base}/#/results`, 'results', page.getByRole('button', { name: 'Start job' })],
    [jobUrl, 'job', page.locator('img[data-figure="scree"]')],
    [replayUrl, 'replay', page.getByRole('button', { name: 'Play' })],
  ]) {
    await page.goto(url);
    await ready.waitFor();
    await page.waitForTimeout(300);  // what loads after it
    check(await page.evaluate(() => document.documentElement.scrollWidth) <= 800, `the ${name} page fits 800 px`);
    await page.screenshot({ path: path.join(artifacts, `${name}-800x600.png`) });
    await audit(page, `the ${name} page at 800×600`);
  }
  check(violations.length === 0, `no accessibility violations:\n  ${violations.join('\n  ')}`);
  check(consoleErrors.length === 0, `no errors in the page's console: ${consoleErrors.join('; ')}`);
  console.log(`browser test passed: ${frames} live frames; ${audited.length} pages audited by axe-core; screenshots in ${artifacts}`);
} catch (e) {
  failed = true;
  for (const p of browser.contexts().flatMap((c) => c.pages())) {
    await p.screenshot({ path: path.join(artifacts, `failure-${Date.now()}.png`), fullPage: true }).catch(() => {});
    const shown = await p.locator('.error:visible').allTextContents().catch(() => []);
    if (shown.length) console.error(`errors shown on ${p.url()}: ${shown.join(' | ')}`);
  }
  console.error(e.stack ?? e.message);
  if (consoleErrors.length) console.error(`the pages' console said: ${consoleErrors.join('; ')}`);
  console.error(serverLog.slice(-2000));
} finally {
  await browser.close();
  server.kill('SIGTERM');
  rmSync(dir, { recursive: true, force: true });
}
process.exit(failed ? 1 : 0);
