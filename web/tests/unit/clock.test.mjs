// The browser's estimate of the server's clock, and the countdowns built on it.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { endsAtMs, ServerClock, trialPhase } from '../../js/clock.js';

test('with no sample the local clock is taken as the server\'s', () => {
  const c = new ServerClock();
  assert.equal(c.offsetMs, 0);
  assert.equal(c.now(1000), 1000);
});

test('a sample puts the server\'s reading in the middle of the round trip', () => {
  const c = new ServerClock();
  // Sent at local 10 000, answered at 10 100; the server said 60 050: 50 s ahead.
  c.sample(10000, 10100, 60050);
  assert.equal(c.offsetMs, 50000);
  assert.equal(c.now(20000), 70000);
  assert.equal(c.secondsUntil(72500, 20000), 2.5);
});

test('the sample with the shortest round trip wins, among the recent ones', () => {
  const c = new ServerClock();
  c.sample(0, 400, 1000);   // slow: offset 800 ± 200
  c.sample(1000, 1010, 1905);  // fast: offset 900 ± 5
  c.sample(2000, 2300, 2950);  // slow again
  assert.equal(c.offsetMs, 900);
  for (let i = 0; i < 8; ++i) c.sample(10000 + i, 10000 + i + 100, 10000 + i + 50 - 3000);
  assert.equal(c.offsetMs, -3000, 'the old fast sample is forgotten: the local clock may have been stepped');
});

test('answers without a server time or with a negative round trip are ignored', () => {
  const c = new ServerClock();
  c.sample(100, 50, 5000);
  c.sample(100, 150, undefined);
  assert.equal(c.offsetMs, 0);
});

test('a timed read samples the clock and passes the body on', async () => {
  const c = new ServerClock();
  const body = await c.timed(async () => ({ server_time_ms: Date.now() + 3_600_000, x: 1 }));
  assert.equal(body.x, 1);
  assert.ok(Math.abs(c.offsetMs - 3_600_000) < 1000);
});

test('a trial ends its seconds after it started', () => {
  assert.equal(endsAtMs({ started_at_ms: 1000, seconds: 5 }), 6000);
});

test('a trial counts down its get-ready time, then its recording, on the server clock', () => {
  // Asked for at 1 000 ms with a 3 s get-ready: its first frame is due at 4 000, 5 s long.
  const r = { started_at_ms: 4000, seconds: 5 };
  assert.deepEqual(trialPhase(r, 1000), { phase: 'get ready', until: 4000 });
  assert.deepEqual(trialPhase(r, 3999), { phase: 'get ready', until: 4000 });
  assert.deepEqual(trialPhase(r, 4000), { phase: 'recording', until: 9000 });
  assert.deepEqual(trialPhase(r, 9000), { phase: 'ended', until: 9000 });
});
