//! Where a field sits in the TOML text: line and column for error messages.

/// 1-based line and column of byte offset `at` in `text`.
pub(super) fn line_col(text: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |s| s.chars().count()) + 1;
    (line, col)
}

/// Finds the line and column of a field given by its dotted path (`robot.start_m`,
/// `obstacle[2].height_m`) in world text written with ordinary tables and `[[obstacle]]` arrays.
/// Returns `None` where the field is not written in the file (a default) or cannot be found.
pub fn locate_field(text: &str, path: &str) -> Option<(usize, usize)> {
    let mut table = String::new();
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    for (n, raw) in text.lines().enumerate() {
        let line = raw.trim_start();
        let indent = raw.len() - line.len();
        if let Some(rest) = line.strip_prefix("[[") {
            let name = rest.split("]]").next()?.trim().to_string();
            let i = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{i}]");
            *i += 1;
            if table == path {
                return Some((n + 1, indent + 1));
            }
            continue;
        }
        if let Some(rest) = line.strip_prefix('[') {
            table = rest.split(']').next()?.trim().to_string();
            if table == path {
                return Some((n + 1, indent + 1));
            }
            continue;
        }
        if let Some(eq) = line.find('=') {
            let key = line[..eq].trim().trim_matches('"');
            if key.is_empty() || key.starts_with('#') {
                continue;
            }
            let full = if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            };
            if full == path {
                return Some((n + 1, indent + 1));
            }
        }
    }
    None
}

/// The dotted path of the key or table written on 1-based `line` (the inverse of
/// [`locate_field`]), e.g. `robot.mass_kg` or `obstacle[1]`.
pub fn field_at_line(text: &str, line: usize) -> Option<String> {
    let mut table = String::new();
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    for (n, raw) in text.lines().enumerate() {
        let l = raw.trim_start();
        let here = n + 1 == line;
        if let Some(rest) = l.strip_prefix("[[") {
            let name = rest.split("]]").next()?.trim().to_string();
            let i = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{i}]");
            *i += 1;
        } else if let Some(rest) = l.strip_prefix('[') {
            table = rest.split(']').next()?.trim().to_string();
        } else if here {
            let key = l.split('=').next()?.trim().trim_matches('"');
            if key.is_empty() || key.starts_with('#') {
                return (!table.is_empty()).then(|| table.clone());
            }
            return Some(if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            });
        }
        if here {
            return (!table.is_empty()).then(|| table.clone());
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_nested_and_array_fields() {
        let text = "name = \"x\"\n[robot]\n  start_m = [1, 2]\n[[obstacle]]\nheight_m = 1\n[[obstacle]]\n height_m = 2\n";
        assert_eq!(locate_field(text, "name"), Some((1, 1)));
        assert_eq!(locate_field(text, "robot.start_m"), Some((3, 3)));
        assert_eq!(locate_field(text, "obstacle[1].height_m"), Some((7, 2)));
        assert_eq!(locate_field(text, "obstacle[2].height_m"), None);
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
    }
}
