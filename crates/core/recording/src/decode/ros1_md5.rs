//! The md5sum ROS 1 gives a message type (`rosmsg md5`, genmsg's
//! `compute_md5`), from a full definition as a bag's connection header or an
//! MCAP `ros1msg` schema carries it: the type's text, then each dependency
//! after a line of `=` and `MSG: pkg/Type`.
//!
//! The digest is the MD5 of the type's canonical text: its constants as
//! `type name=value`, then its fields, a built-in type as written
//! (`float64[9] covariance`), any other type replaced by its own md5sum
//! (`<md5> pose`, arrays too), one per line, without the last newline.

use std::collections::HashMap;

use md5::{Digest, Md5};

/// ROS 1's built-in field types.
const BUILTINS: &[&str] = &[
    "bool", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32", "float64", "string",
    "time", "duration", "byte", "char",
];

/// The md5sum of `type_name` (e.g. `sensor_msgs/Imu`) as `definition` defines it.
pub fn ros1_md5sum(type_name: &str, definition: &str) -> Result<String, String> {
    let sections = sections(type_name, definition);
    let mut done = HashMap::new();
    md5_of(type_name, &sections, &mut done, 0)
}

/// The definition split into (type, text) sections.
fn sections<'a>(type_name: &str, definition: &'a str) -> HashMap<String, &'a str> {
    let mut out = HashMap::new();
    let mut name = type_name.to_string();
    let mut start = 0;
    let mut at = 0;
    for line in definition.split_inclusive('\n') {
        let trimmed = line.trim();
        if trimmed.len() >= 3 && trimmed.bytes().all(|b| b == b'=') {
            out.insert(name.clone(), &definition[start..at]);
            start = at + line.len();
            name = String::new();
        } else if name.is_empty() {
            if let Some(t) = trimmed.strip_prefix("MSG:") {
                name = t.trim().to_string();
                start = at + line.len();
            }
        }
        at += line.len();
    }
    out.insert(name, &definition[start..]);
    out
}

/// `Header` is `std_msgs/Header`; a bare type is in its user's package.
fn resolve(field_type: &str, package: &str) -> String {
    match field_type {
        "Header" => "std_msgs/Header".into(),
        t if t.contains('/') => t.into(),
        t => format!("{package}/{t}"),
    }
}

fn md5_of(
    type_name: &str,
    sections: &HashMap<String, &str>,
    done: &mut HashMap<String, String>,
    depth: usize,
) -> Result<String, String> {
    if let Some(md5) = done.get(type_name) {
        return Ok(md5.clone());
    }
    if depth > 64 {
        return Err(format!("`{type_name}` nests too deep (a definition that includes itself?)"));
    }
    let text = sections.get(type_name).ok_or_else(|| format!("the definition lacks `{type_name}`"))?;
    let package = type_name.split('/').next().unwrap_or_default();
    let (mut constants, mut fields) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (field_type, rest) =
            line.split_once(char::is_whitespace).ok_or_else(|| format!("`{line}`: no field name"))?;
        let rest = rest.trim_start();
        // A constant: `type NAME=value` (a string's value runs to the end of the line, `#` included).
        let constant =
            rest.split_once('=').filter(|(name, _)| !name.contains('#') && !name.trim().contains(char::is_whitespace));
        if let Some((name, value)) = constant {
            let value =
                if field_type == "string" { value.trim() } else { value.split('#').next().unwrap_or_default().trim() };
            constants.push(format!("{field_type} {}={value}", name.trim()));
            continue;
        }
        let name = rest.split(['#', ' ', '\t']).next().unwrap_or_default();
        let bare = field_type.split('[').next().unwrap_or_default();
        if BUILTINS.contains(&bare) {
            fields.push(format!("{field_type} {name}"));
        } else {
            let sub = resolve(bare, package);
            fields.push(format!("{} {name}", md5_of(&sub, sections, done, depth + 1)?));
        }
    }
    let canonical = constants.into_iter().chain(fields).collect::<Vec<_>>().join("\n");
    let md5: String = Md5::digest(canonical.as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
    done.insert(type_name.to_string(), md5.clone());
    Ok(md5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_md5sums_ros1_gives_standard_types() {
        // As `rosmsg md5` prints them (ROS Noetic).
        assert_eq!(ros1_md5sum("std_msgs/String", "string data\n").unwrap(), "992ce8a1687cec8c8bd883ec73ca41d1");
        let header = "uint32 seq\ntime stamp\nstring frame_id\n";
        assert_eq!(ros1_md5sum("std_msgs/Header", header).unwrap(), "2176decaecbce78abc3b96ef049fabed");
        let point = "# a point\nfloat64 x\nfloat64 y\nfloat64 z\n";
        assert_eq!(ros1_md5sum("geometry_msgs/Point", point).unwrap(), "4a842b65f413084dc2b10fb484ea7f17");
        let stamped = format!(
            "Header header\nPoint point\n{}\nMSG: std_msgs/Header\n{header}{}\nMSG: geometry_msgs/Point\n{point}",
            "=".repeat(80),
            "=".repeat(80)
        );
        assert_eq!(ros1_md5sum("geometry_msgs/PointStamped", &stamped).unwrap(), "c63aecb41bfdfd6b7e1fac37c7cbe7bf");
        // Constants come first, a string constant keeps its `#`.
        assert_eq!(
            ros1_md5sum("x/Y", "uint8 A = 1 # one\nstring S=a # b\nfloat64 v\n").unwrap(),
            format!("{:x}", Md5::digest(b"uint8 A=1\nstring S=a # b\nfloat64 v"))
        );
        assert!(ros1_md5sum("x/Y", "Missing m\n").unwrap_err().contains("x/Missing"));
    }
}
