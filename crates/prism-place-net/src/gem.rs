//! Generalized-mean (GeM) pooling with a learnable exponent (Radenović et al., TPAMI 2019), the
//! pooling of every MSSPlace-G branch (Sec. IV-B):
//!
//! `GeM(x)_c = ( mean_i max(x_{c,i}, ε)^p )^{1/p}`
//!
//! over the spatial positions `i` of channel `c` (a feature map), or over the cameras `i` of a
//! descriptor component (the "G" of MSSPlace-G: a 1D GeM fuses the per-camera descriptors
//! instead of summing them). `p = 1` is average pooling, `p → ∞` max pooling; `p` starts at 3
//! and is trained. The power is computed as `exp(p · ln x)`, which is defined for the clamped
//! `x ≥ ε` and differentiable in both `x` and `p`.

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor};

/// Smallest activation entering the power, which keeps `ln x` finite.
const EPSILON: f64 = 1e-6;
/// Starting exponent, as in the GeM paper and MSSPlace.
const INITIAL_P: f32 = 3.0;

/// GeM pooling over the last axis of a `[batch, channels, positions]` tensor.
#[derive(Module, Debug)]
pub struct Gem {
    /// The exponent `p` (one value).
    pub p: Param<Tensor<1>>,
}

impl Gem {
    /// A GeM layer with `p = 3`.
    pub fn new(device: &Device) -> Self {
        Self {
            p: Param::from_tensor(Tensor::from_floats([INITIAL_P], device)),
        }
    }

    /// `[batch, channels, positions]` → `[batch, channels]`.
    pub fn forward(&self, input: Tensor<3>) -> Tensor<2> {
        let p = self.p.val().reshape([1, 1, 1]);
        let powered = (input.clamp_min(EPSILON).log() * p.clone()).exp();
        let mean = powered.mean_dim(2).clamp_min(EPSILON);
        (mean.log() / p).exp().squeeze_dim(2)
    }

    /// GeM over the spatial positions of a `[batch, channels, height, width]` feature map.
    pub fn forward_map(&self, input: Tensor<4>) -> Tensor<2> {
        let [batch, channels, height, width] = input.dims();
        self.forward(input.reshape([batch, channels, height * width]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gem_lies_between_the_mean_and_the_maximum() {
        let device = Device::flex();
        let gem = Gem::new(&device);
        let input = Tensor::<3>::from_floats([[[1.0, 2.0, 6.0]]], &device);
        let pooled: Vec<f32> = gem.forward(input).into_data().try_to_vec::<f32>().unwrap();
        let expected = ((1.0f32 + 8.0 + 216.0) / 3.0).powf(1.0 / 3.0);
        assert!(
            (pooled[0] - expected).abs() < 1e-4,
            "{pooled:?} vs {expected}"
        );
        assert!(pooled[0] > 3.0 && pooled[0] < 6.0);
    }
}
