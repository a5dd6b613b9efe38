//! Pure forward kernels, shared by the tape ops and usable with no tape at
//! all (the rollout / inference path). In-place and `_into` variants write
//! into preallocated buffers.

pub use super::conv::conv2d_forward;
pub use super::elementwise::{binary_map, broadcast_shape, reduce_to_shape};
pub use super::matmul::{bmm_into, gemm, linear_into, matmul, matmul_into};
pub use super::softmax::{
    log_softmax_axis_inplace, log_softmax_masked_inplace, softmax_axis_inplace,
    softmax_masked_inplace, MASKED_LOG_PROB,
};
pub use super::unary::{
    clamp_inplace, elu_inplace, leaky_relu_inplace, relu_inplace, sigmoid_inplace, tanh_inplace,
};
