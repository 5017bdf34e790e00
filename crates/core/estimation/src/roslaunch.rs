//! roslaunch XML files (ROS 1's `.launch` and `.test`, and the XML dialect of
//! ROS 2's launch), evaluated as roslaunch would load them, without starting
//! anything: the nodes the file would start, the parameter server it would
//! fill, and its static transforms.
//!
//! Read: `<arg>` (`value`, `default`, required) and `$(arg x)` (ROS 2:
//! `<let>`, `$(var x)`), `if`/`unless`, `<group ns>` and node `ns` (ROS 2:
//! `namespace`, `<push-ros-namespace>`), `<param>` with its `type` (roslaunch's
//! own guessing when absent: an integer, a float with a `.`, `true`/`false`,
//! else a string), `<rosparam>` (`param`, `ns`, `command="load"` inline or
//! from `file`, `command="delete"`, `subst_value`), `<include>` with its
//! `<arg>`s, `ns` and `pass_all_args`, `<remap>`, `<node>` and `<test>`.
//!
//! The core reads no file: an include, a `<rosparam file>` or a `<param
//! textfile>` is asked of the caller by name (`read_file`), most likely name
//! first. A path under `$(find pkg)` (or `$(find-pkg-share pkg)`) is asked
//! for as the file's name, then its path inside the package, then with the
//! package folder: the CLI looks beside the launch file, the page among the
//! files imported with it. What cannot be honoured (an include not found,
//! `$(env)`, `$(eval)`, `<param command>`) is said in [`LaunchFile::notes`].

use std::collections::HashMap;

use nalgebra::UnitQuaternion;
use serde_yaml::Value;

use crate::msgs::{Header, Quaternion, TransformStamped, Vector3};

/// Includes nested deeper than this are refused (a file including itself).
const MAX_INCLUDE_DEPTH: usize = 16;
/// Files read for one launch file, includes and rosparam files together
/// (a file including itself twice would otherwise be read 2^16 times).
const MAX_FILES_READ: usize = 256;

/// What a launch file would start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodeElement {
    /// A `<node>`.
    Node,
    /// A `<test>` (rostest): a node whose parameters hold the test's expectations.
    Test,
}

/// One `<node>` or `<test>` of a launch file, includes expanded.
#[derive(Clone, Debug, PartialEq)]
pub struct LaunchNode {
    /// `<node>` or `<test>`.
    pub element: NodeElement,
    /// The package (`pkg`).
    pub pkg: String,
    /// The executable: `type` (ROS 1) or `exec` (ROS 2).
    pub executable: String,
    /// The node's full name, `/ns/name` (a test's `test-name`).
    pub name: String,
    /// `args`, substitutions applied.
    pub args: String,
    /// The remappings that apply to the node (`from`, `to`; those of enclosing
    /// groups first), as written.
    pub remaps: Vec<(String, String)>,
    /// Where it is written: `file:line`.
    pub place: String,
}

impl LaunchNode {
    /// The namespace the node runs in (`/` or `/a/b`).
    pub fn namespace(&self) -> &str {
        match self.name.rsplit_once('/') {
            Some(("", _)) | None => "/",
            Some((ns, _)) => ns,
        }
    }

    /// The node's own name, without its namespace.
    pub fn base_name(&self) -> &str {
        self.name.rsplit('/').next().unwrap_or(&self.name)
    }

    /// Where a topic the node subscribes to (`name`, as it resolves the
    /// name) goes after the node's remappings: an absolute name.
    pub fn remapped(&self, name: &str) -> String {
        let resolved = resolve_name(self.namespace(), name);
        let mut out = resolved.clone();
        for (from, to) in &self.remaps {
            if resolve_name(self.namespace(), from) == resolved {
                out = resolve_name(self.namespace(), to);
            }
        }
        out
    }
}

/// A static transform a launch file publishes (`static_transform_publisher`).
#[derive(Clone, Debug, PartialEq)]
pub struct StaticTransform {
    /// The publishing node's name.
    pub node: String,
    /// Where it is written: `file:line`.
    pub place: String,
    /// `parent_from_child` (header frame: the parent).
    pub transform: TransformStamped,
}

/// A launch file, loaded.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LaunchFile {
    /// Every `<node>` and `<test>` that would start, in file order.
    pub nodes: Vec<LaunchNode>,
    /// The parameter server the file fills: full names (`/ns/node/param`;
    /// YAML mappings set key by key, `/`-separated), in the order first set,
    /// each with its last value.
    pub params: Vec<(String, Value)>,
    /// What roslaunch would do that rovmap does not: includes not found,
    /// substitutions it cannot evaluate, parameters from commands.
    pub notes: Vec<String>,
}

/// Why a launch file could not be loaded.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LaunchError {
    /// Not well-formed XML.
    #[error("{file}: not well-formed XML: {message}")]
    Xml {
        /// The file.
        file: String,
        /// The XML parser's message (with the line).
        message: String,
    },
    /// The root element is not `<launch>`.
    #[error("{file}: the root element is <{root}>, not <launch>: not a roslaunch file")]
    NotLaunch {
        /// The file.
        file: String,
        /// The root element's name.
        root: String,
    },
    /// Something roslaunch itself refuses: an argument without a value, a
    /// parameter without a name, a value of the wrong type.
    #[error("{place}: {message}")]
    Invalid {
        /// `file:line`.
        place: String,
        /// What is wrong.
        message: String,
    },
}

impl LaunchFile {
    /// Whether `text` is a launch file rather than YAML: its first element,
    /// after any XML declaration and comments, is `<launch>`.
    pub fn looks_like_launch(text: &str) -> bool {
        let mut rest = text.trim_start_matches('\u{feff}').trim_start();
        loop {
            if let Some(after) = rest.strip_prefix("<?") {
                rest = after.split_once("?>").map_or("", |(_, r)| r).trim_start();
            } else if let Some(after) = rest.strip_prefix("<!--") {
                rest = after.split_once("-->").map_or("", |(_, r)| r).trim_start();
            } else {
                return rest.starts_with("<launch");
            }
        }
    }

    /// Loads a launch file: `file` names it in messages, `args` are given as
    /// on roslaunch's command line (`name:=value`), and `read_file` returns
    /// the text of a file the launch file names (an include, a rosparam
    /// file), or `None`; it is called with the most likely name first.
    pub fn parse(
        text: &str,
        file: &str,
        args: &[(String, String)],
        read_file: &mut dyn FnMut(&str) -> Option<String>,
    ) -> Result<LaunchFile, LaunchError> {
        LaunchFile::parse_in(text, file, args, "/", read_file)
    }

    /// [`parse`](Self::parse) with the whole file in `namespace` (`/coug1`),
    /// as roslaunch runs with `ROS_NAMESPACE` set: every node, parameter
    /// and remapping it names relatively lands under it.
    pub fn parse_in(
        text: &str,
        file: &str,
        args: &[(String, String)],
        namespace: &str,
        read_file: &mut dyn FnMut(&str) -> Option<String>,
    ) -> Result<LaunchFile, LaunchError> {
        let mut loader = Loader { out: LaunchFile::default(), read_file, files_read: 0 };
        let passed: HashMap<String, String> = args.iter().cloned().collect();
        let root = Scope { ns: resolve_name("/", namespace), remaps: Vec::new() };
        loader.file(text, file, passed, &root, 0)?;
        Ok(loader.out)
    }

    /// The private parameters of `node` (those under its name), by their
    /// name relative to it (`odom0_config`, `nested/key`).
    pub fn private_params(&self, node: &LaunchNode) -> Vec<(String, Value)> {
        let prefix = format!("{}/", node.name);
        self.params
            .iter()
            .filter_map(|(k, v)| k.strip_prefix(&prefix).map(|rest| (rest.to_string(), v.clone())))
            .collect()
    }

    /// The transforms of the file's `static_transform_publisher` nodes
    /// (tf2_ros: `x y z yaw pitch roll parent child` or `x y z qx qy qz qw
    /// parent child`; tf's adds a period in ms; ROS 2's `--x .. --frame-id ..
    /// --child-frame-id ..` flags too), and a problem for each node whose
    /// arguments are not one of those forms.
    pub fn static_transforms(&self) -> (Vec<StaticTransform>, Vec<String>) {
        let mut transforms = Vec::new();
        let mut problems = Vec::new();
        for node in &self.nodes {
            let publishes = node.element == NodeElement::Node
                && matches!(node.pkg.as_str(), "tf2_ros" | "tf")
                && node.executable == "static_transform_publisher";
            if !publishes {
                continue;
            }
            match static_transform_args(&node.args, node.pkg == "tf") {
                Ok((parent, child, xyz, q)) => transforms.push(StaticTransform {
                    node: node.name.clone(),
                    place: node.place.clone(),
                    transform: TransformStamped {
                        header: Header { frame_id: parent, ..Default::default() },
                        child_frame_id: child,
                        transform: crate::msgs::Transform {
                            translation: Vector3 { x: xyz[0], y: xyz[1], z: xyz[2] },
                            rotation: Quaternion::from_na(&q),
                        },
                    },
                }),
                Err(why) => problems.push(format!(
                    "{} ({}, static_transform_publisher args `{}`): {why}",
                    node.name, node.place, node.args
                )),
            }
        }
        (transforms, problems)
    }

    fn set(&mut self, name: String, value: Value) {
        // A mapping is set key by key, as rosparam does.
        if let Value::Mapping(map) = value {
            for (k, v) in map {
                let key = match k {
                    Value::String(s) => s,
                    other => serde_yaml::to_string(&other).unwrap_or_default().trim().to_string(),
                };
                self.set(resolve_name(&name, &key), v);
            }
            return;
        }
        match self.params.iter_mut().find(|(k, _)| *k == name) {
            Some(slot) => slot.1 = value,
            None => self.params.push((name, value)),
        }
    }

    fn delete(&mut self, name: &str) {
        let under = format!("{name}/");
        self.params.retain(|(k, _)| k != name && !k.starts_with(&under));
    }
}

/// `x y z yaw pitch roll parent child` and the other forms, as
/// `(parent, child, translation, rotation)`.
fn static_transform_args(
    args: &str,
    with_period: bool,
) -> Result<(String, String, [f64; 3], UnitQuaternion<f64>), String> {
    let words: Vec<&str> = args.split_whitespace().collect();
    let number = |w: &str| -> Result<f64, String> {
        w.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| format!("`{w}` is not a finite number"))
    };
    if words.iter().any(|w| w.starts_with("--")) {
        // ROS 2: named arguments, each missing number 0, identity rotation.
        let mut named: HashMap<&str, &str> = HashMap::new();
        let mut it = words.iter();
        while let Some(w) = it.next() {
            let key = w.trim_start_matches('-');
            let value = it.next().ok_or_else(|| format!("`{w}` has no value"))?;
            named.insert(key, value);
        }
        let get = |k: &str| named.get(k).map_or(Ok(0.0), |v| number(v));
        let xyz = [get("x")?, get("y")?, get("z")?];
        let q = if ["qx", "qy", "qz", "qw"].iter().any(|k| named.contains_key(k)) {
            let w = named.get("qw").map_or(Ok(1.0), |v| number(v))?;
            quaternion(get("qx")?, get("qy")?, get("qz")?, w)?
        } else {
            UnitQuaternion::from_euler_angles(get("roll")?, get("pitch")?, get("yaw")?)
        };
        let frame = |k: &str| named.get(k).map(|s| s.to_string()).ok_or_else(|| format!("no --{k}"));
        return Ok((frame("frame-id")?, frame("child-frame-id")?, xyz, q));
    }
    let frames = words.len().saturating_sub(usize::from(with_period));
    let numbers = frames.checked_sub(2).ok_or_else(|| "too few arguments".to_string())?;
    let values = words[..numbers].iter().map(|w| number(w)).collect::<Result<Vec<_>, _>>()?;
    if with_period {
        number(words[words.len() - 1]).map_err(|e| format!("the period (ms): {e}"))?;
    }
    let (parent, child) = (words[numbers].to_string(), words[numbers + 1].to_string());
    let xyz = match values.get(..3) {
        Some(v) => [v[0], v[1], v[2]],
        None => return Err("too few arguments".into()),
    };
    let q = match values.len() {
        // Yaw about z, then pitch about y, then roll about x (tf2's setRPY(roll, pitch, yaw)).
        6 => UnitQuaternion::from_euler_angles(values[5], values[4], values[3]),
        7 => quaternion(values[3], values[4], values[5], values[6])?,
        n => {
            return Err(format!(
                "expected 6 numbers (x y z yaw pitch roll) or 7 (x y z qx qy qz qw) before the frames, found {n}"
            ))
        }
    };
    Ok((parent, child, xyz, q))
}

fn quaternion(x: f64, y: f64, z: f64, w: f64) -> Result<UnitQuaternion<f64>, String> {
    let q = nalgebra::Quaternion::new(w, x, y, z);
    if q.norm() < 1e-9 {
        return Err("the quaternion is zero".into());
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

/// `name` resolved in namespace `ns` (both ROS graph names): absolute names
/// as they are, relative ones under `ns`.
pub fn resolve_name(ns: &str, name: &str) -> String {
    if name.starts_with('/') {
        return collapse(name);
    }
    collapse(&format!("{}/{}", ns.trim_end_matches('/'), name))
}

fn collapse(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').filter(|s| !s.is_empty()).collect();
    format!("/{}", parts.join("/"))
}

/// The namespace and remappings in force at an element.
#[derive(Clone)]
struct Scope {
    ns: String,
    remaps: Vec<(String, String)>,
}

/// One file being loaded: its name, text (for line numbers) and arguments.
struct FileContext<'t> {
    name: String,
    text: &'t str,
    /// Arguments passed by the includer (or the command line).
    passed: HashMap<String, String>,
    /// Arguments with a value so far (declared in document order).
    args: HashMap<String, String>,
    /// Arguments declared without a value or default and not passed.
    required: Vec<String>,
}

impl FileContext<'_> {
    fn place(&self, node: roxmltree::Node) -> String {
        let line = self.text[..node.range().start].matches('\n').count() + 1;
        format!("{}:{line}", self.name)
    }
}

struct Loader<'r> {
    out: LaunchFile,
    read_file: &'r mut dyn FnMut(&str) -> Option<String>,
    files_read: usize,
}

impl Loader<'_> {
    fn file(
        &mut self,
        text: &str,
        name: &str,
        passed: HashMap<String, String>,
        scope: &Scope,
        depth: usize,
    ) -> Result<(), LaunchError> {
        let options = roxmltree::ParsingOptions { allow_dtd: true, ..Default::default() };
        let doc = roxmltree::Document::parse_with_options(text, options)
            .map_err(|e| LaunchError::Xml { file: name.into(), message: e.to_string() })?;
        let root = doc.root_element();
        if root.tag_name().name() != "launch" {
            return Err(LaunchError::NotLaunch { file: name.into(), root: root.tag_name().name().into() });
        }
        let mut ctx = FileContext { name: name.into(), text, passed, args: HashMap::new(), required: Vec::new() };
        self.children(root, scope.clone(), None, &mut ctx, depth)
    }

    /// The children of `parent`; `node`: the node they belong to, if any
    /// (its full name: their relative parameters are private to it).
    fn children(
        &mut self,
        parent: roxmltree::Node,
        mut scope: Scope,
        node: Option<&str>,
        ctx: &mut FileContext,
        depth: usize,
    ) -> Result<(), LaunchError> {
        for el in parent.children().filter(|n| n.is_element()) {
            if !self.condition(el, ctx)? {
                continue;
            }
            let place = ctx.place(el);
            match el.tag_name().name() {
                "arg" => self.arg(el, ctx)?,
                "let" => {
                    let name = required_attr(el, "name", &place)?;
                    let value = self.attr(el, "value", ctx)?.unwrap_or_default();
                    ctx.args.insert(name.into(), value);
                }
                "param" => self.param(el, &scope, node, ctx)?,
                "rosparam" => self.rosparam(el, &scope, node, ctx)?,
                "remap" => scope.remaps.push(self.remap(el, ctx)?),
                "group" => {
                    let mut inner = scope.clone();
                    if let Some(ns) = self.namespace_attr(el, ctx)? {
                        inner.ns = resolve_name(&scope.ns, &ns);
                    }
                    self.children(el, inner, node, ctx, depth)?;
                }
                "push-ros-namespace" | "push_ros_namespace" => {
                    if let Some(ns) = self.attr(el, "namespace", ctx)? {
                        scope.ns = resolve_name(&scope.ns, &ns);
                    }
                }
                "include" => self.include(el, &scope, ctx, depth)?,
                "node" | "test" => self.node(el, &scope, ctx)?,
                "env" | "set_env" | "unset_env" | "machine" | "master" | "executable" => {}
                other => self.out.notes.push(format!("{place}: <{other}> is not a roslaunch element: ignored")),
            }
        }
        Ok(())
    }

    /// `if` / `unless`: whether the element applies.
    fn condition(&mut self, el: roxmltree::Node, ctx: &mut FileContext) -> Result<bool, LaunchError> {
        for (attr, wanted) in [("if", true), ("unless", false)] {
            let Some(value) = self.attr(el, attr, ctx)? else { continue };
            match value.trim().to_ascii_lowercase().as_str() {
                "true" | "1" => return Ok(wanted),
                "false" | "0" => return Ok(!wanted),
                _ => self.out.notes.push(format!(
                    "{}: `{attr}=\"{value}\"` cannot be evaluated by rovmap: the element is read",
                    ctx.place(el)
                )),
            }
        }
        Ok(true)
    }

    fn arg(&mut self, el: roxmltree::Node, ctx: &mut FileContext) -> Result<(), LaunchError> {
        let place = ctx.place(el);
        let name = required_attr(el, "name", &place)?.to_string();
        if let Some(value) = self.attr(el, "value", ctx)? {
            ctx.args.insert(name, value);
        } else if let Some(passed) = ctx.passed.get(&name).cloned() {
            ctx.args.insert(name, passed);
        } else if let Some(default) = self.attr(el, "default", ctx)? {
            ctx.args.insert(name, default);
        } else {
            ctx.required.push(name);
        }
        Ok(())
    }

    /// The attribute with substitutions applied.
    fn attr(&mut self, el: roxmltree::Node, name: &str, ctx: &FileContext) -> Result<Option<String>, LaunchError> {
        match el.attribute(name) {
            None => Ok(None),
            Some(raw) => self.substitute(raw, ctx, &ctx.place(el)).map(Some),
        }
    }

    /// roslaunch's `$(...)` substitutions.
    fn substitute(&mut self, raw: &str, ctx: &FileContext, place: &str) -> Result<String, LaunchError> {
        let mut out = String::new();
        let mut rest = raw;
        while let Some(start) = rest.find("$(") {
            out.push_str(&rest[..start]);
            let body_and_rest = &rest[start + 2..];
            // The matching `)` ($(eval) may hold parentheses).
            let mut depth = 1usize;
            let end = body_and_rest.char_indices().find_map(|(i, c)| {
                match c {
                    '(' => depth += 1,
                    ')' => depth -= 1,
                    _ => {}
                }
                (depth == 0).then_some(i)
            });
            let Some(end) = end else {
                return Err(LaunchError::Invalid {
                    place: place.into(),
                    message: format!("`{raw}`: a `$(` without its `)`"),
                });
            };
            let body = body_and_rest[..end].trim();
            let (command, argument) = body.split_once(char::is_whitespace).unwrap_or((body, ""));
            let argument = argument.trim();
            match command {
                "arg" | "var" => match ctx.args.get(argument) {
                    Some(v) => out.push_str(v),
                    None => {
                        let why = if ctx.required.iter().any(|r| r == argument) {
                            "is required (declared without a value or default) and was not given"
                        } else {
                            "is not declared before its use"
                        };
                        return Err(LaunchError::Invalid {
                            place: place.into(),
                            message: format!("argument `{argument}` {why}"),
                        });
                    }
                },
                // Packages are not installed here: kept, and a file under one is
                // looked for by its name (see `file_candidates`).
                "find" | "find-pkg-share" | "find-pkg-prefix" => out.push_str(&format!("$(find {argument})")),
                "dirname" => out.push('.'),
                "anon" => out.push_str(argument),
                "optenv" => {
                    let (var, default) = argument.split_once(char::is_whitespace).unwrap_or((argument, ""));
                    self.out.notes.push(format!(
                        "{place}: `$(optenv {var})`: rovmap does not read the environment; taking the default `{}`",
                        default.trim()
                    ));
                    out.push_str(default.trim());
                }
                "env" => {
                    self.out.notes.push(format!(
                        "{place}: `$(env {argument})`: rovmap does not read the environment; taken as empty"
                    ));
                }
                _ => {
                    self.out.notes.push(format!("{place}: `$({body})` cannot be evaluated by rovmap: kept as written"));
                    out.push_str(&format!("$({body})"));
                }
            }
            rest = &body_and_rest[end + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }

    /// The text of a file the launch file names, or a note saying it was not found.
    fn read_named(&mut self, written: &str, place: &str, what: &str) -> Result<Option<String>, LaunchError> {
        self.files_read += 1;
        if self.files_read > MAX_FILES_READ {
            return Err(LaunchError::Invalid {
                place: place.into(),
                message: format!(
                    "more than {MAX_FILES_READ} included and rosparam files (does a file include itself?)"
                ),
            });
        }
        let candidates = file_candidates(written);
        for candidate in &candidates {
            if let Some(text) = (self.read_file)(candidate) {
                return Ok(Some(text));
            }
        }
        self.out.notes.push(format!(
            "{place}: {what} `{written}` not found (looked for {}): not read",
            candidates.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(", ")
        ));
        Ok(None)
    }

    fn include(
        &mut self,
        el: roxmltree::Node,
        scope: &Scope,
        ctx: &mut FileContext,
        depth: usize,
    ) -> Result<(), LaunchError> {
        let place = ctx.place(el);
        let file = self
            .attr(el, "file", ctx)?
            .ok_or_else(|| LaunchError::Invalid { place: place.clone(), message: "<include> without `file`".into() })?;
        if depth >= MAX_INCLUDE_DEPTH {
            return Err(LaunchError::Invalid {
                place,
                message: format!("includes nested deeper than {MAX_INCLUDE_DEPTH} (does a file include itself?)"),
            });
        }
        let mut passed = if el.attribute("pass_all_args").is_some_and(|v| v.trim() == "true") {
            ctx.args.clone()
        } else {
            HashMap::new()
        };
        for child in el.children().filter(|n| n.is_element() && n.tag_name().name() == "arg") {
            if !self.condition(child, ctx)? {
                continue;
            }
            let child_place = ctx.place(child);
            let name = required_attr(child, "name", &child_place)?.to_string();
            let value = self.attr(child, "value", ctx)?.or(self.attr(child, "default", ctx)?).unwrap_or_default();
            passed.insert(name, value);
        }
        let mut inner = scope.clone();
        if let Some(ns) = self.attr(el, "ns", ctx)? {
            inner.ns = resolve_name(&scope.ns, &ns);
        }
        let Some(text) = self.read_named(&file, &place, "included file")? else {
            return Ok(());
        };
        let shown = file.rsplit('/').next().unwrap_or(&file).to_string();
        self.file(&text, &shown, passed, &inner, depth + 1)
    }

    /// A `<remap from to>`, substitutions applied.
    fn remap(&mut self, el: roxmltree::Node, ctx: &FileContext) -> Result<(String, String), LaunchError> {
        Ok((self.attr(el, "from", ctx)?.unwrap_or_default(), self.attr(el, "to", ctx)?.unwrap_or_default()))
    }

    /// An element's namespace: `ns` (ROS 1) or `namespace` (ROS 2).
    fn namespace_attr(&mut self, el: roxmltree::Node, ctx: &FileContext) -> Result<Option<String>, LaunchError> {
        Ok(self.attr(el, "ns", ctx)?.or(self.attr(el, "namespace", ctx)?))
    }

    fn node(&mut self, el: roxmltree::Node, scope: &Scope, ctx: &mut FileContext) -> Result<(), LaunchError> {
        let place = ctx.place(el);
        let element = if el.tag_name().name() == "test" { NodeElement::Test } else { NodeElement::Node };
        let pkg = self.attr(el, "pkg", ctx)?.unwrap_or_default();
        let executable = match self.attr(el, "type", ctx)? {
            Some(t) => t,
            None => self.attr(el, "exec", ctx)?.unwrap_or_default(),
        };
        let name_attr = if element == NodeElement::Test { "test-name" } else { "name" };
        let name = match self.attr(el, name_attr, ctx)? {
            Some(n) => n,
            None if !executable.is_empty() => executable.clone(),
            None => {
                return Err(LaunchError::Invalid {
                    place,
                    message: format!("<{}> without `{name_attr}`", el.tag_name().name()),
                })
            }
        };
        let mut ns = scope.ns.clone();
        if let Some(node_ns) = self.namespace_attr(el, ctx)? {
            ns = resolve_name(&ns, &node_ns);
        }
        let full = resolve_name(&ns, &name);
        let args = self.attr(el, "args", ctx)?.unwrap_or_default();
        // The enclosing remappings, then the node's own; its parameters.
        let mut remaps = scope.remaps.clone();
        let inner = Scope { ns, remaps: Vec::new() };
        for child in el.children().filter(|n| n.is_element()) {
            if !self.condition(child, ctx)? {
                continue;
            }
            match child.tag_name().name() {
                "remap" => remaps.push(self.remap(child, ctx)?),
                "param" => self.param(child, &inner, Some(&full), ctx)?,
                "rosparam" => self.rosparam(child, &inner, Some(&full), ctx)?,
                "env" => {}
                other => self.out.notes.push(format!("{}: <{other}> inside <node> is not read", ctx.place(child))),
            }
        }
        self.out.nodes.push(LaunchNode { element, pkg, executable, name: full, args, remaps, place });
        Ok(())
    }

    /// A parameter's full name: private to the node it is inside (relative
    /// and `~` names), else in the scope's namespace.
    fn param_name(&mut self, name: &str, scope: &Scope, node: Option<&str>, place: &str) -> String {
        let private = name.strip_prefix("~").map(|n| n.trim_start_matches('/'));
        match (node, private) {
            (Some(node), Some(rest)) => resolve_name(node, rest),
            (Some(node), None) => resolve_name(node, name),
            (None, Some(rest)) => {
                self.out.notes.push(format!("{place}: private parameter `{name}` outside a node: read as `{rest}`"));
                resolve_name(&scope.ns, rest)
            }
            (None, None) => resolve_name(&scope.ns, name),
        }
    }

    fn param(
        &mut self,
        el: roxmltree::Node,
        scope: &Scope,
        node: Option<&str>,
        ctx: &FileContext,
    ) -> Result<(), LaunchError> {
        let place = ctx.place(el);
        if let Some(from) = self.attr(el, "from", ctx)? {
            self.out.notes.push(format!(
                "{place}: <param from=\"{from}\"> (a ROS 2 parameter file): not read; import that YAML file itself"
            ));
            return Ok(());
        }
        let name = self
            .attr(el, "name", ctx)?
            .ok_or_else(|| LaunchError::Invalid { place: place.clone(), message: "<param> without `name`".into() })?;
        let full = self.param_name(&name, scope, node, &place);
        let kind = self.attr(el, "type", ctx)?;
        let text = if let Some(value) = self.attr(el, "value", ctx)? {
            value
        } else if let Some(file) = self.attr(el, "textfile", ctx)? {
            match self.read_named(&file, &place, "text file")? {
                Some(t) => t,
                None => return Ok(()),
            }
        } else {
            let how = if el.attribute("command").is_some() { "from a command" } else { "from a binary file" };
            self.out.notes.push(format!("{place}: parameter `{name}` is set {how}: rovmap does not run it, not set"));
            return Ok(());
        };
        let value = param_value(&text, kind.as_deref())
            .map_err(|message| LaunchError::Invalid { place, message: format!("parameter `{name}`: {message}") })?;
        self.out.set(full, value);
        Ok(())
    }

    fn rosparam(
        &mut self,
        el: roxmltree::Node,
        scope: &Scope,
        node: Option<&str>,
        ctx: &FileContext,
    ) -> Result<(), LaunchError> {
        let place = ctx.place(el);
        let mut base = match node {
            Some(node) => node.to_string(),
            None => scope.ns.clone(),
        };
        if let Some(ns) = self.attr(el, "ns", ctx)? {
            base = resolve_name(&base, ns.trim_start_matches('~'));
        }
        let param = self.attr(el, "param", ctx)?;
        let target = |param: &str| resolve_name(&base, param.trim_start_matches('~'));
        let command = self.attr(el, "command", ctx)?.unwrap_or_else(|| "load".into());
        match command.as_str() {
            "delete" => {
                let name = param.as_deref().map_or_else(|| base.clone(), target);
                self.out.delete(&name);
                return Ok(());
            }
            "dump" => return Ok(()),
            "load" => {}
            other => {
                return Err(LaunchError::Invalid {
                    place,
                    message: format!("<rosparam command=\"{other}\">: not a command"),
                })
            }
        }
        let mut text = match self.attr(el, "file", ctx)? {
            Some(file) => match self.read_named(&file, &place, "rosparam file")? {
                Some(t) => t,
                None => return Ok(()),
            },
            None => el.descendants().filter(|n| n.is_text()).filter_map(|n| n.text()).collect::<String>(),
        };
        if el.attribute("subst_value").is_some_and(|v| v.trim() == "true") {
            text = self.substitute(&text, ctx, &place)?;
        }
        if text.trim().is_empty() {
            return Ok(());
        }
        let value: Value = crate::yaml::from_str(&text).map_err(|e| LaunchError::Invalid {
            place: place.clone(),
            message: format!("<rosparam>: invalid YAML: {e}"),
        })?;
        match (param, value) {
            (Some(p), value) => self.out.set(target(&p), value),
            (None, Value::Mapping(map)) => self.out.set(base, Value::Mapping(map)),
            (None, Value::Null) => {}
            (None, _) => {
                return Err(LaunchError::Invalid {
                    place,
                    message: "<rosparam> without `param` must hold a mapping of parameters".into(),
                })
            }
        }
        Ok(())
    }
}

fn required_attr<'a>(el: roxmltree::Node<'a, '_>, name: &str, place: &str) -> Result<&'a str, LaunchError> {
    el.attribute(name).ok_or_else(|| LaunchError::Invalid {
        place: place.into(),
        message: format!("<{}> without `{name}`", el.tag_name().name()),
    })
}

/// A `<param>`'s value by its `type`; without one, as roslaunch guesses:
/// an integer, a float when it has a `.`, `true`/`false`, else a string.
fn param_value(text: &str, kind: Option<&str>) -> Result<Value, String> {
    let trimmed = text.trim();
    let as_bool = |t: &str| match t.to_ascii_lowercase().as_str() {
        "true" | "1" | "yes" | "on" => Ok(Value::Bool(true)),
        "false" | "0" | "no" | "off" => Ok(Value::Bool(false)),
        _ => Err(format!("`{t}` is not a boolean")),
    };
    match kind.map(str::trim) {
        Some("str" | "string") => Ok(Value::String(text.to_string())),
        Some("int") => trimmed.parse::<i64>().map(Value::from).map_err(|_| format!("`{trimmed}` is not an integer")),
        Some("double" | "float") => {
            trimmed.parse::<f64>().map(Value::from).map_err(|_| format!("`{trimmed}` is not a number"))
        }
        Some("bool" | "boolean") => as_bool(trimmed),
        Some("yaml") => crate::yaml::from_str(text).map_err(|e| format!("invalid YAML: {e}")),
        Some("auto") | None => {
            if let Ok(i) = trimmed.parse::<i64>() {
                return Ok(Value::from(i));
            }
            if trimmed.contains('.') {
                if let Ok(f) = trimmed.parse::<f64>() {
                    return Ok(Value::from(f));
                }
            }
            match trimmed.to_ascii_lowercase().as_str() {
                "true" => Ok(Value::Bool(true)),
                "false" => Ok(Value::Bool(false)),
                _ => Ok(Value::String(text.to_string())),
            }
        }
        Some(other) => Err(format!("`type=\"{other}\"` is not one of str, int, double, bool, yaml")),
    }
}

/// The names a file the launch file names is asked for, most likely first.
/// `$(find pkg)/launch/x.launch`: `x.launch` (beside the launch file), then
/// `launch/x.launch`, then `pkg/launch/x.launch`; other paths as written,
/// then by their file name.
fn file_candidates(written: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut push = |c: String| {
        if !c.is_empty() && !out.contains(&c) {
            out.push(c);
        }
    };
    let base = written.rsplit('/').next().unwrap_or(written).to_string();
    if let Some(start) = written.find("$(find ") {
        let after = &written[start + "$(find ".len()..];
        let (pkg, rest) = after.split_once(')').unwrap_or((after, ""));
        let rest = rest.trim_start_matches('/');
        push(base);
        push(rest.to_string());
        push(format!("{}/{rest}", pkg.trim()));
    } else {
        push(written.trim_start_matches("./").to_string());
        push(base);
    }
    out
}

#[cfg(test)]
mod tests;
