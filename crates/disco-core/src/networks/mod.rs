//! Small networks on ndarray with explicit forward caches and hand-written backward.
//!
//! Every network keeps its parameters in one flat `Vec<f32>`; layers are views into
//! it at fixed offsets. Gradients have the same flat layout, so optimizers, gradient
//! clipping, target updates and saving are operations on plain slices.
//!
//! The one network shape the suite needs, [`Net`], has two inputs:
//! `h0 = relu(enc(obs) + W_m msg + b0)`, then a trunk of linear layers with ReLU
//! between them. The observation encoder is a row gather for one-hot inputs
//! (a 256-way one-hot costs a copy of one row, not a 256-wide product) or a dense
//! linear layer for vector observations. The C-Net is a `Net` without message
//! input; the A-Net has one.

use ndarray::{Array1, Array2, ArrayView2, ArrayViewMut2};
use ndarray_rand::rand_distr::Uniform;
use ndarray_rand::RandomExt;
use serde::{Deserialize, Serialize};

use crate::error::{DiscoError, Result};
use crate::rng::Rng;

pub mod gemm;
pub mod recurrent;

use gemm::{matmul, Init};

mod kernels;
mod layers;
mod net;
mod optim;

pub(crate) use kernels::*;
pub use layers::*;
pub use net::*;
pub use optim::*;

#[cfg(test)]
mod tests;
