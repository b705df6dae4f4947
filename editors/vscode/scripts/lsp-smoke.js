// Starts `ASMC lsp` exactly as extension.js does (the command, then `lsp`,
// LSP over stdio) and checks that it answers: initialize, a document with a
// syntax error gets a diagnostic, shutdown and exit end it with status 0.
// Usage: node scripts/lsp-smoke.js ASMC_BINARY
'use strict';

const { spawn } = require('node:child_process');

const asmc = process.argv[2];
if (!asmc) {
  console.error('usage: node scripts/lsp-smoke.js ASMC_BINARY');
  process.exit(2);
}
const server = spawn(asmc, ['lsp'], { stdio: ['pipe', 'pipe', 'inherit'] });
const timer = setTimeout(() => fail('no answer within 20 s'), 20000);

function fail(why) {
  console.error(`lsp-smoke: ${why}`);
  server.kill();
  process.exit(1);
}

function send(message) {
  const body = Buffer.from(JSON.stringify({ jsonrpc: '2.0', ...message }));
  server.stdin.write(`Content-Length: ${body.length}\r\n\r\n`);
  server.stdin.write(body);
}

// Content-Length framing of the messages the server writes.
let buffer = Buffer.alloc(0);
const waiting = [];
server.stdout.on('data', (chunk) => {
  buffer = Buffer.concat([buffer, chunk]);
  for (;;) {
    const end = buffer.indexOf('\r\n\r\n');
    if (end < 0) return;
    const length = Number(/Content-Length: *(\d+)/i.exec(buffer.subarray(0, end).toString())?.[1]);
    if (!Number.isFinite(length)) fail('a message without Content-Length');
    if (buffer.length < end + 4 + length) return;
    const message = JSON.parse(buffer.subarray(end + 4, end + 4 + length).toString());
    buffer = buffer.subarray(end + 4 + length);
    for (const w of waiting.slice()) {
      if (w.test(message)) {
        waiting.splice(waiting.indexOf(w), 1);
        w.resolve(message);
      }
    }
  }
});
server.on('error', (err) => fail(`cannot start ${asmc} lsp: ${err.message}`));

const next = (test) => new Promise((resolve) => waiting.push({ test, resolve }));

(async () => {
  const uri = 'file:///tmp/asmc-lsp-smoke/shelf.asm';
  send({ id: 1, method: 'initialize', params: { processId: process.pid, rootUri: null, capabilities: {} } });
  const init = await next((m) => m.id === 1);
  if (!init.result || !init.result.capabilities) fail(`initialize: ${JSON.stringify(init)}`);
  send({ method: 'initialized', params: {} });
  const diagnostics = next((m) => m.method === 'textDocument/publishDiagnostics' && m.params.uri === uri);
  send({
    method: 'textDocument/didOpen',
    params: {
      textDocument: { uri, languageId: 'asmc', version: 1, text: 'assembly shelf {\n  prat board {}\n}\n' },
    },
  });
  const published = await diagnostics;
  if (published.params.diagnostics.length === 0) fail('no diagnostic for a syntax error');
  send({ id: 2, method: 'shutdown' });
  await next((m) => m.id === 2);
  send({ method: 'exit' });
  server.on('exit', (code) => {
    clearTimeout(timer);
    if (code !== 0) fail(`exit status ${code}`);
    const d = published.params.diagnostics[0];
    console.log(`  asmc lsp: initialize, a diagnostic (${d.code ?? ''} ${d.message.split('\n')[0]}), shutdown`);
  });
})();
