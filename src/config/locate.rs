//! Finds where a key path sits in RON text, so that an error found after
//! parsing (a value out of range) can still name its line and column.
//!
//! This is a small tokenizer and a walk over nested groups, not a parser:
//! it trusts that the text already parsed, and when it cannot follow the
//! path to the end it returns the deepest place it reached.

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    /// A struct field.
    Key(String),
    /// A list or tuple element.
    Index(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Ident,
    Open(u8),
    Close(u8),
    Colon,
    Comma,
    Literal,
}

#[derive(Debug, Clone)]
struct Token<'a> {
    kind: Kind,
    text: &'a str,
    line: usize,
    col: usize,
}

/// Splits RON text into tokens; comments and white space are dropped.
fn tokenize(src: &str) -> Vec<Token<'_>> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let (mut i, mut line, mut line_start) = (0usize, 1usize, 0usize);
    let col_of = |start: usize, line_start: usize| src[line_start..start].chars().count() + 1;
    while i < bytes.len() {
        let c = bytes[i];
        let start = i;
        match c {
            b'\n' => {
                i += 1;
                line += 1;
                line_start = i;
                continue;
            }
            c if c.is_ascii_whitespace() => {
                i += 1;
                continue;
            }
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                let mut depth = 0usize;
                while i < bytes.len() {
                    if bytes[i] == b'/' && bytes.get(i + 1) == Some(&b'*') {
                        depth += 1;
                        i += 2;
                    } else if bytes[i] == b'*' && bytes.get(i + 1) == Some(&b'/') {
                        depth -= 1;
                        i += 2;
                        if depth == 0 {
                            break;
                        }
                    } else {
                        if bytes[i] == b'\n' {
                            line += 1;
                            line_start = i + 1;
                        }
                        i += 1;
                    }
                }
                continue;
            }
            _ => {}
        }
        let (tok_line, tok_col) = (line, col_of(start, line_start));
        let kind = match c {
            b'(' | b'[' | b'{' => {
                i += 1;
                Kind::Open(c)
            }
            b')' | b']' | b'}' => {
                i += 1;
                Kind::Close(c)
            }
            b':' => {
                i += 1;
                Kind::Colon
            }
            b',' => {
                i += 1;
                Kind::Comma
            }
            b'r' | b'b' if raw_string_len(&bytes[i..]).is_some() => {
                let len = raw_string_len(&bytes[i..]).unwrap_or(1);
                for &b in &bytes[i..i + len] {
                    if b == b'\n' {
                        line += 1;
                    }
                }
                if let Some(nl) = bytes[i..i + len].iter().rposition(|&b| b == b'\n') {
                    line_start = i + nl + 1;
                }
                i += len;
                Kind::Literal
            }
            b'"' | b'\'' => {
                i += 1;
                while i < bytes.len() && bytes[i] != c {
                    if bytes[i] == b'\\' {
                        i += 1;
                    } else if bytes[i] == b'\n' {
                        line += 1;
                        line_start = i + 1;
                    }
                    i += 1;
                }
                i = (i + 1).min(bytes.len());
                Kind::Literal
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                while i < bytes.len()
                    && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_' || bytes[i] == b'#')
                {
                    i += 1;
                }
                Kind::Ident
            }
            _ => {
                // Numbers and anything else: up to the next delimiter.
                i += 1;
                while i < bytes.len()
                    && !bytes[i].is_ascii_whitespace()
                    && !b"()[]{}:,".contains(&bytes[i])
                {
                    i += 1;
                }
                Kind::Literal
            }
        };
        let text = src.get(start..i).unwrap_or("");
        out.push(Token {
            kind,
            text,
            line: tok_line,
            col: tok_col,
        });
    }
    out
}

/// Length of the raw or byte string (`r#"…"#`, `br"…"`, `b"…"`) at the
/// start of `s`, if one starts there.
fn raw_string_len(s: &[u8]) -> Option<usize> {
    let mut i = 0;
    if s.first() == Some(&b'b') {
        i += 1;
    }
    let raw = s.get(i) == Some(&b'r');
    if raw {
        i += 1;
    } else if i == 0 {
        return None;
    }
    let hashes = s[i..].iter().take_while(|&&b| b == b'#').count();
    if !raw && hashes > 0 {
        return None;
    }
    i += hashes;
    if s.get(i) != Some(&b'"') {
        return None;
    }
    i += 1;
    if !raw {
        // b"…": escapes as in a plain string.
        while i < s.len() && s[i] != b'"' {
            i += if s[i] == b'\\' { 2 } else { 1 };
        }
        return Some((i + 1).min(s.len()));
    }
    while i < s.len() {
        if s[i] == b'"'
            && s[i + 1..]
                .iter()
                .take(hashes)
                .filter(|&&b| b == b'#')
                .count()
                == hashes
        {
            return Some(i + 1 + hashes);
        }
        i += 1;
    }
    Some(s.len())
}

struct Walker<'a> {
    toks: Vec<Token<'a>>,
}

impl Walker<'_> {
    fn kind(&self, i: usize) -> Option<Kind> {
        self.toks.get(i).map(|t| t.kind)
    }

    /// Index just past the value starting at `i`.
    fn skip_value(&self, i: usize) -> usize {
        let mut j = i;
        if self.kind(j) == Some(Kind::Ident) && matches!(self.kind(j + 1), Some(Kind::Open(_))) {
            j += 1;
        }
        match self.kind(j) {
            Some(Kind::Open(_)) => {
                let mut depth = 0usize;
                while let Some(k) = self.kind(j) {
                    match k {
                        Kind::Open(_) => depth += 1,
                        Kind::Close(_) => {
                            depth -= 1;
                            if depth == 0 {
                                return j + 1;
                            }
                        }
                        _ => {}
                    }
                    j += 1;
                }
                j
            }
            Some(_) => j + 1,
            None => j,
        }
    }

    /// The group (index of its opening token) that the value at `i` opens,
    /// if it is `Name(..)`, `(..)`, `[..]` or `{..}`.
    fn group_of(&self, i: usize) -> Option<usize> {
        match self.kind(i)? {
            Kind::Open(_) => Some(i),
            Kind::Ident if matches!(self.kind(i + 1), Some(Kind::Open(_))) => Some(i + 1),
            _ => None,
        }
    }

    /// The elements of the group opened at `open`: for each, the index of
    /// its key (if `key: value`) and of its value.
    fn elements(&self, open: usize) -> Vec<(Option<usize>, usize)> {
        let mut out = Vec::new();
        let mut j = open + 1;
        while let Some(k) = self.kind(j) {
            if matches!(k, Kind::Close(_)) {
                break;
            }
            if k == Kind::Comma {
                j += 1;
                continue;
            }
            // Struct fields (`name:`) and map keys (`"liver":`, `1:`).
            let keyed =
                matches!(k, Kind::Ident | Kind::Literal) && self.kind(j + 1) == Some(Kind::Colon);
            let (key, value) = if keyed { (Some(j), j + 2) } else { (None, j) };
            out.push((key, value));
            let next = self.skip_value(value);
            j = next.max(j + 1);
        }
        out
    }

    /// Follows one step from the value at `value`; returns the token to
    /// report and the value to continue from.
    fn step(&self, value: usize, seg: &Seg) -> Option<(usize, usize)> {
        let open = self.group_of(value)?;
        let elems = self.elements(open);
        let found = match seg {
            Seg::Key(name) => elems
                .iter()
                .find(|(k, _)| k.is_some_and(|k| key_text(self.toks[k].text) == name))
                .map(|&(k, v)| (k.unwrap_or(v), v)),
            Seg::Index(n) => {
                let positional: Vec<_> = elems.iter().filter(|(k, _)| k.is_none()).collect();
                let wrapper = self.toks[open].text != "["
                    && positional.len() == 1
                    && self.group_of(positional[0].1).is_some();
                if wrapper {
                    None // `Some([..])`: the list is inside; see below.
                } else {
                    positional.get(*n).map(|&&(_, v)| (v, v))
                }
            }
        };
        if found.is_some() {
            return found;
        }
        // Look through newtype wrappers such as `Add(Box(..))` or `Some(..)`.
        match elems.as_slice() {
            [(None, inner)] if self.group_of(*inner).is_some() => self.step(*inner, seg),
            _ => None,
        }
    }
}

/// A key as a path names it: a quoted map key without its quotes.
fn key_text(t: &str) -> &str {
    t.strip_prefix('"')
        .and_then(|t| t.strip_suffix('"'))
        .unwrap_or(t)
}

/// Line and column (1-based) of the key path `path` in `src`: the key
/// token of the last field, or the start of the last element. When the
/// path cannot be followed to its end, the deepest place reached; `(1, 1)`
/// if not even the top-level value is found.
pub fn locate(src: &str, path: &[Seg]) -> (usize, usize) {
    let w = Walker {
        toks: tokenize(src),
    };
    if w.toks.is_empty() {
        return (1, 1);
    }
    let mut report = 0usize;
    let mut value = 0usize;
    for seg in path {
        match w.step(value, seg) {
            Some((r, v)) => {
                report = r;
                value = v;
            }
            None => break,
        }
    }
    let t = &w.toks[report];
    (t.line, t.col)
}

/// Formats a key path the way error messages show it: `a.b[2].c`.
pub fn display(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(k: &str) -> Seg {
        Seg::Key(k.into())
    }

    const SRC: &str = r#"// a scene
Scene(
    name: "x",
    volume: (
        dims: (4, 5, 6),
        /* nested /* comment */ */
        shapes: [
            Add(Box(min: (0, 0, 0), max: (1, 1, 1))),
            Subtract(Sphere(center: (1, 1, 1), radius: -2.0)),
        ],
    ),
    layout: (max_level: Some(9)),
)"#;

    #[test]
    fn finds_nested_keys_through_wrappers() {
        assert_eq!(locate(SRC, &[key("name")]), (3, 5));
        assert_eq!(locate(SRC, &[key("volume"), key("dims")]), (5, 9));
        assert_eq!(
            locate(SRC, &[key("volume"), key("dims"), Seg::Index(2)]),
            (5, 22)
        );
        let radius = [key("volume"), key("shapes"), Seg::Index(1), key("radius")];
        assert_eq!(locate(SRC, &radius), (9, 48));
        assert_eq!(locate(SRC, &[key("layout"), key("max_level")]), (12, 14));
    }

    #[test]
    fn stops_at_the_deepest_place_it_reaches() {
        let missing = [key("volume"), key("shapes"), Seg::Index(7)];
        assert_eq!(locate(SRC, &missing), (7, 9));
        assert_eq!(locate("", &missing), (1, 1));
    }

    #[test]
    fn raw_strings_with_quotes_are_one_token() {
        let src = "Scene(\n  name: r#\"5\" tall\"#,\n  volume: (dims: (16, 0, 16)),\n)";
        let p = [key("volume"), key("dims"), Seg::Index(1)];
        assert_eq!(locate(src, &p), (3, 23));
        assert_eq!(raw_string_len(b"r#\"a\"b\"# rest"), Some(8));
        assert_eq!(raw_string_len(b"rest"), None);
        assert_eq!(raw_string_len(b"b\"x\\\"y\" z"), Some(7));
    }

    #[test]
    fn displays_paths() {
        let p = [key("volume"), key("shapes"), Seg::Index(1), key("radius")];
        assert_eq!(display(&p), "volume.shapes[1].radius");
    }
}
