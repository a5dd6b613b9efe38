//! Linear, Conv2d and MLP layers. Each keeps the [`ParamId`]s of its tensors
//! in a [`ParamStore`] and has two forwards: `forward_tape` (a minibatch on a
//! [`Tape`]; `vars` from [`ParamStore::to_tape`]) and `infer` (one sample, no tape).

use super::init::{orthogonal_array, orthogonal_linear};
use super::kernels::{self, ConvGeom};
use super::params::{ParamId, ParamStore};
use crate::tensor::{Act, Array, Scalar, Tape, Var};
use ndarray::IxDyn;
use rand::rngs::SmallRng;

/// Fully connected layer `y = x W + b`, `W [in, out]`, `b [out]`.
#[derive(Clone, Debug)]
pub struct Linear {
    /// Weight `[d_in, d_out]` (name `<prefix>.W`).
    pub w: ParamId,
    /// Bias `[d_out]` (name `<prefix>.b`).
    pub b: ParamId,
    pub d_in: usize,
    pub d_out: usize,
}

impl Linear {
    /// Adds `<name>.W` (orthogonal, `gain`) and `<name>.b` (zeros) to `store`.
    pub fn new<F: Scalar>(
        store: &mut ParamStore<F>,
        name: &str,
        d_in: usize,
        d_out: usize,
        gain: f64,
        rng: &mut SmallRng,
    ) -> Self {
        let w = store.add(
            &format!("{name}.W"),
            orthogonal_linear(d_in, d_out, gain, rng),
        );
        let b = store.add(&format!("{name}.b"), Array::zeros(IxDyn(&[d_out])));
        Linear { w, b, d_in, d_out }
    }

    /// `x [B, d_in] -> [B, d_out]` (one fused tape node).
    pub fn forward_tape<F: Scalar>(&self, tape: &mut Tape<F>, vars: &[Var], x: Var) -> Var {
        self.forward_tape_act(tape, vars, x, Activation::Identity)
    }

    /// `act(x W + b)`: `x [B, d_in] -> [B, d_out]`, one fused tape node
    /// (matmul, bias and activation with one backward rule).
    pub fn forward_tape_act<F: Scalar>(
        &self,
        tape: &mut Tape<F>,
        vars: &[Var],
        x: Var,
        act: Activation,
    ) -> Var {
        tape.linear(x, vars[self.w], Some(vars[self.b]), act.fused())
    }

    /// One sample: `x [d_in] -> out [d_out]`.
    pub fn infer<F: Scalar>(&self, store: &ParamStore<F>, x: &[F], out: &mut [F]) {
        kernels::linear_vec(x, store.slice(self.w), store.slice(self.b), out);
    }
}

/// 2-D convolution, square kernel, `W [O, C, k, k]`, `b [O]`.
#[derive(Clone, Debug)]
pub struct Conv2d {
    /// Weight `[c_out, c_in, k, k]` (name `<prefix>.W`).
    pub w: ParamId,
    /// Bias `[c_out]` (name `<prefix>.b`).
    pub b: ParamId,
    pub c_in: usize,
    pub c_out: usize,
    pub k: usize,
    pub stride: usize,
    pub pad: usize,
}

impl Conv2d {
    /// Adds `<name>.W` (orthogonal on `[O, C*k*k]`, `gain`) and `<name>.b` (zeros).
    #[allow(clippy::too_many_arguments)]
    pub fn new<F: Scalar>(
        store: &mut ParamStore<F>,
        name: &str,
        c_in: usize,
        c_out: usize,
        k: usize,
        stride: usize,
        pad: usize,
        gain: f64,
        rng: &mut SmallRng,
    ) -> Self {
        let w = store.add(
            &format!("{name}.W"),
            orthogonal_array(&[c_out, c_in, k, k], gain, rng),
        );
        let b = store.add(&format!("{name}.b"), Array::zeros(IxDyn(&[c_out])));
        Conv2d {
            w,
            b,
            c_in,
            c_out,
            k,
            stride,
            pad,
        }
    }

    /// Geometry for an `h x w` input.
    pub fn geom(&self, h: usize, w: usize) -> ConvGeom {
        ConvGeom {
            c: self.c_in,
            h,
            w,
            o: self.c_out,
            k: self.k,
            stride: self.stride,
            pad: self.pad,
        }
    }

    /// `x [B, C, H, W] -> [B, O, H', W']`.
    pub fn forward_tape<F: Scalar>(&self, tape: &mut Tape<F>, vars: &[Var], x: Var) -> Var {
        tape.conv2d(x, vars[self.w], Some(vars[self.b]), self.stride, self.pad)
    }

    /// One sample `x [C, h, w] -> out [O, h', w']`; `cols` is scratch of
    /// `geom(h, w).cols_len()` values.
    pub fn infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        g: &ConvGeom,
        x: &[F],
        cols: &mut [F],
        out: &mut [F],
    ) {
        kernels::conv2d_single(g, x, store.slice(self.w), store.slice(self.b), cols, out);
    }
}

/// Elementwise nonlinearity after a layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    Relu,
    Tanh,
    Identity,
}

impl Activation {
    /// On the tape.
    pub fn tape<F: Scalar>(self, tape: &mut Tape<F>, x: Var) -> Var {
        match self {
            Activation::Relu => tape.relu(x),
            Activation::Tanh => tape.tanh(x),
            Activation::Identity => x,
        }
    }

    /// The tape's fused-activation tag.
    pub fn fused(self) -> Act {
        match self {
            Activation::Relu => Act::Relu,
            Activation::Tanh => Act::Tanh,
            Activation::Identity => Act::Identity,
        }
    }

    /// In place on a slice.
    pub fn apply<F: Scalar>(self, x: &mut [F]) {
        match self {
            Activation::Relu => kernels::relu_inplace(x),
            Activation::Tanh => kernels::tanh_inplace(x),
            Activation::Identity => {}
        }
    }
}

/// Stack of [`Linear`] layers, each followed by `act` (also the last one).
#[derive(Clone, Debug)]
pub struct Mlp {
    pub layers: Vec<Linear>,
    pub act: Activation,
}

impl Mlp {
    /// Layers `<name>.fc1, <name>.fc2, ...` of widths `dims[0] -> dims[1] -> ...`, orthogonal `gain`.
    pub fn new<F: Scalar>(
        store: &mut ParamStore<F>,
        name: &str,
        dims: &[usize],
        act: Activation,
        gain: f64,
        rng: &mut SmallRng,
    ) -> Self {
        let layers = dims
            .windows(2)
            .enumerate()
            .map(|(i, w)| Linear::new(store, &format!("{name}.fc{}", i + 1), w[0], w[1], gain, rng))
            .collect();
        Mlp { layers, act }
    }

    /// Output width.
    pub fn d_out(&self) -> usize {
        self.layers.last().expect("non-empty MLP").d_out
    }

    /// `x [B, dims[0]] -> [B, dims[last]]`.
    pub fn forward_tape<F: Scalar>(&self, tape: &mut Tape<F>, vars: &[Var], mut x: Var) -> Var {
        for l in &self.layers {
            x = l.forward_tape_act(tape, vars, x, self.act);
        }
        x
    }

    /// One sample; `bufs` from [`Mlp::buffers`]. Returns the output slice (the last buffer).
    pub fn infer<'a, F: Scalar>(
        &self,
        store: &ParamStore<F>,
        x: &[F],
        bufs: &'a mut [Vec<F>],
    ) -> &'a [F] {
        for (i, l) in self.layers.iter().enumerate() {
            let (done, rest) = bufs.split_at_mut(i);
            let input: &[F] = if i == 0 { x } else { &done[i - 1] };
            l.infer(store, input, &mut rest[0]);
            self.act.apply(&mut rest[0]);
        }
        &bufs[self.layers.len() - 1]
    }

    /// One zeroed buffer per layer output.
    pub fn buffers<F: Scalar>(&self) -> Vec<Vec<F>> {
        self.layers
            .iter()
            .map(|l| vec![F::zero(); l.d_out])
            .collect()
    }
}
