//! Class names: the ultralytics `names` metadata string and sidecar files.
//!
//! [`parse_class_names`] accepts, and tells apart by their shape:
//!
//! * **Python literals**, what ultralytics (and YOLOv5's `export.py`) write
//!   into the ONNX `metadata_props["names"]`: `str()` of a dict
//!   `{0: 'person', 1: "men's shoe"}` or of a list `['person', 'bicycle']`,
//!   with `'` or `"` quotes and Python's escapes (`\\`, `\'`, `\n`, `\xNN`,
//!   `\uNNNN`, ...).
//! * **JSON**: a list `["a", "b"]` or an object `{"0": "a", "1": "b"}`
//!   (keys are class ids written as strings), JSON escapes included.
//! * **YAML** with a top-level `names:` key, as in an ultralytics dataset
//!   `data.yaml`: a mapping (`0: person`) or a list (`- person`, or the flow
//!   `[person, bicycle]`). A top-level `nc:`, when present, must agree.
//! * **One name per line** (darknet's `coco.names`): anything else. Lines are
//!   trimmed; blank lines are skipped.
//!
//! A mapping's keys must be exactly the class ids `0..n` (in any order); the
//! result is indexed by class id.

use std::collections::BTreeMap;

use super::DetectorError;

/// Parses class names from the ultralytics metadata string or a sidecar file
/// (formats in the [module documentation](self)). Returns the names indexed
/// by class id.
///
/// # Errors
///
/// [`DetectorError::ClassNames`] for empty text, malformed literals, keys
/// that are not the ids `0..n`, a `names:` value that is neither a list nor
/// a mapping, or a disagreeing `nc:`.
pub fn parse_class_names(text: &str) -> Result<Vec<String>, DetectorError> {
    let text = text.trim_start_matches('\u{feff}').trim();
    if text.is_empty() {
        return Err(names_error("the text is empty; expected a list or mapping of class names"));
    }
    if text.starts_with('{') || text.starts_with('[') {
        return match Literal::parse(text) {
            Ok(literal) => names_from_literal(literal),
            // A YAML flow collection with unquoted names (`{0: person}`) is not a
            // Python/JSON literal; YAML reads it. Report the literal parser's
            // error if YAML cannot either, since that is the common format.
            Err(literal_error) => match crate::yaml::from_str::<serde_yaml::Value>(text) {
                Ok(value) => names_from_yaml(&value),
                Err(_) => Err(names_error(&literal_error)),
            },
        };
    }
    if text.lines().any(|line| line.starts_with("names:")) {
        let document: serde_yaml::Value =
            crate::yaml::from_str(text).map_err(|e| names_error(&format!("invalid YAML: {e}")))?;
        let names =
            document.get("names").ok_or_else(|| names_error("the YAML document has no top-level `names` key"))?;
        let parsed = names_from_yaml(names)?;
        if let Some(nc) = document.get("nc") {
            let nc = nc
                .as_u64()
                .ok_or_else(|| names_error(&format!("`nc` is {}; expected a class count", yaml_scalar_text(nc))))?;
            if nc != parsed.len() as u64 {
                return Err(names_error(&format!("`nc` is {nc} but `names` lists {} classes", parsed.len())));
            }
        }
        return Ok(parsed);
    }
    Ok(text.lines().map(str::trim).filter(|line| !line.is_empty()).map(str::to_owned).collect())
}

fn names_error(reason: &str) -> DetectorError {
    DetectorError::ClassNames { reason: reason.to_owned() }
}

/// Orders `(id, name)` pairs by id, checking they are exactly `0..n`.
fn names_from_ids(pairs: Vec<(u64, String)>) -> Result<Vec<String>, DetectorError> {
    let count = pairs.len();
    let mut by_id = BTreeMap::new();
    for (id, name) in pairs {
        if by_id.insert(id, name).is_some() {
            return Err(names_error(&format!("class id {id} appears twice")));
        }
    }
    for (expected, &id) in by_id.keys().enumerate() {
        if id != expected as u64 {
            return Err(names_error(&format!(
                "class ids must be 0..{count} without gaps, but id {expected} is missing (next id is {id})"
            )));
        }
    }
    Ok(by_id.into_values().collect())
}

// ---- Python / JSON literals --------------------------------------------------

/// The subset of Python/JSON literals class names come in.
#[derive(Debug, PartialEq)]
enum Literal {
    List(Vec<Literal>),
    Dict(Vec<(Literal, Literal)>),
    Str(String),
    Int(u64),
}

fn names_from_literal(literal: Literal) -> Result<Vec<String>, DetectorError> {
    match literal {
        Literal::List(items) => items
            .into_iter()
            .enumerate()
            .map(|(i, item)| match item {
                Literal::Str(name) => Ok(name),
                other => Err(names_error(&format!("list item {i} is {}; expected a quoted name", other.kind()))),
            })
            .collect(),
        Literal::Dict(entries) => {
            let pairs = entries
                .into_iter()
                .map(|(key, value)| {
                    let id = match &key {
                        Literal::Int(id) => *id,
                        Literal::Str(s) => s.trim().parse::<u64>().map_err(|_| {
                            names_error(&format!("key {s:?} is not a class id (a non-negative integer)"))
                        })?,
                        other => return Err(names_error(&format!("a key is {}; expected a class id", other.kind()))),
                    };
                    match value {
                        Literal::Str(name) => Ok((id, name)),
                        other => Err(names_error(&format!(
                            "the name of class {id} is {}; expected a quoted name",
                            other.kind()
                        ))),
                    }
                })
                .collect::<Result<Vec<_>, _>>()?;
            names_from_ids(pairs)
        }
        other => Err(names_error(&format!("the text is {}; expected a list or mapping", other.kind()))),
    }
}

impl Literal {
    fn kind(&self) -> &'static str {
        match self {
            Literal::List(_) => "a list",
            Literal::Dict(_) => "a mapping",
            Literal::Str(_) => "a string",
            Literal::Int(_) => "an integer",
        }
    }

    /// Parses the whole of `text` as one literal; the error says what was
    /// expected where.
    fn parse(text: &str) -> Result<Literal, String> {
        let mut parser = Parser { chars: text.char_indices().peekable(), text, depth: 0 };
        let value = parser.value()?;
        parser.skip_space();
        match parser.chars.peek() {
            None => Ok(value),
            Some(&(at, c)) => Err(format!("unexpected {c:?} at byte {at} after the end of the literal")),
        }
    }
}

struct Parser<'a> {
    chars: std::iter::Peekable<std::str::CharIndices<'a>>,
    text: &'a str,
    /// Open `[` / `{` around the current value: bounded, since the parser
    /// recurses and the text comes from a model file.
    depth: usize,
}

/// Deepest nesting a names literal may have (a class list has one or two).
const MAX_LITERAL_DEPTH: usize = 64;

impl Parser<'_> {
    fn skip_space(&mut self) {
        while self.chars.next_if(|&(_, c)| c.is_whitespace()).is_some() {}
    }

    fn position(&mut self) -> usize {
        self.chars.peek().map_or(self.text.len(), |&(at, _)| at)
    }

    fn value(&mut self) -> Result<Literal, String> {
        self.skip_space();
        let at = self.position();
        let opens = matches!(self.chars.peek(), Some((_, '[' | '{')));
        if opens && self.depth >= MAX_LITERAL_DEPTH {
            return Err(format!("nested deeper than {MAX_LITERAL_DEPTH} levels at byte {at}"));
        }
        self.depth += usize::from(opens);
        let value = self.nested_value(at);
        self.depth -= usize::from(opens);
        value
    }

    fn nested_value(&mut self, at: usize) -> Result<Literal, String> {
        match self.chars.peek().map(|&(_, c)| c) {
            None => Err("unexpected end of text; expected a value".to_owned()),
            Some('[') => {
                self.chars.next();
                let mut items = Vec::new();
                self.sequence(']', |p| {
                    items.push(p.value()?);
                    Ok(())
                })?;
                Ok(Literal::List(items))
            }
            Some('{') => {
                self.chars.next();
                let mut entries = Vec::new();
                self.sequence('}', |p| {
                    let key = p.value()?;
                    p.skip_space();
                    match p.chars.next() {
                        Some((_, ':')) => {}
                        Some((at, c)) => return Err(format!("expected `:` after a key at byte {at}, found {c:?}")),
                        None => return Err("unexpected end of text; expected `:` after a key".to_owned()),
                    }
                    entries.push((key, p.value()?));
                    Ok(())
                })?;
                Ok(Literal::Dict(entries))
            }
            Some(quote @ ('\'' | '"')) => {
                self.chars.next();
                self.string(quote, at).map(Literal::Str)
            }
            Some(c) if c.is_ascii_digit() => {
                let mut digits = String::new();
                while let Some((_, d)) = self.chars.next_if(|&(_, d)| d.is_ascii_digit() || d == '_') {
                    if d != '_' {
                        digits.push(d);
                    }
                }
                digits.parse().map(Literal::Int).map_err(|_| format!("integer at byte {at} is too large"))
            }
            Some(c) => Err(format!("unexpected {c:?} at byte {at}; expected a quoted name, a number, `[` or `{{`")),
        }
    }

    /// Comma-separated items up to `close` (a trailing comma is allowed).
    fn sequence(&mut self, close: char, mut item: impl FnMut(&mut Self) -> Result<(), String>) -> Result<(), String> {
        loop {
            self.skip_space();
            if self.chars.next_if(|&(_, c)| c == close).is_some() {
                return Ok(());
            }
            item(self)?;
            self.skip_space();
            match self.chars.next() {
                Some((_, ',')) => {}
                Some((_, c)) if c == close => return Ok(()),
                Some((at, c)) => return Err(format!("expected `,` or `{close}` at byte {at}, found {c:?}")),
                None => return Err(format!("unexpected end of text; expected `,` or `{close}`")),
            }
        }
    }

    /// A string after its opening `quote` (at byte `start`), with Python's
    /// and JSON's backslash escapes.
    fn string(&mut self, quote: char, start: usize) -> Result<String, String> {
        let mut out = String::new();
        loop {
            let Some((_, c)) = self.chars.next() else {
                return Err(format!("string starting at byte {start} is not closed"));
            };
            if c == quote {
                return Ok(out);
            }
            if c != '\\' {
                out.push(c);
                continue;
            }
            let Some((at, e)) = self.chars.next() else {
                return Err(format!("string starting at byte {start} is not closed"));
            };
            match e {
                '\\' | '\'' | '"' | '/' => out.push(e),
                'n' => out.push('\n'),
                't' => out.push('\t'),
                'r' => out.push('\r'),
                'b' => out.push('\u{8}'),
                'f' => out.push('\u{c}'),
                'a' => out.push('\u{7}'),
                'v' => out.push('\u{b}'),
                '0' => out.push('\0'),
                'x' | 'u' | 'U' => {
                    let digits = match e {
                        'x' => 2,
                        'u' => 4,
                        _ => 8,
                    };
                    let mut code = self.hex(digits, at)?;
                    // JSON writes characters beyond the BMP as surrogate pairs.
                    if (0xd800..0xdc00).contains(&code) {
                        let low = self.low_surrogate();
                        if let Some(low) = low {
                            code = 0x10000 + ((code - 0xd800) << 10) + (low - 0xdc00);
                        }
                    }
                    out.push(
                        char::from_u32(code)
                            .ok_or_else(|| format!("escape at byte {at} is not a valid character (U+{code:X})"))?,
                    );
                }
                // Python keeps unknown escapes verbatim.
                other => {
                    out.push('\\');
                    out.push(other);
                }
            }
        }
    }

    fn hex(&mut self, digits: usize, at: usize) -> Result<u32, String> {
        let mut code = 0u32;
        for _ in 0..digits {
            let d = self
                .chars
                .next()
                .and_then(|(_, c)| c.to_digit(16))
                .ok_or_else(|| format!("escape at byte {at} needs {digits} hex digits"))?;
            code = code * 16 + d;
        }
        Ok(code)
    }

    /// A following `\uDC00`-`\uDFFF` escape, consumed only if it is one.
    fn low_surrogate(&mut self) -> Option<u32> {
        let mut look = self.chars.clone();
        if look.next()?.1 != '\\' || look.next()?.1 != 'u' {
            return None;
        }
        let mut code = 0;
        for _ in 0..4 {
            code = code * 16 + look.next()?.1.to_digit(16)?;
        }
        if (0xdc00..0xe000).contains(&code) {
            self.chars = look;
            Some(code)
        } else {
            None
        }
    }
}

// ---- YAML ----------------------------------------------------------------------

fn yaml_scalar_text(value: &serde_yaml::Value) -> String {
    match value {
        serde_yaml::Value::String(s) => s.clone(),
        serde_yaml::Value::Number(n) => n.to_string(),
        serde_yaml::Value::Bool(b) => b.to_string(),
        serde_yaml::Value::Null => "null".to_owned(),
        serde_yaml::Value::Sequence(_) => "a list".to_owned(),
        serde_yaml::Value::Mapping(_) => "a mapping".to_owned(),
        serde_yaml::Value::Tagged(t) => yaml_scalar_text(&t.value),
    }
}

/// A YAML scalar as a class name (`- 1` or `- true` are names too).
fn yaml_name(value: &serde_yaml::Value, what: &str) -> Result<String, DetectorError> {
    match value {
        serde_yaml::Value::String(s) => Ok(s.clone()),
        serde_yaml::Value::Number(n) => Ok(n.to_string()),
        serde_yaml::Value::Bool(b) => Ok(b.to_string()),
        other => Err(names_error(&format!("{what} is {}; expected a name", yaml_scalar_text(other)))),
    }
}

fn names_from_yaml(value: &serde_yaml::Value) -> Result<Vec<String>, DetectorError> {
    match value {
        serde_yaml::Value::Sequence(items) => {
            items.iter().enumerate().map(|(i, item)| yaml_name(item, &format!("list item {i}"))).collect()
        }
        serde_yaml::Value::Mapping(map) => {
            let pairs = map
                .iter()
                .map(|(key, value)| {
                    let id = match key {
                        serde_yaml::Value::Number(n) => n.as_u64(),
                        serde_yaml::Value::String(s) => s.trim().parse().ok(),
                        _ => None,
                    }
                    .ok_or_else(|| {
                        names_error(&format!(
                            "key {} is not a class id (a non-negative integer)",
                            yaml_scalar_text(key)
                        ))
                    })?;
                    Ok((id, yaml_name(value, &format!("the name of class {id}"))?))
                })
                .collect::<Result<Vec<_>, DetectorError>>()?;
            names_from_ids(pairs)
        }
        serde_yaml::Value::Tagged(tagged) => names_from_yaml(&tagged.value),
        other => Err(names_error(&format!(
            "`names` is {}; expected a list or a mapping of class ids to names",
            yaml_scalar_text(other)
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(text: &str) -> Vec<String> {
        parse_class_names(text).unwrap_or_else(|e| panic!("{text:?}: {e}"))
    }

    fn reason(text: &str) -> String {
        match parse_class_names(text) {
            Err(DetectorError::ClassNames { reason }) => reason,
            other => panic!("{text:?}: expected a ClassNames error, got {other:?}"),
        }
    }

    /// Issue 19: a model's `names` nested 100 000 deep is an error, not a
    /// stack overflow (the literal parser recurses; YAML is guarded too).
    #[test]
    fn deep_nesting_is_an_error_not_a_crash() {
        for open in ["[", "{0: "] {
            let deep = open.repeat(100_000);
            let e = reason(&deep);
            assert!(e.contains("nested deeper than 64 levels") || e.contains("deeper than 64"), "{e}");
        }
    }

    #[test]
    fn ultralytics_dict_repr() {
        assert_eq!(names("{0: 'plastic', 1: 'glass'}"), ["plastic", "glass"]);
        // Python switches to double quotes when the name has a single quote.
        assert_eq!(names(r#"{0: "men's shoe", 1: 'b'}"#), ["men's shoe", "b"]);
        assert_eq!(names(r#"{0: 'it\'s "x"', 1: 'back\\slash'}"#), [r#"it's "x""#, r"back\slash"]);
        assert_eq!(names(r"{0: 'caf\xe9', 1: '\u00fc\U0001f600'}"), ["café", "ü😀"]);
        // Keys out of order, trailing comma, newlines.
        assert_eq!(names("{\n 1: 'b',\n 0: 'a',\n}"), ["a", "b"]);
    }

    #[test]
    fn python_and_json_lists() {
        assert_eq!(names("['person', 'bicycle']"), ["person", "bicycle"]);
        assert_eq!(names(r#"["a", "b\"c", "\ud83d\ude00"]"#), ["a", "b\"c", "😀"]);
        assert_eq!(names("[]"), Vec::<String>::new());
    }

    #[test]
    fn json_object_with_string_keys() {
        assert_eq!(names(r#"{"0": "a", "2": "c", "1": "b"}"#), ["a", "b", "c"]);
    }

    #[test]
    fn yaml_data_files() {
        let mapping = "path: ../datasets/pool\ntrain: images/train\nnc: 2\nnames:\n  0: rov\n  1: buoy  # a comment\n";
        assert_eq!(names(mapping), ["rov", "buoy"]);
        assert_eq!(names("names:\n  - rov\n  - 'buoy'\n  - 3\n"), ["rov", "buoy", "3"]);
        assert_eq!(names("names: [rov, buoy]\n"), ["rov", "buoy"]);
        // YAML flow mapping with unquoted names, outside a document.
        assert_eq!(names("{0: rov, 1: buoy}"), ["rov", "buoy"]);
    }

    #[test]
    fn one_name_per_line() {
        assert_eq!(names("person\r\nbicycle\n\ntraffic light\n"), ["person", "bicycle", "traffic light"]);
        assert_eq!(names("\u{feff}solo"), ["solo"]);
    }

    #[test]
    fn errors_say_what_is_wrong() {
        assert!(reason("").contains("empty"));
        assert!(reason("{0: 'a', 2: 'c'}").contains("id 1 is missing"));
        assert!(reason("{0: 'a', 0: 'b'}").contains("appears twice"));
        assert!(reason("{0: 'a', 1: 'b'").contains("`,` or `}`"));
        assert!(reason("{0: 'a}").contains("not closed"));
        assert!(reason("['a', 3]").contains("list item 1 is an integer"));
        assert!(reason("nc: 3\nnames: [a, b]\n").contains("`nc` is 3"));
        assert!(reason("names: 7\n").contains("expected a list or a mapping"));
        assert!(reason("{'x': 'a'}").contains("not a class id"));
    }

    #[test]
    fn literal_parser_rejects_trailing_text() {
        assert!(Literal::parse("['a'] x").unwrap_err().contains("after the end"));
    }
}
