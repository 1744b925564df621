//! Poses spread over a world's free space: the frames of the place-recognition datasets
//! (Table III's protocol, Sec. V-A), both for evaluation and for training.

use crate::distance::clearance;
use crate::tour::ROBOT_CLEARANCE;
use crate::world::World;
use prism_topomap::Pose2;

/// Poses on a `spacing`-metre grid over the cells with the robot's clearance, at the yaws 0°,
/// 90°, 180° and 270° each (four poses a spot, consecutive).
pub fn grid_poses(world: &World, spacing: f64) -> Vec<Pose2> {
    let clearance = clearance(world);
    let extent = world.extent();
    let mut poses = Vec::new();
    if !(spacing.is_finite() && spacing > 0.0) {
        return poses;
    }
    let mut y = 0.5 * spacing;
    while y < extent[1] {
        let mut x = 0.5 * spacing;
        while x < extent[0] {
            let open = world.cell_of([x, y]).is_some_and(|(c, r)| {
                world.is_free(c, r) && clearance[world.index(c, r)] >= ROBOT_CLEARANCE
            });
            if open {
                for quarter in 0..4 {
                    poses.push(Pose2::new(
                        x,
                        y,
                        f64::from(quarter) * std::f64::consts::FRAC_PI_2,
                    ));
                }
            }
            x += spacing;
        }
        y += spacing;
    }
    poses
}
