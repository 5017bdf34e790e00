//! Dynamically quantised models run on tract's float kernels.
//!
//! `onnxruntime.quantization.quantize_dynamic` (what `yolo export int8=True`
//! and most user scripts call) turns each `Conv` into
//! `DynamicQuantizeLinear -> ConvInteger -> Cast -> Mul(scales)` and each
//! `MatMul` into the same around `MatMulInteger`. tract 0.23 runs the
//! integer products 15-80x slower than onnxruntime; its float products are
//! within 1.5x. So, before tract sees the graph, each `ConvInteger` /
//! `MatMulInteger` whose weights are constants becomes the float operator on
//! the same integers: the activations cast to float less their zero point,
//! the weights dequantised once to float integers less theirs. Products and
//! sums of those integers are exact in float32 up to 2^24, and within a few
//! units in 10^7 past it, far inside the model's own quantisation error, so
//! the outputs are onnxruntime's to float rounding; the activations are still
//! quantised, as the model says, by `DynamicQuantizeLinear` written in float
//! operators (tract's own is a scalar loop, a third of the time). Where the
//! quantiser's scale multiply follows the product, it is folded in (weights
//! dequantised with their scale, activations multiplied by theirs), so tract
//! fuses the bias as it does for a float model: a quantised YOLOv8n then runs
//! at its float speed (0.97-1.09x, `examples/profile_detector`).

use std::collections::{HashMap, HashSet};

use tract_onnx::pb;
use tract_onnx::pb::tensor_proto::DataType;

/// What [`run_integer_ops_as_float`] changed in a graph.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct IntegerOps {
    /// `ConvInteger` / `MatMulInteger` nodes now run as float `Conv` / `MatMul`.
    pub rewritten: usize,
    /// `DynamicQuantizeLinear` nodes now written in float operators.
    pub dynamic_quantizers: usize,
    /// Products whose scale multiply (`Mul(Cast(product), x_scale *
    /// w_scale)`) was folded into them: weights dequantised with their
    /// scale, activations multiplied by theirs.
    pub scales_folded: usize,
    /// Integer nodes left as they are (weights computed at run time, or
    /// zero points of a form not handled), with why: they still run, slowly.
    pub left: Vec<String>,
}

/// Rewrites the graph's `ConvInteger` and `MatMulInteger` nodes (see the
/// module documentation). Nodes it cannot rewrite are left in place and
/// listed in [`IntegerOps::left`].
pub fn run_integer_ops_as_float(graph: &mut pb::GraphProto) -> IntegerOps {
    let mut report = IntegerOps::default();
    let constants: HashMap<String, pb::TensorProto> = constant_tensors(graph);
    // Consumers of each value, to know whether an integer output may become
    // float (it may when only Casts read it, as the quantiser writes).
    let mut consumers: HashMap<&str, Vec<&pb::NodeProto>> = HashMap::new();
    for node in &graph.node {
        for input in &node.input {
            consumers.entry(input.as_str()).or_default().push(node);
        }
    }
    let graph_outputs: HashSet<&str> = graph.output.iter().map(|o| o.name.as_str()).collect();
    let only_cast_reads = |value: &str| {
        !graph_outputs.contains(value)
            && consumers.get(value).is_some_and(|c| c.iter().all(|n| n.op_type == "Cast" && n.domain.is_empty()))
    };

    let folds = scale_folds(graph, &constants, &consumers, &graph_outputs);
    // The Cast and Mul of each fold applied, filled as products are
    // rewritten: they come after their product in the (topological) order.
    let mut folded: HashSet<&str> = HashSet::new();

    let mut nodes = Vec::with_capacity(graph.node.len());
    let mut initializers = Vec::new();
    let mut centred: HashMap<(String, String), String> = HashMap::new();
    let mut dequantized: HashMap<String, String> = HashMap::new();
    for node in &graph.node {
        if node.output.first().is_some_and(|o| folded.contains(o.as_str())) {
            continue;
        }
        let kind = match (node.op_type.as_str(), node.domain.as_str()) {
            ("ConvInteger", "") => Kind::Conv,
            ("MatMulInteger", "") => Kind::MatMul,
            ("DynamicQuantizeLinear", "") if node.input.len() == 1 && node.output.len() == 3 => {
                let centred_name = format!("{}__rovmap_centred", node.output[0]);
                nodes.extend(dynamic_quantizer_in_float(node, &centred_name));
                centred.insert((node.output[0].clone(), node.output[2].clone()), centred_name);
                report.dynamic_quantizers += 1;
                continue;
            }
            _ => {
                nodes.push(node.clone());
                continue;
            }
        };
        let fold = folds.get(&node.output[0]);
        let output_may_be_float = only_cast_reads(&node.output[0]);
        let rewrite = rewrite_one(node, kind, &constants, &mut centred, &mut dequantized, fold, output_may_be_float);
        match rewrite {
            Ok(Rewrite { nodes: new_nodes, weights }) => {
                nodes.extend(new_nodes);
                initializers.push(weights);
                report.rewritten += 1;
                if let Some(fold) = fold {
                    folded.extend(fold.replaced.iter().map(String::as_str));
                    report.scales_folded += 1;
                }
            }
            Err(why) => {
                report.left.push(format!("{} `{}`: {why}", node.op_type, node.name));
                nodes.push(node.clone());
            }
        }
    }
    graph.node = nodes;
    graph.initializer.extend(initializers);
    if report.dynamic_quantizers > 0 {
        for (name, value) in [(ZERO, 0.0), (ONE, 1.0), (LEVELS, 255.0), (ROUNDER, ROUNDER_VALUE)] {
            graph.initializer.push(pb::TensorProto {
                name: name.into(),
                data_type: DataType::Float as i32,
                raw_data: value.to_le_bytes().to_vec(),
                ..Default::default()
            });
        }
    }
    report
}

/// Scalar constants the float quantizers use.
const ZERO: &str = "__rovmap_zero";
const LEVELS: &str = "__rovmap_255";
const ONE: &str = "__rovmap_one";
const ROUNDER: &str = "__rovmap_rounder";
/// 1.5 x 2^23: for |v| < 2^22, `(v + R) - R` is `v` rounded to the nearest
/// integer, ties to even (float addition rounds so), in two vectorised
/// additions; tract's Round is a scalar call a value. Quantised values stay
/// within +-512.
const ROUNDER_VALUE: f32 = 12_582_912.0;

/// `DynamicQuantizeLinear(x) -> (y, y_scale, y_zero_point)` in float
/// operators, to the ONNX definition: the range of `x` widened to hold 0,
/// `y_scale = (max - min) / 255`, `y_zero_point = saturate(round(-min /
/// y_scale))`, `y = saturate(round(x / y_scale) + y_zero_point)` (rounding
/// half to even, saturating to 0..=255). It also writes `centred_name`,
/// `y - y_zero_point` as float, which the float products take instead of
/// casting the uint8 values back (tract's own quantizer is a scalar loop:
/// a third of a quantised YOLOv8n's time). An all-zero `x` gives scale 1, as
/// onnxruntime does (the definition would divide by 0).
fn dynamic_quantizer_in_float(node: &pb::NodeProto, centred_name: &str) -> Vec<pb::NodeProto> {
    let x = node.input[0].as_str();
    let (y, scale, zero_point) = (&node.output[0], &node.output[1], &node.output[2]);
    let name = |what: &str| format!("{y}__rovmap_{what}");
    let round = |input: &str, output: &str| {
        let shifted = format!("{output}__shifted");
        [simple("Add", &[input, ROUNDER], &shifted, node), simple("Sub", &[&shifted, ROUNDER], output, node)]
    };
    let reduce = |op: &str, output: &str| {
        let mut n = simple(op, &[x], output, node);
        n.attribute.push(int_attribute("keepdims", 0));
        n
    };
    let (min, max, lo, hi, range, empty, raw_scale) =
        (name("min"), name("max"), name("lo"), name("hi"), name("range"), name("empty"), name("raw_scale"));
    let (zp_raw, zp_unrounded, zp_rounded, zp_float) =
        (name("zp_raw"), name("zp_unrounded"), name("zp_rounded"), name("zp_float"));
    let (q_raw, q_round, q_shifted, q_float) = (name("q_raw"), name("q_round"), name("q_shifted"), name("q_float"));
    let mut nodes = vec![
        reduce("ReduceMin", &min),
        reduce("ReduceMax", &max),
        simple("Min", &[&min, ZERO], &lo, node),
        simple("Max", &[&max, ZERO], &hi, node),
        simple("Sub", &[&hi, &lo], &range, node),
        simple("Div", &[&range, LEVELS], &raw_scale, node),
        simple("Equal", &[&range, ZERO], &empty, node),
        simple("Where", &[&empty, ONE, &raw_scale], scale, node),
        simple("Sub", &[ZERO, &lo], &zp_raw, node),
        simple("Div", &[&zp_raw, scale], &zp_unrounded, node),
    ];
    nodes.extend(round(&zp_unrounded, &zp_rounded));
    nodes.push(simple("Clip", &[&zp_rounded, ZERO, LEVELS], &zp_float, node));
    nodes.push(simple("Div", &[x, scale], &q_raw, node));
    nodes.extend(round(&q_raw, &q_round));
    nodes.extend([
        simple("Add", &[&q_round, &zp_float], &q_shifted, node),
        simple("Clip", &[&q_shifted, ZERO, LEVELS], &q_float, node),
        simple("Sub", &[&q_float, &zp_float], centred_name, node),
        cast(&q_float, y, DataType::Uint8),
        cast(&zp_float, zero_point, DataType::Uint8),
    ]);
    nodes
}

fn int_attribute(name: &str, value: i64) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Int as i32,
        i: value,
        ..Default::default()
    }
}

/// The scale multiply after an integer product, folded into it: the
/// quantiser writes `Mul(Cast(ConvInteger(..)), Mul(x_scale, w_scale))`,
/// which tract would run as a separate pass over the product.
struct ScaleFold {
    /// Outputs of the `Cast` and `Mul` nodes it replaces.
    replaced: [String; 2],
    /// The `Mul`'s output, which the float product now writes.
    output: String,
    /// The activation's scale (a `DynamicQuantizeLinear` output).
    activation_scale: String,
    /// The weights' scale, one or one per channel.
    weight_scale: Vec<f32>,
}

/// The scale folds of the graph, by integer product output.
fn scale_folds(
    graph: &pb::GraphProto,
    constants: &HashMap<String, pb::TensorProto>,
    consumers: &HashMap<&str, Vec<&pb::NodeProto>>,
    graph_outputs: &HashSet<&str>,
) -> HashMap<String, ScaleFold> {
    let plain = |n: &pb::NodeProto, op: &str| n.op_type == op && n.domain.is_empty();
    let producer: HashMap<&str, &pb::NodeProto> =
        graph.node.iter().flat_map(|n| n.output.iter().map(move |o| (o.as_str(), n))).collect();
    // The scale output of the DynamicQuantizeLinear that quantised each value.
    let activation_scale: HashMap<&str, &str> = (graph.node.iter())
        .filter(|n| plain(n, "DynamicQuantizeLinear") && n.output.len() == 3)
        .map(|n| (n.output[0].as_str(), n.output[1].as_str()))
        .collect();
    let only_reader = |value: &str| match consumers.get(value).map(Vec::as_slice) {
        Some([reader]) if !graph_outputs.contains(value) => Some(*reader),
        _ => None,
    };
    let mut folds = HashMap::new();
    for node in graph.node.iter().filter(|n| plain(n, "ConvInteger") || plain(n, "MatMulInteger")) {
        let fold = (|| {
            let x_scale = *activation_scale.get(node.input.first()?.as_str())?;
            let cast = only_reader(&node.output[0]).filter(|c| plain(c, "Cast"))?;
            let to_float = cast.attribute.iter().any(|a| a.name == "to" && a.i == DataType::Float as i64);
            let mul = only_reader(cast.output.first()?).filter(|m| to_float && plain(m, "Mul"))?;
            let scales = mul.input.iter().find(|i| **i != cast.output[0])?;
            let scales = producer.get(scales.as_str()).filter(|p| plain(p, "Mul") && p.input.len() == 2)?;
            let weight_scale = match (scales.input[0].as_str(), scales.input[1].as_str()) {
                (a, w) | (w, a) if a == x_scale => floats(constants.get(w)?)?,
                _ => return None,
            };
            Some(ScaleFold {
                replaced: [cast.output[0].clone(), mul.output.first()?.clone()],
                output: mul.output[0].clone(),
                activation_scale: x_scale.to_string(),
                weight_scale,
            })
        })();
        if let Some(fold) = fold {
            folds.insert(node.output[0].clone(), fold);
        }
    }
    folds
}

/// The values of a float tensor.
fn floats(tensor: &pb::TensorProto) -> Option<Vec<f32>> {
    if tensor.data_type != DataType::Float as i32 {
        return None;
    }
    if tensor.raw_data.is_empty() {
        return Some(tensor.float_data.clone());
    }
    Some(tensor.raw_data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Conv,
    MatMul,
}

struct Rewrite {
    nodes: Vec<pb::NodeProto>,
    weights: pb::TensorProto,
}

fn rewrite_one(
    node: &pb::NodeProto,
    kind: Kind,
    constants: &HashMap<String, pb::TensorProto>,
    centred: &mut HashMap<(String, String), String>,
    dequantized: &mut HashMap<String, String>,
    fold: Option<&ScaleFold>,
    output_may_be_float: bool,
) -> Result<Rewrite, String> {
    let input = |i: usize| node.input.get(i).filter(|name| !name.is_empty());
    let (Some(x), Some(w)) = (input(0), input(1)) else {
        return Err("it has fewer than two inputs".into());
    };
    let weights = constants.get(w.as_str()).ok_or("its weights are not a constant")?;
    let weight_values = integers(weights).map_err(|e| format!("weights `{w}`: {e}"))?;
    let weight_zero = match input(3) {
        Some(name) => {
            let zero = constants.get(name.as_str()).ok_or("its weight zero point is not a constant")?;
            integers(zero).map_err(|e| format!("weight zero point `{name}`: {e}"))?
        }
        None => vec![0],
    };
    let dims: Vec<usize> = weights.dims.iter().map(|&d| usize::try_from(d).unwrap_or(0)).collect();
    // The axis a per-channel zero point runs along: output channels (the
    // first) for a convolution's weights, columns (the last) for MatMul's B.
    let per_channel_axis = match kind {
        Kind::Conv => 0,
        Kind::MatMul => dims.len().saturating_sub(1),
    };
    let channels = dims.get(per_channel_axis).copied().unwrap_or(0);
    let inner: usize = dims[per_channel_axis + 1..].iter().product();
    if weight_values.len() != dims.iter().product::<usize>() || weight_values.is_empty() {
        return Err(format!("weights `{w}` hold {} values for the shape {:?}", weight_values.len(), weights.dims));
    }
    if weight_zero.len() != 1 && weight_zero.len() != channels {
        return Err(format!("{} weight zero points for {channels} channels", weight_zero.len()));
    }
    let weight_scale = fold.map_or(&[1.0][..], |f| &f.weight_scale[..]);
    if weight_scale.len() != 1 && weight_scale.len() != channels {
        return Err(format!("{} weight scales for {channels} channels", weight_scale.len()));
    }
    // Index of weight `i`'s entry in a per-channel list (or the one entry).
    let channel_of = |len: usize, i: usize| if len == 1 { 0 } else { (i / inner) % channels };
    let float_weights: Vec<f32> = (weight_values.iter().enumerate())
        .map(|(i, &v)| {
            let zero = weight_zero[channel_of(weight_zero.len(), i)];
            (v - zero) as f32 * weight_scale[channel_of(weight_scale.len(), i)]
        })
        .collect();
    let weights_name = format!("{w}__rovmap_float");
    let weights = pb::TensorProto {
        name: weights_name.clone(),
        dims: weights.dims.clone(),
        data_type: DataType::Float as i32,
        raw_data: float_weights.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ..Default::default()
    };

    let mut nodes = Vec::new();
    // Activations: cast to float and centred on their zero point, once per
    // (activation, zero point) pair even when several nodes read them.
    let x_zero = input(2).cloned().unwrap_or_default();
    let activation = match centred.get(&(x.clone(), x_zero.clone())) {
        Some(name) => name.clone(),
        None => {
            let as_float = format!("{x}__rovmap_float");
            nodes.push(cast(x, &as_float, DataType::Float));
            let name = if x_zero.is_empty() {
                as_float
            } else {
                let zero_float = format!("{x_zero}__rovmap_float");
                let name = format!("{x}__rovmap_centred");
                nodes.push(cast(&x_zero, &zero_float, DataType::Float));
                nodes.push(simple("Sub", &[&as_float, &zero_float], &name, node));
                name
            };
            centred.insert((x.clone(), x_zero), name.clone());
            name
        }
    };
    // With the scales folded in, the product is the dequantized one: the
    // activations times their scale, the weights already times theirs.
    let activation = match fold {
        Some(fold) => dequantized
            .entry(activation.clone())
            .or_insert_with(|| {
                let name = format!("{activation}__rovmap_dequantized");
                nodes.push(simple("Mul", &[&activation, &fold.activation_scale], &name, node));
                name
            })
            .clone(),
        None => activation,
    };
    let output = fold.map_or(&node.output[0], |f| &f.output);
    let output_may_be_float = output_may_be_float || fold.is_some();
    let float_output = if output_may_be_float { output.clone() } else { format!("{output}__rovmap_float") };
    let op = match kind {
        Kind::Conv => "Conv",
        Kind::MatMul => "MatMul",
    };
    let mut product = simple(op, &[&activation, &weights_name], &float_output, node);
    if kind == Kind::Conv {
        product.attribute = node.attribute.clone();
    }
    nodes.push(product);
    if !output_may_be_float {
        // Something other than a Cast reads the int32 product: give it one.
        nodes.push(cast(&float_output, output, DataType::Int32));
    }
    Ok(Rewrite { nodes, weights })
}

fn simple(op: &str, inputs: &[&str], output: &str, origin: &pb::NodeProto) -> pb::NodeProto {
    pb::NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.to_string()],
        name: format!("{}__rovmap_{op}_{output}", origin.name),
        op_type: op.into(),
        ..Default::default()
    }
}

fn cast(input: &str, output: &str, to: DataType) -> pb::NodeProto {
    pb::NodeProto {
        input: vec![input.into()],
        output: vec![output.into()],
        name: format!("{output}__rovmap_cast"),
        op_type: "Cast".into(),
        attribute: vec![int_attribute("to", to as i64)],
        ..Default::default()
    }
}

/// Initializers and `Constant` nodes' values, by name.
fn constant_tensors(graph: &pb::GraphProto) -> HashMap<String, pb::TensorProto> {
    let mut constants: HashMap<String, pb::TensorProto> =
        graph.initializer.iter().map(|t| (t.name.clone(), t.clone())).collect();
    for node in graph.node.iter().filter(|n| n.op_type == "Constant" && n.domain.is_empty()) {
        let value = node.attribute.iter().find(|a| a.name == "value").and_then(|a| a.t.clone());
        if let (Some(value), Some(output)) = (value, node.output.first()) {
            constants.insert(output.clone(), value);
        }
    }
    constants
}

/// The values of an int8 or uint8 tensor, widened.
fn integers(tensor: &pb::TensorProto) -> Result<Vec<i32>, String> {
    let signed = match DataType::try_from(tensor.data_type) {
        Ok(DataType::Int8) => true,
        Ok(DataType::Uint8) => false,
        _ => return Err(format!("element type {} is not int8 or uint8", tensor.data_type)),
    };
    if !tensor.raw_data.is_empty() {
        return Ok(tensor.raw_data.iter().map(|&b| if signed { i32::from(b as i8) } else { i32::from(b) }).collect());
    }
    // Without raw bytes, ONNX keeps 8-bit values one per int32.
    Ok(tensor.int32_data.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tensor(name: &str, dims: &[i64], data_type: DataType, raw: Vec<u8>) -> pb::TensorProto {
        pb::TensorProto {
            name: name.into(),
            dims: dims.to_vec(),
            data_type: data_type as i32,
            raw_data: raw,
            ..Default::default()
        }
    }

    fn node(op: &str, inputs: &[&str], output: &str) -> pb::NodeProto {
        pb::NodeProto {
            op_type: op.into(),
            name: format!("{op}_{output}"),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            ..Default::default()
        }
    }

    fn floats(t: &pb::TensorProto) -> Vec<f32> {
        t.raw_data.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
    }

    #[test]
    fn per_channel_zero_points_are_taken_off_each_output_channel() {
        let mut graph = pb::GraphProto {
            node: vec![node("ConvInteger", &["xq", "w", "xz", "wz"], "y"), node("Cast", &["y"], "yf")],
            initializer: vec![
                // Two output channels of 1x1x2 weights, int8.
                tensor("w", &[2, 1, 1, 2], DataType::Int8, vec![5, 251, 0, 10]),
                tensor("wz", &[2], DataType::Int8, vec![1, 2]),
            ],
            ..Default::default()
        };
        let report = run_integer_ops_as_float(&mut graph);
        assert_eq!((report.rewritten, report.left.len()), (1, 0), "{report:?}");
        let weights = graph.initializer.iter().find(|t| t.name == "w__rovmap_float").expect("float weights");
        // 5 - 1, -5 - 1 | 0 - 2, 10 - 2
        assert_eq!(floats(weights), [4.0, -6.0, -2.0, 8.0]);
        let ops: Vec<&str> = graph.node.iter().map(|n| n.op_type.as_str()).collect();
        assert_eq!(ops, ["Cast", "Cast", "Sub", "Conv", "Cast"]);
        // Only a Cast reads y, so the Conv writes it directly.
        assert_eq!(graph.node[3].output, ["y"]);
        assert_eq!(graph.node[3].input, ["xq__rovmap_centred", "w__rovmap_float"]);
    }

    #[test]
    fn matmul_zero_points_run_along_columns_and_an_int_reader_gets_a_cast() {
        let mut graph = pb::GraphProto {
            node: vec![node("MatMulInteger", &["a", "b", "", "bz"], "p"), node("Add", &["p", "p"], "q")],
            initializer: vec![
                tensor("b", &[2, 3], DataType::Uint8, vec![10, 20, 30, 40, 50, 60]),
                tensor("bz", &[3], DataType::Uint8, vec![1, 2, 3]),
            ],
            ..Default::default()
        };
        let report = run_integer_ops_as_float(&mut graph);
        assert_eq!(report.rewritten, 1, "{report:?}");
        let weights = graph.initializer.iter().find(|t| t.name == "b__rovmap_float").expect("float weights");
        assert_eq!(floats(weights), [9.0, 18.0, 27.0, 39.0, 48.0, 57.0]);
        let ops: Vec<&str> = graph.node.iter().map(|n| n.op_type.as_str()).collect();
        // No activation zero point: cast only; the Add reads int32 as before.
        assert_eq!(ops, ["Cast", "MatMul", "Cast", "Add"]);
        assert_eq!(graph.node[2].output, ["p"]);
    }

    /// The quantiser's pattern around a product that cannot be rewritten
    /// keeps its Cast and Mul, so the graph stays whole.
    #[test]
    fn a_scale_fold_is_applied_only_with_its_product() {
        let mut scales = node("Mul", &["x_scale", "w_scale"], "s");
        scales.name = "scales".into();
        let mut graph = pb::GraphProto {
            node: vec![
                pb::NodeProto {
                    op_type: "DynamicQuantizeLinear".into(),
                    input: vec!["x".into()],
                    output: vec!["xq".into(), "x_scale".into(), "xz".into()],
                    ..Default::default()
                },
                scales,
                node("ConvInteger", &["xq", "w_runtime", "xz"], "y"),
                cast("y", "yf", DataType::Float),
                node("Mul", &["yf", "s"], "out"),
            ],
            initializer: vec![tensor("w_scale", &[], DataType::Float, 0.5f32.to_le_bytes().to_vec())],
            ..Default::default()
        };
        let report = run_integer_ops_as_float(&mut graph);
        assert_eq!((report.rewritten, report.scales_folded, report.left.len()), (0, 0, 1), "{report:?}");
        let outputs: Vec<&str> = graph.node.iter().map(|n| n.output[0].as_str()).collect();
        assert!(outputs.contains(&"yf") && outputs.contains(&"out"), "{outputs:?}");
    }

    #[test]
    fn weights_computed_at_run_time_are_left_integer_and_said() {
        let mut graph =
            pb::GraphProto { node: vec![node("ConvInteger", &["xq", "w_runtime"], "y")], ..Default::default() };
        let report = run_integer_ops_as_float(&mut graph);
        assert_eq!(report.rewritten, 0);
        assert!(report.left[0].contains("weights are not a constant"), "{report:?}");
        assert_eq!(graph.node.len(), 1);
    }
}
