//! Loading an ONNX export with tract: checks, sizing, optimisation, running.

use std::collections::HashMap;

use tract_onnx::pb;
use tract_onnx::pb::tensor_shape_proto::dimension::Value as DimValue;
use tract_onnx::prelude::*;

use super::grid_head::{yolox_rows, GridHead};
use super::layout::HeadHint;
use super::names::parse_class_names;
use super::InputConvention;
use super::{DetectorError, DetectorOptions, OutputLayout, DEFAULT_INPUT_SIZE};

/// Largest model input rovmap builds (4096x4096 pixels: 200 MB for the
/// input tensor alone, far more for the activations).
const MAX_INPUT_PIXELS: u64 = 4096 * 4096;

/// The element types an image input can have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum InputType {
    F32,
    F16,
}

/// A prepared model: the optimised plan with what it was checked to be.
#[derive(Debug)]
pub(crate) struct Model {
    plan: Arc<TypedRunnableModel>,
    input_type: InputType,
    pub(crate) input_name: String,
    pub(crate) input_width: u32,
    pub(crate) input_height: u32,
    pub(crate) output_name: String,
    pub(crate) layout: OutputLayout,
    /// How frames become input values (RT-DETR stretches them, YOLOX takes
    /// BGR 0-255 in the top-left corner).
    pub(crate) input: InputConvention,
    /// The head leaves its boxes on the grid: decoded after each run.
    pub(crate) grid: Option<GridHead>,
    /// The graph was cut before its NMS: its boxes are corners, turned into
    /// centres after each run.
    pub(crate) corner_boxes: bool,
    pub(crate) class_names: Vec<String>,
    /// Integer products run as float ones, and those left integer.
    pub(crate) integer_ops: super::IntegerOps,
    /// A float16 graph widened to float32 at load (`detect/float16.rs`).
    pub(crate) float16_widened: bool,
}

/// One dimension of a declared ONNX shape.
#[derive(Clone, Debug, PartialEq)]
enum Dim {
    Fixed(i64),
    /// A named (`dim_param`) or unnamed unknown dimension.
    Symbolic(String),
}

impl std::fmt::Display for Dim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dim::Fixed(v) => write!(f, "{v}"),
            Dim::Symbolic(s) if s.is_empty() => f.write_str("?"),
            Dim::Symbolic(s) => f.write_str(s),
        }
    }
}

fn shape_text<T: std::fmt::Display>(dims: &[T]) -> String {
    let items: Vec<String> = dims.iter().map(ToString::to_string).collect();
    format!("[{}]", items.join(", "))
}

/// `{e:#}`-style chain of a tract error, on one line.
fn chain(e: &TractError) -> String {
    format!("{e:#}").replace('\n', " ")
}

fn elem_type_name(code: i32) -> String {
    pb::tensor_proto::DataType::try_from(code)
        .map(|t| t.as_str_name().to_lowercase())
        .unwrap_or_else(|_| format!("code {code}"))
}

/// The declared shape of a graph input, or `None` if it has no tensor type.
fn declared_shape(info: &pb::ValueInfoProto) -> Option<(i32, Option<Vec<Dim>>)> {
    let Some(pb::type_proto::Value::TensorType(tensor)) = info.r#type.as_ref()?.value.as_ref() else {
        return None;
    };
    let dims = tensor.shape.as_ref().map(|shape| {
        shape
            .dim
            .iter()
            .map(|d| match &d.value {
                Some(DimValue::DimValue(v)) => Dim::Fixed(*v),
                Some(DimValue::DimParam(p)) => Dim::Symbolic(p.clone()),
                None => Dim::Symbolic(String::new()),
            })
            .collect()
    });
    Some((tensor.elem_type, dims))
}

/// The message of a caught panic.
fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".to_owned())
}

/// Ultralytics' `imgsz` metadata, `[h, w]` (or a single `s`), as `(w, h)`.
/// Rewrites every single-axis softmax over a non-trailing axis as
/// elementwise ops: `exp(x - max) / sum(exp(x - max))` along that axis, the
/// lane maximum taken by halving (the max of the two halves, repeated) and
/// tract's reduction for an odd remainder. Same values, in a few passes over
/// contiguous memory.
///
/// Why: YOLOv8's DFL head (ultralytics' exports, and the bundled model) takes
/// a softmax over axis 1 of `[1, 16, 4, anchors]`. tract 0.23 runs a softmax
/// off the last axis one strided lane at a time: 95 ms of a 129 ms forward
/// pass on the bundled model (`cargo run --release -p rovmap-core --example
/// profile_detector`). Rewritten, it takes about 1 ms. (Moving the axis last
/// for tract's row kernel still cost 5 ms on 16-element rows, and tract's
/// max reduction along an inner axis 2.5 ms.) Done after `into_optimized`, so
/// no optimisation pass folds it back.
pub fn unfold_inner_axis_softmax(mut model: TypedModel) -> TractResult<TypedModel> {
    use tract_onnx::tract_core::ops::{
        array::Slice,
        math,
        nn::{Reduce, Reducer, Softmax},
    };
    for id in model.eval_order()? {
        let node = model.node(id);
        let Some(softmax) = node.op_as::<Softmax>() else { continue };
        let rank = model.outlet_fact(node.inputs[0])?.rank();
        let &[axis] = &*softmax.axes else { continue };
        if axis + 1 == rank {
            continue;
        }
        let Some(len) = model.outlet_fact(node.inputs[0])?.shape[axis].as_i64() else { continue };
        let len = len as usize;
        let mut patch = TypedModelPatch::default();
        let input = patch.tap_model(&model, node.inputs[0])?;
        let name = &node.name;
        // The lane maximum by halving (max of the two halves, repeated), as
        // far as the length allows, then tract's reduction for what is left.
        let (mut max, mut len) = (input, len);
        let mut level = 0;
        while len > 1 && len % 2 == 0 {
            let half = len / 2;
            let low = patch.wire_node(format!("{name}.max{level}.low"), Slice::new(axis, 0, half), &[max])?;
            let high = patch.wire_node(format!("{name}.max{level}.high"), Slice::new(axis, half, len), &[max])?;
            max = patch.wire_node(format!("{name}.max{level}"), math::max(), &[low[0], high[0]])?[0];
            (len, level) = (half, level + 1);
        }
        if len > 1 {
            max =
                patch.wire_node(format!("{name}.max"), Reduce { axes: tvec![axis], reducer: Reducer::Max }, &[max])?[0];
        }
        let shifted = patch.wire_node(format!("{name}.shift"), math::sub(), &[input, max])?;
        let exp = patch.wire_node(format!("{name}.exp"), math::exp(), &shifted)?;
        let sum = patch.wire_node(format!("{name}.sum"), Reduce { axes: tvec![axis], reducer: Reducer::Sum }, &exp)?;
        let back = patch.wire_node(format!("{name}.div"), math::div(), &[exp[0], sum[0]])?;
        patch.shunt_outside(&model, OutletId::new(id, 0), back[0])?;
        patch.apply(&mut model)?;
    }
    model.into_compact()
}

/// One value of ultralytics' `args` metadata, a Python dict literal such as
/// `{'batch': 1, 'nms': True, 'dynamic': False}`.
fn metadata_arg<'a>(args: &'a str, key: &str) -> Option<&'a str> {
    let quoted = format!("'{key}':");
    let rest = &args[args.find(&quoted)? + quoted.len()..];
    Some(rest[..rest.find([',', '}']).unwrap_or(rest.len())].trim())
}

fn metadata_imgsz(text: &str) -> Option<(u32, u32)> {
    let values: Vec<u32> = text
        .trim_matches(|c: char| c == '[' || c == ']' || c == '(' || c == ')' || c.is_whitespace())
        .split(',')
        .map(|v| v.trim().parse().ok())
        .collect::<Option<_>>()?;
    match values[..] {
        [s] => Some((s, s)),
        [h, w] => Some((w, h)),
        _ => None,
    }
}

impl Model {
    /// [`Model::load_unguarded`], with a panic inside tract (which some
    /// corrupted graphs trigger, e.g. a pooling kernel of the wrong rank
    /// indexing out of bounds during shape inference) turned into
    /// [`DetectorError::Model`], so that no input bytes can panic the caller.
    pub(crate) fn load(bytes: &[u8], options: DetectorOptions) -> Result<Model, DetectorError> {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| Model::load_unguarded(bytes, options))).unwrap_or_else(
            |panic| {
                Err(DetectorError::Model {
                    stage: "analysed",
                    reason: format!("tract panicked: {}", panic_text(&*panic)),
                })
            },
        )
    }

    fn load_unguarded(bytes: &[u8], options: DetectorOptions) -> Result<Model, DetectorError> {
        if bytes.is_empty() {
            return Err(DetectorError::NotOnnx { reason: "the buffer is empty".to_owned() });
        }
        let onnx = tract_onnx::onnx();
        let mut proto = onnx
            .proto_model_for_read(&mut &bytes[..])
            .map_err(|e| DetectorError::NotOnnx { reason: format!("protobuf decoding failed: {}", chain(&e)) })?;
        let integer_ops = proto.graph.as_mut().map(super::integer_ops::run_integer_ops_as_float).unwrap_or_default();
        let float16_widened = proto.graph.as_mut().map_or(0, super::float16::run_float16_as_float32) > 0;
        let nms_cut = match proto.graph.as_mut().map(super::embedded_nms::cut_before_nms) {
            Some(Err(reason)) => return Err(DetectorError::Model { stage: "loaded", reason }),
            Some(Ok(cut)) => cut.is_some(),
            None => false,
        };
        let graph = match &proto.graph {
            Some(graph) if !graph.output.is_empty() && !graph.node.is_empty() => graph,
            Some(_) => {
                return Err(DetectorError::NotOnnx { reason: "the graph has no nodes or no outputs".to_owned() })
            }
            None => return Err(DetectorError::NotOnnx { reason: "it has no graph".to_owned() }),
        };
        let metadata: HashMap<&str, &str> =
            proto.metadata_props.iter().map(|p| (p.key.as_str(), p.value.as_str())).collect();
        if let Some(task) = metadata.get("task").map(|t| t.trim()) {
            if !task.is_empty() && task != "detect" {
                return Err(DetectorError::Task { task: task.to_owned() });
            }
        }
        if let Some(t) =
            graph.initializer.iter().find(|t| t.data_location == Some(pb::tensor_proto::DataLocation::External as i32))
        {
            return Err(DetectorError::Model {
                stage: "loaded",
                reason: format!(
                    "initializer `{}` is stored in an external data file; export a self-contained .onnx (weights inside)",
                    t.name
                ),
            });
        }

        // ---- the input: one [1, 3, H, W] float image -------------------------
        let initializers: std::collections::HashSet<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
        let inputs: Vec<&pb::ValueInfoProto> =
            graph.input.iter().filter(|i| !initializers.contains(i.name.as_str())).collect();
        let [input] = inputs[..] else {
            return Err(DetectorError::InputCount {
                found: inputs.len(),
                names: inputs.iter().map(|i| format!("`{}`", i.name)).collect::<Vec<_>>().join(", "),
            });
        };
        let input_name = input.name.clone();
        let (elem_type, dims) = declared_shape(input).ok_or_else(|| DetectorError::InputType {
            name: input_name.clone(),
            found: "none (not a tensor)".to_owned(),
        })?;
        let input_type = match pb::tensor_proto::DataType::try_from(elem_type) {
            Ok(pb::tensor_proto::DataType::Float) => InputType::F32,
            Ok(pb::tensor_proto::DataType::Float16) => InputType::F16,
            _ => return Err(DetectorError::InputType { name: input_name, found: elem_type_name(elem_type) }),
        };
        // A missing shape is treated as fully symbolic.
        let dims = dims.unwrap_or_else(|| vec![Dim::Symbolic(String::new()); 4]);
        let shape_error =
            |reason: String| DetectorError::InputShape { name: input_name.clone(), shape: shape_text(&dims), reason };
        let [batch, channels, height, width] = &dims[..] else {
            return Err(shape_error(format!("it has {} dimensions, expected 4", dims.len())));
        };
        if let Dim::Fixed(b) = batch {
            if *b != 1 {
                return Err(shape_error(format!("batch is {b}, expected 1 (export with batch=1 or dynamic)")));
            }
        }
        if let Dim::Fixed(c) = channels {
            if *c != 3 {
                let hint = if matches!(width, Dim::Fixed(3)) { " (channels-last NHWC? expected NCHW)" } else { "" };
                return Err(shape_error(format!("dimension 1 (channels) is {c}, expected 3{hint}")));
            }
        }
        for (what, dim) in [("height", height), ("width", width)] {
            if let Dim::Fixed(v) = dim {
                if *v <= 0 || *v > i64::from(u32::MAX) {
                    return Err(shape_error(format!("{what} is {v}, expected a positive size")));
                }
            }
        }
        let (input_width, input_height) = match (width, height) {
            (Dim::Fixed(w), Dim::Fixed(h)) => {
                let fixed = (*w as u32, *h as u32);
                if let Some(requested) = options.input_size {
                    if requested != fixed {
                        return Err(DetectorError::InputSize {
                            width: requested.0,
                            height: requested.1,
                            reason: format!(
                                "the model's input `{input_name}` has the fixed size {}x{} (width x height); leave DetectorOptions::input_size unset or set it to that",
                                fixed.0, fixed.1
                            ),
                        });
                    }
                }
                fixed
            }
            _ => {
                let size = options
                    .input_size
                    .or_else(|| metadata.get("imgsz").and_then(|s| metadata_imgsz(s)))
                    .unwrap_or(DEFAULT_INPUT_SIZE);
                let fixed_part = |dim: &Dim, requested: u32| match dim {
                    Dim::Fixed(v) if *v != i64::from(requested) => Some(*v),
                    _ => None,
                };
                if let Some(v) = fixed_part(width, size.0) {
                    return Err(DetectorError::InputSize {
                        width: size.0,
                        height: size.1,
                        reason: format!("the model's input width is fixed at {v}"),
                    });
                }
                if let Some(v) = fixed_part(height, size.1) {
                    return Err(DetectorError::InputSize {
                        width: size.0,
                        height: size.1,
                        reason: format!("the model's input height is fixed at {v}"),
                    });
                }
                let stride = metadata.get("stride").and_then(|s| s.trim().parse::<u32>().ok()).unwrap_or(1);
                if size.0 == 0
                    || size.1 == 0
                    || !size.0.is_multiple_of(stride.max(1))
                    || !size.1.is_multiple_of(stride.max(1))
                {
                    return Err(DetectorError::InputSize {
                        width: size.0,
                        height: size.1,
                        reason: format!("expected positive multiples of the model's stride {stride}"),
                    });
                }
                size
            }
        };
        // Checked before tract sizes a single tensor: a model (or a request)
        // declaring a 30000x30000 input would otherwise abort allocating.
        if u64::from(input_width) * u64::from(input_height) > MAX_INPUT_PIXELS {
            return Err(DetectorError::InputSize {
                width: input_width,
                height: input_height,
                reason: format!(
                    "larger than rovmap's limit of {MAX_INPUT_PIXELS} input pixels (4096x4096); YOLO models run at 320-1280"
                ),
            });
        }

        // ---- names and the end-to-end flag from the metadata ------------------
        let (class_names, names_origin) = match options.class_names {
            Some(names) => (Some(names), "DetectorOptions::class_names"),
            None => match metadata.get("names") {
                Some(text) => (
                    Some(parse_class_names(text).map_err(|e| DetectorError::MetadataNames {
                        reason: match e {
                            DetectorError::ClassNames { reason } => reason,
                            other => other.to_string(),
                        },
                    })?),
                    "the model's metadata `names`",
                ),
                None => (None, ""),
            },
        };
        let is_true = |v: &str| matches!(v.trim().to_ascii_lowercase().as_str(), "true" | "1");
        // `nms=True` puts NonMaxSuppression in the graph, and its rows are
        // the end-to-end ones (x1, y1, x2, y2, score, class); once the graph
        // is cut before it (`embedded_nms`), the head is an ordinary one.
        let head = if metadata.get("head").is_some_and(|h| h.trim() == "RTDETRDecoder") {
            HeadHint::RtDetr
        } else if !nms_cut
            && (metadata.get("end2end").is_some_and(|v| is_true(v))
                || metadata.get("args").and_then(|a| metadata_arg(a, "nms")).is_some_and(is_true))
        {
            HeadHint::EndToEnd
        } else {
            HeadHint::Unknown
        };

        // ---- tract: load, fix the input, analyse --------------------------------
        // A dynamic export (`yolo export dynamic=True`) names its sizes as
        // symbols in every declared intermediate shape too (onnxslim writes
        // them as value_info): with the input fixed to concrete sizes, tract
        // would fail to unify `batch` with 1. The fixed input decides them all.
        // So does a cut `nms=True` export, whose value_info names the
        // data-dependent lengths of the wrapper.
        let onnx = if nms_cut || dims.iter().any(|d| matches!(d, Dim::Symbolic(_))) {
            onnx.with_ignore_value_info(true).with_ignore_output_shapes(true)
        } else {
            onnx
        };
        let mut model = onnx
            .model_for_proto_model(&proto)
            .map_err(|e| DetectorError::Model { stage: "loaded", reason: chain(&e) })?;
        let datum_type = match input_type {
            InputType::F32 => f32::datum_type(),
            InputType::F16 => f16::datum_type(),
        };
        let input_shape = [1usize, 3, input_height as usize, input_width as usize];
        model
            .set_input_fact(0, InferenceFact::dt_shape(datum_type, input_shape))
            .map_err(|e| DetectorError::Model { stage: "loaded", reason: chain(&e) })?;
        let mut typed = model.into_typed().map_err(|e| DetectorError::Model {
            stage: "analysed",
            reason: format!("at input size {input_width}x{input_height}: {}", chain(&e)),
        })?;

        // ---- the detection output: the first rank-3 one ----------------------------
        let outlets =
            typed.output_outlets().map_err(|e| DetectorError::Model { stage: "analysed", reason: chain(&e) })?.to_vec();
        let output_name = |ix: usize| {
            graph.output.get(ix).map_or_else(|| typed.node(outlets[ix].node).name.clone(), |o| o.name.clone())
        };
        let facts: Vec<TypedFact> = outlets
            .iter()
            .map(|&o| typed.outlet_fact(o).cloned())
            .collect::<TractResult<_>>()
            .map_err(|e| DetectorError::Model { stage: "analysed", reason: chain(&e) })?;
        let fact_shape = |fact: &TypedFact| fact.shape.iter().map(|d| d.to_string()).collect::<Vec<_>>();
        let Some(ix) = facts.iter().position(|f| f.rank() == 3) else {
            return Err(DetectorError::NotADetector {
                name: output_name(0),
                shape: shape_text(&fact_shape(&facts[0])),
                detail: if facts.len() > 1 {
                    format!(" (none of its {} outputs has rank 3)", facts.len())
                } else {
                    String::new()
                },
            });
        };
        let name = output_name(ix);
        let fact = &facts[ix];
        let shape = shape_text(&fact_shape(fact));
        let not_detector =
            |detail: String| DetectorError::NotADetector { name: name.clone(), shape: shape.clone(), detail };
        if !matches!(fact.datum_type, DatumType::F32 | DatumType::F16 | DatumType::F64) {
            return Err(not_detector(format!("; its element type is {:?}, expected a float", fact.datum_type)));
        }
        let Some(concrete) = fact.shape.as_concrete().map(<[usize]>::to_vec) else {
            return Err(not_detector(format!("; its shape is not fixed at input size {input_width}x{input_height}")));
        };
        // With names, their count picks the layout; if no layout fits it but
        // the shape alone makes sense, the names are what is wrong.
        let layout = match OutputLayout::from_output_shape(&concrete, class_names.as_ref().map(Vec::len), head) {
            Ok(layout) => layout,
            Err(detail) => match (&class_names, OutputLayout::from_output_shape(&concrete, None, head)) {
                (Some(_), Ok(layout)) => layout,
                _ => return Err(not_detector(detail)),
            },
        };
        if nms_cut && !matches!(layout, OutputLayout::YoloV8 { .. }) {
            return Err(not_detector(format!(
                "; cut before its NonMaxSuppression, the head is {layout}, expected ultralytics' [1, 4+nc, N]"
            )));
        }
        let class_names = match (class_names, layout.num_classes()) {
            (Some(names), Some(nc)) if names.len() != nc => {
                return Err(DetectorError::ClassCount {
                    origin: names_origin,
                    given: names.len(),
                    expected: nc,
                    output: name,
                    shape,
                });
            }
            (Some(names), _) => names,
            (None, Some(nc)) => (0..nc).map(|c| format!("class{c}")).collect(),
            (None, None) => Vec::new(),
        };

        // ---- optimise once, for that output only ----------------------------------
        typed
            .select_output_outlets(&[outlets[ix]])
            .map_err(|e| DetectorError::Model { stage: "optimised", reason: chain(&e) })?;
        let plan = typed
            .into_optimized()
            .and_then(unfold_inner_axis_softmax)
            .and_then(|m| m.into_runnable())
            .map_err(|e| DetectorError::Model { stage: "optimised", reason: chain(&e) })?;
        let mut model = Model {
            plan,
            input_type,
            input_name,
            input_width,
            input_height,
            output_name: name,
            layout,
            input: if head == HeadHint::RtDetr { InputConvention::STRETCHED } else { InputConvention::ULTRALYTICS },
            grid: None,
            corner_boxes: nms_cut,
            class_names,
            integer_ops,
            float16_widened,
        };
        if let Err(undecoded) = model.check_boxes_are_in_pixels() {
            // Boxes left on the grid: as many rows as YOLOX's three grids
            // have cells (YOLOX), or three times that (raw YOLOv5), and no
            // ultralytics metadata saying otherwise.
            let rows = yolox_rows(input_width, input_height);
            let plain = head == HeadHint::Unknown && !metadata.contains_key("stride");
            let grid = match model.layout {
                OutputLayout::YoloV5 { num_candidates, .. } if plain && Some(num_candidates) == rows => GridHead::Yolox,
                OutputLayout::YoloV5 { num_candidates, .. } if plain && rows.map(|r| 3 * r) == Some(num_candidates) => {
                    match options.anchors {
                        Some(anchors) if anchors.len() == 9 => GridHead::YoloV5 { anchors },
                        given => return Err(DetectorError::Anchors { given: given.map_or(0, |a| a.len()) }),
                    }
                }
                _ => return Err(undecoded),
            };
            if grid == GridHead::Yolox {
                model.input = InputConvention::YOLOX;
            }
            model.grid = Some(grid);
            model.check_boxes_are_in_pixels()?;
        }
        Ok(model)
    }

    /// Runs the model once on a grey frame (the letterbox padding colour)
    /// and checks that its box centres span the input, as a head decoding
    /// boxes to pixels gives whatever the frame: its anchors cover the image.
    /// Normalised (0-1) boxes or undecoded grid offsets reach a small part of
    /// it and would give tiny boxes, or none, with no error.
    fn check_boxes_are_in_pixels(&self) -> Result<(), DetectorError> {
        let grey = f32::from(super::PAD_VALUE) / self.input.divisor;
        let output = self.run(vec![grey; 3 * self.input_width as usize * self.input_height as usize])?;
        let Some((cx, cy)) = self.layout.largest_centre(&output) else { return Ok(()) };
        let (width, height) = (self.input_width, self.input_height);
        if cx < width as f32 / 4.0 && cy < height as f32 / 4.0 {
            return Err(DetectorError::Undecoded { cx, cy, width, height });
        }
        Ok(())
    }

    /// Runs the plan on an NCHW `f32` input of the model's size and returns
    /// the detection output as `f32`, row-major.
    /// A panic inside tract becomes [`DetectorError::Inference`].
    pub(crate) fn run(&self, input_nchw: Vec<f32>) -> Result<Vec<f32>, DetectorError> {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.run_unguarded(input_nchw))).unwrap_or_else(
            |panic| Err(DetectorError::Inference { reason: format!("tract panicked: {}", panic_text(&*panic)) }),
        )
    }

    fn run_unguarded(&self, input_nchw: Vec<f32>) -> Result<Vec<f32>, DetectorError> {
        let inference = |e: TractError| DetectorError::Inference { reason: chain(&e) };
        let shape = (1, 3, self.input_height as usize, self.input_width as usize);
        let input = tract_ndarray::Array4::from_shape_vec(shape, input_nchw)
            .map_err(|e| DetectorError::Inference { reason: e.to_string() })?
            .into_tensor();
        let input = match self.input_type {
            InputType::F32 => input,
            InputType::F16 => input.cast_to::<f16>().map_err(inference)?.into_owned(),
        };
        let outputs = self.plan.run(tvec![input.into_tvalue()]).map_err(inference)?;
        let output = outputs
            .first()
            .ok_or_else(|| DetectorError::Inference { reason: "the model returned no output".to_owned() })?;
        let expected: usize = self.layout.output_shape().iter().product();
        let output = output.cast_to::<f32>().map_err(inference)?;
        let mut values =
            output.try_as_plain_ram().and_then(|v| v.as_slice::<f32>().map(<[f32]>::to_vec)).map_err(inference)?;
        if values.len() != expected {
            return Err(DetectorError::Inference {
                reason: format!(
                    "output has {} values, expected {expected} for shape {:?}",
                    values.len(),
                    self.layout.output_shape()
                ),
            });
        }
        match self.layout {
            OutputLayout::YoloV8 { num_candidates, .. } if self.corner_boxes => {
                super::embedded_nms::corners_to_centres(&mut values, num_candidates);
            }
            OutputLayout::YoloV5 { num_classes, .. } => {
                if let Some(grid) = &self.grid {
                    grid.decode(&mut values, 5 + num_classes, self.input_width, self.input_height);
                }
            }
            _ => {}
        }
        Ok(values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rewrite gives tract's own softmax values, on an axis that halves
    /// twice and leaves an odd remainder (12 -> 6 -> 3), with large logits
    /// (which overflow `exp` unless the maximum is subtracted).
    #[test]
    fn unfolded_softmax_matches_tracts_softmax() {
        use tract_onnx::tract_core::ops::nn::{Softmax, SoftmaxKind};
        let mut model = TypedModel::default();
        let source = model.add_source("x", f32::fact([2, 12, 5])).unwrap();
        let softmax = Softmax { axes: tvec![1], quant_output_dt: None, kind: SoftmaxKind::Softmax };
        let out = model.wire_node("softmax", softmax, &[source]).unwrap();
        model.select_output_outlets(&out).unwrap();
        let x = tract_ndarray::Array3::from_shape_fn((2, 12, 5), |(a, b, c)| {
            ((a * 60 + b * 5 + c) as f32 * 7.3).sin() * 200.0
        });
        let run = |m: TypedModel| {
            let out =
                m.into_runnable().unwrap().run(tvec![Tensor::from(x.clone()).into()]).unwrap().remove(0).into_tensor();
            out.try_as_plain_ram().unwrap().as_slice::<f32>().unwrap().to_vec()
        };
        let reference = run(model.clone());
        let unfolded = unfold_inner_axis_softmax(model).unwrap();
        assert!(unfolded.nodes().iter().all(|n| n.op_as::<Softmax>().is_none()), "softmax left in the graph");
        let got = run(unfolded);
        assert!(got.iter().all(|v| v.is_finite()));
        let worst = reference.iter().zip(&got).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(worst < 1e-6, "largest difference {worst}");
    }

    #[test]
    fn args_metadata_values() {
        let args = "{'data': None, 'batch': 1, 'nms': True, 'dynamic': False}";
        assert_eq!(metadata_arg(args, "nms"), Some("True"));
        assert_eq!(metadata_arg(args, "dynamic"), Some("False"));
        assert_eq!(metadata_arg(args, "half"), None);
    }

    #[test]
    fn imgsz_metadata_is_height_then_width() {
        assert_eq!(metadata_imgsz("[480, 640]"), Some((640, 480)));
        assert_eq!(metadata_imgsz("640"), Some((640, 640)));
        assert_eq!(metadata_imgsz("[1, 2, 3]"), None);
        assert_eq!(metadata_imgsz("x"), None);
    }

    #[test]
    fn not_onnx_bytes() {
        for bytes in [&b""[..], b"hello, this is not a protobuf \xff\xff\xff\xff", &[0x0a, 0x80]] {
            match Model::load(bytes, DetectorOptions::default()) {
                Err(DetectorError::NotOnnx { reason }) => assert!(!reason.is_empty()),
                other => panic!("{bytes:?}: {other:?}"),
            }
        }
    }
}
