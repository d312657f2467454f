// The one numbering of trials that people read (issue 15 item 4).
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { planTrial, trialName } from '../../js/names.js';

test('a trial reads as movement, repetition and attempt', () => {
  assert.equal(trialName({ movement: 'P1', name: 'Pataka', repetition: 2, attempt: 1 }), 'P1 Pataka · rep 2 · attempt 1');
  assert.equal(trialName({ movement: 'O3', repetition: 1 }), 'O3 · rep 1');
});

test('an attempt is found in the plan by its database id', () => {
  const plan = { trials: [
    { movement: 'P1', name: 'Pataka', repetition: 1, attempts: [{ trial_id: 7, attempt: 1, status: 'done' }] },
    { movement: 'P1', name: 'Pataka', repetition: 2, attempts: [{ trial_id: 8, attempt: 1, status: 'rejected' }, { trial_id: 9, attempt: 2, status: 'done' }] }] };
  assert.deepEqual(planTrial(plan, 9), { movement: 'P1', name: 'Pataka', repetition: 2, attempt: 2, status: 'done' });
  assert.equal(planTrial(plan, 10), null);
  assert.equal(planTrial(null, 9), null);
});
