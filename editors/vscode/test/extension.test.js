// node --test: extension.js against a stand-in `vscode` module and language
// client, so no VS Code is needed. It checks the two things the extension
// promises: it starts exactly `<asmc.path> lsp` over stdio, and it hands a
// .asm file that is assembly language back to another language.
'use strict';

const test = require('node:test');
const assert = require('node:assert/strict');
const Module = require('node:module');
const path = require('node:path');

function fakeVscode({ config = {}, languages = ['plaintext'], documents = [] }) {
  const calls = { setLanguage: [], errors: [], handlers: {} };
  const on = (name) => (fn) => {
    calls.handlers[name] = fn;
    return { dispose() {} };
  };
  const vscode = {
    Range: class {
      constructor(...args) {
        this.args = args;
      }
    },
    workspace: {
      textDocuments: documents,
      getConfiguration: () => ({ get: (key) => config[key] }),
      onDidOpenTextDocument: on('open'),
      onDidCloseTextDocument: on('close'),
      onDidSaveTextDocument: on('save'),
      onDidChangeConfiguration: on('config'),
    },
    languages: {
      getLanguages: async () => languages,
      setTextDocumentLanguage: async (doc, id) => {
        calls.setLanguage.push([doc.fileName, id]);
        doc.languageId = id;
        return doc;
      },
    },
    commands: { registerCommand: (id, fn) => ((calls.handlers[id] = fn), { dispose() {} }) },
    window: { showErrorMessage: (msg) => calls.errors.push(msg) },
  };
  return { vscode, calls };
}

function loadExtension(vscode) {
  const clients = [];
  class LanguageClient {
    constructor(id, name, serverOptions, clientOptions) {
      Object.assign(this, { id, name, serverOptions, clientOptions });
      clients.push(this);
    }
    async start() {}
    async stop() {}
  }
  const extPath = path.join(__dirname, '..', 'extension.js');
  const originalLoad = Module._load;
  Module._load = function (request, ...rest) {
    if (request === 'vscode') return vscode;
    if (request === 'vscode-languageclient/node') return { LanguageClient };
    return originalLoad.call(this, request, ...rest);
  };
  try {
    delete require.cache[require.resolve(extPath)];
    return { ext: require(extPath), clients };
  } finally {
    Module._load = originalLoad;
  }
}

function doc(fileName, text, languageId = 'asmc') {
  const d = {
    fileName,
    languageId,
    text,
    uri: { toString: () => `file://${fileName}` },
    getText: () => d.text,
  };
  return d;
}

const context = () => ({ subscriptions: [] });

test('starts `asmc lsp` over stdio, asmc.path deciding the binary', async () => {
  for (const [config, command] of [
    [{}, 'asmc'],
    [{ path: '/opt/asmc/bin/asmc' }, '/opt/asmc/bin/asmc'],
  ]) {
    const { vscode } = fakeVscode({ config });
    const { ext, clients } = loadExtension(vscode);
    await ext.activate(context());
    assert.equal(clients.length, 1);
    // No transport: the client then adds no --stdio argument.
    assert.deepEqual(clients[0].serverOptions, { command, args: ['lsp'] });
    assert.deepEqual(
      clients[0].clientOptions.documentSelector.map((s) => s.language),
      ['asmc', 'asmc'],
    );
  }
});

test('an assembly-language .asm goes back, an asmc one stays', async () => {
  const nasm = doc('/w/boot.asm', 'section .text\nglobal _start\n');
  const drawer = doc('/w/drawer.asm', '// a drawer\nuse std\nassembly drawer {}\n');
  const udev = doc('/w/99-usb.rules', 'SUBSYSTEM=="usb", MODE="0666"\n');
  const { vscode, calls } = fakeVscode({
    languages: ['plaintext', 'asmc', 'nasm'],
    documents: [nasm, drawer],
  });
  const { ext } = loadExtension(vscode);
  await ext.activate(context());
  await calls.handlers.open(udev);
  assert.deepEqual(calls.setLanguage, [
    ['/w/boot.asm', 'nasm'],
    ['/w/99-usb.rules', 'plaintext'],
  ]);
  assert.equal(drawer.languageId, 'asmc');
});

test('asmc.assemblyLanguage wins; no assembly extension means plaintext', async () => {
  {
    const { vscode, calls } = fakeVscode({
      config: { assemblyLanguage: 'x86' },
      languages: ['nasm'],
      documents: [doc('/w/a.asm', 'mov ax, 1\n'), doc('/w/70-u.rules', 'KERNEL=="sd*"\n')],
    });
    await loadExtension(vscode).ext.activate(context());
    assert.deepEqual(calls.setLanguage, [
      ['/w/a.asm', 'x86'],
      ['/w/70-u.rules', 'plaintext'],
    ]);
  }
  {
    const { vscode, calls } = fakeVscode({ documents: [doc('/w/a.asm', 'mov ax, 1\n')] });
    await loadExtension(vscode).ext.activate(context());
    assert.deepEqual(calls.setLanguage, [['/w/a.asm', 'plaintext']]);
  }
});

test('asmc chosen by hand after a hand-back is kept', async () => {
  const nasm = doc('/w/boot.asm', 'mov ax, 1\n');
  const { vscode, calls } = fakeVscode({ documents: [nasm] });
  await loadExtension(vscode).ext.activate(context());
  assert.equal(calls.setLanguage.length, 1);
  // The user picks asmc: VS Code closes the document and reopens it as asmc.
  calls.handlers.close(nasm);
  nasm.languageId = 'asmc';
  await calls.handlers.open(nasm);
  assert.equal(calls.setLanguage.length, 1);
  assert.equal(nasm.languageId, 'asmc');
});

test('a file empty when opened is decided at its first save with content', async () => {
  const fresh = doc('/w/new.asm', '');
  const other = doc('/w/other.asm', '// just a comment\n');
  const { vscode, calls } = fakeVscode({ languages: ['nasm'], documents: [fresh, other] });
  await loadExtension(vscode).ext.activate(context());
  assert.deepEqual(calls.setLanguage, []);
  fresh.text = 'section .text\n';
  await calls.handlers.save(fresh);
  other.text = '// just a comment\nassembly shelf {\n}\n';
  await calls.handlers.save(other);
  other.text = 'mov ax, 1\n'; // decided: asmc stays, whatever comes later
  await calls.handlers.save(other);
  assert.deepEqual(calls.setLanguage, [['/w/new.asm', 'nasm']]);
});
