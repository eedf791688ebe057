//! Dotted-path navigation in RON source text: locates fields for error messages and applies
//! `--set PATH=VALUE` overrides while keeping every other byte (and so every line number) intact.
//!
//! Paths name struct fields by their names and list or tuple items by their 0-based index:
//! `integrator.mass_scaling`, `phases.1.pressure`, `powder.radius.min`.

/// Byte offset just past whitespace and comments starting at `i`.
fn skip_trivia(s: &[u8], mut i: usize) -> usize {
    loop {
        while i < s.len() && s[i].is_ascii_whitespace() {
            i += 1;
        }
        if s[i..].starts_with(b"//") {
            while i < s.len() && s[i] != b'\n' {
                i += 1;
            }
        } else if s[i..].starts_with(b"/*") {
            i += 2;
            while i < s.len() && !s[i..].starts_with(b"*/") {
                i += 1;
            }
            i = (i + 2).min(s.len());
        } else {
            return i;
        }
    }
}

/// Offset just past the string literal starting at `i` (which is `"`).
fn skip_string(s: &[u8], mut i: usize) -> usize {
    i += 1;
    while i < s.len() {
        match s[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    s.len()
}

/// `value` on one line: its comments and runs of whitespace each made one space (strings kept
/// as they are), so that text copied into another line leaves every line number intact.
fn one_line(value: &str) -> String {
    let s = value.as_bytes();
    let mut out = Vec::with_capacity(s.len());
    let mut i = 0;
    while i < s.len() {
        if s[i] == b'"' {
            let j = skip_string(s, i);
            out.extend_from_slice(&s[i..j]);
            i = j;
        } else if s[i].is_ascii_whitespace()
            || s[i..].starts_with(b"//")
            || s[i..].starts_with(b"/*")
        {
            i = skip_trivia(s, i);
            out.push(b' ');
        } else {
            out.push(s[i]);
            i += 1;
        }
    }
    // only whole UTF-8 sequences were copied (the cuts are at ASCII bytes)
    String::from_utf8_lossy(&out).trim().to_string()
}

/// End (exclusive) of the value starting at `i`: stops at a `,` or closing bracket at depth 0.
fn value_end(s: &[u8], mut i: usize) -> usize {
    let mut depth = 0usize;
    let mut last_non_trivia = i;
    while i < s.len() {
        let j = skip_trivia(s, i);
        if j != i {
            i = j;
            continue;
        }
        match s[i] {
            b'"' => {
                i = skip_string(s, i);
                last_non_trivia = i;
                continue;
            }
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => {
                if depth == 0 {
                    return last_non_trivia;
                }
                depth -= 1;
            }
            b',' if depth == 0 => return last_non_trivia,
            _ => {}
        }
        i += 1;
        last_non_trivia = i;
    }
    last_non_trivia
}

/// Whether `v` is one whole value: its brackets close in order (outside strings and comments),
/// its strings end, no `,` at the top ends it early, and no `//` comment runs past it. An
/// override that is not would take the rest of the pipeline into its brackets (or its comment),
/// and the error would then name another field.
fn one_value(v: &str) -> bool {
    let s = v.as_bytes();
    let mut open = Vec::new();
    let mut i = 0;
    while i < s.len() {
        let j = skip_trivia(s, i);
        if j != i {
            if s[i..j].windows(2).any(|w| w == b"//") {
                return false;
            }
            i = j;
            continue;
        }
        match s[i] {
            b'"' => {
                let end = skip_string(s, i);
                if end == s.len() && (end < i + 2 || s[end - 1] != b'"') {
                    return false;
                }
                i = end;
                continue;
            }
            b'(' => open.push(b')'),
            b'[' => open.push(b']'),
            b'{' => open.push(b'}'),
            c @ (b')' | b']' | b'}') if open.pop() != Some(c) => return false,
            b',' if open.is_empty() => return false,
            _ => {}
        }
        i += 1;
    }
    open.is_empty()
}

/// Given a value starting at `i`, the offset just past its opening bracket, and the bracket.
fn open_bracket(s: &[u8], i: usize) -> Option<(usize, u8)> {
    let mut j = skip_trivia(s, i);
    while j < s.len() && (s[j].is_ascii_alphanumeric() || s[j] == b'_') {
        j += 1;
    }
    j = skip_trivia(s, j);
    match s.get(j) {
        Some(&b) if b == b'(' || b == b'[' => Some((j + 1, b)),
        _ => None,
    }
}

/// The items (start, end) directly inside the bracket opened just before `i`.
fn items(s: &[u8], mut i: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    loop {
        i = skip_trivia(s, i);
        if i >= s.len() || matches!(s[i], b')' | b']') {
            return out;
        }
        let end = value_end(s, i);
        out.push((i, end));
        i = skip_trivia(s, end);
        if i < s.len() && s[i] == b',' {
            i += 1;
        } else {
            return out;
        }
    }
}

/// If item `(a, b)` is `ident: value`, the identifier and the value's start.
fn field_of(s: &[u8], a: usize, b: usize) -> Option<(&str, usize)> {
    let mut j = a;
    while j < b && (s[j].is_ascii_alphanumeric() || s[j] == b'_') {
        j += 1;
    }
    if j == a {
        return None;
    }
    let k = skip_trivia(s, j);
    if k < b && s[k] == b':' {
        let name = std::str::from_utf8(&s[a..j]).ok()?;
        Some((name, skip_trivia(s, k + 1)))
    } else {
        None
    }
}

/// Where the walk along a path ended.
enum Walk {
    /// The value of the whole path: (start, end).
    Found(usize, usize),
    /// The last component is a missing field of the struct opened just before this offset;
    /// the second number is the offset of the deepest part found.
    MissingField(usize, usize),
    /// Not found; offset of the deepest part found.
    Lost(usize),
}

fn walk(source: &str, path: &str) -> Walk {
    let s = source.as_bytes();
    let start = skip_trivia(s, 0);
    let mut cur = (start, value_end(s, start));
    let parts: Vec<&str> = path.split('.').filter(|p| !p.is_empty()).collect();
    for (n, part) in parts.iter().enumerate() {
        let Some((inside, _)) = open_bracket(s, cur.0) else {
            return Walk::Lost(cur.0);
        };
        let list = items(s, inside);
        if let Ok(k) = part.parse::<usize>() {
            match list.get(k) {
                Some(&it) => cur = it,
                None => return Walk::Lost(cur.0),
            }
            continue;
        }
        let found = list.iter().find_map(|&(a, b)| {
            field_of(s, a, b)
                .filter(|(name, _)| name == part)
                .map(|(_, v)| (v, value_end(s, v)))
        });
        match found {
            Some(v) => cur = v,
            None => {
                // a newtype enum variant `Compaction(duration: …)` holds its fields directly;
                // a single item without a field name may wrap them (`Die(diameter: …)` is direct)
                return if n + 1 == parts.len() {
                    Walk::MissingField(inside, cur.0)
                } else {
                    Walk::Lost(cur.0)
                };
            }
        }
    }
    Walk::Found(cur.0, cur.1)
}

/// Byte offset of the value at `path`, or of the deepest part of the path that exists.
pub fn find_path(source: &str, path: &str) -> Option<usize> {
    match walk(source, path) {
        Walk::Found(a, _) => Some(a),
        Walk::MissingField(_, deepest) | Walk::Lost(deepest) => Some(deepest),
    }
}

/// The RON text of the value at `path`, if the source states it.
pub fn value_at<'a>(source: &'a str, path: &str) -> Option<&'a str> {
    match walk(source, path) {
        Walk::Found(a, b) => Some(&source[a..b]),
        _ => None,
    }
}

/// Apply one `PATH=VALUE` override. VALUE is RON text; a bare word replacing a string
/// is quoted for convenience. A missing field of an existing struct is inserted.
pub fn apply_override(source: &str, assignment: &str) -> Result<String, String> {
    let (path, value) = assignment
        .split_once('=')
        .ok_or_else(|| "expected PATH=VALUE".to_string())?;
    let path = path.trim();
    let value = value.trim();
    if path.is_empty() {
        return Err("the path before `=` is empty".into());
    }
    if value.is_empty() {
        return Err("the value after `=` is empty".into());
    }
    if !one_value(value) {
        return Err(format!(
            "`{value}` is not one whole value (a bracket or a string is left open or closed \
             twice, a `,` ends it, or a `//` comment runs past it)"
        ));
    }
    match walk(source, path) {
        Walk::Found(a, b) => {
            let old = &source[a..b];
            let new = if old.starts_with('"') && !value.starts_with('"') {
                format!("{value:?}")
            } else {
                value.to_string()
            };
            Ok(format!("{}{}{}", &source[..a], new, &source[b..]))
        }
        Walk::MissingField(inside, _) => {
            let name = path.rsplit('.').next().unwrap_or(path);
            Ok(format!(
                "{}{}: {}, {}",
                &source[..inside],
                name,
                value,
                &source[inside..]
            ))
        }
        Walk::Lost(_) => {
            // the deepest part of the path the pipeline states, and the first that it lacks
            let parts: Vec<&str> = path.split('.').collect();
            let known = (1..parts.len())
                .rev()
                .find(|&k| matches!(walk(source, &parts[..k].join(".")), Walk::Found(..)));
            let top = match walk(source, "integrator") {
                Walk::Found(a, b) => Some(&source[a..b]),
                _ => None,
            };
            match (known, top) {
                // a phase's missing integrator starts as the pipeline's, then takes the field
                (Some(k), Some(top)) if k + 1 < parts.len() && parts[k] == "integrator" => {
                    let lacks = parts[..=k].join(".");
                    let with = apply_override(source, &format!("{lacks}={}", one_line(top)))?;
                    apply_override(&with, assignment)
                }
                (Some(k), _) if k + 1 < parts.len() => {
                    let (have, lacks) = (parts[..k].join("."), parts[..=k].join("."));
                    Err(format!(
                        "`{have}` has no `{}`: give it whole, as `--set {lacks}=…` with its \
                         required fields (e.g. `--set {lacks}=Integrator(time_step: Auto(safety: 0.2), \
                         mass_scaling: 1e11)` for an integrator)",
                        parts[k]
                    ))
                }
                _ => Err(format!("no field `{path}` in the pipeline")),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = "Pipeline(\n  name: \"a\", // c\n  integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1e12),\n  phases: [Filling(method: Pour), Compaction(duration: 60.0, pressure: 3.0e7)],\n)";

    #[test]
    fn override_replaces_a_nested_number() {
        let out = apply_override(SRC, "integrator.mass_scaling=1e11").unwrap();
        assert!(out.contains("mass_scaling: 1e11)"));
        let out = apply_override(SRC, "integrator.time_step.safety=0.5").unwrap();
        assert!(out.contains("Auto(safety: 0.5)"));
    }

    #[test]
    fn override_reaches_list_items_and_inserts_missing_fields() {
        let out = apply_override(SRC, "phases.1.pressure=1e6").unwrap();
        assert!(out.contains("pressure: 1e6)"));
        let out = apply_override(SRC, "phases.1.temperature=500").unwrap();
        assert!(out.contains("Compaction(temperature: 500, duration"));
    }

    #[test]
    fn override_quotes_bare_words_for_strings() {
        let out = apply_override(SRC, "name=b").unwrap();
        assert!(out.contains("name: \"b\""));
    }

    #[test]
    fn an_override_value_left_open_is_refused_instead_of_swallowing_the_next_field() {
        for bad in [
            "[",
            "(1, 2",
            "1, 2",
            ")",
            "[1, 2)",
            "\"open",
            "1e12 // note",
        ] {
            let e = apply_override(SRC, &format!("integrator.mass_scaling={bad}")).unwrap_err();
            assert!(e.contains("not one whole value"), "{bad}: {e}");
        }
        for good in [
            "[1, 2]",
            "Auto(period_fraction: 0.01)",
            "\"a, (b // c\"",
            "1e12 /* a comment, with a comma */",
        ] {
            let out = apply_override(SRC, &format!("integrator.mass_scaling={good}")).unwrap();
            assert!(out.contains(good), "{good}");
        }
    }

    #[test]
    fn a_field_of_a_phases_missing_integrator_starts_from_the_pipelines_integrator() {
        let out = apply_override(SRC, "phases.1.integrator.mass_scaling=1e11").unwrap();
        assert!(
            out.contains(
                "Compaction(integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1e11)"
            ),
            "{out}"
        );
        // the pipeline's own is unchanged
        assert!(
            out.contains(
                "integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1e12),"
            )
        );
        // a commented, multi-line integrator is copied onto the phase's line
        let commented = SRC.replace(
            "Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1e12)",
            "Integrator(\n    // the step\n    time_step: Auto(safety: 0.2), /* S */ mass_scaling: 1e12,\n  )",
        );
        let out = apply_override(&commented, "phases.1.integrator.mass_scaling=1e11").unwrap();
        assert_eq!(out.lines().count(), commented.lines().count(), "{out}");
        assert!(
            out.contains(
                "Compaction(integrator: Integrator( time_step: Auto(safety: 0.2), mass_scaling: 1e11, )"
            ),
            "{out}"
        );
    }

    #[test]
    fn an_override_inside_a_missing_struct_says_to_give_the_struct_whole() {
        let bare = SRC.replace(
            "  integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1e12),\n",
            "",
        );
        let e = apply_override(&bare, "phases.1.integrator.mass_scaling=1e11").unwrap_err();
        assert!(e.contains("`phases.1` has no `integrator`"), "{e}");
        let whole =
            "phases.1.integrator=Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1e11)";
        let out = apply_override(SRC, whole).unwrap();
        assert!(out.contains("Compaction(integrator: Integrator("), "{out}");
    }

    #[test]
    fn override_of_unknown_path_is_an_error() {
        assert!(apply_override(SRC, "nothing.here=1").is_err());
        assert!(apply_override(SRC, "novalue").is_err());
    }

    #[test]
    fn value_at_gives_the_stated_value_and_nothing_for_an_absent_field() {
        assert_eq!(
            value_at(SRC, "integrator.time_step"),
            Some("Auto(safety: 0.2)")
        );
        assert_eq!(value_at(SRC, "phases.1.pressure"), Some("3.0e7"));
        assert_eq!(value_at(SRC, "phases.1.temperature"), None);
    }

    #[test]
    fn find_path_points_at_the_value() {
        let at = find_path(SRC, "phases.1.duration").unwrap();
        assert!(SRC[at..].starts_with("60.0"));
    }
}
