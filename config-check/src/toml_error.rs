//! One-line messages for TOML errors, naming the key path.
//!
//! `toml`'s own error is a multi-line snippet that shows the line but names only the last key
//! ("missing field `lat_deg`"); a process must print one line such as
//! "missing key `site.lat_deg`".
//!
//! ```
//! use ssgc_config::one_line_toml_error;
//!
//! #[derive(serde::Deserialize)]
//! #[allow(dead_code)]
//! struct Site { lat_deg: f64 }
//! #[derive(serde::Deserialize)]
//! #[allow(dead_code)]
//! struct File { site: Site }
//!
//! let text = "[site]\nlon_deg = 30\n";
//! let error = toml::from_str::<File>(text).err().unwrap();
//! assert_eq!(one_line_toml_error(text, &error), "missing key `site.lat_deg`");
//! ```

use std::ops::Range;

/// Condenses a `toml` error (a multi-line snippet without the key) into one line naming the
/// key path, e.g. "missing key `site.lat_deg`". The path is found by matching the error's span
/// against the spans of the parsed document.
pub fn one_line_toml_error(text: &str, error: &toml::de::Error) -> String {
    let message = error
        .message()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    let Some(span) = error.span() else {
        return message;
    };
    let message = plain_expected(&message);
    let (line, column) = line_column(text, span.start);
    let root = match toml::de::DeTable::parse(text) {
        Ok(root) => root,
        // Not valid TOML: the position is what helps.
        Err(_) if message == "duplicate key" => {
            return match duplicate_key_path(text, &span) {
                Some(path) => format!("line {line}, column {column}: duplicate key `{path}`"),
                None => format!("line {line}, column {column}: {message}"),
            };
        }
        Err(_) => return format!("line {line}, column {column}: {message}"),
    };
    let mut nodes = Vec::new();
    collect_nodes(root.get_ref(), "", 0, &mut nodes);

    if let Some(field) = between(&message, "missing field `", "`") {
        let table = nodes
            .iter()
            .filter(|n| n.is_table && n.value_span == span)
            .max_by_key(|n| n.depth);
        let key = match table {
            Some(table) => format!("{}.{field}", table.path),
            None => field.to_string(),
        };
        return format!("missing key `{key}`");
    }
    let Some(path) = path_at(&nodes, &span) else {
        return format!("line {line}, column {column}: {message}");
    };
    if let Some(rest) = message.strip_prefix("unknown field ") {
        let expected = rest.split_once(", ").map(|(_, e)| e).unwrap_or("");
        return format!("unknown key `{path}` ({expected})");
    }
    if let Some(rest) = message.strip_prefix("invalid type: ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return format!("invalid type for `{path}`: expected {expected}, found {found}");
        }
    }
    if let Some(rest) = message.strip_prefix("invalid value: ") {
        return format!("invalid value for `{path}`: {rest}");
    }
    if message.starts_with("unknown variant ") {
        return format!("invalid value for `{path}`: {message}");
    }
    format!("`{path}`: {message}")
}

/// A key or value of the parsed document with its dotted path (`motion.turns[1].at_h`).
struct Node {
    path: String,
    depth: usize,
    key_span: Option<Range<usize>>,
    value_span: Range<usize>,
    is_table: bool,
}

fn collect_nodes(table: &toml::de::DeTable<'_>, prefix: &str, depth: usize, out: &mut Vec<Node>) {
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{prefix}.{}", key.get_ref())
        };
        collect_value(value, path, depth + 1, Some(key.span()), out);
    }
}

fn collect_value(
    value: &toml::Spanned<toml::de::DeValue<'_>>,
    path: String,
    depth: usize,
    key_span: Option<Range<usize>>,
    out: &mut Vec<Node>,
) {
    match value.get_ref() {
        toml::de::DeValue::Table(table) => collect_nodes(table, &path, depth, out),
        toml::de::DeValue::Array(array) => {
            for (i, element) in array.iter().enumerate() {
                collect_value(element, format!("{path}[{i}]"), depth + 1, None, out);
            }
        }
        _ => {}
    }
    out.push(Node {
        path,
        depth,
        key_span,
        value_span: value.span(),
        is_table: value.get_ref().is_table(),
    });
}

/// The key at `span`: its key span, else its value span, else the smallest value enclosing it.
fn path_at(nodes: &[Node], span: &Range<usize>) -> Option<String> {
    let by_key = nodes.iter().find(|n| n.key_span.as_ref() == Some(span));
    let by_value = || {
        nodes
            .iter()
            .filter(|n| n.value_span == *span)
            .max_by_key(|n| n.depth)
    };
    let enclosing = || {
        nodes
            .iter()
            .filter(|n| n.value_span.start <= span.start && span.end <= n.value_span.end)
            .min_by_key(|n| (n.value_span.len(), usize::MAX - n.depth))
    };
    by_key
        .or_else(by_value)
        .or_else(enclosing)
        .map(|n| n.path.clone())
}

/// The full path of the duplicate key at `span`: the key under the last `[table]` header before
/// it (the recoverable parser keeps the first occurrence only, so the span names no node).
fn duplicate_key_path(text: &str, span: &Range<usize>) -> Option<String> {
    let key = text.get(span.clone())?.trim();
    let (root, _) = toml::de::DeTable::parse_recoverable(text);
    let mut nodes = Vec::new();
    collect_nodes(root.get_ref(), "", 0, &mut nodes);
    let header = nodes
        .iter()
        .filter(|n| n.is_table && n.value_span.end <= span.start)
        .filter(|n| text[n.value_span.clone()].starts_with('['))
        .max_by_key(|n| (n.value_span.start, n.depth));
    Some(match header {
        Some(header) => format!("{}.{key}", header.path),
        None => key.to_string(),
    })
}

fn between<'a>(text: &'a str, start: &str, end: &str) -> Option<&'a str> {
    let rest = text.strip_prefix(start)?;
    rest.split_once(end).map(|(inside, _)| inside)
}

/// serde's Rust type name after "expected ", as a TOML user would say it.
fn plain_expected(message: &str) -> String {
    match message.rsplit_once(", expected ") {
        Some((head, expected)) => format!("{head}, expected {}", plain_type(expected)),
        None => message.to_string(),
    }
}

fn plain_type(expected: &str) -> &str {
    match expected {
        "f64" | "f32" => "a number",
        "u8" | "u16" | "u32" | "u64" | "usize" => "a non-negative integer",
        "i8" | "i16" | "i32" | "i64" | "isize" => "an integer",
        "a sequence" => "an array",
        "a map" => "a table",
        other => other,
    }
}

fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.chars().rev().take_while(|&c| c != '\n').count() + 1;
    (line, column)
}
