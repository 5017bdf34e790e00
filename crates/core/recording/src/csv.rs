//! CSV as RFC 4180 writes it: fields holding a comma, a quote or a line break
//! (or padded with spaces) are quoted, quotes inside doubled. One writer and one reader, so that what
//! rovmap exports (a class named `plastic, soft`) reads back as it was.

use std::borrow::Cow;

/// One field, quoted when it must be.
pub fn field(text: &str) -> Cow<'_, str> {
    // Leading or trailing spaces too: the reader trims unquoted fields.
    if text.contains([',', '"', '\n', '\r']) || text.trim() != text {
        Cow::Owned(format!("\"{}\"", text.replace('"', "\"\"")))
    } else {
        Cow::Borrowed(text)
    }
}

/// One CSV record: the 1-based line it starts on, and its fields.
pub type Record = (usize, Vec<String>);

/// A CSV syntax error: the 1-based line, and what is wrong.
pub type SyntaxError = (usize, String);

/// The records of `text` with the 1-based line each starts on. Fields are
/// trimmed unless quoted; blank lines and lines starting with `#` are
/// skipped. An unterminated quote is an error naming its line.
pub fn records(text: &str) -> Result<Vec<Record>, SyntaxError> {
    let mut out = Vec::new();
    let mut chars = text.chars().peekable();
    let mut line = 1;
    while chars.peek().is_some() {
        let start = line;
        if matches!(chars.peek(), Some('#')) {
            for c in chars.by_ref() {
                if c == '\n' {
                    line += 1;
                    break;
                }
            }
            continue;
        }
        let mut fields = Vec::new();
        let mut current = String::new();
        let mut quoted = false;
        loop {
            match chars.next() {
                None => break,
                Some('"') if current.trim().is_empty() && !quoted => {
                    quoted = true;
                    current.clear();
                    loop {
                        match chars.next() {
                            None => return Err((start, "a quoted field is not closed".into())),
                            Some('"') if chars.peek() == Some(&'"') => {
                                chars.next();
                                current.push('"');
                            }
                            Some('"') => break,
                            Some(c) => {
                                if c == '\n' {
                                    line += 1;
                                }
                                current.push(c);
                            }
                        }
                    }
                }
                Some(',') => {
                    fields.push(finish(std::mem::take(&mut current), quoted));
                    quoted = false;
                }
                Some('\n') => {
                    line += 1;
                    break;
                }
                Some(c) if quoted && c != '\r' && !c.is_whitespace() => {
                    return Err((line, format!("`{c}` after a closing quote (expected `,` or the end of the line)")))
                }
                Some(c) => current.push(c),
            }
        }
        fields.push(finish(current, quoted));
        if !(fields.len() == 1 && fields[0].is_empty()) {
            out.push((start, fields));
        }
    }
    Ok(out)
}

fn finish(text: String, quoted: bool) -> String {
    if quoted {
        text
    } else {
        text.trim().to_string()
    }
}

/// A number field: finite, or why not (`nan`, `inf`, empty and text are refused).
pub fn finite_number(text: &str) -> Option<f64> {
    text.parse::<f64>().ok().filter(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_round_trip_through_quoting() {
        let awkward = ["plain", "plastic, soft", "a \"b\"", "two\nlines", "", " padded "];
        let line: Vec<String> = awkward.iter().map(|f| field(f).into_owned()).collect();
        let text = format!("{}\nnext,row\n", line.join(","));
        let parsed = records(&text).expect("parse");
        assert_eq!(parsed[0].0, 1);
        let want: Vec<String> = awkward.iter().map(|s| s.to_string()).collect();
        assert_eq!(parsed[0].1, want);
        assert_eq!(parsed[1], (3, vec!["next".to_string(), "row".to_string()]));
    }

    #[test]
    fn comments_blank_lines_and_bad_quotes() {
        let parsed = records("# note\n\n a , b \r\n").expect("parse");
        assert_eq!(parsed, [(3, vec!["a".to_string(), "b".to_string()])]);
        assert_eq!(records("x\n\"open,1\n").unwrap_err().0, 2);
        assert!(records("\"a\"b,1").unwrap_err().1.contains("after a closing quote"));
        assert_eq!(finite_number("nan"), None);
        assert_eq!(finite_number(" 1"), None);
        assert_eq!(finite_number("1.5"), Some(1.5));
    }
}
