// The protocol form against the real schema and the default protocol.
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { test } from 'node:test';

import { documentOf, FieldError, fieldsOf, formOf, labelOf, locate, valueOfField } from '../../js/protocol.js';

const read = (file) => JSON.parse(readFileSync(new URL(`../../../${file}`, import.meta.url)));
const schema = read('schemas/protocol.schema.json');
const shenoy = read('api/protocols/shenoy2022.json');
const fields = fieldsOf(schema);

test('the form has every field of the schema', () => {
  const keys = (list) => list.map((f) => f.key).sort();
  assert.deepEqual(keys(fields.protocol), Object.keys(schema.properties).filter((k) => k !== 'movements').sort());
  assert.deepEqual(keys(fields.movement), Object.keys(schema.definitions.movement.properties).filter((k) => k !== 'target_deg').sort());
  assert.equal(fields.angles.length, 21);
  assert.equal(fields.protocol.find((f) => f.key === 'name').required, true);
  assert.equal(fields.protocol.find((f) => f.key === 'rate_hz').widget, 'number');
  assert.equal(fields.movement.find((f) => f.key === 'kind').widget, 'select');
  assert.equal(labelOf('trial_duration_s'), 'trial duration (s)');
});

test('a protocol comes out of the form as it went in', () => {
  const { values, movements } = formOf(fields, shenoy);
  assert.deepEqual(documentOf(fields, values, movements), shenoy);
  const targeted = { ...shenoy, movements: [{ id: 'X1', name: 'fist', kind: 'grasp', trials: 2, target_deg: { I_MCP_flexion: 80, T_IP_flexion: -5.5 } }] };
  const form = formOf(fields, targeted);
  assert.deepEqual(documentOf(fields, form.values, form.movements), targeted);
});

test('blank optional fields are left out; a blank required text is sent for the server to name', () => {
  const { values, movements } = formOf(fields, shenoy);
  values.title = '  ';
  values.name = '';
  movements[0].group = '';
  movements[0].target_deg.I_MCP_flexion = '';
  for (const angle of fields.angles) movements[1].target_deg[angle] = ' ';
  const doc = documentOf(fields, values, movements);
  assert.equal('title' in doc, false);
  assert.equal(doc.name, '');
  assert.equal('group' in doc.movements[0], false);
  assert.equal('I_MCP_flexion' in doc.movements[0].target_deg, false);
  assert.equal(Object.keys(doc.movements[0].target_deg).length, 20);
  assert.equal('target_deg' in doc.movements[1], false);
});

test('numbers that do not parse are refused with the pointer of their field', () => {
  const rate = fields.protocol.find((f) => f.key === 'rate_hz');
  assert.equal(valueOfField(rate, ' 240 ', '/rate_hz'), 240);
  assert.throws(() => valueOfField(rate, '', '/rate_hz'), (e) => e instanceof FieldError && e.pointer === '/rate_hz' && /required/.test(e.message));
  assert.throws(() => valueOfField(rate, '12 Hz', '/rate_hz'), /not a number/);
  const { values, movements } = formOf(fields, shenoy);
  movements[2].target_deg.M_PIP_flexion = 'ninety';
  assert.throws(() => documentOf(fields, values, movements),
    (e) => e instanceof FieldError && e.pointer === '/movements/2/target_deg/M_PIP_flexion');
});

test('a yes/no field is a box to tick, round-tripped, left out when unticked', () => {
  const auto = fields.protocol.find((f) => f.key === 'auto_accept');
  assert.equal(auto.widget, 'checkbox');
  const { values, movements } = formOf(fields, { ...shenoy, auto_accept: true });
  assert.equal(values.auto_accept, 'true');
  assert.equal(documentOf(fields, values, movements).auto_accept, true);
  assert.equal('auto_accept' in documentOf(fields, { ...values, auto_accept: '' }, movements), false);
  assert.throws(() => formOf(fields, { ...shenoy, auto_accept: 'yes' }), (e) => e.pointer === '/auto_accept');
});

test('a document the form cannot show as it is is refused, saying where', () => {
  const refused = (doc, pointer) => assert.throws(() => formOf(fields, doc),
    (e) => e instanceof FieldError && e.pointer === pointer, `${JSON.stringify(doc).slice(0, 60)} at ${pointer}`);
  refused(null, '/');
  refused([], '/');
  refused({ ...shenoy, tempo: 1 }, '/tempo');
  refused({ ...shenoy, rate_hz: [240] }, '/rate_hz');
  refused({ ...shenoy, name: 7 }, '/name');
  refused({ ...shenoy, movements: {} }, '/movements');
  refused({ ...shenoy, movements: [null] }, '/movements/0');
  refused({ ...shenoy, movements: [{ id: { x: 1 }, name: 'a', kind: 'posture' }] }, '/movements/0/id');
  refused({ ...shenoy, movements: [{ id: 'A', name: 'a', kind: 'dance' }] }, '/movements/0/kind');
  refused({ ...shenoy, movements: [{ id: 'A', name: 'a', kind: 'posture', trials: '3' }] }, '/movements/0/trials');
  refused({ ...shenoy, movements: [{ id: 'A', name: 'a', kind: 'posture', target_deg: 'flat' }] }, '/movements/0/target_deg');
  refused({ ...shenoy, movements: [{ id: 'A', name: 'a', kind: 'posture', target_deg: { wrist: 3 } }] }, '/movements/0/target_deg/wrist');
  assert.deepEqual(formOf(fields, { movements: [] }).movements, []);
});

test('a pointer names a protocol field, a movement and its field or angle, or the whole document', () => {
  assert.deepEqual(locate('/trials_per_movement'), { key: 'trials_per_movement' });
  assert.deepEqual(locate('/movements/3/name'), { row: 3, key: 'name', angle: undefined });
  assert.deepEqual(locate('/movements/0/target_deg/I_MCP_flexion'), { row: 0, key: 'target_deg', angle: 'I_MCP_flexion' });
  assert.deepEqual(locate('/movements/7'), { row: 7, key: undefined, angle: undefined });
  assert.deepEqual(locate('/movements'), { key: 'movements' });
  assert.deepEqual(locate('/'), { key: undefined });
  assert.deepEqual(locate(''), { key: undefined });
  assert.deepEqual(locate('/a~1b~0c'), { key: 'a/b~c' });
});
