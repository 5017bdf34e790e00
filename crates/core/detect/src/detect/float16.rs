//! Float16 exports (`yolo export half=True`) run in float32.
//!
//! Why: tract computes a float16 graph in float16 throughout, accumulating
//! convolutions in it too; onnxruntime keeps more precision. On a tiny
//! ultralytics export (fixtures/detector/ultralytics/v8_half.onnx) tract's
//! float16 boxes were 0.5 px from onnxruntime's, more than the export's own
//! error (onnxruntime's float16 against the float32 export, 0.38 px). Widened
//! at load, the weights keep their float16 values (so the model is the one
//! exported) and the arithmetic is float32: within the export's own error of
//! onnxruntime's, and on CPUs without float16 arithmetic no slower.
//!
//! The rewrite: every float16 initializer, `Constant` value and
//! `ConstantOfShape` value becomes float32 with the same values, every
//! `Cast` to float16 casts to float32 instead, and float16 graph inputs,
//! outputs and value_info are declared float32.

use tract_onnx::pb;
use tract_onnx::pb::tensor_proto::DataType;
use tract_onnx::prelude::f16;

/// Widens a float16 graph to float32 (see the module documentation).
/// Returns how many tensors and casts were rewritten (0: not a float16
/// graph, untouched).
pub(crate) fn run_float16_as_float32(graph: &mut pb::GraphProto) -> usize {
    let mut rewritten = 0;
    for tensor in &mut graph.initializer {
        rewritten += usize::from(widen(tensor));
    }
    for node in graph.node.iter_mut().filter(|n| n.domain.is_empty()) {
        for attribute in &mut node.attribute {
            match (node.op_type.as_str(), attribute.name.as_str()) {
                ("Constant" | "ConstantOfShape", "value") => {
                    if let Some(tensor) = attribute.t.as_mut() {
                        rewritten += usize::from(widen(tensor));
                    }
                }
                ("Cast", "to") if attribute.i == DataType::Float16 as i64 => {
                    attribute.i = DataType::Float as i64;
                    rewritten += 1;
                }
                _ => {}
            }
        }
    }
    if rewritten > 0 {
        for info in graph.input.iter_mut().chain(&mut graph.output).chain(&mut graph.value_info) {
            if let Some(pb::type_proto::Value::TensorType(tensor)) = info.r#type.as_mut().and_then(|t| t.value.as_mut())
            {
                if tensor.elem_type == DataType::Float16 as i32 {
                    tensor.elem_type = DataType::Float as i32;
                }
            }
        }
    }
    rewritten
}

/// Rewrites a float16 tensor as float32 with the same values; `false` for
/// other tensors (and external or malformed float16 data, left for tract
/// to report).
fn widen(tensor: &mut pb::TensorProto) -> bool {
    if tensor.data_type != DataType::Float16 as i32 {
        return false;
    }
    // Float16 values are either raw little-endian bytes or one bit pattern
    // per int32 (ONNX's `int32_data` for 16-bit types).
    let values: Vec<f32> = if !tensor.raw_data.is_empty() {
        if !tensor.raw_data.len().is_multiple_of(2) {
            return false;
        }
        tensor.raw_data.chunks_exact(2).map(|b| f16::from_bits(u16::from_le_bytes([b[0], b[1]])).to_f32()).collect()
    } else {
        tensor.int32_data.iter().map(|&bits| f16::from_bits(bits as u16).to_f32()).collect()
    };
    tensor.data_type = DataType::Float as i32;
    tensor.int32_data.clear();
    tensor.raw_data = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f16_tensor(name: &str, values: &[f32], raw: bool) -> pb::TensorProto {
        let bits: Vec<u16> = values.iter().map(|&v| f16::from_f32(v).to_bits()).collect();
        pb::TensorProto {
            name: name.to_owned(),
            dims: vec![values.len() as i64],
            data_type: DataType::Float16 as i32,
            raw_data: if raw { bits.iter().flat_map(|b| b.to_le_bytes()).collect() } else { Vec::new() },
            int32_data: if raw { Vec::new() } else { bits.iter().map(|&b| i32::from(b)).collect() },
            ..Default::default()
        }
    }

    fn floats(tensor: &pb::TensorProto) -> Vec<f32> {
        assert_eq!(tensor.data_type, DataType::Float as i32);
        tensor.raw_data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
    }

    #[test]
    fn float16_tensors_and_casts_become_float32_with_the_same_values() {
        let values = [0.1, -2.5, 65504.0, 1e-7];
        let expected: Vec<f32> = values.iter().map(|&v| f16::from_f32(v).to_f32()).collect();
        let cast = pb::NodeProto {
            op_type: "Cast".to_owned(),
            attribute: vec![pb::AttributeProto {
                name: "to".to_owned(),
                i: DataType::Float16 as i64,
                ..Default::default()
            }],
            ..Default::default()
        };
        let constant = pb::NodeProto {
            op_type: "Constant".to_owned(),
            attribute: vec![pb::AttributeProto {
                name: "value".to_owned(),
                t: Some(f16_tensor("c", &values, false)),
                ..Default::default()
            }],
            ..Default::default()
        };
        let mut graph = pb::GraphProto {
            initializer: vec![
                f16_tensor("w", &values, true),
                pb::TensorProto { data_type: DataType::Int64 as i32, ..Default::default() },
            ],
            node: vec![cast, constant],
            ..Default::default()
        };
        assert_eq!(run_float16_as_float32(&mut graph), 3);
        assert_eq!(floats(&graph.initializer[0]), expected);
        assert_eq!(graph.initializer[1].data_type, DataType::Int64 as i32);
        assert_eq!(graph.node[0].attribute[0].i, DataType::Float as i64);
        assert_eq!(floats(graph.node[1].attribute[0].t.as_ref().unwrap()), expected);
    }

    #[test]
    fn a_float32_graph_is_untouched() {
        let mut graph = pb::GraphProto {
            initializer: vec![pb::TensorProto {
                data_type: DataType::Float as i32,
                raw_data: vec![0; 4],
                ..Default::default()
            }],
            ..Default::default()
        };
        let before = graph.clone();
        assert_eq!(run_float16_as_float32(&mut graph), 0);
        assert_eq!(graph, before);
    }
}
