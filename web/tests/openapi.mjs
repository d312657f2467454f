// The served OpenAPI document against what others wrote: @apidevtools/swagger-parser validates
// it (OpenAPI 3.1 and its refs) and @redocly/cli lints it with its recommended rules; either's
// error fails the test. The document is fetched without a token, as a tool would.
//   node web/tests/openapi.mjs HANDLAB_BINARY
import { execFileSync, spawn } from 'node:child_process';
import { mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

import SwaggerParser from '@apidevtools/swagger-parser';

const here = path.dirname(fileURLToPath(import.meta.url));
const web = path.resolve(here, '..');
const dir = mkdtempSync(path.join(tmpdir(), 'handlab-openapi-'));
const server = spawn(process.argv[2], ['serve', '--db', path.join(dir, 'h.sqlite'), '--port', '0'],
  { stdio: ['ignore', 'pipe', 'inherit'] });
let failed = false;
try {
  const base = await new Promise((resolve, reject) => {
    let out = '';
    server.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/listening on (http:\/\/[0-9.]+:[0-9]+)/);
      if (m) resolve(m[1]);
    });
    server.on('exit', (code) => reject(new Error(`the server exited (${code})`)));
    setTimeout(() => reject(new Error('the server did not start')), 20000);
  });
  const answer = await fetch(`${base}/api/v1/openapi.json`);
  if (!answer.ok) throw new Error(`GET /api/v1/openapi.json without a token: ${answer.status}`);
  const doc = await answer.json();
  const file = path.join(dir, 'openapi.json');
  writeFileSync(file, JSON.stringify(doc, null, 2));

  // swagger-parser: the document against the OpenAPI 3.1 schema, every $ref resolved.
  const api = await SwaggerParser.validate(structuredClone(doc));
  console.log(`swagger-parser: valid OpenAPI ${api.openapi}, ${Object.keys(api.paths).length} paths`);

  // Redocly's linter, offline (no telemetry, no update check): no error; warnings are listed.
  const redocly = path.join(web, 'node_modules', '@redocly', 'cli', 'bin', 'cli.js');
  try {
    const out = execFileSync(process.execPath, [redocly, 'lint', file, '--format=stylish'], {
      env: { ...process.env, REDOCLY_TELEMETRY: 'off', REDOCLY_SUPPRESS_UPDATE_NOTICE: 'true', NO_COLOR: '1' },
      encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
    console.log(`redocly lint: no errors\n${out}`);
  } catch (e) {
    throw new Error(`redocly lint found errors:\n${e.stdout}\n${e.stderr}`);
  }
} catch (e) {
  failed = true;
  console.error(e.stack ?? e.message);
} finally {
  server.kill('SIGTERM');
  rmSync(dir, { recursive: true, force: true });
}
process.exit(failed ? 1 : 0);
