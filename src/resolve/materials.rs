//! A part's `material` block: its values checked, its image files found.

use super::confine::Reach;
use super::render::first_time;
use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::model::Material;
use crate::source::Span;
use crate::syntax::ast::{self, MaterialField, Spanned};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// The material of `m`; a wrong field is reported and left at its default.
pub fn material(m: &ast::Material, dir: &Path, reach: &Reach, diags: &mut Diagnostics) -> Material {
    let mut out = Material::default();
    let mut seen: BTreeMap<&'static str, Span> = BTreeMap::new();
    for field in &m.fields {
        let (key, span) = match field {
            MaterialField::Colour(c) => ("colour", c.span),
            MaterialField::Roughness(r) => ("roughness", r.span),
            MaterialField::Texture(t) => ("texture", t.span),
            MaterialField::NormalMap(n) => ("normal_map", n.span),
        };
        if !first_time(&mut seen, key, span, diags) {
            continue;
        }
        match field {
            MaterialField::Colour(c) => out.colour = colour(c, diags),
            MaterialField::Roughness(r) => out.roughness = roughness(r, diags),
            MaterialField::Texture(t) => out.texture = image(t, "texture", dir, reach, diags),
            MaterialField::NormalMap(n) => {
                out.normal_map = image(n, "normal map", dir, reach, diags)
            }
        }
    }
    out
}

fn colour(c: &Spanned<String>, diags: &mut Diagnostics) -> Option<[u8; 3]> {
    let hex = &c.node[1..];
    if hex.len() == 6 && hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).expect("checked hex digits");
        return Some([byte(0), byte(2), byte(4)]);
    }
    diags.push(
        Diagnostic::error(
            codes::BAD_MATERIAL,
            c.span,
            format!("`{}` is not a colour", c.node),
        )
        .label("not `#` and six hex digits")
        .help("write the colour as `#rrggbb` in sRGB, as colour pickers show it: `#8b5a2b` is a mid brown"),
    );
    None
}

fn roughness(r: &Spanned<f64>, diags: &mut Diagnostics) -> Option<f64> {
    if (0.0..=1.0).contains(&r.node) {
        return Some(r.node);
    }
    diags.push(
        Diagnostic::error(
            codes::BAD_MATERIAL,
            r.span,
            format!("a roughness is 0 to 1, not {}", r.node),
        )
        .label("out of range")
        .help(
            "0 is a mirror-like polish, 1 fully matte; bare wood is about 0.6, machined metal 0.3",
        ),
    );
    None
}

/// What an image file of each format starts with.
const SIGNATURES: &[(&str, &str, &[u8])] = &[
    ("png", "PNG", b"\x89PNG\r\n\x1a\n"),
    ("jpg", "JPEG", b"\xff\xd8\xff"),
    ("jpeg", "JPEG", b"\xff\xd8\xff"),
];

/// The path of the image `written`, when it lies in the project, exists and
/// is a PNG or JPEG file by its name and its first bytes.
fn image(
    written: &Spanned<String>,
    what: &str,
    dir: &Path,
    reach: &Reach,
    diags: &mut Diagnostics,
) -> Option<PathBuf> {
    let path = match reach.resolve(dir, &written.node) {
        Ok(p) => p,
        Err(why) => {
            diags.push(why.diagnostic(what, &written.node, written.span));
            return None;
        }
    };
    let refuse = |code, message: String, label: &str, help: &str| {
        Diagnostic::error(code, written.span, message)
            .label(label)
            .help(help)
    };
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let Some((_, format, signature)) = SIGNATURES.iter().find(|(ext, ..)| *ext == extension) else {
        diags.push(refuse(
            codes::TEXTURE_UNSUPPORTED,
            format!("{what} `{}` is neither a PNG nor a JPEG file", written.node),
            "unsupported image format",
            "convert the image to PNG (or JPEG) and name it `.png` (`.jpg`)",
        ));
        return None;
    };
    let mut head = vec![0; signature.len()];
    let read = std::fs::File::open(&path).and_then(|mut f| f.read_exact(&mut head));
    match read {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound || !path.is_file() => {
            diags.push(refuse(
                codes::TEXTURE_MISSING,
                format!("{what} `{}` does not exist", written.node),
                "no such file",
                "image paths are relative to the .asm file",
            ));
            None
        }
        Ok(()) if head == *signature => Some(path),
        _ => {
            diags.push(refuse(
                codes::TEXTURE_UNSUPPORTED,
                format!("{what} `{}` is not a {format} image", written.node),
                "not the image its name says",
                "re-export the image from an image editor as PNG or JPEG",
            ));
            None
        }
    }
}
