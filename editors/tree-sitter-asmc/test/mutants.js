// Writes mutated copies of the given sources: in each copy one or two
// tokens are deleted, replaced by another token of the file or by a token
// of the language, or doubled. tools/check_editors.sh then asks the
// compiler and tree-sitter whether each copy parses; they must agree, which
// tests the grammar on far more (and more broken) text than the repository
// holds. Seeded, so every run writes the same copies.
// Usage: node test/mutants.js OUT_DIR COPIES_PER_FILE FILE...   (prints the paths written)
'use strict';

const fs = require('node:fs');
const path = require('node:path');

const [outDir, perFile, ...files] = process.argv.slice(2);

// mulberry32: a small seeded generator; Math.random cannot be seeded.
let seed = 20;
function random() {
  seed = (seed + 0x6d2b79f5) | 0;
  let t = Math.imul(seed ^ (seed >>> 15), 1 | seed);
  t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
  return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
}
const pick = (list) => list[Math.floor(random() * list.length)];

const TOKEN = /[A-Za-z_][A-Za-z0-9_]*|-?\d+(?:\.\d+)?|"[^"\n]*"|[^\sA-Za-z0-9_]/g;
const LANGUAGE = ['x', 'part', 'on', 'not', '(', ')', '{', '}', ',', '.', '%', 'mm', '-', '+y',
  '"a"', '1', '1.5', '[', ']', ':', '=', 'use', 'rule', 'assembly', '/* c */', '//c\n'];

fs.mkdirSync(outDir, { recursive: true });
let n = 0;
for (const file of files) {
  const source = fs.readFileSync(file, 'utf8');
  const own = [...source.matchAll(TOKEN)].map((m) => m[0]);
  for (let k = 0; k < Number(perFile); k++) {
    let text = source;
    for (let edits = random() < 0.33 ? 2 : 1; edits > 0; edits--) {
      const tokens = [...text.matchAll(TOKEN)];
      if (tokens.length === 0) break;
      const t = pick(tokens);
      const [before, after] = [text.slice(0, t.index), text.slice(t.index + t[0].length)];
      const r = random();
      if (r < 0.35) text = before + after;
      else if (r < 0.7) text = before + pick(own) + after;
      else if (r < 0.85) text = `${before}${t[0]} ${t[0]}${after}`;
      else text = `${before}${pick(LANGUAGE)} ${after}`;
    }
    const out = path.join(outDir, `m${n++}${path.extname(file)}`);
    fs.writeFileSync(out, text);
    console.log(out);
  }
}
