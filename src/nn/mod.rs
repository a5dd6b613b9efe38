//! Layers, the paper's GAT, policy heads, Adam and the named parameter store,
//! assembled into the SPEC §3 actor-critic. Uses only [`crate::tensor`].
//! See `docs/NN.md`.

pub mod actor_critic;
pub mod adam;
pub mod dist;
pub mod encoder;
pub mod gat;
pub mod init;
pub mod kernels;
pub mod layers;
pub mod params;
pub mod tensor_file;

pub use actor_critic::{
    ActOut, ActorCritic, ActorCriticConfig, InferPre, InferWorkspace, PolicyInputs, PolicyOutputs,
};
pub use adam::{clip_grad_norm, collect_grads, Adam, AdamConfig};
pub use dist::MaskedCategoricalTape;
pub use encoder::{EncoderDims, EncoderNames, MapEncoder};
pub use gat::{GatForm, GatLayer, GatPre};
pub use layers::{Activation, Conv2d, Linear, Mlp};
pub use params::{ParamId, ParamStore, ParamsError};
