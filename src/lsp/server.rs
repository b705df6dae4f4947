//! The message loop: open documents, checks debounced after typing, and
//! one answer per request.

use super::analysis::Analysis;
use super::position::{Encoding, Lines};
use super::{actions, complete, diagnostics, hover, navigate, outline, uri};
use crate::source::identity;
use lsp_server::{Connection, ErrorCode, Message, Notification, Request, RequestId, Response};
use lsp_types::notification::{
    DidChangeTextDocument, DidCloseTextDocument, DidOpenTextDocument, DidSaveTextDocument,
    Notification as _, PublishDiagnostics,
};
use lsp_types::request::{
    CodeActionRequest, Completion, DocumentSymbolRequest, Formatting, GotoDefinition, HoverRequest,
    References, Request as _, SemanticTokensFullRequest,
};
use lsp_types::{
    CodeActionOrCommand, CodeActionProviderCapability, CompletionOptions, CompletionResponse,
    DocumentSymbolResponse, GotoDefinitionResponse, Hover, HoverContents, HoverProviderCapability,
    InitializeParams, Location, MarkupContent, MarkupKind, OneOf, PositionEncodingKind,
    PublishDiagnosticsParams, SemanticTokens, SemanticTokensFullOptions, SemanticTokensLegend,
    SemanticTokensOptions, SemanticTokensResult, SemanticTokensServerCapabilities,
    ServerCapabilities, TextDocumentSyncCapability, TextDocumentSyncKind, Uri,
};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::rc::Rc;
use std::time::{Duration, Instant};

/// How long typing must pause before the open files are checked again
/// and their diagnostics sent: a check per keystroke would only be
/// replaced by the next one.
pub const DEBOUNCE: Duration = Duration::from_millis(150);

pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// Serves one editor over stdin and stdout until it says `exit`.
pub fn run_stdio() -> Result<(), Error> {
    let (connection, threads) = Connection::stdio();
    let served = serve(connection);
    // A message that is not LSP ends the reader thread first, and the loop
    // only sees the channel close: the reader's error is the one to tell.
    threads
        .join()
        .map_err(|e| format!("cannot read the editor's messages: {e}"))?;
    served
}

/// Serves one editor over `connection`: the handshake, then the loop.
pub fn serve(connection: Connection) -> Result<(), Error> {
    let (id, params) = connection.initialize_start().map_err(|e| -> Error {
        if e.channel_is_disconnected() {
            "the editor closed the connection before `initialize`".into()
        } else {
            e.into()
        }
    })?;
    let params: InitializeParams = serde_json::from_value(params)?;
    let utf8 = params
        .capabilities
        .general
        .and_then(|g| g.position_encodings)
        .is_some_and(|e| e.contains(&PositionEncodingKind::UTF8));
    let encoding = if utf8 {
        Encoding::Utf8
    } else {
        Encoding::Utf16
    };
    let result = serde_json::json!({
        "capabilities": capabilities(encoding),
        "serverInfo": { "name": "asmc", "version": env!("CARGO_PKG_VERSION") },
    });
    connection.initialize_finish(id, result)?;
    let mut server = Server {
        connection: &connection,
        encoding,
        docs: BTreeMap::new(),
        analyses: BTreeMap::new(),
        last_parsed: BTreeMap::new(),
        published: BTreeSet::new(),
        due: None,
    };
    server.run()
}

fn capabilities(encoding: Encoding) -> ServerCapabilities {
    ServerCapabilities {
        position_encoding: Some(match encoding {
            Encoding::Utf8 => PositionEncodingKind::UTF8,
            Encoding::Utf16 => PositionEncodingKind::UTF16,
        }),
        text_document_sync: Some(TextDocumentSyncCapability::Kind(TextDocumentSyncKind::FULL)),
        hover_provider: Some(HoverProviderCapability::Simple(true)),
        definition_provider: Some(OneOf::Left(true)),
        references_provider: Some(OneOf::Left(true)),
        completion_provider: Some(CompletionOptions {
            trigger_characters: Some(vec![".".into(), " ".into()]),
            ..Default::default()
        }),
        document_symbol_provider: Some(OneOf::Left(true)),
        document_formatting_provider: Some(OneOf::Left(true)),
        code_action_provider: Some(CodeActionProviderCapability::Simple(true)),
        semantic_tokens_provider: Some(SemanticTokensServerCapabilities::SemanticTokensOptions(
            SemanticTokensOptions {
                legend: SemanticTokensLegend {
                    token_types: outline::TOKEN_TYPES.to_vec(),
                    token_modifiers: outline::TOKEN_MODIFIERS.to_vec(),
                },
                full: Some(SemanticTokensFullOptions::Bool(true)),
                ..Default::default()
            },
        )),
        ..Default::default()
    }
}

struct Doc {
    uri: Uri,
    path: PathBuf,
    text: String,
}

struct Server<'a> {
    connection: &'a Connection,
    encoding: Encoding,
    /// The open documents, by canonical path.
    docs: BTreeMap<PathBuf, Doc>,
    /// The analysis of each open document as it is now; emptied by every
    /// change, since any open file may be imported by another.
    analyses: BTreeMap<PathBuf, Rc<Analysis>>,
    /// The last analysis of each document whose text parsed, for
    /// completion while the text being typed does not.
    last_parsed: BTreeMap<PathBuf, Rc<Analysis>>,
    /// The files diagnostics were last sent for, to clear them.
    published: BTreeSet<PathBuf>,
    /// When the open files are to be checked and their diagnostics sent.
    due: Option<Instant>,
}

impl Server<'_> {
    fn run(&mut self) -> Result<(), Error> {
        loop {
            let message = match self.due {
                Some(due) => {
                    let wait = due.saturating_duration_since(Instant::now());
                    match self.connection.receiver.recv_timeout(wait) {
                        Ok(m) => m,
                        Err(crossbeam_timeout) if crossbeam_timeout.is_timeout() => {
                            self.due = None;
                            self.publish()?;
                            continue;
                        }
                        Err(_) => return Ok(()),
                    }
                }
                None => match self.connection.receiver.recv() {
                    Ok(m) => m,
                    Err(_) => return Ok(()),
                },
            };
            match message {
                Message::Request(request) => {
                    if self.connection.handle_shutdown(&request)? {
                        return Ok(());
                    }
                    let response = self.answer(request);
                    self.connection.sender.send(Message::Response(response))?;
                }
                Message::Notification(n) => {
                    if n.method == "exit" {
                        return Ok(());
                    }
                    self.notified(n);
                }
                Message::Response(_) => {}
            }
        }
    }

    fn notified(&mut self, n: Notification) {
        let now = Instant::now();
        match n.method.as_str() {
            DidOpenTextDocument::METHOD => {
                if let Ok(p) =
                    n.extract::<lsp_types::DidOpenTextDocumentParams>(DidOpenTextDocument::METHOD)
                {
                    self.open(p.text_document.uri, p.text_document.text);
                    self.due = Some(now);
                }
            }
            DidChangeTextDocument::METHOD => {
                if let Ok(mut p) = n.extract::<lsp_types::DidChangeTextDocumentParams>(
                    DidChangeTextDocument::METHOD,
                ) {
                    // Full synchronisation: the last change is the text.
                    if let Some(change) = p.content_changes.pop() {
                        self.open(p.text_document.uri, change.text);
                        self.due = Some(now + DEBOUNCE);
                    }
                }
            }
            DidCloseTextDocument::METHOD => {
                if let Ok(p) =
                    n.extract::<lsp_types::DidCloseTextDocumentParams>(DidCloseTextDocument::METHOD)
                {
                    if let Some(path) = uri::to_path(&p.text_document.uri) {
                        let key = identity(&path);
                        self.docs.remove(&key);
                        self.last_parsed.remove(&key);
                        self.analyses.clear();
                        self.due = Some(now);
                    }
                }
            }
            DidSaveTextDocument::METHOD => self.due = Some(now),
            _ => {}
        }
    }

    fn open(&mut self, uri: Uri, text: String) {
        let Some(path) = uri::to_path(&uri) else {
            return;
        };
        self.analyses.clear();
        self.docs.insert(identity(&path), Doc { uri, path, text });
    }

    /// The analysis of the open document at `key`, made if out of date.
    fn analysis(&mut self, key: &PathBuf) -> Option<&Analysis> {
        let doc = self.docs.get(key)?;
        if !self.analyses.contains_key(key) {
            let overlay = self
                .docs
                .iter()
                .map(|(k, d)| (k.clone(), d.text.clone()))
                .collect();
            let analysis = Rc::new(Analysis::new(&doc.path, overlay));
            if analysis
                .file(&doc.path)
                .is_some_and(|f| analysis.index.files.contains_key(&f))
            {
                self.last_parsed.insert(key.clone(), Rc::clone(&analysis));
            }
            self.analyses.insert(key.clone(), analysis);
        }
        self.analyses.get(key).map(|a| &**a)
    }

    /// Checks every open document and sends the diagnostics of every file
    /// those checks read; files that had some and have none now (closed
    /// ones included) are cleared.
    fn publish(&mut self) -> Result<(), Error> {
        // Every open document gets an answer, an empty one when clean.
        let mut all: BTreeMap<PathBuf, Vec<lsp_types::Diagnostic>> =
            self.docs.keys().map(|k| (k.clone(), Vec::new())).collect();
        let keys: Vec<PathBuf> = self.docs.keys().cloned().collect();
        for key in keys {
            let encoding = self.encoding;
            let Some(analysis) = self.analysis(&key) else {
                continue;
            };
            for (path, found) in diagnostics::by_file(analysis, encoding) {
                let list = all.entry(path).or_default();
                for d in found {
                    if !list.contains(&d) {
                        list.push(d);
                    }
                }
            }
        }
        let cleared: Vec<PathBuf> = self
            .published
            .iter()
            .filter(|p| !all.contains_key(*p))
            .cloned()
            .collect();
        for path in cleared {
            all.insert(path, Vec::new());
        }
        self.published = all
            .iter()
            .filter(|(_, d)| !d.is_empty())
            .map(|(p, _)| p.clone())
            .collect();
        for (path, diagnostics) in all {
            let Some(uri) = self
                .docs
                .get(&path)
                .map(|d| d.uri.clone())
                .or_else(|| uri::from_path(&path))
            else {
                continue;
            };
            let params = PublishDiagnosticsParams {
                uri,
                diagnostics,
                version: None,
            };
            self.connection
                .sender
                .send(Message::Notification(Notification::new(
                    PublishDiagnostics::METHOD.into(),
                    params,
                )))?;
        }
        Ok(())
    }

    fn answer(&mut self, request: Request) -> Response {
        let id = request.id.clone();
        let method = request.method.clone();
        // A request must never take the editor's server down with it.
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.dispatch(request))) {
            Ok(Ok(response)) => response,
            Ok(Err(message)) => Response::new_err(id, ErrorCode::InvalidParams as i32, message),
            Err(_) => Response::new_err(
                id,
                ErrorCode::InternalError as i32,
                format!("asmc failed on `{method}`; please report it"),
            ),
        }
    }

    fn dispatch(&mut self, request: Request) -> Result<Response, String> {
        let id = request.id.clone();
        match request.method.as_str() {
            HoverRequest::METHOD => {
                let p: lsp_types::HoverParams = params(request)?;
                let pos = p.text_document_position_params;
                let hover = self.at(
                    &pos.text_document.uri,
                    pos.position,
                    |a, file, offset, lines| {
                        hover::hover(a, file, offset).map(|(span, text)| Hover {
                            contents: HoverContents::Markup(MarkupContent {
                                kind: MarkupKind::Markdown,
                                value: text,
                            }),
                            range: Some(lines.range(span.start, span.end)),
                        })
                    },
                );
                ok(id, hover.flatten())
            }
            GotoDefinition::METHOD => {
                let p: lsp_types::GotoDefinitionParams = params(request)?;
                let pos = p.text_document_position_params;
                let encoding = self.encoding;
                let found = self.at(
                    &pos.text_document.uri,
                    pos.position,
                    |a, file, offset, _| navigate::definition(a, file, offset, encoding),
                );
                ok(id, found.flatten().map(GotoDefinitionResponse::Scalar))
            }
            References::METHOD => {
                let p: lsp_types::ReferenceParams = params(request)?;
                let pos = p.text_document_position;
                let locations = self.references(
                    &pos.text_document.uri,
                    pos.position,
                    p.context.include_declaration,
                );
                ok(id, locations)
            }
            Completion::METHOD => {
                let p: lsp_types::CompletionParams = params(request)?;
                let pos = p.text_document_position;
                let items = self.completion(&pos.text_document.uri, pos.position);
                ok(id, items.map(CompletionResponse::Array))
            }
            DocumentSymbolRequest::METHOD => {
                let p: lsp_types::DocumentSymbolParams = params(request)?;
                let symbols = self.whole(&p.text_document.uri, |a, file, lines| {
                    DocumentSymbolResponse::Nested(outline::document_symbols(a, file, lines))
                });
                ok(id, symbols)
            }
            SemanticTokensFullRequest::METHOD => {
                let p: lsp_types::SemanticTokensParams = params(request)?;
                let tokens = self.whole(&p.text_document.uri, |a, file, lines| {
                    SemanticTokensResult::Tokens(SemanticTokens {
                        result_id: None,
                        data: outline::semantic_tokens(a, file, lines),
                    })
                });
                ok(id, tokens)
            }
            Formatting::METHOD => {
                let p: lsp_types::DocumentFormattingParams = params(request)?;
                let encoding = self.encoding;
                let edits = self
                    .doc(&p.text_document.uri)
                    .map(|d| actions::format(&d.text, &Lines::new(&d.text, encoding)));
                ok(id, edits)
            }
            CodeActionRequest::METHOD => {
                let p: lsp_types::CodeActionParams = params(request)?;
                let encoding = self.encoding;
                let uri = p.text_document.uri.clone();
                let fixes = self.whole(&uri, |a, file, lines| {
                    let path = identity(&a.source(file).path);
                    let diagnostics = diagnostics::by_file(a, encoding)
                        .remove(&path)
                        .unwrap_or_default();
                    actions::quick_fixes(&uri, &a.source(file).text, lines, &diagnostics, p.range)
                        .into_iter()
                        .map(CodeActionOrCommand::CodeAction)
                        .collect::<Vec<_>>()
                });
                ok(id, fixes)
            }
            _ => Ok(Response::new_err(
                id,
                ErrorCode::MethodNotFound as i32,
                format!("asmc lsp does not answer `{}`", request.method),
            )),
        }
    }

    fn doc(&self, uri: &Uri) -> Option<&Doc> {
        self.docs.get(&identity(&uri::to_path(uri)?))
    }

    /// `f` over the open document's analysis, file and lines.
    fn whole<T>(
        &mut self,
        uri: &Uri,
        f: impl FnOnce(&Analysis, crate::source::FileId, &Lines) -> T,
    ) -> Option<T> {
        let key = identity(&uri::to_path(uri)?);
        let encoding = self.encoding;
        let analysis = self.analysis(&key)?;
        let file = analysis.file(&key)?;
        let lines = Lines::new(&analysis.source(file).text, encoding);
        Some(f(analysis, file, &lines))
    }

    /// `f` at a position of an open document, as a byte offset.
    fn at<T>(
        &mut self,
        uri: &Uri,
        position: lsp_types::Position,
        f: impl FnOnce(&Analysis, crate::source::FileId, usize, &Lines) -> T,
    ) -> Option<T> {
        self.whole(uri, |a, file, lines| {
            f(a, file, lines.offset(position), lines)
        })
    }

    /// The references in every open document's analysis to what the name
    /// at `position` names: a rule's uses are in the assemblies that
    /// import its pack, which its own file's analysis does not read.
    fn references(
        &mut self,
        uri: &Uri,
        position: lsp_types::Position,
        with_definition: bool,
    ) -> Vec<Location> {
        let encoding = self.encoding;
        let Some(target) = self.at(uri, position, |a, file, offset, _| {
            let o = a.index.at(file, offset)?;
            let s = &a.index.symbols[o.symbol];
            Some((
                s.kind,
                s.scope.clone(),
                s.name.clone(),
                identity(&a.source(s.def.file).path),
            ))
        }) else {
            return Vec::new();
        };
        let Some((kind, scope, name, def_path)) = target else {
            return Vec::new();
        };
        let mut out: Vec<Location> = Vec::new();
        let keys: Vec<PathBuf> = self.docs.keys().cloned().collect();
        for key in keys {
            let Some(a) = self.analysis(&key) else {
                continue;
            };
            let Some(symbol) = a.index.find(kind, &scope, &name) else {
                continue;
            };
            let def = a.index.symbols[symbol].def;
            if identity(&a.source(def.file).path) != def_path {
                continue;
            }
            for u in a
                .index
                .uses_of(symbol)
                .filter(|u| with_definition || !u.is_def)
            {
                if let Some(l) = navigate::location(a, u.span, encoding) {
                    if !out.contains(&l) {
                        out.push(l);
                    }
                }
            }
        }
        out.sort_by(|a, b| {
            (a.uri.as_str(), a.range.start.line, a.range.start.character).cmp(&(
                b.uri.as_str(),
                b.range.start.line,
                b.range.start.character,
            ))
        });
        out
    }

    /// Completion at `position`, from the names of the last text of the
    /// document that parsed.
    fn completion(
        &mut self,
        uri: &Uri,
        position: lsp_types::Position,
    ) -> Option<Vec<lsp_types::CompletionItem>> {
        let key = identity(&uri::to_path(uri)?);
        let encoding = self.encoding;
        self.analysis(&key)?;
        let doc = self.docs.get(&key)?;
        let offset = Lines::new(&doc.text, encoding).offset(position);
        let analysis = self
            .last_parsed
            .get(&key)
            .or_else(|| self.analyses.get(&key))?;
        Some(complete::complete(&analysis.index, &doc.text, offset))
    }
}

fn params<P: serde::de::DeserializeOwned>(request: Request) -> Result<P, String> {
    serde_json::from_value(request.params)
        .map_err(|e| format!("invalid parameters for `{}`: {e}", request.method))
}

fn ok<T: serde::Serialize>(id: RequestId, result: T) -> Result<Response, String> {
    Ok(Response::new_ok(id, result))
}
