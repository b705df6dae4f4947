// Decides by content whether a `.asm` or `.rules` file is asmc.
//
// `.asm` is also the extension of assembly-language sources (NASM, MASM,
// GNU as) and `.rules` that of udev, polkit and other rule files, so the
// extension alone cannot tell. The language has a simple rule instead: once
// comments and whitespace are skipped, an asmc file starts with `use std`,
// `use "PATH"`, `assembly NAME` or `rule NAME` (docs/language.md#files).
// Nothing else can start one, and none of these starts an assembly-language
// source (`use32`, `rule:` and `assembly:` are other words). A file with
// nothing but comments and whitespace says nothing either way: "empty".
//
// No VS Code API here, so `node --test` tests it on its own.
'use strict';

// Skips whitespace, a byte-order mark, line and block comments.
function skipTrivia(text, i) {
  for (;;) {
    while (i < text.length && /[\s\uFEFF]/.test(text[i])) i++;
    if (text.startsWith('//', i)) {
      const end = text.indexOf('\n', i);
      i = end < 0 ? text.length : end + 1;
    } else if (text.startsWith('/*', i)) {
      const end = text.indexOf('*/', i + 2);
      i = end < 0 ? text.length : end + 2;
    } else {
      return i;
    }
  }
}

const WORD = /[A-Za-z_][A-Za-z0-9_]*/y;

function wordAt(text, i) {
  WORD.lastIndex = i;
  const m = WORD.exec(text);
  return m ? m[0] : null;
}

/**
 * @param {string} text the document's text (its first few kilobytes are enough)
 * @returns {'asmc' | 'other' | 'empty'}
 */
function classify(text) {
  let i = skipTrivia(text, 0);
  if (i >= text.length) return 'empty';
  const first = wordAt(text, i);
  if (first === null) return 'other';
  i = skipTrivia(text, i + first.length);
  const next = i < text.length ? text[i] : '';
  if (first === 'use') {
    if (next === '"' || wordAt(text, i) === 'std') return 'asmc';
    return 'other';
  }
  if (first === 'assembly' || first === 'rule') {
    const name = wordAt(text, i);
    if (name === null) return 'other';
    // `assembly NAME {` / `rule NAME {`; the brace may not be typed yet, but
    // `rule foo:` or `assembly x, y` are not asmc.
    const after = skipTrivia(text, i + name.length);
    return after >= text.length || text[after] === '{' ? 'asmc' : 'other';
  }
  return 'other';
}

/** True where the extension keeps the document as asmc. */
function isAsmc(text) {
  return classify(text) !== 'other';
}

module.exports = { classify, isAsmc };
