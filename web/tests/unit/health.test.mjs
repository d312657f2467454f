// The live health of the stations, as the console shows it.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { healthSummary, stationHealth } from '../../js/health.js';

// A second at 100 Hz where station 9 (M_MP) missed half the frames and station 16 (L_DP) had
// two damaged samples.
const event = {
  seconds: 1, frames: 100, rate_hz: 99, dropped: 1,
  stations: Array.from({ length: 16 }, (_, i) => ({ station: i + 1, rate_hz: 99, missing: 0, damaged: 0 })),
};
event.stations[8] = { station: 9, rate_hz: 49.5, missing: 50, damaged: 0 };
event.stations[15] = { station: 16, rate_hz: 97.02, missing: 0, damaged: 2 };

test('each station is sound, poor or lost by its missing and damaged samples', () => {
  const s = stationHealth(event);
  assert.equal(s.length, 16);
  assert.deepEqual(s[0], { station: 1, name: 'REF', state: 'ok', text: '1 REF: 99 Hz' });
  assert.equal(s[8].state, 'poor');  // half, not more than half
  assert.equal(s[8].text, '9 M_MP: 50 Hz, 50 missing');
  assert.equal(s[15].state, 'poor');
  assert.equal(s[15].text, '16 L_DP: 97 Hz, 2 damaged');
  const lost = stationHealth({ ...event, stations: [{ station: 2, rate_hz: 10, missing: 60, damaged: 30 }] });
  assert.equal(lost[0].state, 'lost');
  assert.equal(lost[0].text, '2 T_MC: 10 Hz, 60 missing, 30 damaged');
});

test('the summary names the frame rate, the drops and only the stations that are not sound', () => {
  assert.equal(healthSummary(event),
    '99.0 Hz, 1 dropped in the last 1.0 s; not sound: 9 M_MP: 50 Hz, 50 missing; 16 L_DP: 97 Hz, 2 damaged');
  const sound = { ...event, stations: event.stations.map((s) => ({ ...s, missing: 0, damaged: 0 })) };
  assert.equal(healthSummary(sound), '99.0 Hz, 1 dropped in the last 1.0 s; all 16 stations sound');
});
