//! MSSPlace-G (Sec. IV-B, Fig. 3) and the ablations of Table III.
//!
//! - image branch: every camera image through one shared [`Encoder`], then the per-camera
//!   descriptors fused into `d_img`, by a sum (MSSPlace) or by a 1D [`Gem`] over the cameras
//!   (MSSPlace-G);
//! - range branch: the BEV raster of the cloud or scan ([`crate::bev`]) through its own
//!   [`Encoder`] into `d_cloud`;
//! - `d = concat(d̂_img, d̂_cloud) / √2`, each part L2-normalised first, so that `d` has unit
//!   length and both modalities weigh alike in the L2 distances of retrieval.

use crate::bev::{BEV_CHANNELS, BevGeometry};
use crate::encoder::{Encoder, EncoderConfig};
use crate::gem::Gem;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Which branches a model has and how the image descriptors are fused (Table III's rows).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// Cameras only, fused by GeM.
    ImageOnly,
    /// The range branch only (a cloud, or a 2D scan for the laser-only model).
    RangeOnly,
    /// Both branches, camera descriptors summed (the original MSSPlace).
    Mssplace,
    /// Both branches, camera descriptors fused by a 1D GeM (the paper's MSSPlace-G).
    MssplaceG,
}

impl Variant {
    /// Every variant, in Table III's order.
    pub const ALL: [Variant; 4] = [
        Variant::ImageOnly,
        Variant::RangeOnly,
        Variant::Mssplace,
        Variant::MssplaceG,
    ];

    /// Whether the model has the image branch.
    pub fn uses_images(self) -> bool {
        self != Variant::RangeOnly
    }

    /// Whether the model has the range branch.
    pub fn uses_range(self) -> bool {
        self != Variant::ImageOnly
    }

    /// The name used on the command line and in weight files.
    pub fn name(self) -> &'static str {
        match self {
            Variant::ImageOnly => "image-only",
            Variant::RangeOnly => "range-only",
            Variant::Mssplace => "mssplace",
            Variant::MssplaceG => "mssplace-g",
        }
    }
}

impl std::str::FromStr for Variant {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        Variant::ALL
            .into_iter()
            .find(|v| v.name() == text)
            .ok_or_else(|| {
                format!("unknown model {text:?}: expected image-only, range-only, mssplace or mssplace-g")
            })
    }
}

/// Everything that fixes a model's shape and inputs; saved beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Branches and fusion.
    pub variant: Variant,
    /// Cameras per frame the image branch expects (`front`, `back`).
    pub cameras: usize,
    /// Image size the cameras are resampled to, `[width, height]` pixels.
    pub image_size: [usize; 2],
    /// Image encoder.
    pub image_encoder: EncoderConfig,
    /// BEV raster of the range branch.
    pub bev: BevGeometry,
    /// Range encoder.
    pub range_encoder: EncoderConfig,
}

impl ModelConfig {
    /// The shipped shape of `variant`: 64 × 48 images and a 64 × 64 BEV raster of 0.5 m cells,
    /// each through ResNet's stem (a stride-2 convolution and a stride-2 max pool); the image
    /// encoder has three residual stages of 16 to 64 channels (the authors cut ResNet18 after
    /// `layer3`), the range encoder four of 16 to 128; 128 values a branch.
    pub fn new(variant: Variant) -> Self {
        Self {
            variant,
            cameras: 2,
            image_size: [64, 48],
            image_encoder: EncoderConfig {
                input_channels: 3,
                stem_stride: 2,
                stem_pool: true,
                widths: vec![16, 32, 64],
                descriptor: 128,
            },
            bev: BevGeometry::default(),
            range_encoder: EncoderConfig {
                input_channels: BEV_CHANNELS,
                stem_stride: 2,
                stem_pool: true,
                widths: vec![16, 32, 64, 128],
                descriptor: 128,
            },
        }
    }

    /// Length of the fused descriptor.
    pub fn dimension(&self) -> usize {
        let image = if self.variant.uses_images() {
            self.image_encoder.descriptor
        } else {
            0
        };
        let range = if self.variant.uses_range() {
            self.range_encoder.descriptor
        } else {
            0
        };
        image + range
    }

    /// Values of one frame's camera input (`cameras × 3 × height × width`).
    pub fn image_values(&self) -> usize {
        self.cameras * 3 * self.image_size[0] * self.image_size[1]
    }
}

/// The inputs of a batch of frames, as flat channel-major values.
#[derive(Clone, Debug, Default)]
pub struct BatchInput {
    /// Frames in the batch.
    pub frames: usize,
    /// `frames × cameras × 3 × height × width` values in [0, 1] (empty without images).
    pub images: Vec<f32>,
    /// `frames × BEV_CHANNELS × size × size` values (empty without the range branch).
    pub bev: Vec<f32>,
}

/// The descriptors of a batch: each branch's (unit length) and the fused one.
#[derive(Clone, Debug)]
pub struct Descriptors {
    /// `d̂_img`, `[frames, image descriptor]`.
    pub image: Option<Tensor<2>>,
    /// `d̂_cloud`, `[frames, range descriptor]`.
    pub range: Option<Tensor<2>>,
    /// `d`, `[frames, dimension]`.
    pub fused: Tensor<2>,
}

/// An MSSPlace / MSSPlace-G network.
#[derive(Module, Debug)]
pub struct MssPlace {
    image: Option<Encoder>,
    /// The 1D GeM that fuses the camera descriptors (MSSPlace-G); `None` sums them (MSSPlace).
    camera_gem: Option<Gem>,
    range: Option<Encoder>,
}

/// `x / ‖x‖` along the descriptor axis.
fn normalize(x: Tensor<2>) -> Tensor<2> {
    let norm = x.clone().square().sum_dim(1).add_scalar(1e-12).sqrt();
    x / norm
}

impl MssPlace {
    /// A freshly initialised network of `config`'s shape.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let variant = config.variant;
        Self {
            image: variant
                .uses_images()
                .then(|| Encoder::new(&config.image_encoder, device)),
            camera_gem: (variant != Variant::Mssplace).then(|| Gem::new(device)),
            range: variant
                .uses_range()
                .then(|| Encoder::new(&config.range_encoder, device)),
        }
    }

    /// The descriptors of `input` on `device`.
    pub fn forward(
        &self,
        config: &ModelConfig,
        input: &BatchInput,
        device: &Device,
    ) -> Descriptors {
        let frames = input.frames;
        let image = self.image.as_ref().map(|encoder| {
            let [width, height] = config.image_size;
            let cameras = config.cameras;
            let pixels = Tensor::<1>::from_floats(input.images.as_slice(), device).reshape([
                frames * cameras,
                3,
                height,
                width,
            ]);
            let per_camera = encoder.forward(pixels);
            let dimension = config.image_encoder.descriptor;
            let per_camera = per_camera.reshape([frames, cameras, dimension]);
            let fused = match &self.camera_gem {
                Some(gem) => gem.forward(per_camera.swap_dims(1, 2)),
                None => per_camera.sum_dim(1).squeeze_dim(1),
            };
            normalize(fused)
        });
        let range = self.range.as_ref().map(|encoder| {
            let size = config.bev.size;
            let raster = Tensor::<1>::from_floats(input.bev.as_slice(), device).reshape([
                frames,
                BEV_CHANNELS,
                size,
                size,
            ]);
            normalize(encoder.forward(raster))
        });
        let fused = match (&image, &range) {
            (Some(image), Some(range)) => Tensor::cat(vec![image.clone(), range.clone()], 1)
                .mul_scalar(std::f32::consts::FRAC_1_SQRT_2),
            (Some(only), None) | (None, Some(only)) => only.clone(),
            (None, None) => Tensor::zeros([frames, 0], device),
        };
        Descriptors {
            image,
            range,
            fused,
        }
    }
}
