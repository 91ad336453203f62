//! Where in a scene's text an error is: the line of a dotted key, and the
//! key of the value a TOML type error names.

/// The literal value in a serde "invalid type: string \"x\", expected ..." message.
pub(super) fn offending_value(message: &str) -> Option<String> {
    let rest = message
        .strip_prefix("invalid type: ")
        .or_else(|| message.strip_prefix("invalid value: "))?;
    let described = rest.split(", expected").next()?;
    let (_, value) = described.split_once(' ')?;
    Some(value.trim_matches('`').to_string())
}

/// Whether the TOML value text `written` is `value` or an array holding it
/// as an element.
pub(super) fn holds_value(written: &str, value: &str) -> bool {
    let written = written.trim();
    written == value
        || (written.starts_with('[')
            && written
                .trim_matches(|c| c == '[' || c == ']')
                .split(',')
                .any(|element| element.trim() == value))
}

/// The 1-based line of a dotted key (`table.sub.key`) in TOML text, looking
/// in `[table.sub]` sections, inline tables `sub = { key = ... }` under
/// `[table]`, and dotted keys; falls back to the line of the nearest table.
pub fn line_of(source: &str, path: &str) -> Option<usize> {
    let mut current: Vec<String> = Vec::new();
    let mut table_line = None;
    for (i, raw) in source.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.starts_with('[') {
            current = line
                .trim_matches(|c| c == '[' || c == ']')
                .split('.')
                .map(|s| s.trim().to_string())
                .collect();
            if path.starts_with(&current.join(".")) {
                table_line = Some(i + 1);
            }
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            continue;
        };
        let mut full: Vec<String> = current.clone();
        full.extend(key.trim().split('.').map(|s| s.trim().to_string()));
        let full_path = full.join(".");
        if full_path == path {
            return Some(i + 1);
        }
        // An inline table holding the key: `eos = { type = "adiabatic", gamma = -1 }`.
        if path.starts_with(&format!("{full_path}.")) && value.trim_start().starts_with('{') {
            let rest = &path[full_path.len() + 1..];
            if value.contains(rest.split('.').next_back().unwrap_or(rest)) {
                return Some(i + 1);
            }
        }
    }
    table_line
}
