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

/// The table a `[name]` header opens: `name`, or `arr[i].rest` when `name` is `arr.rest` and
/// `arr` is an array of tables whose last element is `i` (a `[blocker.path]` under the
/// `[[blocker]]` it belongs to).
fn header_table(name: &str, counts: &std::collections::HashMap<String, usize>) -> String {
    if let Some((arr, rest)) = name.split_once('.') {
        if let Some(&n) = counts.get(arr) {
            return format!("{arr}[{}].{rest}", n.saturating_sub(1));
        }
    }
    name.to_string()
}

/// The column (0-based, in characters) of key `sub` inside an inline table `{ … }` on `line`.
fn inline_key(line: &str, sub: &str) -> Option<usize> {
    let open = line.find('{')?;
    let mut at = open;
    while let Some(i) = line[at..].find(sub) {
        let start = at + i;
        let before = line[..start].trim_end().chars().last();
        let after = line[start + sub.len()..].trim_start().chars().next();
        if matches!(before, Some('{') | Some(',')) && after == Some('=') {
            return Some(line[..start].chars().count());
        }
        at = start + sub.len();
    }
    None
}

/// Finds the line and column of a field given by its dotted path (`robot.start_m`,
/// `obstacle[2].height_m`, `blocker[0].path.speed_mps`) in world text written with ordinary
/// tables, `[[obstacle]]` arrays and inline tables (`path = { speed_mps = 1.2 }`).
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
            table = header_table(rest.split(']').next()?.trim(), &counts);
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
            if let Some(sub) = path
                .strip_prefix(full.as_str())
                .and_then(|r| r.strip_prefix('.'))
            {
                let col = inline_key(raw, sub).map_or(indent, |c| c);
                return Some((n + 1, col + 1));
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
    fn locate_finds_inline_and_sub_tables_of_array_elements() {
        let text = "[[blocker]]\nkind = \"a\"\npath = { waypoints_m = [[1, 2]], speed_mps = 3 }\n[[blocker]]\n[blocker.walk]\nseed = 4\n";
        assert_eq!(
            locate_field(text, "blocker[0].path.speed_mps"),
            Some((3, 34))
        );
        assert_eq!(
            locate_field(text, "blocker[0].path.waypoints_m"),
            Some((3, 10))
        );
        assert_eq!(locate_field(text, "blocker[1].walk.seed"), Some((6, 1)));
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
    }
}
