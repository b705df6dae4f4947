// node --test: the content rule that decides whether a .asm/.rules file is asmc.
'use strict';

const test = require('node:test');
const assert = require('node:assert/strict');
const fs = require('node:fs');
const path = require('node:path');
const { execFileSync } = require('node:child_process');
const { classify, isAsmc } = require('../classify');

const repo = path.join(__dirname, '..', '..', '..');

test('asmc starts', () => {
  for (const text of [
    'use std\nassembly a {}',
    'use "rules/extra.rules"',
    'assembly shelf {\n}',
    'assembly shelf',
    '\uFEFF// header\n/* block\n comment */\n\n  assembly a {}',
    'rule quarter_turn {\n  omit\n}',
    'rule r{omit}',
    'use/* no space needed */std',
  ]) {
    assert.equal(classify(text), 'asmc', JSON.stringify(text));
  }
});

test('nothing to go by', () => {
  for (const text of ['', '\n\n', '// only a comment\n', '/* open comment']) {
    assert.equal(classify(text), 'empty', JSON.stringify(text));
    assert.ok(isAsmc(text));
  }
});

test('assembly language is not asmc', () => {
  const sources = {
    nasm: 'section .text\n  global _start\n_start:\n  mov eax, 1\n  int 0x80\n',
    nasmBits: '; hello.asm\nbits 64\ndefault rel\n',
    nasmUse: 'use32\norg 0x7c00\n',
    masm: '.386\n.model flat, stdcall\n.code\nmain PROC\n  ret\nmain ENDP\nEND main\n',
    gasArm: '// AArch64\n.global _start\n_start:\n  mov x0, #0\n  ret\n',
    label: 'start:\n  jmp start\n',
    labelNamedRule: 'rule:\n  nop\n',
    labelNamedAssembly: 'assembly:  db 0\n',
    instruction: 'mov ax, bx\n',
    cComment: '/* boot sector */\nORG 7C00h\n',
    useNotAsmc: 'use foo\n',
  };
  for (const [name, text] of Object.entries(sources)) {
    assert.equal(classify(text), 'other', name);
    assert.equal(isAsmc(text), false, name);
  }
});

test('other .rules files are not asmc', () => {
  const udev = '# USB serial\nSUBSYSTEM=="tty", ATTRS{idVendor}=="0403", MODE="0666"\n';
  const polkit = '/* -*- mode: js -*- */\npolkit.addRule(function(action, subject) {\n});\n';
  assert.equal(classify(udev), 'other');
  assert.equal(classify(polkit), 'other');
});

test("every .asm and .rules file of the repository is asmc", () => {
  const files = execFileSync('git', ['ls-files', '*.asm', '*.rules'], { cwd: repo, encoding: 'utf8' })
    .split('\n')
    .filter(Boolean);
  assert.ok(files.length > 10, `only ${files.length} files`);
  for (const file of files) {
    const text = fs.readFileSync(path.join(repo, file), 'latin1');
    assert.equal(classify(text), 'asmc', file);
  }
});
