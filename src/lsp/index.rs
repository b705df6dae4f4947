//! What every name in the loaded files stands for: each definition (a
//! part, a mount, a connector kind, a step, a partition, a rule, a
//! parameter, a rule variable, a pack file) and every place that names it.
//! Built from the compiler's own parse of the sources the compiler read;
//! the checks stay the resolver's, this only connects names for an editor.

use crate::source::{FileId, Sources, Span};
use crate::syntax::ast::{self, Body, Item, PartItem, RuleItem, UseTarget};
use crate::syntax::parse_file;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Kind {
    Assembly,
    Part,
    Mount,
    Connector,
    Partition,
    Step,
    Pack,
    Rule,
    Param,
    Variable,
}

impl Kind {
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Assembly => "assembly",
            Kind::Part => "part",
            Kind::Mount => "mount",
            Kind::Connector => "connector kind",
            Kind::Partition => "partition",
            Kind::Step => "step",
            Kind::Pack => "rule pack",
            Kind::Rule => "rule",
            Kind::Param => "parameter",
            Kind::Variable => "variable",
        }
    }
}

/// One named thing. `scope` tells apart equal names of different owners:
/// the part of a mount, the pack of a rule, `pack.rule` of a parameter.
#[derive(Debug, Clone)]
pub struct Symbol {
    pub kind: Kind,
    pub scope: String,
    pub name: String,
    /// Where it is defined (the first definition where there are several).
    pub def: Span,
    /// The whole item that defines it, for outlines and hovers.
    pub item: Span,
}

impl Symbol {
    /// `part.mount`, `pack.rule`, or the bare name.
    pub fn qualified(&self) -> String {
        if self.scope.is_empty() {
            self.name.clone()
        } else {
            format!("{}.{}", self.scope, self.name)
        }
    }
}

/// A name in the text and the symbol it stands for.
#[derive(Debug, Clone, Copy)]
pub struct Occurrence {
    pub span: Span,
    pub symbol: usize,
    pub is_def: bool,
}

#[derive(Debug, Default)]
pub struct Index {
    pub symbols: Vec<Symbol>,
    pub occurrences: Vec<Occurrence>,
    /// The parse of each file that parsed, for hovers that show the items.
    pub files: BTreeMap<FileId, ast::File>,
    by_key: BTreeMap<(Kind, String, String), usize>,
}

impl Index {
    /// The index of every file in `sources` that parses.
    pub fn build(sources: &Sources) -> Index {
        let mut index = Index::default();
        let mut parsed = Vec::new();
        for (i, file) in sources.files().enumerate() {
            let id = FileId(i as u32);
            if let Ok((ast, _)) = parse_file(id, &file.text) {
                parsed.push((id, pack_name(&file.path), ast));
            }
        }
        // Packs first, so that an assembly's `use std.x` finds the rule
        // defined wherever the pack comes in the sources.
        for (id, pack, ast) in &parsed {
            if let Body::Rules(rules) = &ast.body {
                index.pack(*id, pack, &ast.span, rules);
            }
        }
        for (id, _, ast) in &parsed {
            index.uses(sources, *id, &ast.uses);
            if let Body::Assembly(a) = &ast.body {
                index.assembly(a);
            }
        }
        for (id, _, ast) in parsed {
            index.files.insert(id, ast);
        }
        index
            .occurrences
            .sort_by_key(|o| (o.span.file, o.span.start, o.span.end));
        index
    }

    /// The name under byte `offset` of `file`.
    pub fn at(&self, file: FileId, offset: usize) -> Option<&Occurrence> {
        self.occurrences
            .iter()
            .find(|o| o.span.file == file && o.span.start <= offset && offset <= o.span.end)
    }

    /// Every place naming symbol `symbol`, definitions included.
    pub fn uses_of(&self, symbol: usize) -> impl Iterator<Item = &Occurrence> {
        self.occurrences.iter().filter(move |o| o.symbol == symbol)
    }

    pub fn find(&self, kind: Kind, scope: &str, name: &str) -> Option<usize> {
        self.by_key
            .get(&(kind, scope.to_string(), name.to_string()))
            .copied()
    }

    /// The symbols of one kind (and scope, when given), in definition order.
    pub fn of_kind<'a>(
        &'a self,
        kind: Kind,
        scope: Option<&'a str>,
    ) -> impl Iterator<Item = &'a Symbol> + 'a {
        self.symbols
            .iter()
            .filter(move |s| s.kind == kind && scope.is_none_or(|sc| s.scope == sc))
    }

    fn define(&mut self, kind: Kind, scope: &str, name: &ast::Ident, item: Span) -> usize {
        let key = (kind, scope.to_string(), name.node.clone());
        let symbol = match self.by_key.get(&key) {
            Some(&s) => s,
            None => {
                self.symbols.push(Symbol {
                    kind,
                    scope: scope.to_string(),
                    name: name.node.clone(),
                    def: name.span,
                    item,
                });
                self.by_key.insert(key, self.symbols.len() - 1);
                self.symbols.len() - 1
            }
        };
        self.occurrences.push(Occurrence {
            span: name.span,
            symbol,
            is_def: true,
        });
        symbol
    }

    /// Records `name` as naming the symbol, if there is one.
    fn refer(&mut self, kind: Kind, scope: &str, name: &ast::Ident) -> Option<usize> {
        let symbol = self.find(kind, scope, &name.node)?;
        self.occurrences.push(Occurrence {
            span: name.span,
            symbol,
            is_def: false,
        });
        Some(symbol)
    }

    fn pack(&mut self, file: FileId, pack: &str, whole: &Span, rules: &[ast::Rule]) {
        let at_start = ast::Spanned::new(pack.to_string(), Span::new(file, 0, 0));
        self.define(Kind::Pack, "", &at_start, *whole);
        for rule in rules {
            self.define(Kind::Rule, pack, &rule.name, rule.span);
            let scope = format!("{pack}.{}", rule.name.node);
            for item in &rule.items {
                match item {
                    RuleItem::Param(p) => {
                        self.define(Kind::Param, &scope, &p.name, p.span);
                    }
                    RuleItem::For(f) => {
                        self.expr(&scope, &f.source);
                        self.define(Kind::Variable, &scope, &f.var, f.span);
                        if let Some(filter) = &f.filter {
                            self.expr(&scope, filter);
                        }
                    }
                    RuleItem::Place(p) => {
                        self.expr(&scope, &p.what);
                        self.expr(&scope, &p.on);
                        if let Some(t) = &p.turned {
                            self.expr(&scope, t);
                        }
                    }
                    RuleItem::Swap(s) => {
                        self.expr(&scope, &s.what);
                        self.expr(&scope, &s.with);
                    }
                    RuleItem::Add(a) => {
                        self.expr(&scope, &a.what);
                        self.expr(&scope, &a.on);
                    }
                    _ => {}
                }
            }
        }
    }

    /// A name in a rule's expression is one of its parameters or
    /// variables; the others are the generator's bindings and functions.
    fn expr(&mut self, scope: &str, e: &ast::Expr) {
        match &e.kind {
            ast::ExprKind::Path(names) => {
                if let Some(first) = names.first() {
                    if self.refer(Kind::Param, scope, first).is_none() {
                        self.refer(Kind::Variable, scope, first);
                    }
                }
            }
            ast::ExprKind::Not(inner) => self.expr(scope, inner),
            ast::ExprKind::Binary(_, a, b) => {
                self.expr(scope, a);
                self.expr(scope, b);
            }
            ast::ExprKind::Call(_, args) => {
                for a in args {
                    self.expr(scope, &a.value);
                }
            }
            ast::ExprKind::List(items) => {
                for a in items {
                    self.expr(scope, a);
                }
            }
            ast::ExprKind::Qty(_) | ast::ExprKind::Str(_) => {}
        }
    }

    /// A `use "x.rules"` line names the pack file it imports.
    fn uses(&mut self, sources: &Sources, file: FileId, uses: &[ast::Use]) {
        let dir = sources
            .get(file)
            .path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        for u in uses {
            let name = match &u.target.node {
                UseTarget::Std => "std".to_string(),
                UseTarget::Path(p) => pack_name(&dir.join(p)),
            };
            let ident = ast::Spanned::new(name, u.target.span);
            self.refer(Kind::Pack, "", &ident);
        }
    }

    fn assembly(&mut self, a: &ast::Assembly) {
        self.define(Kind::Assembly, "", &a.name, a.span);
        // Definitions before references: a step may name a part defined
        // below it.
        for item in &a.items {
            match item {
                Item::Connector(c) => {
                    // A kind is its own item: one connector line pairs two.
                    for kind in [&c.from, &c.to] {
                        if self.refer(Kind::Connector, "", kind).is_none() {
                            self.define(Kind::Connector, "", kind, kind.span);
                        }
                    }
                }
                Item::Part(p) => {
                    self.define(Kind::Part, "", &p.name, p.span);
                    for pi in &p.items {
                        if let PartItem::Mount(m) = pi {
                            self.define(Kind::Mount, &p.name.node, &m.id, m.span);
                        }
                    }
                }
                Item::Partition(p) => {
                    self.define(Kind::Partition, "", &p.name, p.span);
                }
                Item::Step(s) => {
                    self.define(Kind::Step, "", &s.id, s.span);
                }
                _ => {}
            }
        }
        for item in &a.items {
            match item {
                Item::Part(p) => {
                    for pi in &p.items {
                        if let PartItem::Mount(m) = pi {
                            self.refer(Kind::Connector, "", &m.kind);
                        }
                    }
                }
                Item::Partition(p) => {
                    for m in &p.members {
                        self.refer(Kind::Part, "", &m.name);
                    }
                }
                Item::Start(s) => {
                    self.refer(Kind::Part, "", &s.part.name);
                }
                Item::Step(s) => {
                    for after in &s.after {
                        self.refer(Kind::Step, "", after);
                    }
                    for m in &s.matings {
                        self.mount_ref(&m.moving);
                        self.mount_ref(&m.target);
                        for o in &m.occupies {
                            self.mount_ref(o);
                        }
                    }
                }
                Item::Errors(e) => {
                    for u in &e.uses {
                        self.refer(Kind::Pack, "", &u.pack);
                        self.refer(Kind::Rule, &u.pack.node, &u.rule);
                        let scope = format!("{}.{}", u.pack.node, u.rule.node);
                        for p in &u.params {
                            self.refer(Kind::Param, &scope, &p.name);
                        }
                    }
                }
                _ => {}
            }
        }
    }

    /// `part.mount`, `part[i].mount` or `partition.member.mount`.
    fn mount_ref(&mut self, r: &ast::MountRef) {
        if self.refer(Kind::Part, "", &r.inst.name).is_some() {
            if let Some(mount) = r.path.first() {
                self.refer(Kind::Mount, &r.inst.name.node, mount);
            }
        } else if self.refer(Kind::Partition, "", &r.inst.name).is_some() {
            if let [member, mount, ..] = r.path.as_slice() {
                self.refer(Kind::Part, "", member);
                self.refer(Kind::Mount, &member.node, mount);
            }
        }
    }
}

/// A pack is named after its file's stem (`std` for the built-in one).
pub fn pack_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}
