// The event-stream parser, on the shapes the server sends (and a few it might).
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { parseEvents } from '../../js/sse.js';

test('complete events are parsed and the partial tail is kept', () => {
  const [events, rest] = parseEvents(
    'event: hello\ndata: {"session": 3}\n\n: keep-alive\n\nevent: frame\ndata: {"t": 0.5}\n\nevent: tri');
  assert.deepEqual(events, [
    { event: 'hello', data: { session: 3 } },
    { event: 'frame', data: { t: 0.5 } },
  ]);
  assert.equal(rest, 'event: tri');
});

test('an event split across reads comes out once, whole', () => {
  let [events, rest] = parseEvents('event: trial\ndata: {"status": "re');
  assert.equal(events.length, 0);
  [events, rest] = parseEvents(rest + 'cording"}\n\n');
  assert.deepEqual(events, [{ event: 'trial', data: { status: 'recording' } }]);
  assert.equal(rest, '');
});

test('multi-line data is joined, text that is not JSON is kept, no event name is "message"', () => {
  const [events] = parseEvents('data: a\ndata: b\n\ndata:{"x":1}\n\n');
  assert.deepEqual(events, [
    { event: 'message', data: 'a\nb' },
    { event: 'message', data: { x: 1 } },
  ]);
});
