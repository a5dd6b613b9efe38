//! Finite-difference gradient checks (PyTorch `gradcheck` style), public so
//! that `nn` and `algo` tests use them too.
//!
//! The loss is rebuilt on a fresh `Tape<f64>` for every perturbed input.
//! Two modes ([`GradCheck::freeze_detach`]):
//! - **frozen** ([`check_gradients`]): on perturbed passes every `detach` returns
//!   the value it had in the unperturbed pass, so a loss with an intended
//!   stop-gradient is checked against the derivative it claims;
//! - **full** ([`check_full_gradients`]): `detach` recomputes its value, so the
//!   check compares against the loss's true derivative and a stray `detach` on
//!   a differentiable path fails it (use it wherever no stop-gradient is intended).
//!
//! Tolerances. With step `h` in f64 the central difference has truncation error
//! ≈ `h²/6·|f'''|` (≈ 2e-13 at `h = 1e-6` for O(1) third derivatives) and
//! round-off ≈ `1e-16·|L|/h` (≈ 1e-10 for `|L| ≈ 1`), so [`ATOL`] = 1e-7 and
//! [`RTOL`] = 1e-6 leave two to three orders of headroom yet catch a 0.01 %
//! error in any entry of size ≥ 1e-3. Since many entries are small, each input's
//! whole gradient is also compared on its norm: `‖a − n‖₂ ≤ ATOL + NORM_RTOL·‖n‖₂`.
//!
//! Coverage: an op kind counts as checked ([`op_kinds_checked`]) only when a
//! passing check propagated a non-zero gradient through a node of that kind
//! (its backward rule handed a non-zero gradient to an input; for `leaf`, a
//! non-zero leaf gradient; for the stop-gradients `constant` and `detach`, the
//! node fed a node that received a non-zero gradient, and a `detach` had a
//! differentiable input, so it really cut a gradient).

use super::{Array, Op, Scalar, Tape, Var};
use ndarray::ArrayD;
use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};

/// Default central-difference step (f64).
pub const EPS: f64 = 1e-6;
/// Default absolute tolerance per entry.
pub const ATOL: f64 = 1e-7;
/// Default relative tolerance per entry (to the numeric value).
pub const RTOL: f64 = 1e-6;
/// Default relative tolerance on each input's gradient norm.
pub const NORM_RTOL: f64 = 1e-6;

static CHECKED: Mutex<BTreeSet<&'static str>> = Mutex::new(BTreeSet::new());

/// Settings of one finite-difference check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradCheck {
    /// Central-difference step `h`.
    pub eps: f64,
    /// Absolute tolerance per entry (and on each norm).
    pub atol: f64,
    /// Relative tolerance per entry.
    pub rtol: f64,
    /// Relative tolerance on each input's gradient norm.
    pub norm_rtol: f64,
    /// Hold every `detach` at its unperturbed value (true) or recompute it (false).
    pub freeze_detach: bool,
}

impl Default for GradCheck {
    /// [`EPS`], [`ATOL`], [`RTOL`], [`NORM_RTOL`], detaches frozen.
    fn default() -> Self {
        GradCheck {
            eps: EPS,
            atol: ATOL,
            rtol: RTOL,
            norm_rtol: NORM_RTOL,
            freeze_detach: true,
        }
    }
}

/// What a passing check measured.
#[derive(Clone, Debug, Default)]
pub struct GradReport {
    /// Largest `|analytic − numeric|` over all entries.
    pub max_abs_err: f64,
    /// Largest `‖a − n‖₂ / ‖n‖₂` over the inputs (inputs with `‖n‖ = 0` skipped).
    pub max_norm_rel_err: f64,
    /// `‖n‖₂` of all numeric gradients together.
    pub grad_norm: f64,
    /// Number of checked entries.
    pub entries: usize,
    /// Op kinds a non-zero gradient was propagated through (see the module doc).
    pub propagated: BTreeSet<&'static str>,
}

impl GradCheck {
    /// The full derivative: default tolerances, detaches recomputed.
    pub fn full() -> Self {
        GradCheck {
            freeze_detach: false,
            ..GradCheck::default()
        }
    }

    /// The same settings with step `h`.
    pub fn with_eps(self, eps: f64) -> Self {
        GradCheck { eps, ..self }
    }

    /// Checks the tape's gradient of the scalar loss `f(tape, leaves)` against
    /// central differences, passing when `|a − n| ≤ atol + rtol·|n|` for every
    /// element of every input and `‖a − n‖₂ ≤ atol + norm_rtol·‖n‖₂` for every
    /// input. `f` must build the same graph for any input values. On success the
    /// propagated op kinds are added to [`op_kinds_checked`]. Returns `Err`
    /// naming the input index, element, analytic and numeric values on mismatch.
    pub fn run(
        &self,
        f: impl Fn(&mut Tape<f64>, &[Var]) -> Var,
        inputs: &[Array<f64>],
    ) -> Result<GradReport, String> {
        let mut work: Vec<Array<f64>> = inputs
            .iter()
            .map(|x| x.as_standard_layout().into_owned())
            .collect();
        let mut tape = Tape::new();
        let vars: Vec<Var> = work.iter().map(|x| tape.leaf(x.clone())).collect();
        let loss = f(&mut tape, &vars);
        if tape.value(loss).len() != 1 {
            return Err(format!(
                "loss must have one element, has shape {:?}",
                tape.shape(loss)
            ));
        }
        let base = tape.scalar(loss);
        if !base.is_finite() {
            return Err(format!("loss is not finite: {base}"));
        }
        let mut passed = Vec::new();
        let grads = tape.backward_traced(loss, Some(&mut passed));
        let analytic: Vec<Array<f64>> = vars
            .iter()
            .zip(&work)
            .map(|(&v, x)| {
                grads
                    .get(v)
                    .cloned()
                    .unwrap_or_else(|| Array::zeros(x.raw_dim()))
            })
            .collect();
        let kinds: BTreeSet<&'static str> = tape.nodes.iter().map(|n| n.op.kind()).collect();
        let propagated = propagated_kinds(&tape, &passed, &analytic);
        let frozen: Option<Arc<Vec<Array<f64>>>> = self.freeze_detach.then(|| {
            Arc::new(
                tape.nodes
                    .iter()
                    .filter(|n| matches!(n.op, Op::Detach { .. }))
                    .map(|n| n.value.clone())
                    .collect(),
            )
        });

        let eval = |tape: &mut Tape<f64>, work: &[Array<f64>]| -> f64 {
            tape.clear();
            tape.frozen_detach = frozen.clone();
            let vars: Vec<Var> = work.iter().map(|x| tape.leaf(x.clone())).collect();
            let l = f(tape, &vars);
            tape.scalar(l)
        };
        let mut report = GradReport {
            propagated,
            ..GradReport::default()
        };
        let mut total_sq = 0.0;
        for i in 0..work.len() {
            if analytic[i].shape() != work[i].shape() {
                return Err(format!(
                    "input {i}: gradient shape {:?} != {:?}",
                    analytic[i].shape(),
                    work[i].shape()
                ));
            }
            let an = analytic[i].as_standard_layout().into_owned();
            let an = an.as_slice().expect("standard layout");
            let (mut err_sq, mut num_sq) = (0.0, 0.0);
            for (j, &a) in an.iter().enumerate() {
                let x0 = work[i].as_slice().expect("standard layout")[j];
                work[i].as_slice_mut().expect("standard layout")[j] = x0 + self.eps;
                let lp = eval(&mut tape, &work);
                work[i].as_slice_mut().expect("standard layout")[j] = x0 - self.eps;
                let lm = eval(&mut tape, &work);
                work[i].as_slice_mut().expect("standard layout")[j] = x0;
                let numeric = (lp - lm) / (2.0 * self.eps);
                let err = (a - numeric).abs();
                let ok = err <= self.atol + self.rtol * numeric.abs();
                if !ok {
                    return Err(format!(
                        "input {i} element {:?} (shape {:?}): analytic {a:.10e}, numeric {numeric:.10e} (h {:e}); ops {:?}",
                        unravel(j, work[i].shape()),
                        work[i].shape(),
                        self.eps,
                        kinds
                    ));
                }
                report.max_abs_err = report.max_abs_err.max(err);
                err_sq += err * err;
                num_sq += numeric * numeric;
            }
            let (err_n, num_n) = (err_sq.sqrt(), num_sq.sqrt());
            let ok = err_n <= self.atol + self.norm_rtol * num_n;
            if !ok {
                return Err(format!(
                    "input {i} (shape {:?}): ‖analytic − numeric‖ {err_n:.3e} > {:e} + {:e}·‖numeric‖ ({num_n:.3e}) (h {:e}); ops {:?}",
                    work[i].shape(),
                    self.atol,
                    self.norm_rtol,
                    self.eps,
                    kinds
                ));
            }
            if num_n > 0.0 {
                report.max_norm_rel_err = report.max_norm_rel_err.max(err_n / num_n);
            }
            total_sq += num_sq;
            report.entries += an.len();
        }
        report.grad_norm = total_sq.sqrt();
        CHECKED
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend(report.propagated.iter().copied());
        Ok(report)
    }
}

/// [`GradCheck::run`] with the defaults: detaches frozen (the derivative the loss claims).
pub fn check_gradients(
    f: impl Fn(&mut Tape<f64>, &[Var]) -> Var,
    inputs: &[Array<f64>],
) -> Result<GradReport, String> {
    GradCheck::default().run(f, inputs)
}

/// [`GradCheck::run`] with detaches recomputed: the loss's true derivative, for
/// losses with no intended stop-gradient (a stray `detach` fails it).
pub fn check_full_gradients(
    f: impl Fn(&mut Tape<f64>, &[Var]) -> Var,
    inputs: &[Array<f64>],
) -> Result<GradReport, String> {
    GradCheck::full().run(f, inputs)
}

/// Op kinds of every node a non-zero gradient went through (module doc).
fn propagated_kinds(
    tape: &Tape<f64>,
    passed: &[bool],
    leaf_grads: &[Array<f64>],
) -> BTreeSet<&'static str> {
    let mut out = BTreeSet::new();
    if leaf_grads.iter().any(|g| g.iter().any(|&x| x != 0.0)) {
        out.insert("leaf");
    }
    for (i, node) in tape.nodes.iter().enumerate() {
        if !passed.get(i).copied().unwrap_or(false) {
            continue;
        }
        out.insert(node.op.kind());
        node.op.for_each_input(|v| {
            let input = &tape.nodes[v.index()];
            match input.op {
                Op::Constant {} => {
                    out.insert("constant");
                }
                Op::Detach { a } if tape.nodes[a.index()].requires_grad => {
                    out.insert("detach");
                }
                _ => {}
            }
        });
    }
    out
}

/// Op kinds propagated through by every check that passed in this process.
pub fn op_kinds_checked() -> BTreeSet<&'static str> {
    CHECKED.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

/// The stop-gradients of a recorded graph: for every `detach` whose input is
/// differentiable, `(node index, kind of the detached input)`. Constants are
/// data, not listed.
pub fn stop_gradients<F: Scalar>(tape: &Tape<F>) -> Vec<(usize, &'static str)> {
    tape.nodes
        .iter()
        .enumerate()
        .filter_map(|(i, n)| match n.op {
            Op::Detach { a } if tape.nodes[a.index()].requires_grad => {
                Some((i, tape.nodes[a.index()].op.kind()))
            }
            _ => None,
        })
        .collect()
}

/// Number of nodes of each op kind in a recorded graph.
pub fn op_counts<F: Scalar>(tape: &Tape<F>) -> std::collections::BTreeMap<&'static str, usize> {
    let mut m = std::collections::BTreeMap::new();
    for n in &tape.nodes {
        *m.entry(n.op.kind()).or_insert(0) += 1;
    }
    m
}

/// Largest f32-vs-f64 discrepancies of one graph ([`compare_f32`]).
#[derive(Clone, Debug, Default)]
pub struct F32Report {
    /// Largest `|y32 − y64| / (|y64| + s)` over every node's value, `s` = the
    /// node's mean absolute value (so entries near 0 are judged at the node's scale).
    pub max_value_err: f64,
    /// The same over every leaf's gradient.
    pub max_grad_err: f64,
}

/// Rebuilds the graph of `f` (recorded in f64 on `inputs`) op by op on a
/// `Tape<f32>` from the f32-rounded inputs and constants, and compares every
/// node's value and every leaf's gradient with the f64 ones. Passes when both
/// relative errors of [`F32Report`] are ≤ `tol`; `Err` names the node and op.
pub fn compare_f32(
    f: impl Fn(&mut Tape<f64>, &[Var]) -> Var,
    inputs: &[Array<f64>],
    tol: f64,
) -> Result<F32Report, String> {
    let mut t64 = Tape::new();
    let vars: Vec<Var> = inputs.iter().map(|x| t64.leaf(x.clone())).collect();
    let loss = f(&mut t64, &vars);
    let g64 = t64.backward(loss);
    let t32 = replay::<f32>(&t64);
    let g32 = t32.backward(loss);
    let mut rep = F32Report::default();
    for (i, (n64, n32)) in t64.nodes.iter().zip(&t32.nodes).enumerate() {
        let e = rel_err(&n32.value, &n64.value);
        let ok = e <= tol;
        if !ok {
            return Err(format!(
                "node {i} ({}): f32 value off by {e:.3e} (relative) > {tol:e}",
                n64.op.kind()
            ));
        }
        rep.max_value_err = rep.max_value_err.max(e);
    }
    for &v in &vars {
        if let (Some(a), Some(b)) = (g32.get(v), g64.get(v)) {
            let e = rel_err(a, b);
            let ok = e <= tol;
            if !ok {
                return Err(format!(
                    "leaf {}: f32 gradient off by {e:.3e} (relative) > {tol:e}",
                    v.index()
                ));
            }
            rep.max_grad_err = rep.max_grad_err.max(e);
        } else if g32.get(v).is_some() != g64.get(v).is_some() {
            return Err(format!(
                "leaf {}: gradient present in one precision only",
                v.index()
            ));
        }
    }
    Ok(rep)
}

/// `max |x − y| / (|y| + mean|y|)` (0 where both are 0).
fn rel_err<F: Scalar>(x: &Array<F>, y: &Array<f64>) -> f64 {
    let s = y.iter().map(|v| v.abs()).sum::<f64>() / y.len().max(1) as f64;
    x.iter().zip(y.iter()).fold(0.0, |m, (&a, &b)| {
        let d = (a.to_f64() - b).abs();
        if d == 0.0 {
            m
        } else {
            m.max(d / (b.abs() + s))
        }
    })
}

/// The graph of `src`, node for node (same `Var` indices), re-executed in `F`
/// from `src`'s leaves and constants rounded to `F`.
fn replay<F: Scalar>(src: &Tape<f64>) -> Tape<F> {
    let mut t = Tape::<F>::with_capacity(src.len());
    let c = |x: f64| F::from_f64(x);
    for node in &src.nodes {
        let want = t.len();
        // ops that record a helper constant first (conv2d's cols, gat_attend's aux)
        // find it already replayed as a constant: drop it and let the op push its own
        let op = &node.op;
        let helper = match op {
            Op::Conv2d { cols, .. } => Some(*cols),
            Op::GatAttend { aux, .. } => Some(*aux),
            _ => None,
        };
        if let Some(h) = helper {
            assert_eq!(
                h.index() + 1,
                want,
                "{}'s helper node is not just before it",
                op.kind()
            );
            t.truncate(h.index());
        }
        use Op::*;
        let _ = match op {
            Leaf {} => t.leaf(node.value.mapv(c)),
            Constant {} => t.constant(node.value.mapv(c)),
            Detach { a } => t.detach(*a),
            Add { a, b } => t.add(*a, *b),
            Sub { a, b } => t.sub(*a, *b),
            Mul { a, b } => t.mul(*a, *b),
            Div { a, b } => t.div(*a, *b),
            Minimum { a, b } => t.minimum(*a, *b),
            Maximum { a, b } => t.maximum(*a, *b),
            Neg { a } => t.neg(*a),
            AddScalar { a, s } => t.add_scalar(*a, c(*s)),
            MulScalar { a, s } => t.mul_scalar(*a, c(*s)),
            Exp { a } => t.exp(*a),
            Log { a } => t.log(*a),
            Sqrt { a } => t.sqrt(*a),
            Square { a } => t.square(*a),
            Tanh { a } => t.tanh(*a),
            Relu { a } => t.relu(*a),
            LeakyRelu { a, slope } => t.leaky_relu(*a, c(*slope)),
            Elu { a, alpha } => t.elu(*a, c(*alpha)),
            Sigmoid { a } => t.sigmoid(*a),
            Clamp { a, lo, hi } => t.clamp(*a, c(*lo), c(*hi)),
            Matmul { a, b } => t.matmul(*a, *b),
            Linear { x, w, b, act } => t.linear(*x, *w, *b, *act),
            Bmm { a, b } => t.bmm(*a, *b),
            Conv2d {
                x,
                w,
                b,
                stride,
                pad,
                ..
            } => t.conv2d(*x, *w, *b, *stride, *pad),
            SumAxis { a, axis, keepdim } => t.sum_axis(*a, *axis, *keepdim),
            MeanAxis { a, axis, keepdim } => t.mean_axis(*a, *axis, *keepdim),
            SumAll { a } => t.sum_all(*a),
            MeanAll { a } => t.mean_all(*a),
            Softmax { a, axis, mask } => t.softmax(*a, *axis, mask.as_ref()),
            LogSoftmax { a, axis, mask } => t.log_softmax(*a, *axis, mask.as_ref()),
            GatAttend { .. } => replay_gat_attend(&mut t, op, src),
            Reshape { a } => t.reshape(*a, node.value.shape()),
            Transpose { a, ax0, ax1 } => t.transpose(*a, *ax0, *ax1),
            Concat { parts, axis } => t.concat(parts, *axis),
            SliceAxis {
                a,
                axis,
                start,
                end,
            } => t.slice_axis(*a, *axis, *start, *end),
            IndexSelect { a, axis, idx } => t.index_select(*a, *axis, idx),
            Gather { a, axis, idx } => t.gather(*a, *axis, idx),
        };
        assert_eq!(
            t.len(),
            want + 1,
            "replay of {} changed the node layout",
            op.kind()
        );
    }
    t
}

/// `gat_attend` of `op` on `t`, its slope read from the aux node of `src`.
fn replay_gat_attend<F: Scalar>(t: &mut Tape<F>, op: &Op, src: &Tape<f64>) -> Var {
    let Op::GatAttend {
        x_self: xs,
        x_nb: xn,
        wa,
        mask,
        aux,
    } = op
    else {
        unreachable!("replay_gat_attend of {}", op.kind())
    };
    let slope = F::from_f64(gat_slope(src.value(*aux)));
    t.gat_attend(*xs, *xn, *wa, mask, slope)
}

/// The LeakyReLU slope recorded in a `gat_attend` aux `[B, N, H, 2]` (factors
/// are 1 or the slope; 1 when every score was positive, where it does not matter).
fn gat_slope(aux: &ArrayD<f64>) -> f64 {
    aux.iter()
        .skip(1)
        .step_by(2)
        .copied()
        .find(|&f| f != 1.0 && f != 0.0)
        .unwrap_or(1.0)
}

/// Row-major multi-index of flat index `j`.
fn unravel(mut j: usize, shape: &[usize]) -> Vec<usize> {
    let mut idx = vec![0; shape.len()];
    for (d, &n) in shape.iter().enumerate().rev() {
        idx[d] = j % n;
        j /= n;
    }
    idx
}
