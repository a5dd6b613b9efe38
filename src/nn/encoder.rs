//! The observation encoder (SPEC §3, paper Fig. 5), one for the GAT actor-critic and MAPPO's
//! actor: the local map `[B, C, G, G]` through conv 3×3 stride 2 → ReLU → conv 3×3 stride 2 →
//! ReLU → flatten → linear → ReLU, beside the features `[B, n_feat]` through a ReLU MLP, the two
//! concatenated into `g = [cnn ‖ mlp]` `[B, cnn_out + mlp]`.
//!
//! Two paths as every layer here: [`MapEncoder::forward_tape`] (training minibatch) and
//! [`MapEncoder::infer`] (one sample, no allocation, into an [`EncoderWorkspace`]).

use super::kernels::{self, ConvGeom};
use super::layers::{Activation, Conv2d, Linear, Mlp};
use super::params::ParamStore;
use crate::tensor::{Scalar, Tape, Var};
use rand::rngs::SmallRng;

/// Sizes of the encoder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EncoderDims {
    /// Map channels C (2: coverage and visited).
    pub map_channels: usize,
    /// Map side G.
    pub grid: usize,
    /// Channels of conv1 and conv2.
    pub conv1: usize,
    pub conv2: usize,
    /// Width of the CNN's linear output.
    pub cnn_out: usize,
    /// Feature length and the feature MLP's width (two layers).
    pub n_feat: usize,
    pub mlp: usize,
}

impl EncoderDims {
    /// Map side after one 3×3 stride-2 pad-1 convolution of side `n`.
    pub fn conv_side(n: usize) -> usize {
        kernels::conv_out_size(n, 3, 2, 1)
    }

    /// Map sides after conv1 and after conv2.
    pub fn conv_sides(&self) -> (usize, usize) {
        let s1 = Self::conv_side(self.grid);
        (s1, Self::conv_side(s1))
    }

    /// Flattened conv2 output, the CNN linear's input.
    pub fn cnn_flat(&self) -> usize {
        let (_, s2) = self.conv_sides();
        self.conv2 * s2 * s2
    }

    /// Width of `g`: `cnn_out + mlp`.
    pub fn d_g(&self) -> usize {
        self.cnn_out + self.mlp
    }
}

/// Parameter names of the four layers (the checkpoints' tensor names; docs/PARAMS_SCHEMA.md).
#[derive(Clone, Copy, Debug)]
pub struct EncoderNames {
    pub conv1: &'static str,
    pub conv2: &'static str,
    pub cnn_fc: &'static str,
    pub feat: &'static str,
}

/// Map CNN + feature MLP → `g [B, cnn_out + mlp]`.
#[derive(Clone, Debug)]
pub struct MapEncoder {
    pub dims: EncoderDims,
    pub conv1: Conv2d,
    pub conv2: Conv2d,
    pub cnn_fc: Linear,
    pub feat_mlp: Mlp,
}

/// Preallocated scratch of [`MapEncoder::infer`].
#[derive(Clone, Debug)]
pub struct EncoderWorkspace<F> {
    geom1: ConvGeom,
    geom2: ConvGeom,
    cols: Vec<F>,
    c1: Vec<F>,
    c2: Vec<F>,
    feat: Vec<Vec<F>>,
}

impl MapEncoder {
    /// Adds the layers to `s` in the order conv1, conv2, CNN linear, feature MLP (orthogonal
    /// init with `gain`, zero biases; the draws of `r` in that order).
    pub fn new<F: Scalar>(
        s: &mut ParamStore<F>,
        names: EncoderNames,
        dims: EncoderDims,
        gain: f64,
        r: &mut SmallRng,
    ) -> Self {
        let d = dims;
        let conv1 = Conv2d::new(s, names.conv1, d.map_channels, d.conv1, 3, 2, 1, gain, r);
        let conv2 = Conv2d::new(s, names.conv2, d.conv1, d.conv2, 3, 2, 1, gain, r);
        let cnn_fc = Linear::new(s, names.cnn_fc, d.cnn_flat(), d.cnn_out, gain, r);
        let feat_mlp = Mlp::new(
            s,
            names.feat,
            &[d.n_feat, d.mlp, d.mlp],
            Activation::Relu,
            gain,
            r,
        );
        MapEncoder {
            dims,
            conv1,
            conv2,
            cnn_fc,
            feat_mlp,
        }
    }

    /// Width of `g`.
    pub fn d_g(&self) -> usize {
        self.dims.d_g()
    }

    /// On the tape: `maps [B, C, G, G]`, `feats [B, n_feat]` → `g [B, d_g]`.
    pub fn forward_tape<F: Scalar>(
        &self,
        tape: &mut Tape<F>,
        vars: &[Var],
        maps: Var,
        feats: Var,
    ) -> Var {
        let b = tape.shape(maps)[0];
        let c = self.conv1.forward_tape(tape, vars, maps);
        let c = tape.relu(c);
        let c = self.conv2.forward_tape(tape, vars, c);
        let c = tape.relu(c);
        let c = tape.reshape(c, &[b, self.dims.cnn_flat()]);
        let c = self
            .cnn_fc
            .forward_tape_act(tape, vars, c, Activation::Relu);
        let e = self.feat_mlp.forward_tape(tape, vars, feats);
        tape.concat(&[c, e], 1)
    }

    /// Scratch for [`MapEncoder::infer`] (allocate once, reuse).
    pub fn workspace<F: Scalar>(&self) -> EncoderWorkspace<F> {
        let g = self.dims.grid;
        let (s1, _) = self.dims.conv_sides();
        let g1 = self.conv1.geom(g, g);
        let g2 = self.conv2.geom(s1, s1);
        EncoderWorkspace {
            geom1: g1,
            geom2: g2,
            cols: vec![F::zero(); g1.cols_len().max(g2.cols_len())],
            c1: vec![F::zero(); g1.out_len()],
            c2: vec![F::zero(); g2.out_len()],
            feat: self.feat_mlp.buffers(),
        }
    }

    /// One sample: `map [C·G·G]`, `feats [n_feat]` → `out_g [d_g]`. No allocation.
    pub fn infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        ws: &mut EncoderWorkspace<F>,
        map: &[F],
        feats: &[F],
        out_g: &mut [F],
    ) {
        self.conv1
            .infer(store, &ws.geom1, map, &mut ws.cols, &mut ws.c1);
        kernels::relu_inplace(&mut ws.c1);
        self.conv2
            .infer(store, &ws.geom2, &ws.c1, &mut ws.cols, &mut ws.c2);
        kernels::relu_inplace(&mut ws.c2);
        let (gc, ge) = out_g[..self.d_g()].split_at_mut(self.dims.cnn_out);
        self.cnn_fc.infer(store, &ws.c2, gc);
        kernels::relu_inplace(gc);
        let e = self.feat_mlp.infer(store, feats, &mut ws.feat);
        ge.copy_from_slice(e);
    }
}
