//! The arena tape: `Var` handles, the closed `Op` enum, the one reverse loop
//! and its one exhaustive backward `match` (each arm calls the rule that sits
//! beside the op's forward in its family file).

use super::matmul::Act;
use super::{
    attention, conv, elementwise, index, matmul, reduce, shape, softmax, unary, Array, Scalar,
};
use ndarray::ArrayD;
use std::sync::Arc;

/// A handle to a node of a [`Tape`]: a plain index, `Copy`, valid until the
/// tape is cleared.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Var(u32);

impl Var {
    /// Position of the node in the tape arena.
    #[inline]
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Defines `Op`, `Op::kind` and `Op::ALL_KINDS` from one list, so the kind
/// list cannot miss a variant (adding a variant adds its kind by construction;
/// the backward `match` in [`backward_node`] then fails to compile until the
/// variant has a rule).
macro_rules! define_ops {
    ($( $(#[doc = $doc:literal])* $name:ident { $($field:ident : $ty:ty),* $(,)? } => $kind:literal, )*) => {
        /// One recorded operation: its input `Var`s and the data its backward
        /// rule needs besides the node's own value. Scalars are kept as `f64`
        /// (exact for `f32` inputs) so `Op` is not generic.
        #[derive(Clone, Debug)]
        pub enum Op {
            $( $(#[doc = $doc])* $name { $($field: $ty),* }, )*
        }

        impl Op {
            /// The kind names of all variants, in declaration order.
            pub const ALL_KINDS: &'static [&'static str] = &[$($kind),*];

            /// Short name of the op (a member of [`Op::ALL_KINDS`]).
            pub fn kind(&self) -> &'static str {
                match self {
                    $( Op::$name { .. } => $kind, )*
                }
            }
        }
    };
}

define_ops! {
    /// Differentiable input (parameter or input); gradients are kept for leaves.
    Leaf {} => "leaf",
    /// Input that never receives a gradient.
    Constant {} => "constant",
    /// Stop-gradient: value of `a`, no gradient flows back.
    Detach { a: Var } => "detach",
    /// `a + b`, broadcasting.
    Add { a: Var, b: Var } => "add",
    /// `a - b`, broadcasting.
    Sub { a: Var, b: Var } => "sub",
    /// `a ⊙ b`, broadcasting.
    Mul { a: Var, b: Var } => "mul",
    /// `a / b`, broadcasting.
    Div { a: Var, b: Var } => "div",
    /// Elementwise `min(a, b)`, broadcasting; ties send the gradient to `a`.
    Minimum { a: Var, b: Var } => "minimum",
    /// Elementwise `max(a, b)`, broadcasting; ties send the gradient to `a`.
    Maximum { a: Var, b: Var } => "maximum",
    /// `-a`.
    Neg { a: Var } => "neg",
    /// `a + s`.
    AddScalar { a: Var, s: f64 } => "add_scalar",
    /// `a · s`.
    MulScalar { a: Var, s: f64 } => "mul_scalar",
    /// `e^a`.
    Exp { a: Var } => "exp",
    /// `ln a`.
    Log { a: Var } => "log",
    /// `√a`.
    Sqrt { a: Var } => "sqrt",
    /// `a²`.
    Square { a: Var } => "square",
    /// `tanh a`.
    Tanh { a: Var } => "tanh",
    /// `max(a, 0)`.
    Relu { a: Var } => "relu",
    /// `a` if `a > 0` else `slope · a`.
    LeakyRelu { a: Var, slope: f64 } => "leaky_relu",
    /// `a` if `a > 0` else `alpha · (e^a − 1)`.
    Elu { a: Var, alpha: f64 } => "elu",
    /// `1 / (1 + e^−a)`.
    Sigmoid { a: Var } => "sigmoid",
    /// `min(max(a, lo), hi)`.
    Clamp { a: Var, lo: f64, hi: f64 } => "clamp",
    /// `[..., k] · [k, m] → [..., m]`.
    Matmul { a: Var, b: Var } => "matmul",
    /// Fused `act(x·w + b)`, `x [..., k]`, `w [k, m]`, `b [m]`.
    Linear { x: Var, w: Var, b: Option<Var>, act: Act } => "linear",
    /// `[B, n, k] · [B, k, m] → [B, n, m]`.
    Bmm { a: Var, b: Var } => "bmm",
    /// 2-D convolution (cross-correlation), im2col + gemm; `cols` is the
    /// constant node holding the forward's patches `[C·kh·kw, B·H'·W']`.
    Conv2d { x: Var, w: Var, b: Option<Var>, stride: usize, pad: usize, cols: Var } => "conv2d",
    /// Sum over one axis.
    SumAxis { a: Var, axis: usize, keepdim: bool } => "sum_axis",
    /// Mean over one axis.
    MeanAxis { a: Var, axis: usize, keepdim: bool } => "mean_axis",
    /// Sum of all elements → shape `[]`.
    SumAll { a: Var } => "sum_all",
    /// Mean of all elements → shape `[]`.
    MeanAll { a: Var } => "mean_all",
    /// Masked softmax over `axis` (mask broadcast to `a`'s shape, true = keep).
    Softmax { a: Var, axis: usize, mask: Option<ArrayD<bool>> } => "softmax",
    /// Masked log-softmax over `axis`.
    LogSoftmax { a: Var, axis: usize, mask: Option<ArrayD<bool>> } => "log_softmax",
    /// Fused factored-GAT attention (`attention.rs`); `aux` holds α and the
    /// LeakyReLU factors `[B, 1+K, H, 2]`.
    GatAttend { x_self: Var, x_nb: Var, wa: Var, mask: ArrayD<bool>, aux: Var } => "gat_attend",
    /// Same elements, new shape.
    Reshape { a: Var } => "reshape",
    /// Swap two axes.
    Transpose { a: Var, ax0: usize, ax1: usize } => "transpose",
    /// Join along an axis.
    Concat { parts: Vec<Var>, axis: usize } => "concat",
    /// `a[.., start..end, ..]` along `axis`.
    SliceAxis { a: Var, axis: usize, start: usize, end: usize } => "slice_axis",
    /// Pick (possibly repeated) indices along `axis`.
    IndexSelect { a: Var, axis: usize, idx: Vec<usize> } => "index_select",
    /// `take_along_axis`: `out[.., j, ..] = a[.., idx[.., j, ..], ..]`.
    Gather { a: Var, axis: usize, idx: ArrayD<usize> } => "gather",
}

impl Op {
    /// Number of variants (`ALL_KINDS.len()`).
    pub const COUNT: usize = Op::ALL_KINDS.len();

    /// Calls `f` on every input `Var` of the op.
    pub fn for_each_input(&self, mut f: impl FnMut(Var)) {
        use Op::*;
        match self {
            Leaf {} | Constant {} => {}
            Detach { a }
            | Neg { a }
            | AddScalar { a, .. }
            | MulScalar { a, .. }
            | Exp { a }
            | Log { a }
            | Sqrt { a }
            | Square { a }
            | Tanh { a }
            | Relu { a }
            | LeakyRelu { a, .. }
            | Elu { a, .. }
            | Sigmoid { a }
            | Clamp { a, .. }
            | SumAxis { a, .. }
            | MeanAxis { a, .. }
            | SumAll { a }
            | MeanAll { a }
            | Softmax { a, .. }
            | LogSoftmax { a, .. }
            | Reshape { a }
            | Transpose { a, .. }
            | SliceAxis { a, .. }
            | IndexSelect { a, .. }
            | Gather { a, .. } => f(*a),
            Add { a, b }
            | Sub { a, b }
            | Mul { a, b }
            | Div { a, b }
            | Minimum { a, b }
            | Maximum { a, b }
            | Matmul { a, b }
            | Bmm { a, b } => {
                f(*a);
                f(*b);
            }
            Conv2d { x, w, b, cols, .. } => {
                f(*cols);
                f(*x);
                f(*w);
                if let Some(b) = b {
                    f(*b);
                }
            }
            Linear { x, w, b, .. } => {
                f(*x);
                f(*w);
                if let Some(b) = b {
                    f(*b);
                }
            }
            GatAttend {
                x_self,
                x_nb,
                wa,
                aux,
                ..
            } => {
                f(*x_self);
                f(*x_nb);
                f(*wa);
                f(*aux);
            }
            Concat { parts, .. } => parts.iter().copied().for_each(f),
        }
    }
}

/// One arena slot: the op that produced it, its value (always standard
/// C-contiguous layout) and whether any leaf reaches it.
#[derive(Clone, Debug)]
pub(crate) struct Node<F: Scalar> {
    pub(crate) op: Op,
    pub(crate) value: Array<F>,
    pub(crate) requires_grad: bool,
}

/// Reverse-mode autodiff tape: an arena of nodes in creation order (so every
/// input precedes its output), no `Rc`/`RefCell`. Build the forward pass with
/// the op methods, then call [`Tape::backward`].
#[derive(Clone, Debug)]
pub struct Tape<F: Scalar> {
    pub(crate) nodes: Vec<Node<F>>,
    /// Gradcheck only: values to return from `detach` calls, in call order.
    pub(crate) frozen_detach: Option<Arc<Vec<Array<F>>>>,
    pub(crate) frozen_next: usize,
}

impl<F: Scalar> Default for Tape<F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: Scalar> Tape<F> {
    /// An empty tape.
    pub fn new() -> Self {
        Tape {
            nodes: Vec::new(),
            frozen_detach: None,
            frozen_next: 0,
        }
    }

    /// An empty tape with room for `n` nodes.
    pub fn with_capacity(n: usize) -> Self {
        Tape {
            nodes: Vec::with_capacity(n),
            frozen_detach: None,
            frozen_next: 0,
        }
    }

    /// Drops all nodes but keeps the arena's capacity (reuse per minibatch).
    /// All `Var`s of this tape become invalid.
    pub fn clear(&mut self) {
        self.nodes.clear();
        self.frozen_next = 0;
    }

    /// Drops every node from index `len` on (e.g. keep the parameter leaves
    /// recorded first and rebuild the rest per minibatch). Vars `< len` stay valid.
    pub fn truncate(&mut self, len: usize) {
        self.nodes.truncate(len);
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Allocated node slots (kept by `clear` / `truncate`).
    pub fn nodes_capacity(&self) -> usize {
        self.nodes.capacity()
    }

    /// True when no node is recorded.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Records a differentiable input (parameter or input data).
    pub fn leaf(&mut self, value: Array<F>) -> Var {
        self.push(Op::Leaf {}, value)
    }

    /// Records an input that never receives a gradient.
    pub fn constant(&mut self, value: Array<F>) -> Var {
        self.push(Op::Constant {}, value)
    }

    /// The value of `v` (standard layout).
    #[inline]
    pub fn value(&self, v: Var) -> &Array<F> {
        &self.nodes[v.index()].value
    }

    /// The shape of `v`.
    #[inline]
    pub fn shape(&self, v: Var) -> &[usize] {
        self.nodes[v.index()].value.shape()
    }

    /// The value of a one-element tensor (any shape with one element).
    pub fn scalar(&self, v: Var) -> F {
        let x = self.value(v);
        assert_eq!(x.len(), 1, "scalar() of a tensor of shape {:?}", x.shape());
        x.iter().copied().next().expect("one element")
    }

    /// The op that produced `v`.
    pub fn op(&self, v: Var) -> &Op {
        &self.nodes[v.index()].op
    }

    /// Whether some leaf reaches `v` (i.e. `backward` may give it a gradient).
    pub fn requires_grad(&self, v: Var) -> bool {
        self.nodes[v.index()].requires_grad
    }

    /// Appends a node. Makes the value standard layout if it is not already.
    pub(crate) fn push(&mut self, op: Op, value: Array<F>) -> Var {
        let requires_grad = match op {
            Op::Leaf {} => true,
            Op::Constant {} | Op::Detach { .. } => false,
            _ => {
                let mut any = false;
                op.for_each_input(|v| any |= self.nodes[v.index()].requires_grad);
                any
            }
        };
        let value = if value.is_standard_layout() {
            value
        } else {
            value.as_standard_layout().into_owned()
        };
        let id = u32::try_from(self.nodes.len()).expect("tape longer than u32::MAX");
        self.nodes.push(Node {
            op,
            value,
            requires_grad,
        });
        Var(id)
    }

    /// Stop-gradient: a copy of `a`'s value through which no gradient flows.
    pub fn detach(&mut self, a: Var) -> Var {
        let value = match &self.frozen_detach {
            Some(frozen) => {
                let v = frozen[self.frozen_next].clone();
                self.frozen_next += 1;
                assert_eq!(
                    v.shape(),
                    self.shape(a),
                    "gradcheck: detach call order changed"
                );
                v
            }
            None => self.value(a).clone(),
        };
        self.push(Op::Detach { a }, value)
    }

    /// Reverse-mode sweep from `loss` (one element). Returns the gradient of
    /// `loss` with respect to every leaf it depends on. Intermediate
    /// gradients are consumed during the sweep (their buffers are reused for
    /// the inputs' gradients) and are not returned.
    pub fn backward(&self, loss: Var) -> Grads<F> {
        self.backward_traced(loss, None)
    }

    /// [`Tape::backward`] that, with `passed = Some(flags)` (gradcheck only), sets
    /// `flags[i]` when node `i`'s backward rule handed a non-zero gradient to an input.
    /// The arithmetic is the same either way.
    pub(crate) fn backward_traced(
        &self,
        loss: Var,
        mut passed: Option<&mut Vec<bool>>,
    ) -> Grads<F> {
        let n = self.nodes.len();
        if let Some(p) = passed.as_deref_mut() {
            *p = vec![false; n];
        }
        let mut grads: Vec<Option<Array<F>>> = (0..n).map(|_| None).collect();
        let lv = self.value(loss);
        assert_eq!(
            lv.len(),
            1,
            "backward() needs a one-element loss, got shape {:?}",
            lv.shape()
        );
        if self.nodes[loss.index()].requires_grad {
            grads[loss.index()] = Some(Array::from_elem(lv.raw_dim(), F::one()));
        }
        for i in (0..=loss.index()).rev() {
            let node = &self.nodes[i];
            if !node.requires_grad || matches!(node.op, Op::Leaf {}) {
                continue;
            }
            let Some(g) = grads[i].take() else { continue };
            let mut acc = Acc {
                nodes: &self.nodes,
                grads: &mut grads,
                nonzero: passed.as_ref().map(|_| false),
            };
            backward_node(&mut acc, &node.op, Var(i as u32), g);
            if let (Some(p), Some(nz)) = (passed.as_deref_mut(), acc.nonzero) {
                p[i] = nz;
            }
        }
        Grads { grads }
    }
}

/// The single exhaustive backward dispatch: one arm per `Op` variant, no
/// wildcard, so a new variant without a rule is a compile error. `g` is the
/// (owned) gradient of `out`; rules may reuse its buffer.
fn backward_node<F: Scalar>(acc: &mut Acc<'_, F>, op: &Op, out: Var, g: Array<F>) {
    use Op::*;
    match op {
        Leaf {} | Constant {} => {}
        Detach { .. } => {}
        Add { a, b } => elementwise::add_backward(acc, g, *a, *b, false),
        Sub { a, b } => elementwise::add_backward(acc, g, *a, *b, true),
        Mul { a, b } => elementwise::mul_backward(acc, g, *a, *b),
        Div { a, b } => elementwise::div_backward(acc, g, *a, *b, out),
        Minimum { a, b } => elementwise::min_max_backward(acc, g, *a, *b, false),
        Maximum { a, b } => elementwise::min_max_backward(acc, g, *a, *b, true),
        Neg { a } => elementwise::neg_backward(acc, g, *a),
        AddScalar { a, .. } => acc.add(*a, g),
        MulScalar { a, s } => elementwise::mul_scalar_backward(acc, g, *a, *s),
        Exp { a } => unary::exp_backward(acc, g, *a, out),
        Log { a } => unary::log_backward(acc, g, *a),
        Sqrt { a } => unary::sqrt_backward(acc, g, *a, out),
        Square { a } => unary::square_backward(acc, g, *a),
        Tanh { a } => unary::tanh_backward(acc, g, *a, out),
        Relu { a } => unary::relu_backward(acc, g, *a, out),
        LeakyRelu { a, slope } => unary::leaky_relu_backward(acc, g, *a, *slope),
        Elu { a, alpha } => unary::elu_backward(acc, g, *a, *alpha, out),
        Sigmoid { a } => unary::sigmoid_backward(acc, g, *a, out),
        Clamp { a, lo, hi } => unary::clamp_backward(acc, g, *a, *lo, *hi),
        Matmul { a, b } => matmul::matmul_backward(acc, g, *a, *b),
        Bmm { a, b } => matmul::bmm_backward(acc, g, *a, *b),
        Linear { x, w, b, act } => matmul::linear_backward(acc, g, *x, *w, *b, *act, out),
        Conv2d {
            x,
            w,
            b,
            stride,
            pad,
            cols,
        } => conv::conv2d_backward(acc, g, *x, *w, *b, *stride, *pad, *cols),
        SumAxis { a, axis, keepdim } => {
            reduce::sum_axis_backward(acc, g, *a, *axis, *keepdim, false)
        }
        MeanAxis { a, axis, keepdim } => {
            reduce::sum_axis_backward(acc, g, *a, *axis, *keepdim, true)
        }
        SumAll { a } => reduce::sum_all_backward(acc, g, *a, false),
        MeanAll { a } => reduce::sum_all_backward(acc, g, *a, true),
        Softmax { a, axis, mask } => {
            softmax::softmax_backward(acc, g, *a, *axis, mask.as_ref(), out)
        }
        LogSoftmax { a, axis, mask } => {
            softmax::log_softmax_backward(acc, g, *a, *axis, mask.as_ref(), out)
        }
        GatAttend {
            x_self,
            x_nb,
            wa,
            mask,
            aux,
        } => attention::gat_attend_backward(acc, g, *x_self, *x_nb, *wa, mask, *aux),
        Reshape { a } => shape::reshape_backward(acc, g, *a),
        Transpose { a, ax0, ax1 } => shape::transpose_backward(acc, g, *a, *ax0, *ax1),
        Concat { parts, axis } => shape::concat_backward(acc, g, parts, *axis),
        SliceAxis {
            a,
            axis,
            start,
            end,
        } => shape::slice_axis_backward(acc, g, *a, *axis, *start, *end),
        IndexSelect { a, axis, idx } => index::index_select_backward(acc, g, *a, *axis, idx),
        Gather { a, axis, idx } => index::gather_backward(acc, g, *a, *axis, idx),
    }
}

/// What a backward rule sees: the forward values (read-only) and the
/// gradient slots it accumulates into.
pub(crate) struct Acc<'a, F: Scalar> {
    nodes: &'a [Node<F>],
    grads: &'a mut [Option<Array<F>>],
    /// Gradcheck only: set when a contribution with a non-zero entry is added.
    nonzero: Option<bool>,
}

impl<'a, F: Scalar> Acc<'a, F> {
    /// Whether `v` needs a gradient (some leaf reaches it).
    #[inline]
    pub(crate) fn wants(&self, v: Var) -> bool {
        self.nodes[v.index()].requires_grad
    }

    /// Forward value of `v` (borrowed from the tape, not from `self`).
    #[inline]
    pub(crate) fn val(&self, v: Var) -> &'a Array<F> {
        &self.nodes[v.index()].value
    }

    /// Accumulates `g` into `v`'s gradient: moved in when it is the first
    /// contribution, added in place otherwise. Ignored if `v` wants none.
    /// Stored gradients are always in standard layout.
    #[inline]
    pub(crate) fn add(&mut self, v: Var, g: Array<F>) {
        if !self.wants(v) {
            return;
        }
        if let Some(nz) = self.nonzero.as_mut() {
            *nz |= g.iter().any(|x| *x != F::zero());
        }
        debug_assert_eq!(g.shape(), self.val(v).shape(), "gradient shape of {:?}", v);
        // Rules may rely on standard-layout gradients (reshape, gemm row views).
        let g = if g.is_standard_layout() {
            g
        } else {
            g.as_standard_layout().into_owned()
        };
        match &mut self.grads[v.index()] {
            Some(acc) => *acc += &g,
            slot @ None => *slot = Some(g),
        }
    }
}

/// Gradients of one backward sweep, indexed by `Var` (leaves only).
#[derive(Clone, Debug)]
pub struct Grads<F: Scalar> {
    grads: Vec<Option<Array<F>>>,
}

impl<F: Scalar> Grads<F> {
    /// Gradient of leaf `v`; `None` if no gradient reached it (or `v` is not a leaf).
    pub fn get(&self, v: Var) -> Option<&Array<F>> {
        self.grads.get(v.index()).and_then(Option::as_ref)
    }

    /// Moves the gradient of `v` out.
    pub fn take(&mut self, v: Var) -> Option<Array<F>> {
        self.grads.get_mut(v.index()).and_then(Option::take)
    }
}
