//! Exports with NMS inside the graph (`yolo export nms=True`): the graph is
//! cut where the head's output enters the NMS wrapper, and rovmap's own
//! NMS runs on it.
//!
//! Why cut rather than run it: the wrapper filters candidates by score
//! (data-dependent shapes), runs `NonMaxSuppression`, and pads the kept rows
//! to `max_det` with shape arithmetic. tract 0.23 analyses it but then
//! slices `0..max_det` from a shorter tensor (ONNX's Slice clamps; tract's
//! optimised one does not), so it fails on every frame with fewer than
//! `max_det` candidates. Cut, the model is an ordinary YOLOv8/11 head, and
//! the profile's thresholds apply (the baked-in ones were fixed at export).
//!
//! The cut point: ultralytics' `NMSModel` starts with `pred.transpose(-1,
//! -2)` of the head's `[1, 4 + nc, N]` output. That is the first Transpose
//! with `perm = [0, 2, 1]` among the NMS node's ancestors, in graph order.
//! Its boxes are corners (`x1, y1, x2, y2`: the exporter sets the head's
//! `xyxy` for NMS), which [`corners_to_centres`] turns back into ultralytics'
//! usual `cx, cy, w, h`.

use std::collections::{HashMap, HashSet};

use tract_onnx::pb;

/// Cuts `graph` before its `NonMaxSuppression` node, if it has one: the
/// graph's only output becomes the head's `[1, 4 + nc, N]` output (boxes as
/// corners), and the nodes that do not feed it are removed. Returns the
/// new output's name, `None` (graph untouched) when there is no NMS.
///
/// # Errors
///
/// A sentence naming why the cut point was not found.
pub(crate) fn cut_before_nms(graph: &mut pb::GraphProto) -> Result<Option<String>, String> {
    let Some(nms) = graph.node.iter().position(|n| n.op_type == "NonMaxSuppression") else {
        return Ok(None);
    };
    let producer: HashMap<&str, usize> =
        graph.node.iter().enumerate().flat_map(|(i, n)| n.output.iter().map(move |o| (o.as_str(), i))).collect();
    let nms_ancestors = ancestors(graph, &producer, graph.node[nms].input.iter().map(String::as_str));
    let transposes_rows = |node: &pb::NodeProto| {
        node.op_type == "Transpose" && node.attribute.iter().any(|a| a.name == "perm" && a.ints == [0, 2, 1])
    };
    let Some(cut) = (0..graph.node.len()).find(|i| nms_ancestors.contains(i) && transposes_rows(&graph.node[*i]))
    else {
        return Err(format!(
            "it has a NonMaxSuppression node (`{}`), and no Transpose [0, 2, 1] of a [1, 4+nc, N] head output before it, where ultralytics' nms=True wrapper starts; export without nms=True",
            graph.node[nms].name
        ));
    };
    let Some(head_output) = graph.node[cut].input.first().cloned() else {
        return Err(format!("its Transpose `{}` before the NonMaxSuppression has no input", graph.node[cut].name));
    };
    let keep = ancestors(graph, &producer, std::iter::once(head_output.as_str()));
    let mut index = 0;
    graph.node.retain(|_| {
        index += 1;
        keep.contains(&(index - 1))
    });
    graph.output = vec![pb::ValueInfoProto { name: head_output.clone(), ..Default::default() }];
    Ok(Some(head_output))
}

/// The nodes (indices) that compute any of `values`, transitively.
fn ancestors<'a>(
    graph: &'a pb::GraphProto,
    producer: &HashMap<&str, usize>,
    values: impl Iterator<Item = &'a str>,
) -> HashSet<usize> {
    let mut seen = HashSet::new();
    let mut stack: Vec<&str> = values.collect();
    while let Some(value) = stack.pop() {
        if let Some(&node) = producer.get(value) {
            if seen.insert(node) {
                stack.extend(graph.node[node].input.iter().map(String::as_str).filter(|v| !v.is_empty()));
            }
        }
    }
    seen
}

/// Rewrites the box rows of an attribute-major `[1, 4 + nc, n]` output from
/// corners (`x1, y1, x2, y2`) to centres (`cx, cy, w, h`), in place.
pub(crate) fn corners_to_centres(output: &mut [f32], n: usize) {
    if output.len() < 4 * n {
        return;
    }
    let (x, rest) = output.split_at_mut(n);
    let (y, rest) = rest.split_at_mut(n);
    let (x2, rest) = rest.split_at_mut(n);
    let y2 = &mut rest[..n];
    for i in 0..n {
        let (x1, y1) = (x[i], y[i]);
        x[i] = (x1 + x2[i]) / 2.0;
        y[i] = (y1 + y2[i]) / 2.0;
        x2[i] -= x1;
        y2[i] -= y1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(op: &str, inputs: &[&str], output: &str) -> pb::NodeProto {
        pb::NodeProto {
            op_type: op.to_owned(),
            name: output.to_owned(),
            input: inputs.iter().map(|s| (*s).to_owned()).collect(),
            output: vec![output.to_owned()],
            ..Default::default()
        }
    }

    fn transpose(input: &str, output: &str, perm: &[i64]) -> pb::NodeProto {
        let mut n = node("Transpose", &[input], output);
        n.attribute.push(pb::AttributeProto { name: "perm".to_owned(), ints: perm.to_vec(), ..Default::default() });
        n
    }

    #[test]
    fn the_graph_is_cut_at_the_wrappers_first_transpose_and_the_rest_dropped() {
        let mut graph = pb::GraphProto {
            node: vec![
                transpose("images", "early", &[0, 1, 3, 2]),
                node("Conv", &["early"], "head"),
                node("Relu", &["images"], "unused"),
                transpose("head", "rows", &[0, 2, 1]),
                node("Split", &["rows"], "boxes"),
                transpose("boxes", "late", &[0, 2, 1]),
                node("NonMaxSuppression", &["late", "boxes"], "keep"),
                node("Gather", &["rows", "keep"], "dets"),
            ],
            output: vec![pb::ValueInfoProto { name: "dets".to_owned(), ..Default::default() }],
            ..Default::default()
        };
        assert_eq!(cut_before_nms(&mut graph), Ok(Some("head".to_owned())));
        let names: Vec<&str> = graph.node.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(names, ["early", "head"]);
        assert_eq!(graph.output[0].name, "head");
    }

    #[test]
    fn no_nms_leaves_the_graph_alone_and_an_unknown_wrapper_is_named() {
        let mut plain = pb::GraphProto { node: vec![node("Conv", &["images"], "head")], ..Default::default() };
        assert_eq!(cut_before_nms(&mut plain), Ok(None));
        assert_eq!(plain.node.len(), 1);
        let mut other =
            pb::GraphProto { node: vec![node("NonMaxSuppression", &["images"], "keep")], ..Default::default() };
        assert!(cut_before_nms(&mut other).unwrap_err().contains("NonMaxSuppression node (`keep`)"));
    }

    #[test]
    fn corners_become_centres() {
        // Two candidates, one class.
        let mut out = [10.0, 0.0, 2.0, 4.0, 30.0, 10.0, 4.0, 8.0, 0.9, 0.1];
        corners_to_centres(&mut out, 2);
        assert_eq!(out, [20.0, 5.0, 3.0, 6.0, 20.0, 10.0, 2.0, 4.0, 0.9, 0.1]);
    }
}
