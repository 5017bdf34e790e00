//! ROS graph names: how a relative topic name resolves, and which recorded
//! names are close to one that is missing (for error messages).

/// The names a topic may resolve to, most specific first (ROS 2's name
/// resolution: absolute, relative to the namespace, private to the node).
pub fn ros_name_candidates(topic: &str, namespace: &str, node: &str) -> Vec<String> {
    let join = |base: &str, rest: &str| format!("{}/{}", base.trim_end_matches('/'), rest.trim_start_matches('/'));
    if topic.starts_with('/') {
        vec![topic.to_string()]
    } else if let Some(private) = topic.strip_prefix("~/").or_else(|| topic.strip_prefix('~')) {
        vec![join(&join(namespace, node), private)]
    } else {
        let mut names = vec![join(namespace, topic)];
        let root = join("/", topic);
        if !names.contains(&root) {
            names.push(root);
        }
        names
    }
}

/// Up to three recorded names closest to `name` (edit distance, ties by name).
pub fn closest_names<'a>(name: &str, recorded: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    fn distance(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut diagonal = row[0];
            row[0] = i + 1;
            for (j, cb) in b.iter().enumerate() {
                let next = (diagonal + usize::from(ca != *cb)).min(row[j] + 1).min(row[j + 1] + 1);
                diagonal = row[j + 1];
                row[j + 1] = next;
            }
        }
        row[b.len()]
    }
    let mut scored: Vec<(usize, &str)> = recorded.into_iter().map(|r| (distance(name, r), r)).collect();
    scored.sort();
    let limit = name.len().max(4) / 2;
    scored.into_iter().filter(|(d, _)| *d <= limit).take(3).map(|(_, r)| format!("`{r}`")).collect()
}
