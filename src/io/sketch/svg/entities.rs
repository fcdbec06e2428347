//! Entity declarations checked before roxmltree expands them: no external entities, and the
//! expanded size bounded exactly (billion laughs).

use std::collections::HashMap;

use super::{MAX_ENTITY_DEPTH, shorten};
use crate::io::sketch::SketchError;

/// Rejects entity declarations that would be loaded from elsewhere or expand the document
/// beyond `limit` bytes, computing the expanded size exactly (an upper bound) from the
/// declarations before anything is expanded. roxmltree bounds only the depth and the fan-out
/// of one reference, not how often a large entity is used.
pub(super) fn check_entities(text: &str, limit: u64) -> Result<(), SketchError> {
    if !text.contains("<!ENTITY") {
        return Ok(());
    }
    enum Decl<'a> {
        Internal(&'a str),
        External(String),
    }
    let mut decls: HashMap<&str, Vec<Decl>> = HashMap::new();
    let mut body = text.len();
    for token in xmlparser::Tokenizer::from(text) {
        let token = token.map_err(|e| SketchError::Entity {
            reason: format!("the DOCTYPE cannot be read: {e}"),
        })?;
        match token {
            xmlparser::Token::EntityDeclaration { name, definition, .. } => {
                let decl = match definition {
                    xmlparser::EntityDefinition::EntityValue(value) => {
                        Decl::Internal(value.as_str())
                    }
                    xmlparser::EntityDefinition::ExternalId(xmlparser::ExternalId::System(uri))
                    | xmlparser::EntityDefinition::ExternalId(xmlparser::ExternalId::Public(
                        _,
                        uri,
                    )) => Decl::External(shorten(uri.as_str())),
                };
                decls.entry(name.as_str()).or_default().push(decl);
            }
            xmlparser::Token::DtdEnd { span } | xmlparser::Token::EmptyDtd { span, .. } => {
                body = span.end();
                break;
            }
            xmlparser::Token::ElementStart { span, .. } => {
                body = span.start();
                break;
            }
            _ => {}
        }
    }
    // `&name;` references in `text` (character references and unterminated ones skipped).
    fn references(text: &str) -> impl Iterator<Item = &str> {
        text.match_indices('&').filter_map(|(i, _)| {
            let rest = &text[i + 1..];
            let end = rest.find(|c: char| c == ';' || c == '&' || c == '<' || c.is_whitespace())?;
            (rest.as_bytes()[end] == b';' && end > 0 && !rest.starts_with('#'))
                .then(|| &rest[..end])
        })
    }
    fn size<'a>(
        name: &'a str,
        decls: &HashMap<&'a str, Vec<Decl<'a>>>,
        sizes: &mut HashMap<&'a str, u64>,
        depth: usize,
    ) -> Result<u64, SketchError> {
        if let Some(&s) = sizes.get(name) {
            return Ok(s);
        }
        // Undeclared (predefined like `&lt;`, or unknown: roxmltree rejects those).
        let Some(list) = decls.get(name) else { return Ok(0) };
        if depth > MAX_ENTITY_DEPTH {
            return Err(SketchError::Entity {
                reason: format!(
                    "entity references nest deeper than {MAX_ENTITY_DEPTH} levels at `{name}` (a loop?)"
                ),
            });
        }
        let mut largest = 0u64;
        for decl in list {
            match decl {
                Decl::External(uri) => {
                    return Err(SketchError::Entity {
                        reason: format!(
                            "the SVG uses the external entity `{name}` (\"{uri}\"); external entities are never loaded"
                        ),
                    });
                }
                Decl::Internal(value) => {
                    let mut s = value.len() as u64;
                    for r in references(value) {
                        s = s.saturating_add(size(r, decls, sizes, depth + 1)?);
                    }
                    largest = largest.max(s);
                }
            }
        }
        sizes.insert(name, largest);
        Ok(largest)
    }
    let mut sizes = HashMap::new();
    let mut total = text.len() as u64;
    for r in references(&text[body..]) {
        total = total.saturating_add(size(r, &decls, &mut sizes, 0)?);
        if total > limit {
            return Err(SketchError::Entity {
                reason: format!(
                    "entity references would expand the SVG beyond the limit of {limit} bytes"
                ),
            });
        }
    }
    Ok(())
}
