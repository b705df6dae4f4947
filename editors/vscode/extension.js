// The asmc extension: the language (package.json), the TextMate grammar
// (syntaxes/, copied from editors/textmate/ when packaged), and this client,
// which starts `asmc lsp` and talks LSP with it over stdio.
'use strict';

const vscode = require('vscode');
const { LanguageClient } = require('vscode-languageclient/node');
const { classify } = require('./classify');

// Language ids that assembly-language extensions give `.asm` files, in the
// order tried when a `.asm` file turns out not to be asmc (asmc.assemblyLanguage
// overrides it). A `.rules` file that is not asmc goes to plaintext.
const ASSEMBLY_LANGUAGES = [
  'asm-collection',
  'asm-intel-x86-generic',
  'nasm',
  'masm',
  'gas',
  'arm',
  'arm64',
  'riscv',
  'asm',
  'assembly',
];

/** @type {LanguageClient | undefined} */
let client;

// Documents already looked at, so that one the user then sets to asmc by
// hand keeps it. Changing a document's language closes and at once reopens
// it; only a close that no open follows within a moment forgets it, so a
// file closed and opened again later is looked at again.
const inspected = new Set();
const closing = new Map();
// Documents that were empty (or only comments) when looked at: the first
// save with something in them decides.
const undecided = new Set();
const FORGET_AFTER_MS = 2000;

function opened(doc) {
  const key = doc.uri.toString();
  clearTimeout(closing.get(key));
  closing.delete(key);
  return inspect(doc);
}

function closed(doc) {
  const key = doc.uri.toString();
  clearTimeout(closing.get(key));
  closing.set(
    key,
    setTimeout(() => {
      closing.delete(key);
      inspected.delete(key);
      undecided.delete(key);
    }, FORGET_AFTER_MS),
  );
}

async function fallbackLanguage(doc) {
  if (doc.fileName.toLowerCase().endsWith('.asm')) {
    const configured = vscode.workspace.getConfiguration('asmc').get('assemblyLanguage');
    if (configured) return configured;
    const known = new Set(await vscode.languages.getLanguages());
    const found = ASSEMBLY_LANGUAGES.find((id) => known.has(id));
    if (found) return found;
  }
  return 'plaintext';
}

/** Hands a `.asm`/`.rules` document that is not asmc back to another language. */
async function inspect(doc) {
  if (doc.languageId !== 'asmc') return;
  const key = doc.uri.toString();
  if (inspected.has(key)) return;
  inspected.add(key);
  await decide(doc);
}

async function decide(doc) {
  const key = doc.uri.toString();
  // The first 64 KiB decide; comments longer than that are not asmc's style.
  const verdict = classify(doc.getText(new vscode.Range(0, 0, 2000, 0)).slice(0, 65536));
  if (verdict === 'empty') undecided.add(key);
  else undecided.delete(key);
  if (verdict !== 'other') return;
  await vscode.languages.setTextDocumentLanguage(doc, await fallbackLanguage(doc));
}

function saved(doc) {
  if (doc.languageId === 'asmc' && undecided.has(doc.uri.toString())) return decide(doc);
}

function startClient() {
  const command = vscode.workspace.getConfiguration('asmc').get('path') || 'asmc';
  // No `transport`: vscode-languageclient then speaks over the child's stdio
  // and adds no `--stdio` argument, so the command is exactly `asmc lsp`.
  const serverOptions = { command, args: ['lsp'] };
  const clientOptions = {
    documentSelector: [
      { scheme: 'file', language: 'asmc' },
      { scheme: 'untitled', language: 'asmc' },
    ],
  };
  client = new LanguageClient('asmc', 'asmc', serverOptions, clientOptions);
  return client.start().catch((err) => {
    vscode.window.showErrorMessage(
      `asmc: could not start \`${command} lsp\` (${err.message}). Set asmc.path to the asmc binary.`,
    );
  });
}

async function restartClient() {
  if (client) {
    const old = client;
    client = undefined;
    await old.stop().catch(() => {});
  }
  await startClient();
}

async function activate(context) {
  context.subscriptions.push(
    vscode.workspace.onDidOpenTextDocument(opened),
    vscode.workspace.onDidCloseTextDocument(closed),
    vscode.workspace.onDidSaveTextDocument(saved),
    vscode.commands.registerCommand('asmc.restartServer', restartClient),
    vscode.workspace.onDidChangeConfiguration((e) => {
      if (e.affectsConfiguration('asmc.path')) restartClient();
    }),
  );
  await Promise.all(vscode.workspace.textDocuments.map(inspect));
  await startClient();
}

async function deactivate() {
  for (const timer of closing.values()) clearTimeout(timer);
  if (client) await client.stop();
}

module.exports = { activate, deactivate, ASSEMBLY_LANGUAGES };
