// Run by `vsce package` (vscode:prepublish): brings into the extension the
// files that live elsewhere in the repository, since a .vsix holds only what
// is under editors/vscode/. Both results are ignored by git.
'use strict';

const fs = require('fs');
const path = require('path');

const here = path.join(__dirname, '..');
const repo = path.join(here, '..', '..');

fs.mkdirSync(path.join(here, 'syntaxes'), { recursive: true });
fs.copyFileSync(
  path.join(repo, 'editors', 'textmate', 'asmc.tmLanguage.json'),
  path.join(here, 'syntaxes', 'asmc.tmLanguage.json'),
);

// The repository is MIT OR Apache-2.0; the package carries both texts.
const mit = fs.readFileSync(path.join(repo, 'LICENSE-MIT'), 'utf8');
const apache = fs.readFileSync(path.join(repo, 'LICENSE-APACHE'), 'utf8');
fs.writeFileSync(
  path.join(here, 'LICENSE'),
  'asmc is licensed under either of the MIT license or the Apache License 2.0, at your option.\n\n' +
    `${mit.trim()}\n\n${'-'.repeat(72)}\n\n${apache.trim()}\n`,
);
