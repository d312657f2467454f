// Parameter forms and replay timing.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { defaultText, frameAt, labelOf, valueOf, widgetOf } from '../../js/params.js';

test('a parameter gets the widget its schema calls for', () => {
  assert.equal(widgetOf({ enum: ['trial', 'random'] }), 'select');
  assert.equal(widgetOf({ type: 'boolean' }), 'checkbox');
  assert.equal(widgetOf({ type: ['number', 'null'] }), 'number');
  assert.equal(widgetOf({ type: 'integer' }), 'number');
  assert.equal(widgetOf({ type: 'string' }), 'text');
  assert.equal(widgetOf({ type: 'array', items: { enum: ['linear', 'deep'] } }), 'choices');
  assert.equal(widgetOf({ type: 'array', items: { type: 'string' } }), 'list');
  assert.equal(widgetOf({ type: 'array', items: { type: 'integer' } }), 'list');
  assert.equal(widgetOf({ type: 'array', items: { type: 'object' } }), 'json');
  assert.equal(widgetOf({ type: 'object', properties: { from_s: { type: 'number' } } }), 'object');
  assert.equal(widgetOf({ type: 'object' }), 'json');
});

test('a parameter is labelled by its title and says its default', () => {
  assert.equal(labelOf('filter_hz', { title: 'Low-pass cut-off (Hz)' }), 'Low-pass cut-off (Hz)');
  assert.equal(labelOf('seed', {}), 'seed');
  assert.equal(defaultText({ default: 5 }), 'default: 5');
  assert.equal(defaultText({ default: null }), 'default: none');
  assert.equal(defaultText({ default: [1, 2, 3] }), 'default: 1, 2, 3');
  assert.equal(defaultText({}), '');
});

test('sets, lists, nullable numbers and objects are read typed, defaults left out', () => {
  const arch = { type: 'array', items: { enum: ['linear', 'deep'] }, default: ['linear', 'deep'] };
  assert.equal(valueOf('architectures', arch, ['deep', 'linear']), undefined);
  assert.deepEqual(valueOf('architectures', arch, ['deep']), ['deep']);
  const k = { type: 'array', items: { type: 'integer' }, default: [1, 2, 3] };
  assert.equal(valueOf('k', k, '1, 2,3'), undefined);
  assert.deepEqual(valueOf('k', k, '2, 6'), [2, 6]);
  assert.throws(() => valueOf('k', k, '2, six'), /^SyntaxError: k: 'six' is not a number/);
  assert.deepEqual(valueOf('joints', { type: 'array', items: { type: 'string' } }, 'T_IP, I_MCP'), ['T_IP', 'I_MCP']);
  const hz = { type: ['number', 'null'], default: 5 };
  assert.equal(valueOf('filter_hz', hz, { value: '5', none: false }), undefined);
  assert.equal(valueOf('filter_hz', hz, { value: '5', none: true }), null);
  assert.equal(valueOf('filter_hz', { type: ['number', 'null'], default: null }, { value: '', none: true }), undefined);
  assert.equal(valueOf('filter_hz', hz, { value: '8', none: false }), 8);
  assert.equal(valueOf('window', { type: 'object', properties: {} }, {}), undefined);
  assert.deepEqual(valueOf('window', { type: 'object', properties: {} }, { to_s: 2 }), { to_s: 2 });
});

test('defaults are left out so the server fills them in; changes are sent typed', () => {
  assert.equal(valueOf('split', { enum: ['trial', 'random'], default: 'trial' }, '"trial"'), undefined);
  assert.equal(valueOf('split', { enum: ['trial', 'random'], default: 'trial' }, '"random"'), 'random');
  assert.equal(valueOf('keep', { type: 'boolean', default: false }, false), undefined);
  assert.equal(valueOf('keep', { type: 'boolean' }, true), true);
  assert.equal(valueOf('epochs', { type: 'integer', default: 250 }, '250'), undefined);
  assert.equal(valueOf('epochs', { type: 'integer', default: 250 }, '30'), 30);
  assert.equal(valueOf('epochs', { type: 'integer', default: 250 }, ''), undefined);
  assert.deepEqual(valueOf('fixtures', { type: 'array' }, ' [{"movement": "V1"}] '), [{ movement: 'V1' }]);
  assert.equal(valueOf('fixtures', { type: 'array' }, '  '), undefined);
  assert.throws(() => valueOf('fixtures', { type: 'array' }, '[2,'), /^SyntaxError: fixtures: /);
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
