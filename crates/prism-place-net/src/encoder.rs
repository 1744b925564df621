//! A small ResNet-style encoder: the backbone of both MSSPlace-G branches.
//!
//! The authors' image branch is ResNet18 cut after `layer3`, a 1×1 convolution and GeM. No
//! pretrained weights can be had here and training runs on a laptop-class CPU, so this is the
//! same shape scaled down: a 3×3 stem, one basic residual block per stage (He et al., CVPR 2016:
//! `y = relu(x̂ + BN(conv(relu(BN(conv(x))))))`, with `x̂` a strided 1×1 projection where the
//! shape changes), each stage halving the resolution and doubling the width, then a 1×1
//! convolution to the descriptor's size and [`Gem`] over the positions. The range branch runs
//! the same encoder over the BEV raster ([`crate::bev`]).

use crate::gem::Gem;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Shape of one encoder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EncoderConfig {
    /// Input channels (3 for RGB, [`crate::bev::BEV_CHANNELS`] for the BEV raster).
    pub input_channels: usize,
    /// Stride of the stem convolution.
    pub stem_stride: usize,
    /// Whether a 3×3 max pool of stride 2 follows the stem (ResNet's stem: a quarter of the
    /// input's resolution at the first stage).
    #[serde(default)]
    pub stem_pool: bool,
    /// Width of each residual stage; every stage but the first halves the resolution.
    pub widths: Vec<usize>,
    /// Length of the output descriptor.
    pub descriptor: usize,
}

/// 3×3 convolution, padding 1, no bias (a batch norm follows).
fn conv3x3(input: usize, output: usize, stride: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([input, output], [3, 3])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .with_bias(false)
        .init(device)
}

/// Strided 1×1 convolution and batch norm: the shortcut of a block that changes the shape.
#[derive(Module, Debug)]
pub struct Projection {
    conv: Conv2d,
    norm: BatchNorm,
}

/// One basic residual block.
#[derive(Module, Debug)]
pub struct BasicBlock {
    conv1: Conv2d,
    norm1: BatchNorm,
    conv2: Conv2d,
    norm2: BatchNorm,
    /// Strided 1×1 projection of the input where the block changes the shape.
    projection: Option<Projection>,
}

impl BasicBlock {
    fn new(input: usize, output: usize, stride: usize, device: &Device) -> Self {
        let projection = (input != output || stride != 1).then(|| Projection {
            conv: Conv2dConfig::new([input, output], [1, 1])
                .with_stride([stride, stride])
                .with_bias(false)
                .init(device),
            norm: BatchNormConfig::new(output).init(device),
        });
        Self {
            conv1: conv3x3(input, output, stride, device),
            norm1: BatchNormConfig::new(output).init(device),
            conv2: conv3x3(output, output, 1, device),
            norm2: BatchNormConfig::new(output).init(device),
            projection,
        }
    }

    fn forward(&self, input: Tensor<4>) -> Tensor<4> {
        let shortcut = match &self.projection {
            Some(projection) => projection
                .norm
                .forward(projection.conv.forward(input.clone())),
            None => input.clone(),
        };
        let x = relu(self.norm1.forward(self.conv1.forward(input)));
        let x = self.norm2.forward(self.conv2.forward(x));
        relu(x + shortcut)
    }
}

/// Stem, residual stages, 1×1 head and GeM: `[batch, channels, h, w]` → `[batch, descriptor]`.
#[derive(Module, Debug)]
pub struct Encoder {
    stem: Conv2d,
    stem_norm: BatchNorm,
    stem_pool: Option<MaxPool2d>,
    blocks: Vec<BasicBlock>,
    head: Conv2d,
    pool: Gem,
}

impl Encoder {
    /// A freshly initialised encoder (Kaiming-uniform weights from burn's seeded generator).
    pub fn new(config: &EncoderConfig, device: &Device) -> Self {
        let first = config.widths.first().copied().unwrap_or(config.descriptor);
        let mut blocks = Vec::with_capacity(config.widths.len());
        let mut width = first;
        for (stage, &next) in config.widths.iter().enumerate() {
            let stride = if stage == 0 { 1 } else { 2 };
            blocks.push(BasicBlock::new(width, next, stride, device));
            width = next;
        }
        Self {
            stem: conv3x3(config.input_channels, first, config.stem_stride, device),
            stem_norm: BatchNormConfig::new(first).init(device),
            stem_pool: config.stem_pool.then(|| {
                MaxPool2dConfig::new([3, 3])
                    .with_strides([2, 2])
                    .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                    .init()
            }),
            blocks,
            head: Conv2dConfig::new([width, config.descriptor], [1, 1]).init(device),
            pool: Gem::new(device),
        }
    }

    /// The descriptors of a batch of inputs (not normalised).
    pub fn forward(&self, input: Tensor<4>) -> Tensor<2> {
        let mut x = relu(self.stem_norm.forward(self.stem.forward(input)));
        if let Some(pool) = &self.stem_pool {
            x = pool.forward(x);
        }
        for block in &self.blocks {
            x = block.forward(x);
        }
        // The head's output may be negative; GeM needs positive activations.
        self.pool.forward_map(relu(self.head.forward(x)))
    }
}
