//! YAML parsing behind one guard: libyaml (serde_yaml) takes quadratic time
//! on deeply nested flow collections (100 000 `[` take minutes), so text
//! nesting deeper than any configuration needs is refused before parsing.

use serde::de::DeserializeOwned;

/// Deepest flow nesting (`[` / `{`) accepted; robot_localization, camera
/// calibrations, bag metadata and class-name files use two or three.
const MAX_FLOW_DEPTH: usize = 64;

/// Why a YAML text was not read.
#[derive(Debug)]
pub enum YamlError {
    /// Nested deeper than [`MAX_FLOW_DEPTH`].
    TooDeep {
        /// The line (1-based) where the nesting passed the limit.
        line: usize,
    },
    /// Not YAML, or not of the expected shape.
    Syntax(serde_yaml::Error),
}

impl std::fmt::Display for YamlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            YamlError::TooDeep { line } => {
                write!(f, "line {line}: nested deeper than {MAX_FLOW_DEPTH} levels (not a configuration file)")
            }
            YamlError::Syntax(e) => e.fmt(f),
        }
    }
}

/// Parses `text` as YAML into `T`, after the nesting guard.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, YamlError> {
    check_flow_depth(text)?;
    serde_yaml::from_str(text).map_err(YamlError::Syntax)
}

/// Refuses flow collections nested deeper than [`MAX_FLOW_DEPTH`], counting
/// brackets outside quoted scalars and comments.
fn check_flow_depth(text: &str) -> Result<(), YamlError> {
    let (mut depth, mut line) = (0usize, 1usize);
    let mut quote: Option<char> = None;
    let mut previous = '\n';
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        match (quote, c) {
            (_, '\n') => line += 1,
            (Some('\''), '\'') | (Some('"'), '"') => quote = None,
            (Some('"'), '\\') => {
                chars.next();
            }
            (Some(_), _) => {}
            (None, '\'' | '"') => quote = Some(c),
            (None, '#') if previous.is_whitespace() => {
                for c in chars.by_ref() {
                    if c == '\n' {
                        line += 1;
                        break;
                    }
                }
            }
            (None, '[' | '{') => {
                depth += 1;
                if depth > MAX_FLOW_DEPTH {
                    return Err(YamlError::TooDeep { line });
                }
            }
            (None, ']' | '}') => depth = depth.saturating_sub(1),
            _ => {}
        }
        previous = c;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deep_flow_nesting_is_refused_before_parsing_and_normal_files_pass() {
        let deep = format!("a:\n  b: {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
        let err = from_str::<serde_yaml::Value>(&deep).unwrap_err().to_string();
        assert!(err.contains("line 2: nested deeper than 64 levels"), "{err}");
        let fine: serde_yaml::Value = from_str("k: [[1, 2], {a: '[[[', b: \"]]\\\"[\"}]  # [[[[\n").expect("parse");
        assert_eq!(fine["k"][1]["a"].as_str(), Some("[[["));
        let sixty_four = format!("{}{}", "[".repeat(64), "]".repeat(64));
        assert!(from_str::<serde_yaml::Value>(&sixty_four).is_ok());
    }
}
