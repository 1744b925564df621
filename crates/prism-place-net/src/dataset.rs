//! Training and evaluation frames from simulated buildings (`prism-sim`), with the pair labels
//! of the paper's training (Sec. IV-B): positives within 3 m, negatives beyond 10 m or in
//! another building, everything in between ignored.
//!
//! A range sensor that sees less than all around adds one condition to a positive: the two
//! views must overlap by at least half, `|Δyaw| ≤ fov / 2`. A 180° laser facing the other
//! way at the same spot sees none of the same walls, and a positive that no descriptor can
//! match would only be noise to the batch-hard mining (such pairs are ignored instead).
//! The cameras get the same rule for the image branch's own loss ([`PlaceDataset::image_pairs`]):
//! every camera of one frame must look within half a field of view of some camera of the
//! other, so for the front and back cameras a turn of 90° is no positive of the image branch
//! while one of 180° is (the cameras swap, and the fusion does not depend on their order).
//!
//! Every frame of a world is rendered once, at the poses of [`prism_sim::spots::grid_poses`]
//! (four yaws a spot), and kept as the network's inputs: the BEV raster and the camera images
//! resampled to the model's size. Worlds are split by building by the caller: validation and
//! test worlds are never trained on.

use crate::bev::rasterize;
use crate::model::{BatchInput, ModelConfig};
use crate::triplet::Pair;
use prism_sim::sensors::{RangeSensor, RgbCameras, SensorConfig};
use prism_sim::world::World;
use prism_topomap::CameraImage;
use prism_topomap::config::GridConfig;
use rand::SeedableRng;
use rand::rngs::StdRng;

/// Frames nearer than this are the same place, metres.
pub const POSITIVE_DISTANCE: f64 = 3.0;
/// Frames farther than this (or in another world) are different places, metres.
pub const NEGATIVE_DISTANCE: f64 = 10.0;

/// One rendered frame.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Index of its world in the dataset.
    pub world: usize,
    /// Index of its spot (the frames of one spot differ only in yaw).
    pub spot: usize,
    /// Position in its world, metres.
    pub position: [f64; 2],
    /// Heading in its world, radians.
    pub yaw: f64,
    /// Camera input (`ModelConfig::image_values` values; empty when the model has no images).
    pub images: Vec<f32>,
    /// BEV raster (empty when the model has no range branch).
    pub bev: Vec<f32>,
}

/// The frames of some worlds.
#[derive(Clone, Debug, Default)]
pub struct PlaceDataset {
    /// The worlds' names, by index.
    pub worlds: Vec<String>,
    /// All frames, world by world.
    pub samples: Vec<Sample>,
    /// The largest heading difference of two frames of one place, radians (half the range
    /// sensor's field of view; π for one that sees all around).
    pub max_view_turn: f64,
    /// The cameras' yaws in the robot frame and half their horizontal field of view,
    /// radians, for the image branch's positives.
    pub cameras: (Vec<f64>, f64),
}

/// Half the horizontal field of view of the range sensor of `sensors`, radians.
fn max_view_turn(sensors: &SensorConfig) -> f64 {
    match sensors.range_sensor {
        RangeSensor::Laser => (0.5 * sensors.laser.fov_deg.to_radians()).min(std::f64::consts::PI),
        RangeSensor::DepthCameras | RangeSensor::Lidar => std::f64::consts::PI,
    }
}

/// The camera input of a frame: each of the first `config.cameras` images resampled to
/// `config.image_size` (bilinear), channel-major, in [0, 1]; missing cameras are zeros.
pub fn image_values(images: &[CameraImage], config: &ModelConfig) -> Vec<f32> {
    let [width, height] = config.image_size;
    let mut values = vec![0.0f32; config.image_values()];
    let plane = width * height;
    for (camera, image) in images.iter().take(config.cameras).enumerate() {
        let (w, h) = (image.width as usize, image.height as usize);
        if w == 0 || h == 0 || image.rgb.len() < w * h * 3 {
            continue;
        }
        let out = &mut values[camera * 3 * plane..(camera + 1) * 3 * plane];
        for v in 0..height {
            let y = ((v as f64 + 0.5) * h as f64 / height as f64 - 0.5).clamp(0.0, (h - 1) as f64);
            let (y0, fy) = (y.floor() as usize, y.fract() as f32);
            let y1 = (y0 + 1).min(h - 1);
            for u in 0..width {
                let x =
                    ((u as f64 + 0.5) * w as f64 / width as f64 - 0.5).clamp(0.0, (w - 1) as f64);
                let (x0, fx) = (x.floor() as usize, x.fract() as f32);
                let x1 = (x0 + 1).min(w - 1);
                for channel in 0..3 {
                    let at =
                        |xx: usize, yy: usize| f32::from(image.rgb[(yy * w + xx) * 3 + channel]);
                    let top = at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx;
                    let bottom = at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx;
                    out[channel * plane + v * width + u] = (top * (1.0 - fy) + bottom * fy) / 255.0;
                }
            }
        }
    }
    values
}

impl PlaceDataset {
    /// Renders every frame of `worlds` with `sensors` (range noise seeded by `seed`), spots
    /// `spacing` metres apart; `progress` is called after each world with (done, total).
    pub fn render(
        worlds: &[World],
        sensors: &SensorConfig,
        config: &ModelConfig,
        band: &GridConfig,
        spacing: f64,
        seed: u64,
        mut progress: impl FnMut(usize, usize),
    ) -> Self {
        let mut dataset = Self {
            max_view_turn: max_view_turn(sensors),
            cameras: (
                RgbCameras::CAMERAS.iter().map(|c| c.1).collect(),
                0.5 * sensors.rgb.hfov_deg.to_radians(),
            ),
            ..Self::default()
        };
        let mut rng = StdRng::seed_from_u64(seed);
        for (world_index, world) in worlds.iter().enumerate() {
            dataset.worlds.push(world.name().to_string());
            for (index, pose) in prism_sim::spots::grid_poses(world, spacing)
                .into_iter()
                .enumerate()
            {
                let range = sensors.measure(world, pose, &mut rng);
                let images = if config.variant.uses_images() {
                    image_values(&sensors.images(world, pose), config)
                } else {
                    Vec::new()
                };
                let bev = if config.variant.uses_range() {
                    rasterize(&range, config.bev, band)
                } else {
                    Vec::new()
                };
                dataset.samples.push(Sample {
                    world: world_index,
                    spot: index / 4,
                    position: [pose.x, pose.y],
                    yaw: pose.theta,
                    images,
                    bev,
                });
            }
            progress(world_index + 1, worlds.len());
        }
        dataset
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// How frames `a` and `b` relate.
    pub fn pair(&self, a: usize, b: usize) -> Pair {
        let (sa, sb) = (&self.samples[a], &self.samples[b]);
        if a == b {
            return Pair::Ignored;
        }
        if sa.world != sb.world {
            return Pair::Different;
        }
        let distance = (sa.position[0] - sb.position[0]).hypot(sa.position[1] - sb.position[1]);
        let turn = prism_topomap::pose::wrap_angle(sa.yaw - sb.yaw).abs();
        if distance < POSITIVE_DISTANCE {
            if turn <= self.max_view_turn + 1e-9 {
                Pair::Same
            } else {
                Pair::Ignored
            }
        } else if distance > NEGATIVE_DISTANCE {
            Pair::Different
        } else {
            Pair::Ignored
        }
    }

    /// The pair labels of frames `indices`, row-major.
    pub fn pairs(&self, indices: &[usize]) -> Vec<Pair> {
        indices
            .iter()
            .flat_map(|&a| indices.iter().map(move |&b| (a, b)))
            .map(|(a, b)| self.pair(a, b))
            .collect()
    }

    /// Whether every camera of a frame turned by `turn` looks within half a field of view
    /// of some camera of the unturned frame: `∀i ∃j |wrap(turn + y_i − y_j)| ≤ fov / 2`.
    fn cameras_overlap(&self, turn: f64) -> bool {
        let (yaws, half_fov) = &self.cameras;
        yaws.iter().all(|yi| {
            yaws.iter()
                .any(|yj| prism_topomap::pose::wrap_angle(turn + yi - yj).abs() <= half_fov + 1e-9)
        })
    }

    /// The pair labels of frames `indices` for the image branch's loss: their `pairs`
    /// ([`Self::pairs`]), with the positives whose camera views do not overlap ignored.
    pub fn image_pairs(&self, indices: &[usize], pairs: &[Pair]) -> Vec<Pair> {
        let n = indices.len();
        pairs
            .iter()
            .enumerate()
            .map(|(k, &pair)| {
                let (a, b) = (indices[k / n], indices[k % n]);
                let turn = self.samples[a].yaw - self.samples[b].yaw;
                if pair == Pair::Same && !self.cameras_overlap(turn) {
                    Pair::Ignored
                } else {
                    pair
                }
            })
            .collect()
    }

    /// For every frame, the frames of the same place (positives).
    pub fn positives(&self) -> Vec<Vec<usize>> {
        let mut lists = vec![Vec::new(); self.len()];
        for (a, list) in lists.iter_mut().enumerate() {
            let world = self.samples[a].world;
            for b in 0..self.len() {
                if self.samples[b].world == world && self.pair(a, b) == Pair::Same {
                    list.push(b);
                }
            }
        }
        lists
    }

    /// The network input of frames `indices`.
    pub fn batch(&self, indices: &[usize]) -> BatchInput {
        let mut input = BatchInput {
            frames: indices.len(),
            ..BatchInput::default()
        };
        for &index in indices {
            input.images.extend_from_slice(&self.samples[index].images);
            input.bev.extend_from_slice(&self.samples[index].bev);
        }
        input
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_and_back_cameras_overlap_after_a_half_turn_but_not_a_quarter() {
        let data = PlaceDataset {
            cameras: (vec![0.0, std::f64::consts::PI], 45f64.to_radians()),
            ..PlaceDataset::default()
        };
        for (degrees, overlap) in [(0.0, true), (40.0, true), (90.0, false), (180.0, true)] {
            let turn = f64::to_radians(degrees);
            assert_eq!(data.cameras_overlap(turn), overlap, "{degrees}°");
            assert_eq!(data.cameras_overlap(-turn), overlap, "-{degrees}°");
        }
    }
}
