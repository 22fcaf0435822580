//! A small channel-last (NHWC) interpreter for the embedded networks, faster than tract on
//! them (docs/profile.md, "Face finder (fsp-detect)").
//!
//! The ONNX graphs (converted from TFLite by tf2onnx) are NCHW convolutions behind one input
//! transpose. Run as they are by tract, their depthwise convolutions, max-pools, packing of the
//! 1×1 convolutions' inputs and element-wise chains cost more than the arithmetic. Here every
//! activation stays channel-last (H × W × C, C contiguous), which makes
//! - a 1×1 convolution one matrix product (HW × Cin)·(Cin × Cout), by `matrixmultiply` through
//!   `ndarray` (AVX2/FMA kernels chosen at run time), the bias written first;
//! - a depthwise convolution a loop over contiguous channel runs that the compiler vectorises;
//! - a full convolution (the first layer, the last ones) an im2col then one product;
//! - the channel padding of the residual branches a copy, the 2×2 max-pool a pass.
//!
//! Element-wise chains are fused when they are: the PReLU written by `tools/onnx_prelu.py`
//! (a·x + (1 − a)·relu(x)) is one pass, as are a residual Add and the Relu or PReLU after it,
//! and a product of one row (FaceMesh's last layers) is computed once, not as a pair. Only the
//! operators and attribute values these graphs use are accepted; anything else is an error
//! at load time.
//! The graph's transposes are layout changes that channel-last storage makes identities: the
//! input is NHWC, and the outputs are transposed to NHWC before being flattened.
use std::collections::HashMap;
use std::io::Cursor;

use tract_onnx::pb;
use tract_onnx::prelude::tract_ndarray::{linalg::general_mat_mul, ArrayView2, ArrayViewMut2};
use tract_onnx::prelude::Framework;

/// An activation: H × W × C, channel last (a flat vector after the graph's final reshapes).
#[derive(Debug, Clone, Default)]
struct Act {
    h: usize,
    w: usize,
    c: usize,
    data: Vec<f32>,
}

/// One input of a step: its value slot and whether this is its last use (then it is moved).
#[derive(Debug, Clone, Copy)]
struct In {
    slot: usize,
    last: bool,
}

/// A depthwise convolution's weights (`w` kh·kw × C row-major) and geometry (pads top, left,
/// bottom, right).
#[derive(Debug)]
struct DepthWise {
    w: Vec<f32>,
    bias: Vec<f32>,
    k: [usize; 2],
    stride: usize,
    pads: [usize; 4],
}

#[derive(Debug)]
enum Op {
    /// (HW × Cin)·w + bias, `w` Cin × Cout row-major.
    Conv1x1 {
        w: Vec<f32>,
        bias: Vec<f32>,
        cin: usize,
        cout: usize,
    },
    /// im2col then a product; `w` (kh·kw·Cin) × Cout row-major, pads top, left, bottom, right.
    ConvFull {
        w: Vec<f32>,
        bias: Vec<f32>,
        k: [usize; 2],
        stride: usize,
        pads: [usize; 4],
        cin: usize,
        cout: usize,
    },
    DepthWise(DepthWise),
    /// a·x + b·relu(x) per channel.
    PRelu {
        a: Vec<f32>,
        b: Vec<f32>,
    },
    Relu,
    /// 1 / (1 + e^(−x)).
    Sigmoid,
    /// x · m per channel.
    MulC {
        m: Vec<f32>,
    },
    Add {
        relu: bool,
    },
    /// PReLU(x + y), a·s + b·relu(s) per channel.
    AddPRelu {
        a: Vec<f32>,
        b: Vec<f32>,
    },
    MaxPool2,
    /// Zero channels appended.
    PadC {
        extra: usize,
    },
    Identity,
    Concat,
}

impl Op {
    /// Floating-point operations of a convolution with `cin` input channels giving `out`
    /// (2 per multiply-add); 0 for the other steps.
    fn flops(&self, cin: usize, out: &Act) -> u64 {
        let pixels = (out.h * out.w) as u64;
        let macs = match self {
            Op::Conv1x1 { cin, cout, .. } => pixels * (*cin * *cout) as u64,
            Op::ConvFull { k, cin, cout, .. } => pixels * (k[0] * k[1] * *cin * *cout) as u64,
            Op::DepthWise(d) => pixels * (d.k[0] * d.k[1] * cin) as u64,
            _ => 0,
        };
        2 * macs
    }

    fn kind(&self) -> &'static str {
        match self {
            Op::Conv1x1 { .. } => "Conv1x1",
            Op::ConvFull { .. } => "ConvFull",
            Op::DepthWise(_) => "DepthWise",
            Op::PRelu { .. } => "PRelu",
            Op::Relu => "Relu",
            Op::Sigmoid => "Sigmoid",
            Op::MulC { .. } => "MulC",
            Op::Add { relu: true } => "Add+Relu",
            Op::Add { relu: false } => "Add",
            Op::AddPRelu { .. } => "Add+PRelu",
            Op::MaxPool2 => "MaxPool2",
            Op::PadC { .. } => "PadC",
            Op::Identity => "Identity",
            Op::Concat => "Concat",
        }
    }
}

#[derive(Debug)]
struct Step {
    op: Op,
    inputs: Vec<In>,
    out: usize,
}

/// A network compiled from ONNX into channel-last steps.
#[derive(Debug)]
pub struct Net {
    steps: Vec<Step>,
    input: usize,
    input_hw: [usize; 2],
    outputs: Vec<usize>,
    slots: usize,
}

/// Errors are messages.
pub type Res<T> = Result<T, String>;

fn ints(n: &pb::NodeProto, name: &str) -> Option<Vec<i64>> {
    n.attribute
        .iter()
        .find(|a| a.name == name)
        .map(|a| a.ints.clone())
}

fn int(n: &pb::NodeProto, name: &str) -> Option<i64> {
    n.attribute.iter().find(|a| a.name == name).map(|a| a.i)
}

/// A constant's dims and values as f32 (f32 or i64 initialisers, raw or typed).
fn constant(t: &pb::TensorProto) -> Res<(Vec<usize>, Vec<f32>)> {
    let dims = t.dims.iter().map(|&d| d as usize).collect();
    let v = match t.data_type {
        1 if !t.raw_data.is_empty() => t
            .raw_data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect(),
        1 => t.float_data.clone(),
        7 if !t.raw_data.is_empty() => t
            .raw_data
            .chunks_exact(8)
            .map(|b| i64::from_le_bytes(b.try_into().expect("8 bytes")) as f32)
            .collect(),
        7 => t.int64_data.iter().map(|&v| v as f32).collect(),
        d => return Err(format!("constant {} has data type {d}", t.name)),
    };
    Ok((dims, v))
}

impl Net {
    /// Compiles the ONNX model `bytes` whose single input is 1 × H × W × 3 (`input_hw`).
    pub fn load(bytes: &[u8], input_hw: [usize; 2]) -> Res<Net> {
        let model = tract_onnx::onnx()
            .proto_model_for_read(&mut Cursor::new(bytes))
            .map_err(|e| e.to_string())?;
        let g = model.graph.as_ref().ok_or("no graph")?;
        let mut consts: HashMap<&str, (Vec<usize>, Vec<f32>)> = HashMap::new();
        for t in &g.initializer {
            consts.insert(&t.name, constant(t)?);
        }
        for n in &g.node {
            if n.op_type == "Constant" {
                let t = n
                    .attribute
                    .iter()
                    .find_map(|a| a.t.as_ref())
                    .ok_or("Constant without a tensor")?;
                consts.insert(&n.output[0], constant(t)?);
            }
        }
        let nodes: Vec<&pb::NodeProto> =
            g.node.iter().filter(|n| n.op_type != "Constant").collect();
        // Consumers of every value (by node index).
        let mut consumers: HashMap<&str, Vec<usize>> = HashMap::new();
        for (i, n) in nodes.iter().enumerate() {
            for x in &n.input {
                consumers.entry(x.as_str()).or_default().push(i);
            }
        }
        let graph_outputs: Vec<&str> = g.output.iter().map(|o| o.name.as_str()).collect();
        let only_use = |v: &str| -> Option<usize> {
            match consumers.get(v).map(Vec::as_slice) {
                Some([i]) if !graph_outputs.contains(&v) => Some(*i),
                _ => None,
            }
        };
        let mut slot_of: HashMap<String, usize> = HashMap::new();
        let mut slots = 0usize;
        let mut new_slot = |name: &str, slot_of: &mut HashMap<String, usize>| {
            slot_of.insert(name.to_string(), slots);
            slots += 1;
            slots - 1
        };
        let input_name = g
            .input
            .iter()
            .map(|i| i.name.as_str())
            .find(|n| !consts.contains_key(n))
            .ok_or("no input")?;
        let input = new_slot(input_name, &mut slot_of);
        let mut steps: Vec<(Op, Vec<String>, String)> = Vec::new();
        let mut fused = vec![false; nodes.len()];
        let konst = |name: &str| {
            consts
                .get(name)
                .ok_or_else(|| format!("{name} is not a constant"))
        };
        for (i, n) in nodes.iter().enumerate() {
            if fused[i] {
                continue;
            }
            let name = || format!("{} ({})", n.name, n.op_type);
            let x = n.input.first().cloned().unwrap_or_default();
            let out = n.output[0].clone();
            let op = match n.op_type.as_str() {
                "Conv" => {
                    let (wd, w) = konst(&n.input[1])?;
                    let (cout, cin_g, kh, kw) = (wd[0], wd[1], wd[2], wd[3]);
                    let bias = match n.input.get(2) {
                        Some(b) if !b.is_empty() => konst(b)?.1.clone(),
                        _ => vec![0.0; cout],
                    };
                    let group = int(n, "group").unwrap_or(1) as usize;
                    let strides = ints(n, "strides").unwrap_or(vec![1, 1]);
                    if strides.len() != 2 || strides[0] != strides[1] {
                        return Err(format!("{}: strides {strides:?}", name()));
                    }
                    if ints(n, "dilations").is_some_and(|d| d.iter().any(|&v| v != 1)) {
                        return Err(format!("{}: dilations", name()));
                    }
                    let p = ints(n, "pads").unwrap_or(vec![0; 4]);
                    // ONNX pads: begin h, begin w, end h, end w.
                    let pads = [p[0] as usize, p[1] as usize, p[2] as usize, p[3] as usize];
                    let stride = strides[0] as usize;
                    if group == 1 && kh == 1 && kw == 1 && stride == 1 && pads == [0; 4] {
                        let mut wt = vec![0.0; cin_g * cout];
                        for co in 0..cout {
                            for ci in 0..cin_g {
                                wt[ci * cout + co] = w[co * cin_g + ci];
                            }
                        }
                        Op::Conv1x1 {
                            w: wt,
                            bias,
                            cin: cin_g,
                            cout,
                        }
                    } else if group == 1 {
                        let kk = kh * kw * cin_g;
                        let mut wt = vec![0.0; kk * cout];
                        for co in 0..cout {
                            for ci in 0..cin_g {
                                for ky in 0..kh {
                                    for kx in 0..kw {
                                        wt[((ky * kw + kx) * cin_g + ci) * cout + co] =
                                            w[((co * cin_g + ci) * kh + ky) * kw + kx];
                                    }
                                }
                            }
                        }
                        Op::ConvFull {
                            w: wt,
                            bias,
                            k: [kh, kw],
                            stride,
                            pads,
                            cin: cin_g,
                            cout,
                        }
                    } else if group == cout && cin_g == 1 {
                        let mut wt = vec![0.0; kh * kw * cout];
                        for c in 0..cout {
                            for t in 0..kh * kw {
                                wt[t * cout + c] = w[c * kh * kw + t];
                            }
                        }
                        Op::DepthWise(DepthWise {
                            w: wt,
                            bias,
                            k: [kh, kw],
                            stride,
                            pads,
                        })
                    } else {
                        return Err(format!("{}: group {group}", name()));
                    }
                }
                "Mul" if consts.contains_key(n.input[1].as_str()) => {
                    let m = konst(&n.input[1])?.1.clone();
                    // PReLU as tools/onnx_prelu.py writes it: Mul(x, a), Relu(x), Mul(relu, b),
                    // Add(ax, brelu), the intermediate values used once.
                    let prelu = (|| {
                        let add = only_use(&out)?;
                        let relu = consumers
                            .get(x.as_str())?
                            .iter()
                            .copied()
                            .find(|&j| nodes[j].op_type == "Relu")?;
                        let mul_b = only_use(&nodes[relu].output[0])?;
                        if nodes[mul_b].op_type != "Mul"
                            || only_use(&nodes[mul_b].output[0])? != add
                        {
                            return None;
                        }
                        let b = consts.get(nodes[mul_b].input[1].as_str())?;
                        if nodes[add].op_type != "Add" || relu < i || mul_b < i || add < i {
                            return None;
                        }
                        Some((relu, mul_b, add, b.1.clone()))
                    })();
                    match prelu {
                        Some((relu, mul_b, add, b)) if b.len() == m.len() => {
                            fused[relu] = true;
                            fused[mul_b] = true;
                            fused[add] = true;
                            // A residual Add just before, whose sum only this PReLU uses: one
                            // pass for both.
                            let sum_only_here =
                                consumers.get(x.as_str()).is_some_and(|c| c.len() == 2)
                                    && !graph_outputs.contains(&x.as_str());
                            if let Some((Op::Add { relu: false }, _, o)) = steps.last() {
                                if *o == x && sum_only_here {
                                    let (_, ins, _) = steps.pop().expect("the Add");
                                    steps.push((
                                        Op::AddPRelu { a: m, b },
                                        ins,
                                        nodes[add].output[0].clone(),
                                    ));
                                    continue;
                                }
                            }
                            steps.push((
                                Op::PRelu { a: m, b },
                                vec![x],
                                nodes[add].output[0].clone(),
                            ));
                            continue;
                        }
                        _ => Op::MulC { m },
                    }
                }
                "Relu" => Op::Relu,
                "Sigmoid" => Op::Sigmoid,
                "Add" => {
                    if n.input.iter().any(|v| consts.contains_key(v.as_str())) {
                        return Err(format!("{}: adding a constant", name()));
                    }
                    match only_use(&out) {
                        Some(j) if nodes[j].op_type == "Relu" => {
                            fused[j] = true;
                            steps.push((
                                Op::Add { relu: true },
                                n.input.clone(),
                                nodes[j].output[0].clone(),
                            ));
                            continue;
                        }
                        _ => Op::Add { relu: false },
                    }
                }
                "MaxPool" => {
                    let k = ints(n, "kernel_shape").unwrap_or_default();
                    let s = ints(n, "strides").unwrap_or_default();
                    let p = ints(n, "pads").unwrap_or(vec![0; 4]);
                    if k != [2, 2] || s != [2, 2] || p.iter().any(|&v| v != 0) {
                        return Err(format!("{}: kernel {k:?} strides {s:?} pads {p:?}", name()));
                    }
                    Op::MaxPool2
                }
                "Pad" => {
                    let p = &konst(&n.input[1])?.1;
                    // NCHW pads: begins n, c, h, w then ends; only channels at the end.
                    let mode_ok = n
                        .attribute
                        .iter()
                        .all(|a| a.name != "mode" || a.s == b"constant");
                    let value_ok = n.input.get(2).is_none_or(|v| {
                        v.is_empty() || konst(v).is_ok_and(|c| c.1.iter().all(|&x| x == 0.0))
                    });
                    if p.len() != 8
                        || p.iter().enumerate().any(|(k, &v)| k != 5 && v != 0.0)
                        || !mode_ok
                        || !value_ok
                    {
                        return Err(format!("{}: pads {p:?}", name()));
                    }
                    Op::PadC {
                        extra: p[5] as usize,
                    }
                }
                "Transpose" => {
                    let perm = ints(n, "perm").unwrap_or_default();
                    if perm != [0, 3, 1, 2] && perm != [0, 2, 3, 1] {
                        return Err(format!("{}: perm {perm:?}", name()));
                    }
                    Op::Identity
                }
                "Reshape" => Op::Identity,
                "Concat" => Op::Concat,
                _ => return Err(format!("{}: operator not supported", name())),
            };
            let ins: Vec<String> = match op {
                Op::Add { .. } | Op::AddPRelu { .. } | Op::Concat => n.input.clone(),
                _ => vec![x],
            };
            steps.push((op, ins, out));
        }
        // Slots, and each input's last use.
        let mut compiled = Vec::with_capacity(steps.len());
        for (op, ins, out) in steps {
            let inputs = ins
                .iter()
                .map(|v| {
                    slot_of
                        .get(v)
                        .map(|&slot| In { slot, last: false })
                        .ok_or_else(|| format!("{v} is used before it is computed"))
                })
                .collect::<Res<Vec<In>>>()?;
            let out = new_slot(&out, &mut slot_of);
            compiled.push(Step { op, inputs, out });
        }
        let outputs = graph_outputs
            .iter()
            .map(|o| {
                slot_of
                    .get(*o)
                    .copied()
                    .ok_or_else(|| format!("output {o} is not computed"))
            })
            .collect::<Res<Vec<usize>>>()?;
        let mut seen = vec![false; slots];
        for &o in &outputs {
            seen[o] = true;
        }
        for s in compiled.iter_mut().rev() {
            for k in 0..s.inputs.len() {
                let slot = s.inputs[k].slot;
                // An input given twice to one step is not moved.
                let twice = s.inputs.iter().filter(|i| i.slot == slot).count() > 1;
                s.inputs[k].last = !seen[slot] && !twice;
                seen[slot] = true;
            }
        }
        Ok(Net {
            steps: compiled,
            input,
            input_hw,
            outputs,
            slots,
        })
    }

    /// Runs the network on `input` (H × W × 3, channel last); the outputs, flattened channel last,
    /// in the graph's order.
    pub fn run(&self, input: Vec<f32>) -> Res<Vec<Vec<f32>>> {
        self.run_timed(input, &mut |_, _, _, _| {})
    }

    /// [`Net::run`], calling `timer` with each step's index, kind, duration and floating-point
    /// operations (2 per multiply-add of a convolution, none counted elsewhere; for profiling).
    pub fn run_timed(
        &self,
        input: Vec<f32>,
        timer: &mut dyn FnMut(usize, &'static str, std::time::Duration, u64),
    ) -> Res<Vec<Vec<f32>>> {
        let [h, w] = self.input_hw;
        if input.len() != h * w * 3 {
            return Err(format!(
                "input has {} values, expected {}",
                input.len(),
                h * w * 3
            ));
        }
        let mut vals: Vec<Option<Act>> = vec![None; self.slots];
        vals[self.input] = Some(Act {
            h,
            w,
            c: 3,
            data: input,
        });
        for (k, s) in self.steps.iter().enumerate() {
            let cin = s
                .inputs
                .first()
                .and_then(|i| vals[i.slot].as_ref())
                .map_or(0, |a| a.c);
            let t = std::time::Instant::now();
            let out = self.eval(s, &mut vals)?;
            let elapsed = t.elapsed();
            timer(k, s.op.kind(), elapsed, s.op.flops(cin, &out));
            vals[s.out] = Some(out);
        }
        self.outputs
            .iter()
            .map(|&o| {
                vals[o]
                    .take()
                    .map(|a| a.data)
                    .ok_or_else(|| "an output is missing".to_string())
            })
            .collect()
    }

    fn eval(&self, s: &Step, vals: &mut [Option<Act>]) -> Res<Act> {
        Ok(match &s.op {
            Op::Conv1x1 { w, bias, cin, cout } => {
                let x = peek(vals, s.inputs[0])?;
                if x.c != *cin {
                    return Err(format!(
                        "1×1 convolution of {} channels, expected {cin}",
                        x.c
                    ));
                }
                let out = gemm(&x.data, x.h * x.w, *cin, w, bias, *cout);
                let (h, w) = (x.h, x.w);
                if s.inputs[0].last {
                    vals[s.inputs[0].slot] = None;
                }
                Act {
                    h,
                    w,
                    c: *cout,
                    data: out,
                }
            }
            Op::ConvFull {
                w,
                bias,
                k,
                stride,
                pads,
                cin,
                cout,
            } => {
                let x = peek(vals, s.inputs[0])?;
                if x.c != *cin {
                    return Err(format!("convolution of {} channels, expected {cin}", x.c));
                }
                conv(x, w, bias, *k, *stride, *pads, *cout)
            }
            Op::DepthWise(d) => {
                let x = peek(vals, s.inputs[0])?;
                if x.c != d.bias.len() {
                    return Err(format!(
                        "depthwise convolution of {} channels, expected {}",
                        x.c,
                        d.bias.len()
                    ));
                }
                depthwise(x, d)
            }
            Op::PRelu { a, b } => {
                let mut x = get(vals, s.inputs[0])?;
                for px in x.data.chunks_exact_mut(a.len()) {
                    for ((v, &a), &b) in px.iter_mut().zip(a).zip(b) {
                        *v = a * *v + b * v.max(0.0);
                    }
                }
                x
            }
            Op::MulC { m } => {
                let mut x = get(vals, s.inputs[0])?;
                for px in x.data.chunks_exact_mut(m.len()) {
                    for (v, &m) in px.iter_mut().zip(m) {
                        *v *= m;
                    }
                }
                x
            }
            Op::Relu => {
                let mut x = get(vals, s.inputs[0])?;
                for v in &mut x.data {
                    *v = v.max(0.0);
                }
                x
            }
            Op::Sigmoid => {
                let mut x = get(vals, s.inputs[0])?;
                for v in &mut x.data {
                    *v = 1.0 / (1.0 + (-v.clamp(-100.0, 100.0)).exp());
                }
                x
            }
            Op::Add { .. } | Op::AddPRelu { .. } => {
                // In place on whichever input is moved.
                let (i, j) = if s.inputs[1].last && !s.inputs[0].last {
                    (s.inputs[1], s.inputs[0])
                } else {
                    (s.inputs[0], s.inputs[1])
                };
                let mut x = get(vals, i)?;
                let y = peek(vals, j)?;
                if x.data.len() != y.data.len() {
                    return Err("adding tensors of different sizes".into());
                }
                if let Op::AddPRelu { a, b } = &s.op {
                    let c = a.len();
                    for (px, py) in x.data.chunks_exact_mut(c).zip(y.data.chunks_exact(c)) {
                        for (((v, &u), &a), &b) in px.iter_mut().zip(py).zip(a).zip(b) {
                            let t = *v + u;
                            *v = a * t + b * t.max(0.0);
                        }
                    }
                } else if matches!(s.op, Op::Add { relu: true }) {
                    for (v, &u) in x.data.iter_mut().zip(&y.data) {
                        *v = (*v + u).max(0.0);
                    }
                } else {
                    for (v, &u) in x.data.iter_mut().zip(&y.data) {
                        *v += u;
                    }
                }
                if j.last {
                    vals[j.slot] = None;
                }
                x
            }
            Op::MaxPool2 => {
                let x = peek(vals, s.inputs[0])?;
                let (ho, wo, c) = (x.h / 2, x.w / 2, x.c);
                let mut data = vec![0.0; ho * wo * c];
                for oy in 0..ho {
                    let r0 = &x.data[(2 * oy) * x.w * c..][..x.w * c];
                    let r1 = &x.data[(2 * oy + 1) * x.w * c..][..x.w * c];
                    let o = &mut data[oy * wo * c..][..wo * c];
                    for ox in 0..wo {
                        let (a, b) = (&r0[2 * ox * c..][..2 * c], &r1[2 * ox * c..][..2 * c]);
                        for (k, v) in o[ox * c..][..c].iter_mut().enumerate() {
                            *v = a[k].max(a[c + k]).max(b[k].max(b[c + k]));
                        }
                    }
                }
                Act {
                    h: ho,
                    w: wo,
                    c,
                    data,
                }
            }
            Op::PadC { extra } => {
                let x = peek(vals, s.inputs[0])?;
                let c = x.c + extra;
                let mut data = vec![0.0; x.h * x.w * c];
                for (o, i) in data.chunks_exact_mut(c).zip(x.data.chunks_exact(x.c)) {
                    o[..x.c].copy_from_slice(i);
                }
                Act {
                    h: x.h,
                    w: x.w,
                    c,
                    data,
                }
            }
            Op::Identity => get(vals, s.inputs[0])?,
            Op::Concat => {
                let mut data = Vec::new();
                for &i in &s.inputs {
                    data.extend_from_slice(&peek(vals, i)?.data);
                }
                let c = data.len();
                Act {
                    h: 1,
                    w: 1,
                    c,
                    data,
                }
            }
        })
    }
}

/// Input `i`: moved out of its slot on its last use, else copied.
fn get(vals: &mut [Option<Act>], i: In) -> Res<Act> {
    let v = if i.last {
        vals[i.slot].take()
    } else {
        vals[i.slot].clone()
    };
    v.ok_or_else(|| "a value is missing".to_string())
}

/// Input `i`, borrowed.
fn peek(vals: &[Option<Act>], i: In) -> Res<&Act> {
    vals[i.slot]
        .as_ref()
        .ok_or_else(|| "a value is missing".to_string())
}

/// (m × k)·(k × n) + bias (per column), all row-major.
fn gemm(x: &[f32], m: usize, k: usize, w: &[f32], bias: &[f32], n: usize) -> Vec<f32> {
    let mut out = vec![0.0; m * n];
    gemm_into(x, m, k, w, bias, n, &mut out);
    out
}

/// `out` (m × n) = (m × k)·(k × n) + bias. Products with k and n both 64 or more (and more than
/// a few rows) go to `matrixmultiply` (through `ndarray`), whose packing then pays; the others
/// (few channels, or one row) to a kernel that takes two rows at a time, 16, 8 then 4 columns
/// at a time (accumulators the compiler keeps in vector registers), then the rest one by one.
fn gemm_into(x: &[f32], m: usize, k: usize, w: &[f32], bias: &[f32], n: usize, out: &mut [f32]) {
    if k >= 64 && n >= 64 && m >= 16 {
        for r in out.chunks_exact_mut(n) {
            r.copy_from_slice(bias);
        }
        let a = ArrayView2::from_shape((m, k), &x[..m * k]).expect("m × k");
        let b = ArrayView2::from_shape((k, n), w).expect("k × n");
        let mut c = ArrayViewMut2::from_shape((m, n), out).expect("m × n");
        general_mat_mul(1.0, &a, &b, 1.0, &mut c);
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above), all that the function needs.
        #[allow(unsafe_code)]
        return unsafe { small_gemm_avx2(x, m, k, w, bias, n, out) };
    }
    small_gemm(x, m, k, w, bias, n, out);
}

/// [`small_gemm`] compiled for AVX2 (as [`depthwise_avx2`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn small_gemm_avx2(
    x: &[f32],
    m: usize,
    k: usize,
    w: &[f32],
    bias: &[f32],
    n: usize,
    out: &mut [f32],
) {
    small_gemm(x, m, k, w, bias, n, out);
}

/// The products `gemm_into` keeps from `matrixmultiply`: two rows at a time.
#[inline(always)]
fn small_gemm(x: &[f32], m: usize, k: usize, w: &[f32], bias: &[f32], n: usize, out: &mut [f32]) {
    let mut r = 0;
    while r + 2 <= m {
        let (o0, o1) = out[r * n..(r + 2) * n].split_at_mut(n);
        rows(&x[r * k..][..k], &x[(r + 1) * k..][..k], w, bias, o0, o1);
        r += 2;
    }
    if r < m {
        row(&x[r * k..][..k], w, bias, &mut out[r * n..][..n]);
    }
}

/// One output row `o` of `gemm_into` from input row `x0` (the last of an odd count; FaceMesh's
/// last layers are one row).
#[inline(always)]
fn row(x0: &[f32], w: &[f32], bias: &[f32], o: &mut [f32]) {
    let n = bias.len();
    let mut nb = 0;
    while nb + 16 <= n {
        block_one::<16>(x0, w, n, nb, bias, o);
        nb += 16;
    }
    if nb + 8 <= n {
        block_one::<8>(x0, w, n, nb, bias, o);
        nb += 8;
    }
    if nb + 4 <= n {
        block_one::<4>(x0, w, n, nb, bias, o);
        nb += 4;
    }
    for j in nb..n {
        let mut s0 = bias[j];
        for (&p, wr) in x0.iter().zip(w.chunks_exact(n)) {
            s0 += p * wr[j];
        }
        o[j] = s0;
    }
}

/// Columns `nb..nb + B` of one output row.
#[inline(always)]
fn block_one<const B: usize>(
    x0: &[f32],
    w: &[f32],
    n: usize,
    nb: usize,
    bias: &[f32],
    o: &mut [f32],
) {
    let mut a0: [f32; B] = bias[nb..nb + B].try_into().expect("B values");
    for (&p, wr) in x0.iter().zip(w.chunks_exact(n)) {
        let wv: &[f32; B] = wr[nb..nb + B].try_into().expect("B values");
        for j in 0..B {
            a0[j] += p * wv[j];
        }
    }
    o[nb..nb + B].copy_from_slice(&a0);
}

/// Two output rows `o0`, `o1` of `gemm_into` from input rows `x0`, `x1`.
#[inline(always)]
fn rows(x0: &[f32], x1: &[f32], w: &[f32], bias: &[f32], o0: &mut [f32], o1: &mut [f32]) {
    let n = bias.len();
    let mut nb = 0;
    while nb + 16 <= n {
        block::<16>(x0, x1, w, n, nb, bias, o0, o1);
        nb += 16;
    }
    if nb + 8 <= n {
        block::<8>(x0, x1, w, n, nb, bias, o0, o1);
        nb += 8;
    }
    if nb + 4 <= n {
        block::<4>(x0, x1, w, n, nb, bias, o0, o1);
        nb += 4;
    }
    for j in nb..n {
        let (mut s0, mut s1) = (bias[j], bias[j]);
        for ((&p, &q), wr) in x0.iter().zip(x1).zip(w.chunks_exact(n)) {
            s0 += p * wr[j];
            s1 += q * wr[j];
        }
        o0[j] = s0;
        o1[j] = s1;
    }
}

/// Columns `nb..nb + B` of two output rows.
#[inline(always)]
fn block<const B: usize>(
    x0: &[f32],
    x1: &[f32],
    w: &[f32],
    n: usize,
    nb: usize,
    bias: &[f32],
    o0: &mut [f32],
    o1: &mut [f32],
) {
    let mut a0: [f32; B] = bias[nb..nb + B].try_into().expect("B values");
    let mut a1 = a0;
    for ((&p, &q), wr) in x0.iter().zip(x1).zip(w.chunks_exact(n)) {
        let wv: &[f32; B] = wr[nb..nb + B].try_into().expect("B values");
        for j in 0..B {
            a0[j] += p * wv[j];
            a1[j] += q * wv[j];
        }
    }
    o0[nb..nb + B].copy_from_slice(&a0);
    o1[nb..nb + B].copy_from_slice(&a1);
}

/// Output size of a convolution along one axis.
fn out_len(len: usize, k: usize, stride: usize, p0: usize, p1: usize) -> usize {
    (len + p0 + p1 - k) / stride + 1
}

/// A full convolution, one output row at a time: that row's patches ((ky, kx, c) order, zeros
/// outside) gathered, then multiplied by `w` ((kh·kw·C) × Cout).
fn conv(
    x: &Act,
    w: &[f32],
    bias: &[f32],
    k: [usize; 2],
    stride: usize,
    pads: [usize; 4],
    cout: usize,
) -> Act {
    let ho = out_len(x.h, k[0], stride, pads[0], pads[2]);
    let wo = out_len(x.w, k[1], stride, pads[1], pads[3]);
    let c = x.c;
    let row = k[0] * k[1] * c;
    let mut cols = vec![0.0; wo * row];
    let mut data = vec![0.0; ho * wo * cout];
    for oy in 0..ho {
        cols.fill(0.0);
        for ox in 0..wo {
            let r = &mut cols[ox * row..][..row];
            for ky in 0..k[0] {
                let iy = (oy * stride + ky) as isize - pads[0] as isize;
                if iy < 0 || iy >= x.h as isize {
                    continue;
                }
                for kx in 0..k[1] {
                    let ix = (ox * stride + kx) as isize - pads[1] as isize;
                    if ix < 0 || ix >= x.w as isize {
                        continue;
                    }
                    let src = &x.data[(iy as usize * x.w + ix as usize) * c..][..c];
                    let dst = &mut r[(ky * k[1] + kx) * c..][..c];
                    if c == 3 {
                        // RGB: three values, not a call to memcpy.
                        dst[0] = src[0];
                        dst[1] = src[1];
                        dst[2] = src[2];
                    } else {
                        dst.copy_from_slice(src);
                    }
                }
            }
        }
        gemm_into(
            &cols,
            wo,
            row,
            w,
            bias,
            cout,
            &mut data[oy * wo * cout..][..wo * cout],
        );
    }
    Act {
        h: ho,
        w: wo,
        c: cout,
        data,
    }
}

/// Depthwise convolution, channel last: for each output row, each tap adds a contiguous run of
/// channels times the tap's weights ([`depthwise_any`], compiled for AVX2 where the CPU has it).
fn depthwise(x: &Act, d: &DepthWise) -> Act {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above), all that the function needs.
        #[allow(unsafe_code)]
        return unsafe { depthwise_avx2(x, d) };
    }
    depthwise_any(x, d)
}

/// [`depthwise_any`] compiled for AVX2 (eight lanes instead of SSE2's four; the same sums in
/// the same order, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn depthwise_avx2(x: &Act, d: &DepthWise) -> Act {
    depthwise_any(x, d)
}

#[inline(always)]
fn depthwise_any(x: &Act, d: &DepthWise) -> Act {
    let DepthWise {
        w,
        bias,
        k,
        stride,
        pads,
    } = d;
    let (k, stride, pads) = (*k, *stride, *pads);
    let c = x.c;
    let ho = out_len(x.h, k[0], stride, pads[0], pads[2]);
    let wo = out_len(x.w, k[1], stride, pads[1], pads[3]);
    let mut data = Vec::with_capacity(ho * wo * c);
    for _ in 0..ho * wo {
        data.extend_from_slice(bias);
    }
    for oy in 0..ho {
        let orow = &mut data[oy * wo * c..][..wo * c];
        for ky in 0..k[0] {
            let iy = (oy * stride + ky) as isize - pads[0] as isize;
            if iy < 0 || iy >= x.h as isize {
                continue;
            }
            let irow = &x.data[iy as usize * x.w * c..][..x.w * c];
            for kx in 0..k[1] {
                let wk = &w[(ky * k[1] + kx) * c..][..c];
                // Output columns whose input column ox·stride + kx − pad is inside.
                let lo = pads[1].saturating_sub(kx).div_ceil(stride);
                let hi = ((x.w + pads[1]).saturating_sub(kx))
                    .div_ceil(stride)
                    .min(wo);
                for ox in lo..hi {
                    let ix = ox * stride + kx - pads[1];
                    let o = &mut orow[ox * c..][..c];
                    let i = &irow[ix * c..][..c];
                    for ((o, &i), &w) in o.iter_mut().zip(i).zip(wk) {
                        *o += i * w;
                    }
                }
            }
        }
    }
    Act {
        h: ho,
        w: wo,
        c,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tract_onnx::prelude::*;

    /// The interpreter against tract on the same graph and a deterministic, varied input.
    fn matches_tract(bytes: &[u8], side: usize) {
        let net = Net::load(bytes, [side, side]).unwrap();
        let input: Vec<f32> = (0..side * side * 3)
            .map(|i| ((i * 7919 % 1000) as f32 / 500.0 - 1.0) * 0.9)
            .collect();
        let ours = net.run(input.clone()).unwrap();
        let plan = tract_onnx::onnx()
            .model_for_read(&mut Cursor::new(bytes))
            .unwrap()
            .with_input_fact(0, f32::fact([1, side, side, 3]).into())
            .unwrap()
            .into_optimized()
            .unwrap()
            .into_runnable()
            .unwrap();
        let t = Tensor::from_shape(&[1, side, side, 3], &input).unwrap();
        let theirs = plan.run(tvec!(t.into())).unwrap();
        assert_eq!(ours.len(), theirs.len());
        for (o, t) in ours.iter().zip(theirs.iter()) {
            let t = t.to_plain_array_view::<f32>().unwrap();
            let t: Vec<f32> = t.iter().copied().collect();
            assert_eq!(o.len(), t.len());
            let scale = t.iter().fold(0f32, |m, v| m.max(v.abs())).max(1.0);
            let worst = o
                .iter()
                .zip(&t)
                .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                worst < 1e-4 * scale,
                "worst difference {worst} (largest value {scale})"
            );
        }
    }

    #[test]
    fn landmark_network_matches_tract() {
        matches_tract(crate::LANDMARK_ONNX, 192);
    }

    #[test]
    fn landmark_v2_network_matches_tract() {
        matches_tract(crate::LANDMARK_V2_ONNX, 256);
    }

    #[test]
    fn detector_network_matches_tract() {
        matches_tract(crate::DETECTOR_ONNX, 128);
    }
}
