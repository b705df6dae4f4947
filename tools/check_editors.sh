#!/usr/bin/env bash
# The editor support's checks (docs/editors.md#checks): the tree-sitter
# grammar (generated, corpus and highlight tests, highlight snapshots, and
# every .asm/.rules file of the repository and mutated copies of them parsed
# and compared with the compiler), the TextMate grammar (assertion and
# snapshot tests) and the VS Code extension (unit tests, its command
# `asmc lsp` started, packaged to a .vsix whose contents are checked).
#
# Usage: tools/check_editors.sh ASMC_BINARY
#   UPDATE_SNAPSHOTS=1 rewrites the highlight snapshots instead of comparing
#   (after a deliberate change to a grammar, a query or a snapshotted source).
#
# Downloads happen here and only here, from the registries: tree-sitter-cli
# from crates.io (once, into target/tree-sitter-cli), the npm packages pinned
# by the committed package-lock.json files (npm ci).
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$PWD"

if [ $# -ne 1 ]; then
  echo "usage: tools/check_editors.sh ASMC_BINARY" >&2
  exit 2
fi
asmc="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"
[ -x "$asmc" ] || { echo "check_editors: $1 is not an executable" >&2; exit 2; }

update="${UPDATE_SNAPSHOTS:-}"
work="$repo/target/check-editors"
rm -rf "$work"
mkdir -p "$work"
start=$SECONDS
phase() { echo "check_editors: [$((SECONDS - start))s] $*"; }
fail() { echo "check_editors: FAIL: $*" >&2; exit 1; }

# ---- tree-sitter ---------------------------------------------------------

# The npm package tree-sitter-cli downloads its binary from a code host at
# install time, which CI cannot reach; cargo builds the same CLI from
# crates.io. Pinned; reused while the installed one is that version.
ts_version=0.27.1
ts="$repo/target/tree-sitter-cli/bin/tree-sitter"
ts_ok() { [ -x "$1" ] && "$1" --version 2>/dev/null | grep -qF "tree-sitter $ts_version"; }
# One already on PATH serves as well when it is the pinned version.
if ! ts_ok "$ts" && ts_ok "$(command -v tree-sitter || true)"; then
  ts="$(command -v tree-sitter)"
fi
if ! ts_ok "$ts"; then
  phase "installing tree-sitter-cli $ts_version with cargo (once, a few minutes)"
  cargo install --quiet --locked --version "$ts_version" --root "$repo/target/tree-sitter-cli" tree-sitter-cli
fi
phase "tree-sitter: $("$ts" --version)"

# Its own config (the user's is not read) and parser cache under target/.
# The theme names every capture of highlights.scm, so the highlight
# snapshots show each capture in full.
export TREE_SITTER_LIBDIR="$work/tree-sitter-lib"
ts_config="$work/tree-sitter-config.json"
grammar="$repo/editors/tree-sitter-asmc"
{
  printf '{"parser-directories": ["%s"], "theme": {' "$repo/editors"
  grep -o '@[a-z][a-z.]*' "$grammar/queries/highlights.scm" | sort -u | sed 's/^@//; s/.*/"&": "#000000"/' | paste -sd, -
  printf '}}\n'
} >"$ts_config"

phase "tree-sitter generate"
(cd "$grammar" && "$ts" generate)

phase "tree-sitter test (corpus and highlight assertions)"
(cd "$grammar" && "$ts" test --config-path "$ts_config") >"$work/ts-test.log" 2>&1 \
  || { cat "$work/ts-test.log"; fail "tree-sitter test"; }
grep -E 'Total parses|assertions' "$work/ts-test.log" | sed 's/\x1b\[[0-9;]*m//g; s/^ */  /'

phase "tree-sitter highlight snapshots"
snapdir="$grammar/test/snapshots"
mkdir -p "$snapdir"
for src in examples/drawer/drawer.asm rules/std.rules; do
  out="$work/$(basename "$src").html"
  (cd "$grammar" && "$ts" highlight --config-path "$ts_config" --html --layout fragment --style minimal "$repo/$src") >"$out"
  snap="$snapdir/$(basename "$src").html"
  if [ -n "$update" ]; then
    cp "$out" "$snap"
    echo "  updated $snap"
  elif ! diff -u "$snap" "$out" >"$work/diff" 2>&1; then
    head -50 "$work/diff"
    fail "tree-sitter highlighting of $src differs from ${snap#"$repo"/} (UPDATE_SNAPSHOTS=1 to accept)"
  fi
done

# Helix names some captures differently (its themes know constant.numeric,
# not number); its copy of the query is derived here and kept in step.
phase "tree-sitter: the queries compile; Helix's copy of the highlight query"
helix_query="$grammar/queries/helix/highlights.scm"
{
  echo "; Generated from ../highlights.scm by tools/check_editors.sh, with Helix's capture names."
  sed -e 's/@number\b/@constant.numeric/g' \
      -e 's/@string\.escape\b/@constant.character.escape/g' \
      -e 's/@module\b/@namespace/g' \
      -e 's/@property\b/@variable.other.member/g' \
      -e 's/@type\.definition\b/@type/g' \
      -e 's/@keyword\.repeat\b/@keyword.control.repeat/g' \
      -e 's/@function\.call\b/@function/g' \
      "$grammar/queries/highlights.scm"
} >"$work/helix-highlights.scm"
if [ -n "$update" ]; then
  mkdir -p "$(dirname "$helix_query")"
  cp "$work/helix-highlights.scm" "$helix_query"
  echo "  updated $helix_query"
elif ! diff -u "$helix_query" "$work/helix-highlights.scm" >"$work/diff" 2>&1; then
  head -30 "$work/diff"
  fail "${helix_query#"$repo"/} is not derived from highlights.scm (UPDATE_SNAPSHOTS=1 rewrites it)"
fi
# Every query names only nodes the grammar has: each compiles.
for query in "$grammar"/queries/*.scm "$grammar"/queries/*/*.scm; do
  (cd "$grammar" && "$ts" query --config-path "$ts_config" --quiet "$query" "$repo/examples/drawer/drawer.asm" >/dev/null) \
    || fail "${query#"$repo"/} does not compile"
done

# Which files must parse is the compiler's word: one that asmc check finds a
# syntax error in must give an ERROR or MISSING node, any other none. Three
# codes say the compiler refused the file before parsing it (not UTF-8, a
# name too long, brackets nested too deep: src/syntax/convert/mod.rs), so it
# has no verdict on the syntax there; either is fine.
# classify LIST EXPECT: "error|any|clean FILE" for each file of LIST.
classify() {
  local f line own
  : >"$2"
  while IFS= read -r f; do
    # Only the file's own diagnostics (`FILE:LINE:COL: error[asm::CODE]: ...`),
    # not those of the files it imports.
    own=""
    while IFS= read -r line; do
      if [[ "$line" == "$f:"* ]]; then own+="$line"$'\n'; fi
    done < <("$asmc" check "$f" --format short 2>&1 || true)
    case "$own" in
      *'[asm::syntax-error]'*) echo "error $f" ;;
      *'[asm::not-utf8]'* | *'[asm::name-too-long]'* | *'[asm::nesting-too-deep]'*) echo "any $f" ;;
      *) echo "clean $f" ;;
    esac >>"$2"
  done <"$1"
}

# agree LIST EXPECT WHAT: tree-sitter parses the files of LIST (paths from
# the repository's root) and must agree with EXPECT.
agree() {
  sed "s|^\([^/]\)|$repo/\1|" "$1" >"$work/paths"
  (cd "$grammar" && "$ts" parse --config-path "$ts_config" --quiet --json-summary --paths "$work/paths") \
    >"$work/parse.json" 2>"$work/parse.err" || true
  [ -s "$work/parse.json" ] || { cat "$work/parse.err"; fail "tree-sitter parse"; }
  node - "$2" "$work/parse.json" "$repo" <<'JS' || fail "tree-sitter parse of $3"
const fs = require('fs');
const path = require('path');
const [expectFile, parseFile, repo] = process.argv.slice(2);
// --quiet still prints a line per file with errors before the JSON.
const out = fs.readFileSync(parseFile, 'utf8');
const summaries = JSON.parse(out.slice(out.search(/^\{/m))).parse_summaries;
const ok = new Map(summaries.map((s) => [path.resolve(repo, s.file), s.successful]));
const counts = { clean: 0, error: 0, any: 0 };
let bad = 0;
for (const line of fs.readFileSync(expectFile, 'utf8').split('\n').filter(Boolean)) {
  const [want, file] = [line.slice(0, line.indexOf(' ')), line.slice(line.indexOf(' ') + 1)];
  const abs = path.resolve(repo, file);
  counts[want]++;
  if (!ok.has(abs)) { console.error(`  ${file}: not parsed`); bad++; continue; }
  if (want === 'clean' && !ok.get(abs)) { console.error(`  ${file}: asmc parses it, tree-sitter has ERROR/MISSING nodes`); bad++; }
  if (want === 'error' && ok.get(abs)) { console.error(`  ${file}: asmc finds a syntax error, tree-sitter none`); bad++; }
}
// Guard against a vacuous check: there are files with syntax errors.
if (counts.error === 0) { console.error('  no file with a syntax error: the error half checked nothing'); bad++; }
console.log(`  ${counts.clean} files asmc parses (no ERROR node allowed), ${counts.error} with a syntax error (ERROR or MISSING required), ${counts.any} refused before parsing (either)`);
process.exit(bad ? 1 : 0);
JS
}

phase "tree-sitter parse: every .asm and .rules file of the repository"
git ls-files '*.asm' '*.rules' >"$work/files"
classify "$work/files" "$work/expect"
agree "$work/files" "$work/expect" "the repository's files"

# The same question on broken text: mutated copies of the files asmc
# parses, most of them syntax errors (a few seconds).
phase "tree-sitter parse: mutated copies of those files, compared with asmc"
awk '$1 == "clean" { print $2 }' "$work/expect" >"$work/clean"
# shellcheck disable=SC2046
node "$grammar/test/mutants.js" "$work/mutants" 8 $(cat "$work/clean") >"$work/mutant-files"
classify "$work/mutant-files" "$work/mutant-expect"
agree "$work/mutant-files" "$work/mutant-expect" "mutated copies"

# ---- TextMate ------------------------------------------------------------

phase "TextMate grammar: npm ci"
(cd editors/textmate && npm ci --no-audit --no-fund --loglevel=error >/dev/null)

phase "TextMate grammar: assertion tests"
(cd editors/textmate && npx --no-install vscode-tmgrammar-test -g asmc.tmLanguage.json "test/*.asm" "test/*.rules")

# The snapshots are of the repository's own drawer and standard pack; the
# tool keeps NAME.snap beside NAME, so both go to a scratch folder.
phase "TextMate grammar: snapshots of the drawer and the standard pack"
tm="$work/textmate"
mkdir -p "$tm"
cp examples/drawer/drawer.asm rules/std.rules "$tm/"
if [ -n "$update" ]; then
  (cd editors/textmate && npx --no-install vscode-tmgrammar-snap -g asmc.tmLanguage.json -s source.asmc -u "$tm/*.asm" "$tm/*.rules")
  cp "$tm"/*.snap editors/textmate/test/snap/
else
  cp editors/textmate/test/snap/*.snap "$tm/"
  (cd editors/textmate && npx --no-install vscode-tmgrammar-snap -g asmc.tmLanguage.json -s source.asmc "$tm/*.asm" "$tm/*.rules") \
    || fail "TextMate snapshots differ (UPDATE_SNAPSHOTS=1 to accept)"
fi

# ---- VS Code -------------------------------------------------------------

phase "VS Code extension: npm ci"
(cd editors/vscode && npm ci --no-audit --no-fund --loglevel=error >/dev/null)

phase "VS Code extension: node --test"
(cd editors/vscode && node --test --test-reporter=spec test/)

phase "VS Code extension: the command it starts, asmc lsp, answers over stdio"
node editors/vscode/scripts/lsp-smoke.js "$asmc"

phase "VS Code extension: vsce package"
vsix="$repo/target/asmc.vsix"
rm -f "$vsix"
(cd editors/vscode && npx --no-install vsce package --allow-missing-repository --out "$vsix" </dev/null >"$work/vsce.log" 2>&1) \
  || { cat "$work/vsce.log"; fail "vsce package"; }
python3 - "$vsix" editors/textmate/asmc.tmLanguage.json <<'PY' || fail "the .vsix lacks a part"
import json, sys, zipfile
vsix, grammar = sys.argv[1:]
z = zipfile.ZipFile(vsix)
names = set(z.namelist())
need = ["extension/package.json", "extension/extension.js", "extension/classify.js",
        "extension/language-configuration.json", "extension/syntaxes/asmc.tmLanguage.json",
        "extension/node_modules/vscode-languageclient/package.json"]
missing = [n for n in need if n not in names]
manifest = json.loads(z.read("extension/package.json"))
for g in manifest["contributes"]["grammars"]:
    if "extension/" + g["path"].lstrip("./") not in names: missing.append(g["path"])
for l in manifest["contributes"]["languages"]:
    if "extension/" + l["configuration"].lstrip("./") not in names: missing.append(l["configuration"])
if z.read("extension/syntaxes/asmc.tmLanguage.json") != open(grammar, "rb").read():
    missing.append("the grammar of editors/textmate (the packaged one differs)")
leaked = [n for n in names if n.startswith(("extension/test/", "extension/scripts/"))]
for m in missing: print("  missing:", m)
for n in leaked: print("  should not be packaged:", n)
print(f"  {vsix}: {len(names)} files")
sys.exit(1 if missing or leaked else 0)
PY

phase "all editor checks passed"
