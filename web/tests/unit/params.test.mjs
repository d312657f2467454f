// Parameter forms and replay timing.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { frameAt, valueOf, widgetOf } from '../../js/params.js';

test('a parameter gets the widget its schema calls for', () => {
  assert.equal(widgetOf({ enum: ['trial', 'random'] }), 'select');
  assert.equal(widgetOf({ type: 'boolean' }), 'checkbox');
  assert.equal(widgetOf({ type: ['number', 'null'] }), 'number');
  assert.equal(widgetOf({ type: 'integer' }), 'number');
  assert.equal(widgetOf({ type: 'string' }), 'text');
  assert.equal(widgetOf({ type: 'array', items: { type: 'string' } }), 'json');
  assert.equal(widgetOf({ type: 'object' }), 'json');
});

test('defaults are left out so the server fills them in; changes are sent typed', () => {
  assert.equal(valueOf('split', { enum: ['trial', 'random'], default: 'trial' }, '"trial"'), undefined);
  assert.equal(valueOf('split', { enum: ['trial', 'random'], default: 'trial' }, '"random"'), 'random');
  assert.equal(valueOf('keep', { type: 'boolean', default: false }, false), undefined);
  assert.equal(valueOf('keep', { type: 'boolean' }, true), true);
  assert.equal(valueOf('epochs', { type: 'integer', default: 250 }, '250'), undefined);
  assert.equal(valueOf('epochs', { type: 'integer', default: 250 }, '30'), 30);
  assert.equal(valueOf('epochs', { type: 'integer', default: 250 }, ''), undefined);
  assert.deepEqual(valueOf('k', { type: 'array' }, ' [2, 6] '), [2, 6]);
  assert.equal(valueOf('k', { type: 'array' }, '  '), undefined);
  assert.throws(() => valueOf('k', { type: 'array' }, '[2,'), /^SyntaxError: k: /);
});

test('replay finds the frame at a time, from anywhere', () => {
  const t = [0, 0.01, 0.02, 0.03, 0.05];
  assert.equal(frameAt(t, 0), 0);
  assert.equal(frameAt(t, 0.025), 2);
  assert.equal(frameAt(t, 0.025, 4), 2);  // backwards
  assert.equal(frameAt(t, 0.04, 1), 3);
  assert.equal(frameAt(t, 9), 4);
  assert.equal(frameAt(t, -1, 3), 0);
});
