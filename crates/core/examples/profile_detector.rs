//! Where tract spends a detector's forward pass, by op type.
//!   cargo run --release -p rovmap-core --example profile_detector -- MODEL.onnx [RUNS] [OUTPUT.f32]
//! With OUTPUT.f32, the first output on the example's input is written there
//! (little-endian f32), for a comparison with another runtime.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)] // reads fixtures, times itself (crates/core/clippy.toml)
use std::collections::BTreeMap;
use std::time::Instant;
use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let args: Vec<String> = std::env::args().collect();
    let path = &args[1];
    let runs: usize = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(20);
    // As rovmap loads it: integer products of a quantised model run as float.
    let onnx = tract_onnx::onnx();
    let mut proto = onnx.proto_model_for_path(path)?;
    if let Some(graph) = proto.graph.as_mut() {
        let integer = rovmap_core::detect::run_integer_ops_as_float(graph);
        eprintln!("{} integer products as float, {} left", integer.rewritten, integer.left.len());
    }
    let model = onnx.model_for_proto_model(&proto)?.into_optimized()?;
    let model = rovmap_core::detect::unfold_inner_axis_softmax(model)?;
    let fact = model.input_fact(0)?.clone();
    let shape: Vec<usize> = fact.shape.as_concrete().unwrap().to_vec();
    let plan = model.into_runnable()?;
    let input: Tensor = tract_ndarray::ArrayD::<f32>::from_shape_fn(shape.clone(), |ix| {
        ((ix[1] * 7 + ix[2] * 3 + ix[3]) % 255) as f32 / 255.0
    })
    .into();
    let mut state = tract_onnx::tract_core::plan::SimpleState::new(&plan)?;
    let mut by_op: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let mut by_node: BTreeMap<usize, (String, f64)> = BTreeMap::new();
    let mut total = 0.0;
    for run in 0..=runs {
        let t0 = Instant::now();
        state.run_plan_with_eval(tvec!(input.clone().into()), |ctx, st, node, inputs| {
            let t = Instant::now();
            let out = tract_onnx::tract_core::plan::eval(ctx, st, node, inputs);
            if run > 0 {
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let e = by_op.entry(node.op().name().to_string()).or_default();
                e.0 += ms;
                e.1 += 1;
                let n = by_node.entry(node.id).or_insert_with(|| {
                    (format!("{} {:?}", node.name, node.op()).chars().take(160).collect::<String>(), 0.0)
                });
                n.1 += ms;
            }
            out
        })?;
        if run > 0 {
            total += t0.elapsed().as_secs_f64() * 1e3;
        }
    }
    let r = runs as f64;
    println!("total {:.2} ms/run (timing each node)", total / r);
    let mut plain = Vec::new();
    for _ in 0..runs {
        let t0 = Instant::now();
        plan.run(tvec!(input.clone().into()))?;
        plain.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    plain.sort_by(f64::total_cmp);
    if let Some(path) = args.get(3) {
        let output = plan.run(tvec!(input.clone().into()))?.remove(0).into_tensor();
        let values = output.try_as_plain_ram()?.as_slice::<f32>()?.to_vec();
        std::fs::write(path, values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())?;
    }
    println!("median {:.2} ms/run (plain runs)", plain[runs / 2]);
    let mut ops: Vec<_> = by_op.into_iter().collect();
    ops.sort_by(|a, b| b.1 .0.total_cmp(&a.1 .0));
    for (op, (ms, n)) in ops {
        println!("{:>8.2} ms  {:>4} nodes  {}", ms / r, n / runs, op);
    }
    let mut nodes: Vec<_> = by_node.into_values().collect();
    nodes.sort_by(|a, b| b.1.total_cmp(&a.1));
    println!("-- top nodes");
    for (name, ms) in nodes.iter().take(25) {
        println!("{:>8.2} ms  {}", ms / r, name);
    }
    Ok(())
}
